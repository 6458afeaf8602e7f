"""The user's own env failing: an id naming no module, a module that raises or calls sys.exit at import, a
constructor that raises, a step that raises mid-run, action spaces no policy can act in. Each ends in one
sentence naming the env and its error, the env's own traceback below it; a run that fails mid-run saves and
resumes. The same for aced train, aced eval --env, aced bench --env and a sweep's preflight."""

from __future__ import annotations

import os
import sys

import pytest
from helpers import assert_one_sentence, run

from aced_cli.cli import main
from aced_cli.sweeps.launch import last_error
from aced_cli.training.checkpoint import load_npz

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # so that `toy_envs` is importable

import toy_envs  # noqa: E402

TINY = ["--hidden", "16,16", "--batch-size", "32", "--eval-episodes", "1"]
ACED_CLI = os.path.join("aced_cli", "")  # a frame of ours in a traceback


def assert_sentence_then_env_traceback(code, err, sentence, where, last):
    """The sentence on the first line, then the env's traceback from its own frames, none of ours."""
    assert code == 2, err
    first, _, below = err.partition("\n")
    assert first == f"aced: error: {sentence}"
    assert below.startswith("Traceback (most recent call last):\n") and below.endswith(f"\n{last}\n"), err
    assert where in below and ACED_CLI not in below
    assert below.count("Traceback") == 1


def train_args(env, out, *more):
    return ["train", "--env", env, "--learning-starts", "100", *TINY, "--out", out, "--quiet", *more]


@pytest.fixture
def failing(tmp_path):
    """AcedFailing-v0 failing from the step it is told, while its flag file exists; put back as it was after."""
    flag = tmp_path / "fail-while-this-exists"
    flag.touch()
    saved = (toy_envs.AcedFailingEnv.steps, toy_envs.AcedFailingEnv.fail_at, toy_envs.AcedFailingEnv.flag)
    toy_envs.AcedFailingEnv.steps, toy_envs.AcedFailingEnv.flag = 0, str(flag)
    yield toy_envs.AcedFailingEnv
    toy_envs.AcedFailingEnv.steps, toy_envs.AcedFailingEnv.fail_at, toy_envs.AcedFailingEnv.flag = saved


def module_file(tmp_path, monkeypatch, name, text):
    """A module of the user's in tmp_path, importable by name."""
    (tmp_path / f"{name}.py").write_text(text)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, name, raising=False)
    return str(tmp_path / f"{name}.py")


# ---------------------------------------------------------------------------
# Making the env


@pytest.mark.parametrize("env", ["::", ":Pendulum-v1", " :Pendulum-v1"])
def test_an_env_id_with_no_module_before_the_colon_is_one_sentence(env, tmp_path, capsys):
    code, _, err = run(capsys, *train_args(env, tmp_path / "run"))
    assert_one_sentence(code, err, f"environment '{env}' names no module before ':'; give module:EnvId")
    assert not (tmp_path / "run").exists()


def test_a_relative_module_name_is_one_sentence(tmp_path, capsys):
    code, _, err = run(capsys, *train_args(".envs:Mine-v0", tmp_path / "run"))
    assert_one_sentence(code, err, "environment '.envs:Mine-v0': '.envs' is a relative module name")


def test_a_module_that_raises_at_import_is_named_with_its_traceback(tmp_path, monkeypatch, capsys):
    path = module_file(tmp_path, monkeypatch, "aced_user_broken", "x = 1\nraise RuntimeError('a typo in my env')\n")
    code, _, err = run(capsys, *train_args("aced_user_broken:Mine-v0", tmp_path / "run"))
    assert_sentence_then_env_traceback(
        code,
        err,
        "environment 'aced_user_broken:Mine-v0': importing 'aced_user_broken' raised RuntimeError: a typo in my env",
        f'File "{path}", line 2, in <module>',
        "RuntimeError: a typo in my env",
    )
    assert not (tmp_path / "run").exists()


