"""The training loop, the run folder, checkpoints, load_policy and the aced train / eval commands."""

import csv
import json
import platform
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from helpers import ACED_COLUMNS, assert_float32_close

import aced_cli
from aced_cli.cli import main
from aced_cli.training.checkpoint import load_npz, save_npz
from aced_cli.training.envs import ActionScaler

TINY = dict(hidden=(16, 16), batch_size=32, eval_episodes=1)


class CounterEnv(gym.Env):
    """obs = [t, 1]: the step count within the episode. Asymmetric action bounds; records
    every action it receives. Terminates when the first action coordinate is at its top
    tenth (so terminations happen under random actions); time limit 7."""

    received: list = []

    def __init__(self):
        self.observation_space = spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.action_space = spaces.Box(np.array([-3.0, 0.0], np.float32), np.array([1.0, 5.0], np.float32))
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, 1.0]), {}

    def step(self, action):
        CounterEnv.received.append(np.array(action, dtype=np.float64))
        self.t += 1
        terminated = bool(action[0] > 0.6)
        return np.array([float(self.t), 1.0]), 1.0, terminated, False, {}


gym.register("AcedCounter-v0", entry_point=CounterEnv, max_episode_steps=7)


def test_truncation_bootstraps_and_actions_map_to_env_bounds(tmp_path):
    CounterEnv.received = []
    steps = 400
    result = aced_cli.train(
        env="AcedCounter-v0", steps=steps, learning_starts=200, eval_every=0, quiet=True, out=tmp_path / "run", **TINY
    )
    buf = result.buffer
    obs, next_obs, term, act = buf.obs[:steps], buf.next_obs[:steps], buf.terminated[:steps], buf.actions[:steps]
    received = np.array(CounterEnv.received[:steps])
    # time-limit truncation at t = 7 (where the env did not also terminate): stored as not
    # terminated, with the true last observation rather than the reset one
    truncated_rows = np.flatnonzero((next_obs[:, 0] == 7) & (received[:, 0] <= 0.6))
    assert truncated_rows.size > 5
    assert np.all(term[truncated_rows] == 0)
    # termination comes only from the env's own rule, and the next row starts a fresh episode
    assert np.array_equal(term == 1, received[:, 0] > 0.6)
    ends = np.flatnonzero((term == 1) | (next_obs[:, 0] == 7))
    assert np.all(obs[ends[ends < steps - 1] + 1, 0] == 0)
    # agent and buffer keep actions in [-1, 1]; the env receives them mapped to its bounds
    assert np.all(np.abs(act) <= 1.0)
    scaler = ActionScaler([-3.0, 0.0], [1.0, 5.0])
    np.testing.assert_allclose(received, scaler.to_env(act), rtol=1e-6, atol=1e-6)
    assert received[:, 0].min() >= -3.0 and received[:, 0].max() <= 1.0
    assert received[:, 1].min() >= 0.0 and received[:, 1].max() <= 5.0
    # random warm-up actions cover the whole box, in agent units
    assert act[:200].min() < -0.9 and act[:200].max() > 0.9


def test_run_folder_checkpoints_and_policy(tmp_path):
    out = tmp_path / "run"
    result = aced_cli.train(
        env="Pendulum-v1", steps=400, learning_starts=200, eval_every=200, quiet=True, out=out, **TINY
    )
    assert {p.name for p in out.iterdir()} >= {"config.json", "progress.csv", "checkpoint.npz", "best.npz"}
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["env"] == "Pendulum-v1" and config["config"]["phi"] == "power-0.25"
    assert {"numpy", "gymnasium", "mujoco", "python"} <= set(config["versions"])
    rows = list(csv.DictReader(open(out / "progress.csv")))
    assert [int(r["step"]) for r in rows] == [200, 400]
    assert tuple(rows[0].keys()) == ACED_COLUMNS
    assert float(rows[1]["eval_return_mean"]) == pytest.approx(result.last_eval_return)
    # plain arrays plus one JSON string; no pickle needed
    with np.load(out / "checkpoint.npz", allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)
    arrays, meta = load_npz(out / "checkpoint.npz")
    assert meta["step"] == 400 and meta["spaces"]["act_dim"] == 1
    np.testing.assert_array_equal(arrays["actor/W0"], result.algorithm.actor_params["W0"])
    # the policy: env units, single and batched, deterministic = the agent's mode
    policy = aced_cli.load_policy(out / "checkpoint.npz")
    obs = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -2.0]])
    batch_action = policy(obs)
    assert batch_action.shape == (2, 1) and np.all(np.abs(batch_action) <= 2.0)
    # the same call twice is exact; one row against the same row in a batch is equal to float32 rounding
    np.testing.assert_array_equal(policy(obs[0]), policy(obs[0]))
    assert_float32_close(policy(obs[0]), batch_action[0])
    assert_float32_close(batch_action, 2.0 * result.algorithm.act(obs, deterministic=True))  # (a + 1) * 2 - 2 = 2a
    with pytest.raises(ValueError, match="observations of shape"):
        policy(np.zeros(4))


