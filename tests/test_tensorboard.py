"""--tensorboard: real event files of real runs, read back with TensorBoard's own readers; the run is
the same with and without them; a resume appends from its step and writes no step twice."""

import errno
import io
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from helpers import assert_one_sentence
from tensorboard.backend.event_processing import event_accumulator
from tensorboard.backend.event_processing.event_file_loader import EventFileLoader
from tensorboardX import record_writer
from tensorboardX.proto.event_pb2 import Event

import aced_cli
from aced_cli.cli import main
from aced_cli.errors import AcedWarning
from aced_cli.results.report import group_runs
from aced_cli.runs.folders import find_runs, read_run
from aced_cli.sweeps import launch
from aced_cli.sweeps.plan import RunSpec
from aced_cli.training import tensorboard
from aced_cli.training.checkpoint import load_npz
from aced_cli.training.config import TrainConfig
from aced_cli.training.resume import resume

# Pendulum's episodes are 200 steps: every evaluation (each 200 steps) falls on an episode boundary, where
# a resumed run is the uninterrupted one bit for bit; the training metrics are written every 250 steps,
# at 1000 also an evaluation's step; the run ends at 1250, a step of the event file's alone
TINY = dict(
    env="Pendulum-v1",
    learning_starts=100,
    eval_every=200,
    eval_episodes=1,
    hidden=(16, 16),
    batch_size=32,
    seed=3,
    quiet=True,
)
STEPS = 1250
TRAINED = [250, 500, 750, 1000, 1250]
EVALUATED = [200, 400, 600, 800, 1000, 1200]
TRAIN_TAGS = {
    "train/q_loss",
    "train/actor_loss",
    "train/alpha",
    "train/alpha_loss",
    "train/regularizer",
    "train/q_mean",
    "train/action_std",
    "train/action_grad_ratio",
    "train/param_grad_ratio",
    "time/steps_per_s",
}


def scalars(run_dir) -> dict[str, list[tuple[int, float]]]:
    """Every scalar of a run folder's event files as TensorBoard reads them: tag -> [(step, value)]."""
    acc = event_accumulator.EventAccumulator(str(run_dir / "tb"), size_guidance={event_accumulator.SCALARS: 0})
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def raw_steps(run_dir) -> dict[str, list[int]]:
    """tag -> the steps of every event on file holding it, over all the files in name order, as stored:
    a step written twice is there twice, whatever a reader would hide."""
    steps: dict[str, list[int]] = {}
    for path in tensorboard.event_files(run_dir):
        for event in EventFileLoader(str(path)).Load():
            for value in event.summary.value:
                steps.setdefault(value.tag, []).append(event.step)
    return steps


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    """The run with event files, uninterrupted."""
    out = tmp_path_factory.mktemp("full") / "run"
    aced_cli.train(steps=STEPS, out=out, tensorboard=True, **TINY)
    return out


def test_each_scalar_is_at_its_step_with_the_value_progress_csv_has(full):
    found = scalars(full)
    assert set(found) == {"eval/return_mean", "eval/return_std", "rollout/episode_return"} | TRAIN_TAGS
    rows = read_run(full).rows
    assert [s for s, _ in found["eval/return_mean"]] == EVALUATED
    for key in ("eval_return_mean", "eval_return_std"):  # float32 in the file
        tag = "eval/" + key.removeprefix("eval_")
        assert [v for _, v in found[tag]] == pytest.approx([r[key] for r in rows], rel=1e-6)
    # each training episode's return at its last step (every 200th), which the next row's train_return holds
    assert [s for s, _ in found["rollout/episode_return"]] == EVALUATED
    assert [v for _, v in found["rollout/episode_return"]] == pytest.approx([r["train_return"] for r in rows])
    for tag in TRAIN_TAGS:  # the diagnostics too, asked of the update at each of these steps
        assert [s for s, _ in found[tag]] == TRAINED, tag
    # at step 1000 the update logged is the one its progress row records
    row = next(r for r in rows if r["step"] == 1000)
    for column in ("q_loss", "actor_loss", "alpha", "regularizer", "action_std", "action_grad_ratio"):
        assert dict(found[f"train/{column}"])[1000] == pytest.approx(row[column], rel=1e-6), column
    assert all(v > 0 for _, v in found["time/steps_per_s"])


