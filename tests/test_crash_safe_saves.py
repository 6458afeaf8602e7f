"""Saves that survive a crash: a kill at any point of a save leaves a resumable run, progress.csv and
config.json are written atomically, a resume never drops rows silently, and a sweep never rewrites a
finished run."""

import csv
import json
import os
import warnings

import numpy as np
import pytest

import aced_cli
from aced_cli import files
from aced_cli.cli import main
from aced_cli.errors import AcedWarning
from aced_cli.training.checkpoint import load_npz, save_npz
from aced_cli.training.folder import LOOP_COLUMNS, write_progress
from aced_cli.training.resume import resume

TINY = dict(hidden=(16, 16), batch_size=32, eval_episodes=1, buffer_size=5000)
# 600 steps of Pendulum (200-step episodes), saved at every evaluation: each save on an episode boundary
RUN = dict(env="Pendulum-v1", steps=600, learning_starts=200, eval_every=200, seed=3, quiet=True, **TINY)


def rows_without_timing(run_dir):
    rows = list(csv.DictReader(open(run_dir / "progress.csv", newline="")))
    return [{k: v for k, v in r.items() if k not in ("time", "steps_per_s")} for r in rows]


def assert_same_run(a, b):
    """Two run folders that hold the same finished run: weights, buffer and progress rows."""
    for name, kind in (("checkpoint.npz", "aced-checkpoint"), ("buffer.npz", "aced-buffer")):
        x, y = load_npz(a / name, kind)[0], load_npz(b / name, kind)[0]
        assert x.keys() == y.keys()
        for k in x:
            assert np.array_equal(x[k], y[k]), (name, k)
    assert rows_without_timing(a) == rows_without_timing(b)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "run"
    aced_cli.train(out=out, **RUN)
    return out


# ---------------------------------------------------------------------------
# A kill at every point of the save sequence