def test_a_module_that_imports_a_missing_package_says_which(tmp_path, monkeypatch, capsys):
    module_file(tmp_path, monkeypatch, "aced_user_needs", "import aced_no_such_package_at_all\n")
    code, _, err = run(capsys, *train_args("aced_user_needs:Mine-v0", tmp_path / "run"))
    assert code == 2 and err.splitlines()[0] == (
        "aced: error: environment 'aced_user_needs:Mine-v0': importing 'aced_user_needs' raised "
        "ModuleNotFoundError: No module named 'aced_no_such_package_at_all'"
    )


def test_a_module_that_calls_sys_exit_at_import_says_so(tmp_path, monkeypatch, capsys):
    """Before, the command ended with exit code 5 and no output at all."""
    path = module_file(tmp_path, monkeypatch, "aced_user_exits", "import sys\n\nsys.exit(5)\n")
    code, _, err = run(capsys, *train_args("aced_user_exits:Mine-v0", tmp_path / "run"))
    assert_sentence_then_env_traceback(
        code,
        err,
        "environment 'aced_user_exits:Mine-v0': importing 'aced_user_exits' called sys.exit(5)",
        f'File "{path}", line 3, in <module>',
        "SystemExit: 5",
    )


def test_a_constructor_that_raises_is_named_with_its_traceback(tmp_path, capsys):
    code, _, err = run(capsys, *train_args("toy_envs:AcedBrokenInit-v0", tmp_path / "run"))
    assert_sentence_then_env_traceback(
        code,
        err,
        "environment 'toy_envs:AcedBrokenInit-v0': gymnasium.make() raised ValueError: "
        "no robot is attached to /dev/robot0",
        "toy_envs.py",
        "ValueError: no robot is attached to /dev/robot0",
    )
    assert not (tmp_path / "run").exists()


def test_a_close_that_raises_is_named_with_its_traceback(tmp_path, capsys):
    code, _, err = run(capsys, *train_args("toy_envs:AcedBrokenClose-v0", tmp_path / "run"))
    assert_sentence_then_env_traceback(
        code,
        err,
        "environment 'toy_envs:AcedBrokenClose-v0': close() raised OSError: the robot's port is already closed",
        "toy_envs.py",
        "OSError: the robot's port is already closed",
    )


@pytest.mark.parametrize(
    "env, space",
    [
        ("toy_envs:AcedToyMatrixActions-v0", "Box(-1.0, 1.0, (2, 2), float32)"),
        ("toy_envs:AcedToyNoActions-v0", "Box([], [], (0,), float32)"),
    ],
)
def test_actions_that_are_not_a_flat_box_of_at_least_one_are_one_sentence(env, space, tmp_path, capsys):
    code, _, err = run(capsys, *train_args(env, tmp_path / "run"))
    assert_one_sentence(
        code, err, f"environment '{env}' has action space {space}; ACED needs a flat Box of at least one action"
    )


# ---------------------------------------------------------------------------
# An env that fails mid-run