def test_the_run_is_bit_identical_without_the_event_files(full, tmp_path):
    plain = tmp_path / "plain"
    aced_cli.train(steps=STEPS, out=plain, **TINY)
    assert not (plain / "tb").exists()
    a, meta_a = load_npz(full / "checkpoint.npz")
    b, meta_b = load_npz(plain / "checkpoint.npz")
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k
    # the Generator, the last metrics (at 1250, not the diagnostics asked for the event file alone, but
    # those of the evaluation at 1200) and the progress rows
    for key in ("rng", "env_rng", "metrics", "episodes"):
        assert meta_a["trainer"][key] == meta_b["trainer"][key], key
    timing = ("time", "steps_per_s")
    rows = [[{k: v for k, v in r.items() if k not in timing} for r in read_run(p).rows] for p in (full, plain)]
    assert rows[0] == rows[1]


def test_a_resume_appends_from_its_step_and_writes_no_step_twice(full, tmp_path):
    run = tmp_path / "run"
    aced_cli.train(steps=600, out=run, tensorboard=True, **TINY)
    kept = tmp_path / "at600"
    kept.mkdir()
    for name in ("checkpoint.npz", "buffer.npz"):
        shutil.copy(run / name, kept / name)
    # a session that logs to the end, then "crashes" back to its checkpoint of step 600: its events
    # past 600 are on file, its later checkpoints lost
    resume(run, steps=STEPS, quiet=True)
    assert raw_steps(run)["eval/return_mean"] == EVALUATED
    for name in ("checkpoint.npz", "buffer.npz"):
        shutil.copy(kept / name, run / name)
    with pytest.warns(AcedWarning, match="after the checkpoint's step 600"):
        resume(run, steps=STEPS, quiet=True)
    # the first session's file and the last one's: the crashed session's held only steps past 600
    assert [p.name.split(".")[-1] for p in tensorboard.event_files(run)] == ["from0000000000", "from0000000600"]
    stored = raw_steps(run)
    assert stored["eval/return_mean"] == EVALUATED and stored["rollout/episode_return"] == EVALUATED
    assert all(stored[tag] == TRAINED for tag in TRAIN_TAGS)
    # resumed on episode boundaries, the run is the uninterrupted one: the same values at the same steps
    again, once = scalars(run), scalars(full)
    for tag in set(once) - {"time/steps_per_s"}:
        assert again[tag] == once[tag], tag


class FillingDisk(io.FileIO):
    """A file on a disk with ``room`` bytes free: a write takes what fits, then the system refuses
    with ENOSPC, as a real full disk does (under Python's own buffering, as for any file)."""

    def __init__(self, path, room: int):
        super().__init__(path, "wb")
        self.room = room

    def write(self, data) -> int:
        if self.room <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        taken = super().write(bytes(data[: self.room]))
        self.room -= taken
        return taken


def test_a_full_disk_under_the_event_file_is_one_sentence_and_the_resume_is_the_whole_run(
    full, tmp_path, monkeypatch, capsys
):
    # the disk fills partway through a record after step 600's, the checkpoint before it
    (path,) = tensorboard.event_files(full)
    records, _ = tensorboard.read_records(path)
    room = sum(16 + len(r) for r in records if Event.FromString(r).step <= 600) + 40
    monkeypatch.setattr(record_writer, "open_file", lambda name: io.BufferedWriter(FillingDisk(name, room)))
    run = tmp_path / "run"
    flags = ["--env", "Pendulum-v1", "--learning-starts", "100", "--eval-every", "200", "--eval-episodes", "1"]
    flags += ["--hidden", "16,16", "--batch-size", "32", "--seed", "3", "--quiet", "--out", str(run)]
    code = main(["train", *flags, "--steps", str(STEPS), "--tensorboard"])
    (written,) = tensorboard.event_files(run)
    assert_one_sentence(code, capsys.readouterr().err, f"cannot write {written}: No space left on device; ")
    assert load_npz(run / "checkpoint.npz")[1]["step"] == 600  # step 800's save needed the event file first
    monkeypatch.undo()  # space freed: the resume the sentence gives
    assert main(["train", "--resume", str(run), "--steps", str(STEPS), "--quiet"]) == 0
    assert "1 row after the checkpoint's step 600 is dropped" in capsys.readouterr().err  # step 800's
    stored = raw_steps(run)
    assert stored["eval/return_mean"] == EVALUATED and all(stored[tag] == TRAINED for tag in TRAIN_TAGS)
    again, once = scalars(run), scalars(full)
    for tag in set(once) - {"time/steps_per_s"}:
        assert again[tag] == once[tag], tag


