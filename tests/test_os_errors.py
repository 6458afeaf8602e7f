"""The operating system says no: a full disk, a read-only folder, a name too long, a folder where a file
goes. Each is one sentence naming the file and what to do, and the folder keeps what it had.

Each refusal is made for real. A full disk is a small tmpfs, mounted in a mount namespace of its own
(``unshare -m``, so that it never outlives the test), or a limit on file sizes (RLIMIT_FSIZE, with
SIGXFSZ ignored: a write past it fails with EFBIG, as one on a full disk fails with ENOSPC). A read-only
folder is one marked immutable (``chattr +i``: root, as the tests may run, ignores chmod) or, for
another user, chmod'ed; or a read-only bind mount in a namespace of its own.
"""

import contextlib
import math
import os
import resource
import shutil
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import aced_cli
from aced_cli.cli import main
from aced_cli.errors import AcedWarning
from aced_cli.sweeps import launch
from aced_cli.training.checkpoint import load_npz_meta
from aced_cli.training.folder import read_progress
from aced_cli.training.resume import resume

TINY = dict(hidden=(16, 16), batch_size=32, eval_episodes=1, buffer_size=5000)
RUN = dict(env="Pendulum-v1", steps=400, learning_starts=200, eval_every=200, seed=3, quiet=True, **TINY)
TRAIN_FLAGS = "--steps 400 --learning-starts 200 --eval-every 200 --eval-episodes 1 --hidden 16,16".split()


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """A run saved at step 400, to resume to 1,000."""
    out = tmp_path_factory.mktemp("stopped") / "run"
    aced_cli.train(out=out, **RUN)
    return out


def files_of(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def one_sentence(err: str) -> str:
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err.strip()


def aced(*args, cwd=None, preexec_fn=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, ACED_NUMBA="0", COLUMNS="80")
    cmd = [sys.executable, "-m", "aced_cli", *map(str, args)]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, preexec_fn=preexec_fn, timeout=300)


def in_own_mounts(script: str, *args) -> subprocess.CompletedProcess:
    """``sh -c script`` in a mount namespace of its own: its mounts end with it."""
    env = dict(os.environ, ACED_NUMBA="0", COLUMNS="80")
    cmd = ["unshare", "--mount", "--propagation", "private", "sh", "-c", script, "sh", *map(str, args)]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)


