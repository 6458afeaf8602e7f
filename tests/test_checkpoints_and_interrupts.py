"""Checkpoints and interrupts: what a resume does beside continuing the run, bad checkpoints refused, signals,
a second process, the divergence guard, memory and paths, and runs of older versions resumed.

That half a run resumed is the full run bit for bit, for every algorithm, is in tests/test_algorithms.py.
"""

import json
import os
import shlex
import signal
import subprocess
import sys
import time
import zipfile

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from helpers import assert_bit_identical

import aced_cli
from aced_cli.cli import main
from aced_cli.training.checkpoint import CheckpointError, load_npz, save_npz
from aced_cli.training.divergence import TrainingDiverged
from aced_cli.training.resume import resume

TINY = dict(hidden=(16, 16), batch_size=32, eval_episodes=1)


# ---------------------------------------------------------------------------
# Resume: what a resume does besides continuing the run bit for bit


def test_resume_mid_episode_starts_a_fresh_episode(tmp_path):
    common = dict(env="Pendulum-v1", learning_starts=100, eval_every=0, seed=1, quiet=True, **TINY)
    aced_cli.train(steps=250, out=tmp_path / "run", **common)  # 50 steps into the second episode
    meta = load_npz(tmp_path / "run" / "checkpoint.npz")[1]
    assert meta["trainer"]["in_episode"] is True
    result = resume(tmp_path / "run", steps=450, quiet=True)
    # the interrupted episode is not counted: 1 done before, then 200-step episodes from step 251
    assert result.episodes == 2
    buf = result.buffer
    assert len(buf) == 450
    # step 251 starts from a reset observation, not from where the interrupted episode was
    assert not np.array_equal(buf.obs[250], buf.next_obs[249])
    np.testing.assert_array_equal(buf.obs[251], buf.next_obs[250])


def test_a_trainers_state_loaded_into_a_fresh_trainer_continues_as_the_trainer_would(tmp_path):
    """Trainer.state_dict round-trips: loaded (with the agent's and the buffer's) into a fresh trainer of
    the same config, it gives the same state back, and the two trainers then run the same 200 steps."""
    from rich.console import Console

    from aced_cli.training.config import TrainConfig
    from aced_cli.training.trainer import Trainer

    config = TrainConfig(env="Pendulum-v1", steps=600, learning_starts=150, eval_every=200, seed=5, **TINY)

    def trainer(name):
        (tmp_path / name).mkdir()
        return Trainer(config, tmp_path / name, Console(), quiet=True)

    a = trainer("a")
    a.run(callback=lambda row: row["step"] < 400)  # stopped at 400, an episode boundary
    saved = a.state_dict()
    assert saved["step"] == 400 and saved["episodes"] == 2 and saved["n_evaluations"] == 2
    b = trainer("b")
    assert b.state_dict() != saved
    b.algorithm.load_state_dict(a.algorithm.state_dict())
    b.buffer.load_state_dict(a.buffer.state_dict())
    b.load_state_dict(saved)
    assert b.state_dict() == saved
    # the next 200 steps: the env's reset at 401, the updates, the evaluation at 600 (the eval env's RNG)
    a.run()
    b.run()
    assert_bit_identical(load_npz(tmp_path / "a" / "checkpoint.npz")[0], load_npz(tmp_path / "b" / "checkpoint.npz")[0])
    assert_bit_identical(a.buffer.state_dict(), b.buffer.state_dict())
    state_a, state_b = a.state_dict(), b.state_dict()
    assert state_a["step"] == 600
    for key in state_a.keys() - {"elapsed_s", "evaluations"}:
        assert state_a[key] == state_b[key], key
    rows = [
        [{k: v for k, v in r.items() if k not in ("time", "steps_per_s")} for r in s["evaluations"]]
        for s in (state_a, state_b)
    ]
    assert len(rows[0]) == 3 and rows[0] == rows[1]