def test_same_seed_same_run(tmp_path):
    runs = [
        aced_cli.train(
            env="Pendulum-v1",
            steps=300,
            learning_starts=150,
            eval_every=300,
            quiet=True,
            out=tmp_path / f"run{i}",
            seed=seed,
            **TINY,
        )
        for i, seed in enumerate((3, 3, 4))
    ]
    a, b, c = (load_npz(r.run_dir / "checkpoint.npz")[0] for r in runs)
    assert a.keys() == b.keys()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["actor/W0"], c["actor/W0"])


def test_cli_train_then_eval_json(tmp_path, capsys):
    out = tmp_path / "cli-run"
    code = main(
        [
            *(
                "train --env Pendulum-v1 --steps 300 --learning-starts 150 --eval-every "
                "150 --eval-episodes 1 --hidden 16,16 --batch-size 32 --out"
            ).split(),
            str(out),
            *"--policy sg --phi log --n 3".split(),
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "settings" in text and "done" in text
    assert json.loads((out / "config.json").read_text())["config"]["n_samples"] == 3
    code = main(["eval", str(out / "best.npz"), "--episodes", "2", "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) == {"env", "episodes", "mean_return", "std_return", "returns"}
    assert result["env"] == "Pendulum-v1" and len(result["returns"]) == 2
    assert result["mean_return"] == pytest.approx(np.mean(result["returns"]))
    # the same evaluation twice gives the same returns; the table form works too
    assert main(["eval", str(out / "best.npz"), "--episodes", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == result
    assert main(["eval", str(out / "best.npz"), "--episodes", "1", "--stochastic"]) == 0
    assert "stochastic" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "--env", "NoSuchEnv-v9"], "NoSuchEnv-v9"),
        (["train", "--env", "CartPole-v1"], "Box"),
        (["train", "--n", "1"], "--n must be at least 2"),
        (["train", "--target-of", "spread", "--reg", "gmd"], "--target-of spread tunes alpha on the pair term"),
        (["train", "--seed", "-1"], "--seed must be a non-negative integer, got -1"),
        (["train", "--phi", "power-1.5"], "0 < K < 1"),
        (["train", "--phi", "cosine"], "valid forms"),
        (["train", "--alpha", "-0.5"], "--alpha"),
        (["train", "--alpha", "inf"], "--alpha must be 'auto' or a number >= 0, got inf"),
        (["train", "--batch-size", "0"], "--batch-size"),
        (["train", "--steps", "100", "--learning-starts", "200"], "--learning-starts"),
        (["train", "--reg", "entropy", "--policy", "dm"], "--policy sg"),
        (["train", "--hidden", "256,x"], "--hidden"),
        (["eval", "does-not-exist.npz"], "no such file"),
        (["bandit", "--seed", "-1"], "--seed must be a non-negative integer, got -1"),
        (["eval", "x.npz", "--seed", "-1"], "--seed must be a non-negative integer, got -1"),
        (["train", "--threads", "-1"], "--threads must be >= 0 (0: the library's default), got -1"),
        (["train", "--resume", "x", "--threads", "-2"], "--threads must be >= 0"),
        (["bench", "--threads", "-1"], "--threads must be >= 0"),
    ],
)
def test_bad_input_is_one_sentence_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_out_holding_a_run_is_refused_unless_force(tmp_path, capsys):
    out = tmp_path / "run"
    args = [
        *"train --env Pendulum-v1 --steps 50 --learning-starts 50 --eval-every 0 --hidden 8 --out".split(),
        str(out),
    ]
    assert main(args) == 0
    assert main(args) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main(args + ["--force"]) == 0


def test_python_dash_m_runs_the_cli():
    proc = subprocess.run([sys.executable, "-m", "aced_cli", "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "train" in proc.stdout and "eval" in proc.stdout


@pytest.mark.parametrize("argv", [["train", "--steps", "abc"], ["nosuch"], ["eval"], ["train", "--no-such-flag"]])
def test_usage_errors_exit_2_without_a_traceback(argv, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("aced: error: ") and captured.err.count("\n") == 1
    assert f"(see aced{' ' + argv[0] if argv[0] != 'nosuch' else ''} --help)" in captured.err


def test_progress_rows_carry_the_action_grad_ratio_and_older_files_resume(tmp_path):
    run = tmp_path / "run"
    tiny = (
        "--env Pendulum-v1 --learning-starts 200 --eval-every 200 "
        "--eval-episodes 1 --hidden 16,16 --batch-size 32 --quiet"
    ).split()
    assert main(["train", *tiny, "--steps", "400", "--out", str(run)]) == 0
    rows = list(csv.DictReader(open(run / "progress.csv")))
    assert rows[0]["action_grad_ratio"] == "" and float(rows[1]["action_grad_ratio"]) > 0  # no update before 200
    assert rows[0]["param_grad_ratio"] == "" and float(rows[1]["param_grad_ratio"]) > 0
    assert rows[0]["action_std"] == "" and 0 < float(rows[1]["action_std"]) < 1
    # a run written before the columns existed (and before its checkpoint held the progress rows):
    # the resumed run keeps the rows of its progress.csv and adds the columns
    old_fields = [f for f in ACED_COLUMNS if not f.endswith("grad_ratio")]
    with open(run / "progress.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=old_fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    arrays, meta = load_npz(run / "checkpoint.npz")
    del meta["trainer"]["evaluations"]
    save_npz(run / "checkpoint.npz", arrays, meta)
    assert main(["train", "--resume", str(run), "--steps", "600", "--quiet"]) == 0
    again = list(csv.DictReader(open(run / "progress.csv")))
    assert [r["step"] for r in again] == ["200", "400", "600"]
    assert again[1]["action_grad_ratio"] == "" and float(again[2]["action_grad_ratio"]) > 0
    assert again[1]["param_grad_ratio"] == "" and float(again[2]["param_grad_ratio"]) > 0
    assert again[1]["eval_return_mean"] == rows[1]["eval_return_mean"]


def test_valid_settings_pass_the_check():
    from aced_cli.training.config import TrainConfig, validate

    for settings in (
        dict(alpha="0.3"),
        dict(alpha="0"),
        dict(policy="nf", reg="entropy", n_samples=1),
        dict(joint=True),
        dict(policy="gm", noise_dim=4),
        dict(atoms=1),
    ):
        validate(TrainConfig(**settings))  # raises ConfigError on a refusal


class ProbeEnv(gym.Env):
    """Records at every reset whether subnormal floats are flushed to zero, and the BLAS threads."""

    seen: list = []

    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        from aced_cli.training.runtime import get_blas_threads

        super().reset(seed=seed)
        ProbeEnv.seen.append((bool(np.float32(1e-30) * np.float32(1e-10) == 0), get_blas_threads()))
        return np.zeros(2), {}

    def step(self, action):
        return np.zeros(2), 0.0, False, False, {}


gym.register("AcedProbe-v0", entry_point=ProbeEnv, max_episode_steps=10)


def test_aced_train_applies_the_process_settings_and_the_library_leaves_them(tmp_path):
    from aced_cli.training.runtime import get_blas_threads, set_blas_threads

    before = get_blas_threads()
    if before is None:
        pytest.skip("no OpenBLAS found in this process")
    flushes = sys.platform.startswith("linux") and platform.machine().lower() in ("x86_64", "aarch64")
    args = "train --env AcedProbe-v0 --steps 30 --learning-starts 30 --eval-every 0 --hidden 8 --quiet".split()
    try:
        set_blas_threads(1)
        ProbeEnv.seen = []
        assert main([*args, "--threads", "2", "--out", str(tmp_path / "cli")]) == 0
        assert len(ProbeEnv.seen) == 4 and set(ProbeEnv.seen) == {(flushes, 2)}  # the seeded reset, 3 episodes
        assert np.float32(1e-30) * np.float32(1e-10) == np.float32(1e-40)  # the caller's float mode is back
        # --resume without --threads: those the run recorded
        set_blas_threads(1)
        ProbeEnv.seen = []
        assert main(["train", "--resume", str(tmp_path / "cli"), "--steps", "40", "--quiet"]) == 0
        assert ProbeEnv.seen and set(ProbeEnv.seen) == {(flushes, 2)}
        # from Python, the process keeps its own settings; threads is only recorded
        set_blas_threads(1)
        ProbeEnv.seen = []
        aced_cli.train(
            env="AcedProbe-v0",
            steps=30,
            learning_starts=30,
            eval_every=0,
            hidden=(8,),
            threads=2,
            quiet=True,
            out=tmp_path / "api",
        )
        # the seeded reset before the loop sees the caller's mode; the loop flushes subnormals either way
        assert len(ProbeEnv.seen) == 4 and ProbeEnv.seen[0] == (False, 1) and set(ProbeEnv.seen[1:]) == {(flushes, 1)}
    finally:
        set_blas_threads(before)