def test_a_resume_can_turn_the_event_files_on_from_its_step(tmp_path):
    run = tmp_path / "run"
    aced_cli.train(steps=400, out=run, **TINY)
    assert main(["train", "--resume", str(run), "--steps", "600", "--tensorboard", "--quiet"]) == 0
    found = scalars(run)
    assert [s for s, _ in found["eval/return_mean"]] == [600]
    assert [s for s, _ in found["train/q_loss"]] == [500]
    assert json.loads((run / "config.json").read_text())["config"]["tensorboard"] is True
    assert load_npz(run / "checkpoint.npz")[1]["config"]["tensorboard"] is True  # and the next resume goes on


def test_a_run_started_over_in_a_folder_drops_the_earlier_event_files(tmp_path):
    run = tmp_path / "run"
    aced_cli.train(steps=300, out=run, tensorboard=True, **TINY)
    first = tensorboard.event_files(run)
    assert len(first) == 1
    aced_cli.train(steps=300, out=run, force=True, **TINY)
    assert tensorboard.event_files(run) == []


def test_a_cut_last_record_is_dropped_and_the_rest_kept(tmp_path):
    board = tensorboard.Board(tmp_path, 0)
    for step in (1, 2, 3):
        board.episode(step, float(step))
    board.close()
    (path,) = tensorboard.event_files(tmp_path)
    whole = path.read_bytes()
    path.write_bytes(whole + whole[-30:-7])  # a record cut while written
    records, cut = tensorboard.read_records(path)
    assert cut and len(records) == 4  # the file version and the three steps
    tensorboard.keep_through(path, 2)
    records, cut = tensorboard.read_records(path)
    assert not cut and len(records) == 3
    assert raw_steps(tmp_path) == {"rollout/episode_return": [1, 2]}
    tensorboard.keep_through(path, 0)  # no scalar left: no file
    assert not path.exists()


def test_an_old_run_folder_reads_and_the_option_never_splits_a_variant(tmp_path):
    for name, extra in (("old", {}), ("on", {"tensorboard": True})):
        settings = TrainConfig(env="Pendulum-v1", seed=len(name)).to_dict()
        settings.pop("tensorboard")
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.json").write_text(json.dumps({"config": {**settings, **extra}}))
    runs = find_runs([tmp_path])
    assert [r.config.tensorboard for r in runs] == [False, True]
    grouped, _ = group_runs(runs)
    assert list(grouped) == [("Pendulum-v1", "dm-power-0.25")] and len(grouped[("Pendulum-v1", "dm-power-0.25")]) == 2


def test_a_sweep_gives_the_option_to_each_run_and_to_those_it_resumes(tmp_path, capsys):
    out = tmp_path / "sw"
    args = ["sweep", "--envs", "Pendulum-v1", "--variants", "sac,dm-power-0.25", "--seeds", "1", "--out", str(out)]
    tiny = "--steps 300 --learning-starts 100 --eval-every 300 --eval-episodes 1 --hidden 8 --batch-size 16".split()
    assert main([*args, *tiny, "--tensorboard", "--dry-run"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert len(listed) == 2 and all("--tensorboard" in line for line in listed)
    assert main([*args, *tiny, "--tensorboard", "--quiet"]) == 0
    for variant in ("sac", "dm-power-0.25"):
        found = scalars(out / "Pendulum-v1" / variant / "s0")
        assert [s for s, _ in found["eval/return_mean"]] == [300] and [s for s, _ in found["train/q_loss"]] == [250]
    spec = RunSpec("Pendulum-v1", "sac", 0, TrainConfig(tensorboard=True), tmp_path / "r", state="partial")
    assert launch.command(spec, 1)[-1] == "--tensorboard"


@pytest.mark.parametrize(
    "args",
    [
        ["train", "--env", "Pendulum-v1", "--tensorboard"],
        ["sweep", "--envs", "Pendulum-v1", "--variants", "sac", "--seeds", "1", "--tensorboard"],
    ],
)
def test_without_tensorboardx_the_option_says_how_to_install_it_before_any_work(args, tmp_path):
    out = tmp_path / "out"
    code = (
        "import sys; sys.modules['tensorboardX'] = None; from aced_cli.cli import main; "
        f"sys.exit(main({[*args, '--out', str(out)]!r}))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == (
        "aced: error: --tensorboard needs tensorboardX, which is not installed: pip install 'aced-cli[tensorboard]'"
    )
    assert not out.exists()