def test_resume_writes_a_lost_or_broken_config_json_anew(tmp_path):
    run = tmp_path / "run"
    aced_cli.train(env="Pendulum-v1", steps=100, learning_starts=50, eval_every=0, quiet=True, out=run, **TINY)
    (run / "config.json").unlink()
    resume(run, steps=150, quiet=True)
    assert json.loads((run / "config.json").read_text())["config"]["steps"] == 150
    (run / "config.json").write_text("{not json")
    resume(run, steps=200, quiet=True)
    written = json.loads((run / "config.json").read_text())
    assert written["config"]["steps"] == 200 and written["spaces"]["act_dim"] == 1
    assert [m["from_step"] for m in written["machines"]] == [150]  # the machine of steps 1-150 is not known


def test_resume_refuses_what_it_cannot_continue(tmp_path, capsys):
    aced_cli.train(
        env="Pendulum-v1", steps=100, learning_starts=50, eval_every=0, quiet=True, out=tmp_path / "run", **TINY
    )
    assert main(["train", "--resume", str(tmp_path / "nowhere")]) == 2
    assert "no such run folder" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "run"), "--steps", "50"]) == 2
    assert "already done" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "run"), "--env", "Hopper-v4"]) == 2
    assert "--resume" in capsys.readouterr().err
    (tmp_path / "run" / "buffer.npz").unlink()
    assert main(["train", "--resume", str(tmp_path / "run"), "--steps", "200"]) == 2
    assert "buffer.npz" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# Checkpoints that must be refused


@pytest.fixture(scope="module")
def good_checkpoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("ckpt") / "run"
    aced_cli.train(env="Pendulum-v1", steps=60, learning_starts=30, eval_every=0, quiet=True, out=out, **TINY)
    return out / "checkpoint.npz"