def test_a_step_that_raises_mid_run_saves_and_the_run_resumes_once_it_is_fixed(failing, tmp_path, capsys):
    # steps 1-100 are calls 1-100, the evaluation at 100 calls 101-105, steps 101-200 calls 106-205, the
    # evaluation at 200 calls 206-210: the call 250 is step 240's
    failing.fail_at = 250
    out = tmp_path / "my run"
    code, _, err = run(capsys, *train_args("toy_envs:AcedFailing-v0", out, "--steps", "300", "--eval-every", "100"))
    assert_sentence_then_env_traceback(
        code,
        err,
        "environment 'toy_envs:AcedFailing-v0': step() raised RuntimeError: the simulator lost its robot "
        f"(at step 240); saved step 239 to {out / 'checkpoint.npz'}; resume with: aced train --resume '{out}'",
        "toy_envs.py",
        "RuntimeError: the simulator lost its robot\n(on step call 250)",
    )
    assert load_npz(out / "checkpoint.npz")[1]["step"] == 239
    # in a sweep, this is the run's log: the sweep's table shows the sentence, not the env's last line
    (tmp_path / "run.log").write_text(err)
    assert last_error(tmp_path / "run.log") == err.splitlines()[0]
    # still failing: the resume saves again where it fails, and says the same
    code, _, err = run(capsys, "train", "--resume", out, "--quiet")
    assert code == 2 and "(at step 240); saved step 239" in err.splitlines()[0]
    os.remove(failing.flag)  # the env is fixed
    code, _, err = run(capsys, "train", "--resume", out, "--quiet")
    assert code == 0, err
    assert load_npz(out / "checkpoint.npz")[1]["step"] == 300
    rows = (out / "progress.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["100", "200", "300"]


def test_an_evaluation_that_raises_saves_the_step_it_evaluated(failing, tmp_path, capsys):
    failing.fail_at = 103  # the third step of the evaluation at step 100
    out = tmp_path / "run"
    code, _, err = run(capsys, *train_args("toy_envs:AcedFailing-v0", out, "--steps", "300", "--eval-every", "100"))
    assert code == 2
    assert err.splitlines()[0] == (
        "aced: error: environment 'toy_envs:AcedFailing-v0': step() raised RuntimeError: the simulator lost its "
        f"robot (in the evaluation at step 100); saved step 100 to {out / 'checkpoint.npz'}; resume with: "
        f"aced train --resume {out}"
    )
    assert load_npz(out / "checkpoint.npz")[1]["step"] == 100


def test_a_step_that_raises_before_any_step_is_done_says_how_to_start_again(failing, tmp_path, capsys):
    out = tmp_path / "run"
    code, _, err = run(capsys, *train_args("toy_envs:AcedFailing-v0", out, "--steps", "300"))
    assert code == 2 and err.splitlines()[0].endswith(
        "(at step 1); no step was done, so nothing was saved: run the same command again with --force"
    )
    assert not (out / "checkpoint.npz").exists()
    os.remove(failing.flag)
    assert run(capsys, *train_args("toy_envs:AcedFailing-v0", out, "--steps", "120", "--force"))[0] == 0


# ---------------------------------------------------------------------------
# aced eval --env, aced bench --env, a sweep's preflight


@pytest.fixture(scope="module")
def toy_checkpoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("toy") / "run"
    assert main(["train", "--env", "toy_envs:AcedToy-v0", "--steps", "60", "--learning-starts", "30", *TINY,
                 "--eval-every", "0", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    return out / "checkpoint.npz"


def test_eval_on_an_env_whose_step_raises_names_it(toy_checkpoint, failing, capsys):
    failing.fail_at = 3
    code, out, err = run(capsys, "eval", toy_checkpoint, "--env", "toy_envs:AcedFailing-v0", "--json")
    assert out == ""
    assert_sentence_then_env_traceback(
        code,
        err,
        "environment 'toy_envs:AcedFailing-v0': step() raised RuntimeError: the simulator lost its robot",
        "toy_envs.py",
        "RuntimeError: the simulator lost its robot\n(on step call 3)",
    )


@pytest.mark.parametrize("env", [":AcedToy-v0", "toy_envs:AcedBrokenInit-v0"])
def test_eval_on_an_env_that_cannot_be_made_names_it(toy_checkpoint, env, capsys):
    code, _, err = run(capsys, "eval", toy_checkpoint, "--env", env)
    assert code == 2 and err.startswith(f"aced: error: environment '{env}'")


def test_eval_on_a_module_that_calls_sys_exit_says_so(toy_checkpoint, tmp_path, monkeypatch, capsys):
    module_file(tmp_path, monkeypatch, "aced_user_exits_too", "import sys\nsys.exit()\n")
    code, _, err = run(capsys, "eval", toy_checkpoint, "--env", "aced_user_exits_too:Mine-v0")
    assert code == 2 and err.splitlines()[0] == (
        "aced: error: environment 'aced_user_exits_too:Mine-v0': importing 'aced_user_exits_too' called sys.exit()"
    )


@pytest.mark.parametrize("flag", [[], ["--blas-kernels"]])
def test_bench_on_an_env_that_cannot_be_made_names_it(flag, capsys):
    code, _, err = run(capsys, "bench", "--env", "toy_envs:AcedBrokenInit-v0", *flag)
    assert code == 2 and err.splitlines()[0] == (
        "aced: error: environment 'toy_envs:AcedBrokenInit-v0': gymnasium.make() raised ValueError: "
        "no robot is attached to /dev/robot0"
    )
    code, _, err = run(capsys, "bench", "--env", "::", *flag)
    assert_one_sentence(code, err, "environment '::' names no module before ':'")


def test_a_sweeps_preflight_names_the_env_that_fails(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--envs", "Pendulum-v1,toy_envs:AcedBrokenInit-v0", "--variants", "dm-power-0.25"]
    code, _, err = run(capsys, *args, "--seeds", "1", "--out", out, "--dry-run")
    assert code == 2 and err.splitlines()[0] == (
        "aced: error: environment 'toy_envs:AcedBrokenInit-v0': gymnasium.make() raised ValueError: "
        "no robot is attached to /dev/robot0"
    )
    code, _, err = run(capsys, "sweep", "--envs", "toy_envs:AcedToyNoActions-v0", "--variants", "dm-power-0.25",
                       "--seeds", "1", "--out", out, "--dry-run")  # fmt: skip
    assert_one_sentence(code, err, "environment 'toy_envs:AcedToyNoActions-v0' has action space")


def test_bench_on_an_env_whose_step_raises_names_it_and_no_resume(failing, capsys):
    # bench times the loop in a folder it deletes after: the sentence offers no resume of it
    failing.fail_at = 150
    args = ["--steps", "200", "--updates", "1", "--no-memory"]
    code, _, err = run(capsys, "bench", "--env", "toy_envs:AcedFailing-v0", *args)
    first = next((line for line in err.splitlines() if line.startswith("aced: ")), "")  # after its progress lines
    assert code == 2 and first == (
        "aced: error: environment 'toy_envs:AcedFailing-v0': step() raised RuntimeError: the simulator lost "
        "its robot (at step 150)"
    ), err


OLD_API = """
import gymnasium as gym, numpy as np

class Base(gym.Env):
    observation_space = gym.spaces.Box(-1, 1, (3,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3, np.float32), {}
    def step(self, action):
        return np.zeros(3, np.float32), 0.0, False, False, {}

class ObsOnly(Base):  # Gym's old reset, without info
    def reset(self, seed=None, options=None):
        return super().reset(seed=seed)[0]

class WideObs(Base):
    def step(self, action):
        return np.zeros(5, np.float32), 0.0, False, False, {}

class NoReward(Base):
    def step(self, action):
        return np.zeros(3, np.float32), None, False, False, {}

for name in ("ObsOnly", "WideObs", "NoReward"):
    gym.register(f"{name}-v0", entry_point=f"aced_user_old_api:{name}", max_episode_steps=20)
"""


@pytest.mark.parametrize(
    "env, said",
    [
        ("ObsOnly-v0", "reset() returned an ndarray, not Gymnasium's (observation, info)"),
        ("WideObs-v0", "step() returned an observation of shape (5,), where its observation space has shape (3,)"),
        ("NoReward-v0", "step() returned the reward None, not a number"),
    ],
)
def test_an_env_that_returns_what_gymnasiums_api_does_not_is_one_sentence(env, said, tmp_path, monkeypatch, capsys):
    """Such returns failed inside our own code (unpacking, the buffer, float()) with its traceback."""
    module_file(tmp_path, monkeypatch, "aced_user_old_api", OLD_API)
    code, _, err = run(capsys, *train_args(f"aced_user_old_api:{env}", tmp_path / "run", "--steps", "300"))
    assert code == 2 and "Traceback" not in err, err
    assert err.startswith(f"aced: error: environment 'aced_user_old_api:{env}': {said}"), err