def _replaces_of_a_run(tmp_path, monkeypatch) -> list[str]:
    """The file names that os.replace gives, in order, over one whole run."""
    names = []
    real = os.replace

    def recording(src, dst):
        names.append(os.path.basename(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", recording)
    aced_cli.train(out=tmp_path / "counted", **RUN)
    monkeypatch.undo()
    return names


def _killed_at(out, k: int, after: bool) -> int:
    """Run in a forked child that dies (os._exit: no cleanup, as kill -9) at the k-th os.replace,
    just before it or just after it; the child's exit status."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover  (the child)
        try:
            calls = [0]
            real = os.replace

            def dying(src, dst):
                calls[0] += 1
                if calls[0] == k and not after:
                    os._exit(9)
                real(src, dst)
                if calls[0] == k:
                    os._exit(9)

            os.replace = dying
            aced_cli.train(out=out, **RUN)
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


@pytest.mark.long
def test_a_kill_at_any_point_of_a_save_leaves_a_run_that_resumes_to_the_same_result(reference, tmp_path, monkeypatch):
    names = _replaces_of_a_run(tmp_path, monkeypatch)
    # the second evaluation's writes: best.npz (on a new best), then the save: buffer, checkpoint, rename
    second = [i for i, n in enumerate(names, 1) if n == "buffer.next.npz"][1]
    points = [i for i in range(second - 1, second + 3) if names[i - 1] != "progress.csv"]
    assert [names[i - 1] for i in points][-3:] == ["buffer.next.npz", "checkpoint.npz", "buffer.npz"]
    for k in points:
        for after in (False, True):
            out = tmp_path / f"kill-{k}-{'after' if after else 'before'}"
            assert _killed_at(out, k, after) == 9
            step = load_npz(out / "checkpoint.npz")[1]["step"]
            assert step in (200, 400)  # the save before, or this one if its checkpoint committed
            with warnings.catch_warnings():  # killed before its commit, the save's row is dropped with a word
                warnings.simplefilter("ignore", AcedWarning)
                resumed = resume(out, quiet=True)
            assert resumed.steps == 600
            assert_same_run(reference, out)
            assert not list(out.glob(".*.tmp-*")) and not (out / "buffer.next.npz").exists()


# ---------------------------------------------------------------------------
# progress.csv and config.json: atomic, and never cut down by a resume


def test_progress_and_config_are_replaced_whole_or_not_at_all(reference, tmp_path, monkeypatch):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("progress.csv", "config.json"):
        (run / name).write_bytes((reference / name).read_bytes())
    before = {name: (run / name).read_bytes() for name in ("progress.csv", "config.json")}

    def disk_full(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files.os, "replace", disk_full)
    with pytest.raises(OSError, match="No space"):
        write_progress(run / "progress.csv", [], LOOP_COLUMNS)
    from aced_cli.training.config import TrainConfig
    from aced_cli.training.folder import write_config

    with pytest.raises(OSError, match="No space"):
        write_config(run, TrainConfig(), {"obs_dim": 3, "act_dim": 1}, {"alpha_target": None})
    assert {name: (run / name).read_bytes() for name in before} == before
    assert sorted(p.name for p in run.iterdir()) == ["config.json", "progress.csv"]  # no temp file left


def test_a_resume_rewrites_progress_from_the_checkpoint_and_says_what_it_drops(reference, tmp_path, capsys):
    run = tmp_path / "run"
    aced_cli.train(out=run, **{**RUN, "steps": 400})
    path = run / "progress.csv"
    lines = path.read_text().splitlines(keepends=True)
    # a stray quote makes a csv reader swallow the rest of the file; an evaluation logged after the checkpoint
    broken = lines[0] + lines[1].replace(",", ',"', 1) + lines[2] + lines[2].replace("400,", "500,", 1)
    path.write_text(broken)
    assert main(["train", "--resume", str(run), "--steps", "600", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "1 row after the checkpoint's step 400 is dropped" in err and err.startswith("aced: warning: ")
    assert rows_without_timing(run) == rows_without_timing(reference)  # every row kept, none invented


def test_a_checkpoint_without_its_rows_refuses_to_resume_over_a_row_it_cannot_read(tmp_path, capsys):
    run = tmp_path / "run"
    aced_cli.train(out=run, **{**RUN, "steps": 400})
    arrays, meta = load_npz(run / "checkpoint.npz")
    del meta["trainer"]["evaluations"]  # as the checkpoints written before they held them
    save_npz(run / "checkpoint.npz", arrays, meta)
    path = run / "progress.csv"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + lines[1].replace(",", ',"', 1) + lines[2])
    before = path.read_bytes()
    assert main(["train", "--resume", str(run), "--steps", "600", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("aced: error: ") and "progress.csv line 2 cannot be read" in err
    assert len(err.splitlines()) == 1
    assert path.read_bytes() == before


# ---------------------------------------------------------------------------
# A sweep over committed results


def test_a_sweep_leaves_finished_and_checkpointless_runs_as_they_are(reference, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ACED_NUMBA", "0")
    out = tmp_path / "sweep"
    settings = "--steps 600 --learning-starts 200 --eval-every 200 --eval-episodes 1 --hidden 16,16 --batch-size 32"
    sweep = ["sweep", "--envs", "Pendulum-v1", "--variants", "dm-power-0.25", "--seeds", "3,4", "--out", str(out)]
    sweep += [*settings.split(), "--buffer-size", "5000"]
    done, cut = out / "Pendulum-v1" / "dm-power-0.25" / "s3", out / "Pendulum-v1" / "dm-power-0.25" / "s4"
    aced_cli.train(out=done, **RUN)
    aced_cli.train(out=cut, **{**RUN, "seed": 4})
    for folder in (done, cut):  # what results/ commits: config.json and progress.csv only
        for name in ("checkpoint.npz", "buffer.npz", "best.npz"):
            (folder / name).unlink()
    lines = (cut / "progress.csv").read_text().splitlines(keepends=True)
    (cut / "progress.csv").write_text("".join(lines[:2]))  # evaluations to step 200 of 600
    before = {p: p.read_bytes() for f in (done, cut) for p in f.iterdir() if not p.name.startswith(".")}
    capsys.readouterr()

    assert main([*sweep, "--dry-run"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert " done " in listed[0] and " blocked " in listed[1]
    assert main([*sweep, "--quiet"]) == 1  # one run cannot finish
    printed = capsys.readouterr().out
    assert "s4" in printed and "no checkpoint.npz to resume from" in printed.replace("\n", " ")
    assert {p: p.read_bytes() for p in before} == before  # nothing rewritten, nothing deleted
    assert not (out / "logs").exists() or not list((out / "logs").iterdir())  # and nothing ran
    assert json.loads((done / "config.json").read_text())["config"]["seed"] == 3


def test_a_sweep_never_overwrites_a_sweep_json_or_rows_it_cannot_read(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ACED_NUMBA", "0")
    out = tmp_path / "sweep"
    settings = "--steps 600 --learning-starts 200 --eval-every 200 --eval-episodes 1 --hidden 16,16 --batch-size 32"
    sweep = ["sweep", "--envs", "Pendulum-v1", "--variants", "dm-power-0.25", "--seeds", "3,", "--out", str(out)]
    sweep += [*settings.split(), "--buffer-size", "5000", "--quiet"]
    run = out / "Pendulum-v1" / "dm-power-0.25" / "s3"
    aced_cli.train(out=run, **RUN)
    for name in ("checkpoint.npz", "buffer.npz", "best.npz"):
        (run / name).unlink()
    header = (run / "progress.csv").read_text().splitlines()[0]
    (run / "progress.csv").write_text(header + "\n200,oops\n400,\xff\n")  # every row damaged
    (out / "sweep.json").write_bytes(b'{"variants": {"\xff": 1}}')  # not UTF-8
    before = {p: p.read_bytes() for p in [out / "sweep.json", run / "progress.csv"]}
    capsys.readouterr()
    assert main(sweep) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("aced: error: ") and "sweep.json cannot be read" in err and len(err.splitlines()) == 1
    (out / "sweep.json").unlink()
    assert main(sweep) == 1
    printed = capsys.readouterr().out.replace("\n", " ")
    assert "skipped 2 rows it cannot read" in printed and "leaves" in printed
    del before[out / "sweep.json"]
    assert {p: p.read_bytes() for p in before} == before


def test_info_says_a_finished_run_without_its_checkpoint_cannot_be_extended(reference, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("config.json", "progress.csv"):  # as results/ commits a run
        (run / name).write_bytes((reference / name).read_bytes())
    assert main(["info", str(run)]) == 0
    out = capsys.readouterr().out.replace("\n", " ")
    assert "finished; no checkpoint.npz and buffer.npz here" in out and "--resume" not in out


def test_a_resume_refuses_a_checkpoint_with_non_finite_weights(tmp_path, capsys):
    run = tmp_path / "run"
    aced_cli.train(out=run, **{**RUN, "steps": 400})
    arrays, meta = load_npz(run / "checkpoint.npz")
    arrays["actor/W0"] = arrays["actor/W0"].copy()
    arrays["actor/W0"][0, 0] = np.nan  # a damaged file: save never writes one
    save_npz(run / "checkpoint.npz", arrays, meta)
    assert main(["train", "--resume", str(run), "--steps", "600", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"aced: error: --resume {run}: checkpoint.npz holds a non-finite value in 'actor/W0'"


def test_more_sweep_jobs_than_cores_is_said(tmp_path, capsys, monkeypatch):
    from aced_cli.training import config

    monkeypatch.setattr(config, "usable_cores", lambda: 2)
    out = tmp_path / "sweep"
    args = ["sweep", "--envs", "Pendulum-v1", "--variants", "sac", "--seeds", "1", "--out", str(out)]
    assert main([*args, "--jobs", "3", "--dry-run"]) == 0
    err = capsys.readouterr().err
    assert "aced: warning: --jobs 3 x --threads 1 is more than the 2 usable cores" in err
    assert main([*args, "--jobs", "2", "--dry-run"]) == 0
    assert "warning" not in capsys.readouterr().err