class _Evil:
    """Unpickling this would create a file: proof that a pickle payload never runs."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_pickle_payload_is_refused_and_never_runs(good_checkpoint, tmp_path, capsys):
    marker = tmp_path / "pwned"
    arrays, meta = load_npz(good_checkpoint)
    evil = tmp_path / "evil.npz"
    payload = dict(arrays)
    payload["actor/W0"] = np.array([_Evil(str(marker))], dtype=object)
    payload["__meta__"] = np.array(json.dumps(meta))
    np.savez(evil, **payload)  # numpy pickles the object array on write
    for argv in (["eval", str(evil)],):
        assert main(argv) == 2
        assert "object array" in capsys.readouterr().err
    with pytest.raises(CheckpointError, match="object array"):
        aced_cli.load_policy(evil)
    assert not marker.exists()


def test_truncated_foreign_and_missing_files_are_refused(good_checkpoint, tmp_path, capsys):
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good_checkpoint.read_bytes()[:2000])
    text = tmp_path / "notes.npz"
    text.write_text("not a checkpoint")
    plain = tmp_path / "plain.npz"
    np.savez(plain, x=np.zeros(3))
    cases = [
        (truncated, "not a readable"),
        (text, "not a readable"),
        (plain, "not an aced checkpoint"),
        (tmp_path / "missing.npz", "no such file"),
        (tmp_path, "is a folder"),
    ]
    for path, message in cases:
        assert main(["eval", str(path)]) == 2, path
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (path, err)


def test_another_architecture_or_format_version_is_refused(good_checkpoint, tmp_path, capsys):
    arrays, meta = load_npz(good_checkpoint)
    other_arch = dict(meta, config=dict(meta["config"], policy="sg"))  # arrays of a dm actor
    save_npz(tmp_path / "arch.npz", arrays, other_arch)
    assert main(["eval", str(tmp_path / "arch.npz")]) == 2
    assert "does not match" in capsys.readouterr().err
    wider = dict(meta, config=dict(meta["config"], hidden=[32, 32]))
    save_npz(tmp_path / "wider.npz", arrays, wider)
    assert main(["eval", str(tmp_path / "wider.npz")]) == 2
    assert "shape" in capsys.readouterr().err
    save_npz(tmp_path / "future.npz", arrays, dict(meta, format_version=99))
    assert main(["eval", str(tmp_path / "future.npz")]) == 2
    assert "format version 99" in capsys.readouterr().err


def test_other_env_spaces_are_refused(good_checkpoint, capsys):
    assert main(["eval", str(good_checkpoint), "--env", "MountainCarContinuous-v0"]) == 2
    assert "spaces" in capsys.readouterr().err


def test_checkpoints_are_written_atomically(good_checkpoint, tmp_path, monkeypatch):
    from aced_cli.training import checkpoint

    arrays, meta = load_npz(good_checkpoint)
    target = tmp_path / "c.npz"
    save_npz(target, arrays, meta)
    before = target.read_bytes()

    def savez_then_disk_full(f, **payload):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("No space left on device")

    monkeypatch.setattr(checkpoint.np, "savez", savez_then_disk_full)
    with pytest.raises(OSError, match="No space"):
        save_npz(target, arrays, meta)
    assert target.read_bytes() == before  # the old file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["c.npz"]  # and no temp file is left behind
    monkeypatch.undo()
    assert zipfile.is_zipfile(target) and load_npz(target)[1]["step"] == meta["step"]


# ---------------------------------------------------------------------------
# Interrupts


def _start_training(out, steps=200_000):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [
        sys.executable,
        *"-m aced_cli train --env Pendulum-v1 --steps".split(),
        str(steps),
        *"--learning-starts 100 --eval-every 0 --hidden 16,16 --batch-size 32 --out".split(),
        str(out),
    ]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_saves_and_says_how_to_resume(sig, code, tmp_path):
    out = tmp_path / "my run"  # a space: the resume line is quoted as a shell needs it
    proc = _start_training(out)
    deadline = time.time() + 60
    while not (out / "progress.csv").exists() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(2.0)  # well into the updates
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr
    command = stderr.strip().splitlines()[-1].partition("resume with: ")[2]
    assert shlex.split(command) == ["aced", "train", "--resume", str(out)], stderr
    _, meta = load_npz(out / "checkpoint.npz")
    step = meta["step"]
    assert 100 < step < 200_000
    result = resume(out, steps=step + 50, quiet=True)
    assert result.steps == step + 50


def test_a_second_process_never_trains_into_a_running_runs_folder(tmp_path, capsys):
    out = tmp_path / "run"
    proc = _start_training(out)
    try:
        deadline = time.time() + 60
        while not (out / "progress.csv").exists() and time.time() < deadline:
            time.sleep(0.2)
        for args in (["--resume", str(out)], ["--env", "Pendulum-v1", "--out", str(out), "--force"]):
            assert main(["train", *args]) == 2
            err = capsys.readouterr().err
            assert err == f"aced: error: another process is training into {out}; wait for it or stop it\n"
        assert (out / "config.json").exists() and (out / "progress.csv").exists()  # --force deleted nothing
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert resume(out, steps=load_npz(out / "checkpoint.npz")[1]["step"] + 10, quiet=True).steps > 0


# ---------------------------------------------------------------------------
# The divergence guard


class NanAfterEnv(gym.Env):
    """A well-behaved env whose reward turns NaN after 400 steps."""

    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.total = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2), {}

    def step(self, action):
        self.total += 1
        reward = float("nan") if self.total > 400 else -(float(action[0]) ** 2)
        return np.zeros(2), reward, False, False, {}


gym.register("AcedNanAfter-v0", entry_point=NanAfterEnv, max_episode_steps=50)


def test_divergence_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    argv = [
        *(
            "train --env AcedNanAfter-v0 --steps 2000 --learning-starts 100 --eval-every "
            "300 --eval-episodes 1 --hidden 8,8 --batch-size 16 --out"
        ).split(),
        str(out),
        "--quiet",
    ]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 3
    assert "diverged at step" in err and "loss" in err and "checkpoint.npz" in err
    step = int(err.split("diverged at step ")[1].split(":")[0])
    assert 400 < step < 2000
    arrays, meta = load_npz(out / "checkpoint.npz")
    assert meta["step"] == 300  # the last evaluation before the NaN rewards
    assert all(np.all(np.isfinite(a)) for a in arrays.values())
    with pytest.raises(TrainingDiverged):
        aced_cli.train(
            env="AcedNanAfter-v0",
            steps=2000,
            learning_starts=100,
            eval_every=0,
            quiet=True,
            out=tmp_path / "api",
            hidden=(8, 8),
            batch_size=16,
        )


# ---------------------------------------------------------------------------
# Memory and paths


def test_a_buffer_beyond_half_the_free_memory_is_refused(tmp_path, capsys):
    argv = [
        *"train --env Pendulum-v1 --steps".split(),
        str(10**12),
        "--buffer-size",
        str(10**12),
        "--out",
        str(tmp_path / "run"),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "GiB" in err and "--force" in err and "--buffer-size" in err


def test_an_unwritable_out_is_one_sentence(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert (
        main(
            ["train", "--env", "Pendulum-v1", "--steps", "10", "--learning-starts", "5", "--out", str(blocker / "run")]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "run folder" in err and len(err.strip().splitlines()) == 1


def test_a_run_written_before_the_sample_count_was_renamed_evaluates_and_resumes(tmp_path):
    """Run folders and checkpoints of earlier versions name N "n" (now n_samples): they still load."""
    from aced_cli.training.checkpoint import load_npz, save_npz

    run = tmp_path / "old"
    flags = "--env Pendulum-v1 --learning-starts 100 --eval-every 100 --eval-episodes 1 --hidden 8 --quiet".split()
    assert main(["train", *flags, "--steps", "200", "--n", "3", "--out", str(run)]) == 0
    for name in ("checkpoint.npz", "best.npz"):  # rewrite the settings as an earlier version wrote them
        arrays, meta = load_npz(run / name)
        meta["config"]["n"] = meta["config"].pop("n_samples")
        save_npz(run / name, arrays, meta)
    data = json.loads((run / "config.json").read_text())
    data["config"]["n"] = data["config"].pop("n_samples")
    (run / "config.json").write_text(json.dumps(data))
    assert main(["eval", str(run / "best.npz"), "--episodes", "1"]) == 0
    assert main(["train", "--resume", str(run), "--steps", "300", "--quiet"]) == 0
    assert load_npz(run / "checkpoint.npz")[1]["config"]["n_samples"] == 3  # saved again under the new name


def test_a_run_written_before_init_and_bonus_existed_reads_and_resumes_as_what_it_ran(tmp_path, monkeypatch):
    """A config.json or checkpoint without ``init`` or ``bonus`` ran PyTorch's init and the paper's bonus:
    it reads so in every command even where the defaults say otherwise (simulated by changing them)."""
    import dataclasses

    from aced_cli.results.info import run_facts
    from aced_cli.runs.folders import read_run
    from aced_cli.runs.variants import label
    from aced_cli.training.checkpoint import load_npz, save_npz
    from aced_cli.training.config import TrainConfig

    run = tmp_path / "old"
    flags = "--env Pendulum-v1 --learning-starts 100 --eval-every 100 --eval-episodes 1 --hidden 8 --quiet".split()
    assert main(["train", *flags, "--steps", "200", "--out", str(run)]) == 0
    for name in ("checkpoint.npz", "best.npz"):  # the settings as a version before the two settings wrote them
        arrays, meta = load_npz(run / name)
        del meta["config"]["init"], meta["config"]["bonus"]
        save_npz(run / name, arrays, meta)
    data = json.loads((run / "config.json").read_text())
    del data["config"]["init"], data["config"]["bonus"]
    (run / "config.json").write_text(json.dumps(data))
    names = [f.name for f in dataclasses.fields(TrainConfig) if f.default is not dataclasses.MISSING]
    defaults = dict(zip(names, TrainConfig.__init__.__defaults__))
    defaults.update(init="fanin", bonus="centred")  # what the defaults may become
    monkeypatch.setattr(TrainConfig.__init__, "__defaults__", tuple(defaults.values()))
    assert TrainConfig().init == "fanin" and TrainConfig().bonus == "centred"  # the change took
    config = read_run(run).config
    assert (config.init, config.bonus) == ("torch", "plain")
    assert label(config).split()[0] == "dm-power-0.25"  # the variant it ran, not dm-fanin
    assert dict(run_facts(run))["variant"].split()[0] == "dm-power-0.25"  # aced info's rows
    assert main(["eval", str(run / "best.npz"), "--episodes", "1"]) == 0
    assert main(["train", "--resume", str(run), "--steps", "300", "--quiet"]) == 0
    saved = load_npz(run / "checkpoint.npz")[1]["config"]
    assert (saved["init"], saved["bonus"]) == ("torch", "plain")  # and now written out
    assert json.loads((run / "config.json").read_text())["config"]["init"] == "torch"