def can_mount(tmp_path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = tmp_path / "probe"
    probe.mkdir()
    return in_own_mounts('mount -t tmpfs -o size=64k tmpfs "$1"', probe).returncode == 0


@contextlib.contextmanager
def read_only(folder: Path):
    """``folder`` that no process may write in: chmod for a user, chattr +i for root, who ignores chmod."""
    if os.geteuid() != 0:
        folder.chmod(0o555)
        try:
            yield
        finally:
            folder.chmod(0o755)
        return
    if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", folder], capture_output=True).returncode:
        pytest.skip("root ignores chmod, and chattr +i cannot make a folder immutable here")
    try:
        yield
    finally:
        subprocess.run(["chattr", "-i", folder], check=True)


# ---------------------------------------------------------------------------
# A full disk


def _file_size_limit():  # pragma: no cover  (runs in the child, before exec)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # ignored, it stays ignored across exec
    resource.setrlimit(resource.RLIMIT_FSIZE, (40_000, 40_000))  # below a checkpoint's 46 kB


def _resume_on_a_full_disk(mechanism: str, run: Path, tmp_path: Path) -> tuple[subprocess.CompletedProcess, Path]:
    """``aced train --resume`` of a copy of ``run`` on a disk that fills before its first save; the
    stderr, and the folder as the resume left it."""
    if mechanism == "file-size limit":
        copy = tmp_path / "run"
        shutil.copytree(run, copy)
        return aced("train", "--resume", copy, "--steps", 1000, "--quiet", preexec_fn=_file_size_limit), copy
    if not can_mount(tmp_path):
        pytest.skip("cannot mount a tmpfs here (needs root and unshare)")
    disk, after = tmp_path / "disk", tmp_path / "after"
    disk.mkdir()
    # what the run holds, in tmpfs pages, and 40 kB more: the resume's first checkpoint does not fit beside the last
    held = sum(4096 * math.ceil(p.stat().st_size / 4096) for p in run.iterdir()) + 40 * 1024
    script = (
        'mount -t tmpfs -o size="$1" tmpfs "$2" && cp -a "$3" "$2/run" && cd "$2" && '
        '"$4" -m aced_cli train --resume run --steps 1000 --quiet; code=$?; cp -a "$2/run" "$5"; exit $code'
    )
    return in_own_mounts(script, held, disk, run, sys.executable, after), after


@pytest.mark.parametrize("mechanism", ["file-size limit", "full tmpfs"])
def test_a_resume_on_a_full_disk_says_so_keeps_its_checkpoint_and_resumes_once_there_is_room(
    mechanism, stopped, tmp_path
):
    done, folder = _resume_on_a_full_disk(mechanism, stopped, tmp_path)
    assert done.returncode == 2, done.stderr
    err = one_sentence(done.stderr)
    reason = "File too large; raise the limit on file sizes" if mechanism == "file-size limit" else "No space left"
    assert err.startswith("aced: error: cannot write ") and reason in err, err
    assert ".npz: " in err and "resume from its last checkpoint with: aced train --resume " in err, err
    # nothing half-written: the checkpoint and buffer of step 400, no temp file, no buffer of the failed save
    assert load_npz_meta(folder / "checkpoint.npz")["step"] == 400
    assert load_npz_meta(folder / "buffer.npz", kind="aced-buffer")["step"] == 400
    assert sorted(p.name for p in folder.iterdir()) == [
        ".lock",
        "best.npz",
        "buffer.npz",
        "checkpoint.npz",
        "config.json",
        "progress.csv",
    ]
    with warnings.catch_warnings():  # a row logged before the save failed is dropped with a word, and done again
        warnings.simplefilter("ignore", AcedWarning)
        result = resume(folder, steps=1000, quiet=True)
    assert result.steps == 1000 and [r["step"] for r in result.evaluations] == [200, 400, 600, 800, 1000]


def test_a_row_the_disk_refuses_is_taken_back_whole(tmp_path):
    """progress.csv's appends under a limit of 100 bytes: the row that would cross it leaves no part of itself."""
    path = tmp_path / "progress.csv"
    code = (
        "import resource, signal, sys\n"
        "from pathlib import Path\n"
        "from aced_cli.training.folder import LOOP_COLUMNS, ProgressLog\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (100, 100))\n"
        "with ProgressLog(Path(sys.argv[1]), [], LOOP_COLUMNS) as log:\n"
        "    for step in range(1, 10):\n"
        "        log.write({'step': step, 'time': 1.25, 'eval_return_mean': -1000.5})\n"
    )
    env = dict(os.environ, ACED_NUMBA="0")
    done = subprocess.run([sys.executable, "-c", code, path], env=env, capture_output=True, text=True, timeout=60)
    assert f"WriteError: cannot write {path}: File too large" in done.stderr
    rows, skipped = read_progress(path)
    assert skipped is None and [r["step"] for r in rows] == [1, 2]  # the header and two rows fit in 100 bytes
    assert path.read_bytes().endswith(b"\r\n") and path.stat().st_size < 100


# ---------------------------------------------------------------------------
# A read-only folder


def test_a_resume_in_an_immutable_run_folder_is_one_sentence_and_changes_nothing(stopped, tmp_path, capsys):
    copy = tmp_path / "run"
    shutil.copytree(stopped, copy)
    before = files_of(copy)
    with read_only(copy):
        assert main(["train", "--resume", str(copy), "--steps", "600", "--quiet"]) == 2
    err = one_sentence(capsys.readouterr().err)
    assert f"cannot write {copy / 'config.json'}: " in err and f"make {copy} writable" in err
    assert "then run the command again" in err
    assert files_of(copy) == before


def test_a_resume_on_a_read_only_mount_is_one_sentence_and_changes_nothing(stopped, tmp_path):
    if not can_mount(tmp_path):
        pytest.skip("cannot bind-mount here (needs root and unshare)")
    copy = tmp_path / "run"
    shutil.copytree(stopped, copy)
    before = files_of(copy)
    script = 'mount --bind -o ro "$1" "$1" && "$2" -m aced_cli train --resume "$1" --steps 600 --quiet'
    done = in_own_mounts(script, copy, sys.executable)
    assert done.returncode == 2
    err = one_sentence(done.stderr)
    assert f"cannot write to the run folder {copy}: Read-only file system; remount {copy} read-write" in err
    assert files_of(copy) == before


def test_collect_into_a_read_only_folder_is_one_sentence(stopped, tmp_path, capsys):
    source = tmp_path / "sweep" / "Pendulum-v1" / "dm" / "s3"
    shutil.copytree(stopped, source)
    into = tmp_path / "results"
    into.mkdir()
    with read_only(into):
        assert main(["collect", str(tmp_path / "sweep"), str(into)]) == 2
    err = one_sentence(capsys.readouterr().err)
    assert f"cannot write {into / 'Pendulum-v1' / 'dm' / 's3'}: " in err and f"make {into} writable" in err
    assert not any(into.iterdir())


# ---------------------------------------------------------------------------
# A name too long, a folder where a file goes


def test_an_out_of_300_characters_is_one_sentence(tmp_path, capsys):
    out = tmp_path / ("a" * 300)
    assert main(["train", "--env", "Pendulum-v1", *TRAIN_FLAGS, "--out", str(out), "--quiet"]) == 2
    err = one_sentence(capsys.readouterr().err)
    assert f"cannot write to the run folder {out}: File name too long; choose a shorter name" in err


def test_a_plot_of_300_characters_is_refused_before_the_work(stopped, tmp_path, capsys):
    out = tmp_path / ("p" * 300 + ".png")
    assert main(["plot", str(stopped), "--out", str(out)]) == 2
    assert f"--out {out}: File name too long; choose a shorter name" in one_sentence(capsys.readouterr().err)


def test_a_variant_name_too_long_for_its_log_is_refused_before_any_run_starts(tmp_path, capsys):
    out, name = tmp_path / "sweep", "v" * 300
    args = ["sweep", "--envs", "Pendulum-v1", "--variants", f"{name}=--n 4", "--seeds", "1", "--quiet"]
    assert main([*args, *TRAIN_FLAGS, "--out", str(out)]) == 2
    err = one_sentence(capsys.readouterr().err)
    log = out / "logs" / f"Pendulum-v1__{name}__s0.log"
    assert f"cannot write {log}: File name too long; choose a shorter name" in err
    assert not (out / "Pendulum-v1").exists()


def test_a_run_whose_log_cannot_be_written_fails_with_the_sentence(tmp_path):
    log = tmp_path / "run.log"
    log.mkdir()  # a folder where the log goes
    code, message = launch.execute([sys.executable, "-c", "pass"], str(log))
    assert code == 1 and message.startswith(f"cannot write {log}: Is a directory; a folder has its name")


def test_collect_onto_a_folder_named_progress_csv_leaves_that_run_with_a_word(stopped, tmp_path, capsys):
    source = tmp_path / "sweep" / "Pendulum-v1" / "dm" / "s3"
    shutil.copytree(stopped, source)
    there = tmp_path / "results" / "Pendulum-v1" / "dm" / "s3"
    (there / "progress.csv").mkdir(parents=True)
    assert main(["collect", str(tmp_path / "sweep"), str(tmp_path / "results")]) == 0
    captured = capsys.readouterr()
    assert one_sentence(captured.err) == (
        f"aced: warning: {there / 'progress.csv'} is a folder, not a file: {source} is not copied there"
    )
    assert "0 copied; 0 already there; 1 left as they were" in captured.out
    assert sorted(p.name for p in there.iterdir()) == ["progress.csv"]
