"""Absurd options and unwritable outputs: one sentence and exit code 2 before any work, or a one-line
warning where the command can go on; settings that change nothing for a run are found and never
split a variant."""

import contextlib
import dataclasses
import io
import json
import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest
from helpers import assert_one_sentence, run, write_run

import aced_cli
from aced_cli import bandit as bandit_module
from aced_cli.agent import make_algorithm
from aced_cli.benchmark.bench import synthetic_batch
from aced_cli.cli import main
from aced_cli.runs.variants import PRESETS, label
from aced_cli.training import video as vd
from aced_cli.training.checkpoint import CheckpointError, load_npz, load_policy, save_npz
from aced_cli.training.config import (
    DEFAULTS,
    TrainConfig,
    canonical,
    inert_settings,
    usable_cores,
    validate,
)
from aced_cli.training.memory import update_nbytes

TINY = ["--hidden", "16,16", "--batch-size", "32", "--eval-episodes", "1"]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("ckpt") / "run"
    aced_cli.train(
        env="Pendulum-v1",
        steps=60,
        learning_starts=30,
        eval_every=0,
        quiet=True,
        out=out,
        hidden=(16, 16),
        batch_size=32,
        eval_episodes=1,
    )
    return out / "checkpoint.npz"


@pytest.fixture
def no_policy_loads(monkeypatch):
    """The output checks come before any work: loading the policy is already too late."""

    def refuse(*args, **kwargs):
        raise AssertionError("the policy was loaded before the output was checked")

    monkeypatch.setattr(aced_cli.training.checkpoint, "load_policy", refuse)


# ---------------------------------------------------------------------------
# Outputs: a folder, a type nothing writes, a place that cannot be written


UNWRITABLE = "/proc/aced-out"  # no file can be made in /proc, not even by root
needs_proc = pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux's /proc")


@pytest.mark.parametrize(
    "target, message",
    [
        ("{tmp}", "is a folder: give a file name in it"),
        ("{tmp}/x.avi", "give a .mp4 or .gif file"),
        ("{tmp}/x", "give a .mp4 or .gif file"),
        ("{tmp}/missing/x.mp4", "the folder '{tmp}/missing' does not exist"),
        pytest.param(UNWRITABLE + ".mp4", "cannot write in the folder '/proc'", marks=needs_proc),
    ],
)
def test_a_video_that_cannot_be_written_is_refused_before_any_work(
    target, message, checkpoint, tmp_path, capsys, no_policy_loads
):
    code, out, err = run(capsys, "eval", checkpoint, "--video", target.replace("{tmp}", str(tmp_path)))
    assert_one_sentence(code, err, message.replace("{tmp}", str(tmp_path)))
    assert list(tmp_path.iterdir()) == [] and out == ""


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fps", "0"], "--fps must be from 1 to 240"),
        (["--fps", "nan"], "--fps must be from 1 to 240"),
        (["--fps", "1e9"], "--fps must be from 1 to 240"),
        (["--video-size", "100000x100000"], "from 16 to 4096"),
        (["--video-size", "8x8"], "from 16 to 4096"),
        (["--video-episodes", "-1"], "--video-episodes must be from 0"),
        (["--video-episodes", "1000000000"], "--video-episodes must be from 0"),
    ],
)
def test_video_settings_have_bounds(args, message, checkpoint, tmp_path, capsys, no_policy_loads):
    code, _, err = run(capsys, "eval", checkpoint, "--video", tmp_path / "x.gif", *args)
    assert_one_sentence(code, err, message)


@pytest.mark.parametrize("flag, value", [("--fps", "25"), ("--video-size", "160x120"), ("--video-episodes", "2")])
def test_a_video_setting_without_a_video_is_refused(flag, value, checkpoint, capsys, no_policy_loads):
    code, _, err = run(capsys, "eval", checkpoint, flag, value)
    assert_one_sentence(code, err, f"{flag} sets the video, which needs --video")


def _one_run(tmp_path):
    write_run(tmp_path / "runs" / "a", [(100, 1.0), (200, 2.0)], env="Pendulum-v1")
    return tmp_path / "runs"


@pytest.mark.parametrize(
    "target, message",
    [
        ("{tmp}", "is a folder: give a file name in it"),
        ("{tmp}/curves.txt", "give a .png, .pdf or .svg file"),
        pytest.param(UNWRITABLE + ".png", "cannot write in the folder '/proc'", marks=needs_proc),
    ],
)
def test_a_plot_that_cannot_be_written_is_refused(target, message, tmp_path, capsys):
    runs = _one_run(tmp_path)
    code, _, err = run(capsys, "plot", runs, "--out", target.replace("{tmp}", str(tmp_path)))
    assert_one_sentence(code, err, message.replace("{tmp}", str(tmp_path)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]


def test_a_plot_named_without_a_suffix_is_a_png_and_says_so(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    code, out, _ = run(capsys, "plot", _one_run(tmp_path), "--out", tmp_path / "curves")
    assert code == 0 and f"plot: {tmp_path / 'curves.png'} " in out
    assert (tmp_path / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "curves").exists()


BANDIT_FAST = ["--steps", "50", "--grid", "21"]


@pytest.mark.parametrize(
    "target, message",
    [
        ("{tmp}", "--plot {tmp} is a folder"),
        ("{tmp}/fig.jpg", "give a .png, .pdf or .svg file"),
        pytest.param(UNWRITABLE + ".png", "cannot write in the folder '/proc'", marks=needs_proc),
    ],
)
def test_a_bandit_plot_that_cannot_be_written_is_refused(target, message, tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    monkeypatch.setattr(bandit_module, "run", lambda config: pytest.fail("the bandit ran before the check"))
    code, _, err = run(capsys, "bandit", "--plot", target.replace("{tmp}", str(tmp_path)), *BANDIT_FAST)
    assert_one_sentence(code, err, message.replace("{tmp}", str(tmp_path)))


def test_a_bandit_plot_named_without_a_suffix_is_a_png_and_says_so(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    folder = tmp_path / ("a-long-folder-name-" * 6)  # a path longer than a line: said whole, not cut in two
    folder.mkdir()
    code, out, _ = run(capsys, "bandit", "--plot", folder / "fig", *BANDIT_FAST)
    assert code == 0 and f"plot: {folder / 'fig.png'}" in out
    assert (folder / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------
# Memory: a batch, a sample count or networks no memory holds


@pytest.mark.parametrize(
    "args, shown",
    [
        (["--batch-size", "100000000"], "--batch-size 100,000,000"),
        (["--n", "1000000"], "--n 1,000,000"),
        (["--hidden", "100000,100000"], "--hidden 100000,100000"),
        (["--atoms", "1000000000"], "more than half of the"),
        (["--joint", "--joint-samples", "1000000000"], "more than half of the"),
    ],
)
def test_an_update_no_memory_holds_is_refused_before_the_run(args, shown, tmp_path, capsys):
    code, _, err = run(capsys, "train", "--env", "Pendulum-v1", *args, "--out", tmp_path / "run")
    assert_one_sentence(code, err, shown, "GiB available; lower them or pass --force")
    assert not (tmp_path / "run").exists()


def test_a_sweep_refuses_it_too_although_its_runs_get_force(tmp_path, capsys):
    code, _, err = run(
        capsys, "sweep", "--envs", "Pendulum-v1", "--variants", "sac", "--seeds", "1", "--batch-size", "100000000",
        "--out", tmp_path / "sw", "--dry-run",
    )  # fmt: skip
    assert_one_sentence(code, err, "--batch-size 100,000,000")


@pytest.mark.parametrize("overrides, batch", [({}, 2048)])
def test_the_update_estimate_is_near_what_one_update_takes(overrides, batch):
    """The estimate against tracemalloc's peak of building the agent and one update (NumPy's
    allocations are traced): within a factor of 2 either way, enough to refuse what no memory holds."""
    config = dataclasses.replace(DEFAULTS, batch_size=batch, **overrides)
    rng = np.random.default_rng(0)
    data = synthetic_batch(rng, batch, 11, 3)
    tracemalloc.start()
    try:
        agent = make_algorithm(config, 11, 3, rng)
        agent.update(data, rng)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert 0.5 < update_nbytes(config, 11, 3) / peak < 2.0


# ---------------------------------------------------------------------------
# Threads beyond the machine: lowered to its cores, with one line


def test_bench_threads_beyond_the_cores_are_lowered_with_a_warning(capsys, monkeypatch):
    seen = {}

    def fake_run(env, *, threads, **kwargs):  # the timing itself is test_bench's
        seen["threads"] = threads
        return {"env": env}

    monkeypatch.setattr(aced_cli.benchmark.bench, "run", fake_run)
    code, out, err = run(capsys, "bench", "--threads", "9999", "--json", "--no-memory")
    cores = usable_cores()
    assert code == 0 and seen["threads"] == cores and json.loads(out) == {"env": "Hopper-v4"}
    warning = f"aced: warning: --threads 9999 is more than the {cores} usable cores of this machine; using {cores}"
    assert err == warning + "\n"


def test_sweep_threads_beyond_the_cores_are_lowered_with_a_warning(tmp_path, capsys):
    code, out, err = run(
        capsys, "sweep", "--envs", "Pendulum-v1", "--variants", "sac", "--seeds", "1", "--threads", "9999",
        "--out", tmp_path / "sw", "--dry-run",
    )  # fmt: skip
    cores = usable_cores()
    assert code == 0 and err.startswith("aced: warning: --threads 9999 is more than") and err.count("\n") == 1
    assert f"--threads {cores} --out" in out


@pytest.fixture(scope="module")
def sg_run_with_extra_options(tmp_path_factory):
    """aced train with --threads beyond the cores and --atoms, which sg does not use."""
    run_dir = tmp_path_factory.mktemp("train") / "run"
    args = ["train", "--env", "Pendulum-v1", "--policy", "sg", "--atoms", "64", "--threads", "9999", "--steps", "300"]
    args += ["--learning-starts", "200", "--eval-every", "300", *TINY, "--out", str(run_dir)]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(args)
    return code, out.getvalue(), err.getvalue(), run_dir


def test_train_threads_beyond_the_cores_are_lowered_with_a_warning(sg_run_with_extra_options):
    code, _, err, run_dir = sg_run_with_extra_options
    cores = usable_cores()
    assert code == 0
    assert f"aced: warning: --threads 9999 is more than the {cores} usable cores of this machine; using {cores}" in err
    assert json.loads((run_dir / "config.json").read_text())["config"]["threads"] == cores


# ---------------------------------------------------------------------------
# Options that mean nothing for the run


def test_an_option_the_policy_does_not_use_gets_a_warning_and_splits_no_variant(sg_run_with_extra_options):
    code, _, err, run_dir = sg_run_with_extra_options
    assert code == 0 and err.count("\n") == 2  # this warning and the threads'
    assert "aced: warning: --atoms sets the atoms of the dm policy; it means nothing with --policy sg (ignored)" in err
    config = TrainConfig.from_dict(json.loads((run_dir / "config.json").read_text())["config"])
    assert config.atoms == 64 and label(config) == label(dataclasses.replace(config, atoms=DEFAULTS.atoms))
    assert label(config).startswith("sg-power-0.25") and "atoms" not in label(config)


BASE = dict(hidden=(8, 8), batch_size=16, lr=1e-2)
SAC = PRESETS["sac"].overrides
# (the run's settings, a setting that changes nothing for it, another value of that setting)
INERT = [
    ({"policy": "sg"}, "atoms", 4),
    ({"policy": "nf"}, "atoms", 4),
    ({"policy": "sg"}, "noise_dim", 5),
    ({"policy": "gm", "reg": "gmd"}, "phi", "log"),
    (SAC, "phi", "log"),
    ({"reg": "none"}, "phi", "log"),
    ({"reg": "none"}, "alpha", "0.3"),
    ({"alpha": "0.2"}, "target_std", 0.5),
    (SAC, "target_std", 0.5),
    ({"reg": "internal"}, "target_of", "spread"),
    ({}, "joint_samples", 4),
    ({"joint": True, "reg": "internal"}, "joint_samples", 4),
    ({"n_samples": 3}, "n_q", 3),
    (SAC, "n_q", 1),
    ({"reg": "none"}, "bonus", "centred"),
]


def _after_one_update(config: TrainConfig) -> dict:
    rng = np.random.default_rng(3)
    agent = make_algorithm(config, 3, 2, rng)
    agent.update(synthetic_batch(rng, config.batch_size, 3, 2), rng)
    return {**agent.state_dict(), "alpha": np.array(agent.alpha)}


@pytest.mark.parametrize("settings, name, other", INERT)
def test_an_inert_setting_changes_nothing_the_run_computes(settings, name, other):
    """The oracle for inert_settings: the same seed with either value gives the same weights, bit for bit."""
    given = dataclasses.replace(DEFAULTS, **BASE, **settings)
    changed = dataclasses.replace(given, **{name: other})
    validate(changed)
    assert name in inert_settings(changed) and canonical(changed) == canonical(given)
    assert label(changed) == label(given)
    a, b = _after_one_update(given), _after_one_update(changed)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a), name


@pytest.mark.parametrize(
    "settings, name, other",
    [
        ({}, "atoms", 4),
        ({"policy": "gm"}, "noise_dim", 5),
        ({}, "phi", "log"),
        ({"n_samples": 3}, "n_q", 2),
        ({}, "init", "fanin"),
        ({}, "bonus", "centred"),
        (SAC, "bonus", "centred"),
    ],
)
def test_a_setting_that_acts_is_not_called_inert(settings, name, other):
    given = dataclasses.replace(DEFAULTS, **BASE, **settings)
    changed = dataclasses.replace(given, **{name: other})
    assert name not in inert_settings(changed) and canonical(changed) != canonical(given)
    a, b = _after_one_update(given), _after_one_update(changed)
    assert any(a[k].shape != b[k].shape or not np.array_equal(a[k], b[k]) for k in a)


def test_evaluation_episodes_without_evaluations_are_inert():
    config = dataclasses.replace(DEFAULTS, eval_every=0, eval_episodes=3)
    assert "eval_episodes" in inert_settings(config) and canonical(config).eval_episodes == DEFAULTS.eval_episodes


def test_a_variant_whose_own_option_changes_nothing_is_refused(tmp_path, capsys):
    code, _, err = run(
        capsys, "sweep", "--envs", "Pendulum-v1", "--variants", "x=--policy sg --atoms 8", "--seeds", "1",
        "--out", tmp_path / "sw", "--dry-run",
    )  # fmt: skip
    assert_one_sentence(code, err, "variant 'x': --atoms sets the atoms of the dm policy")


def test_an_option_for_every_run_that_changes_nothing_in_any_is_refused_and_in_some_warned(tmp_path, capsys):
    common = ["sweep", "--envs", "Pendulum-v1", "--seeds", "1", "--atoms", "8", "--out", tmp_path / "sw", "--dry-run"]
    code, _, err = run(capsys, *common, "--variants", "sac,sg-log")
    assert_one_sentence(code, err, "(in every variant of this sweep)")
    code, out, err = run(capsys, *common, "--variants", "sac,dm-log")
    assert code == 0 and err == (
        "aced: warning: --atoms changes nothing in the runs of sac "
        "(--atoms sets the atoms of the dm policy; it means nothing with --policy sg)\n"
    )
    assert "dm-log/s0" in out


# ---------------------------------------------------------------------------
# Sweeps: seeds, envs


@pytest.mark.parametrize(
    "seeds, message",
    [
        ("1e20", "--seeds takes a count"),
        ("100000000", "a count must be from 1 to 1,000"),
        ("100000000000000000000", "a count must be from 1 to 1,000"),
        (",".join(map(str, range(1001))), "a sweep takes at most 1,000"),
    ],
)
def test_an_absurd_seed_count_is_refused(seeds, message, tmp_path, capsys):
    code, _, err = run(capsys, "sweep", "--envs", "Pendulum-v1", "--seeds", seeds, "--out", tmp_path, "--dry-run")
    assert_one_sentence(code, err, message)


@pytest.mark.parametrize(
    "envs, message",
    [
        ("Pendulum-v1,Pendulum-v1", "--envs lists Pendulum-v1 twice; give each env once"),
        ("Pendulum-v1, Pendulum-v1 ", "--envs lists Pendulum-v1 twice"),
        ("mypkg:Env-v0,mypkg_Env-v0", "mypkg:Env-v0 and mypkg_Env-v0, whose runs would share the folder"),
    ],
)
def test_an_env_given_twice_is_refused(envs, message, tmp_path, capsys):
    code, _, err = run(capsys, "sweep", "--envs", envs, "--seeds", "1", "--out", tmp_path / "sw", "--dry-run")
    assert_one_sentence(code, err, message)


# ---------------------------------------------------------------------------
# A checkpoint with weights that are not finite


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_checkpoint_with_non_finite_weights_is_refused_naming_the_array(bad, checkpoint, tmp_path, capsys):
    arrays, meta = load_npz(checkpoint)
    name = next(k for k in arrays if k.startswith("actor") and arrays[k].dtype.kind == "f")
    arrays[name] = arrays[name].copy()
    arrays[name].flat[0] = bad
    broken = save_npz(tmp_path / "broken.npz", arrays, meta)
    code, _, err = run(capsys, "eval", broken)
    assert_one_sentence(code, err, f"non-finite value (NaN or infinity) in '{name}'")
    with pytest.raises(CheckpointError, match=name):
        load_policy(broken)


@pytest.mark.parametrize("dtype", [np.int8, np.bool_, np.complex64, np.float16, np.float64])
def test_a_checkpoint_with_weights_of_another_dtype_is_refused_naming_the_array(dtype, checkpoint, tmp_path, capsys):
    """Cast on load, such weights evaluated and trained on other numbers without a word."""
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(checkpoint.parent, folder)
    arrays, meta = load_npz(folder / "checkpoint.npz")
    policy = arrays["actor/W0"]
    for name in ("actor/W0", "qf/W1"):  # the policy, which eval loads, and a critic, which a resume loads too
        arrays[name] = arrays[name].astype(dtype)
    save_npz(folder / "checkpoint.npz", arrays, meta)
    expected = f"'actor/W0' holds {np.dtype(dtype)} values, expected float32"
    code, _, err = run(capsys, "eval", folder / "checkpoint.npz", "--episodes", "1")
    assert_one_sentence(code, err, str(folder / "checkpoint.npz"), expected)
    code, _, err = run(capsys, "train", "--resume", folder, "--steps", meta["step"] + 10, "--quiet")
    assert_one_sentence(code, err, f"--resume {folder}: its checkpoint.npz", expected)
    arrays["actor/W0"] = policy
    save_npz(folder / "checkpoint.npz", arrays, meta)  # only the critic's is wrong: eval takes the policy alone
    code, _, err = run(capsys, "train", "--resume", folder, "--steps", meta["step"] + 10, "--quiet")
    assert_one_sentence(code, err, f"'qf/W1' holds {np.dtype(dtype)} values, expected float32")
    with pytest.raises(CheckpointError, match="'qf/W1' holds"):
        aced_cli.training.checkpoint.load_algorithm_checkpoint(folder / "checkpoint.npz")


@pytest.mark.parametrize("name, dtype", [("obs", np.float64), ("rewards", np.int8), ("terminated", np.bool_)])
def test_a_buffer_of_another_dtype_is_refused_naming_the_array(name, dtype, checkpoint, tmp_path, capsys):
    """The replay buffer a resume loads is checked as the checkpoint is: cast, it would go on from other numbers."""
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(checkpoint.parent, folder)
    arrays, meta = load_npz(folder / "buffer.npz", kind="aced-buffer")
    arrays[name] = arrays[name].astype(dtype)
    save_npz(folder / "buffer.npz", arrays, meta)
    step = load_npz(folder / "checkpoint.npz")[1]["step"]
    code, _, err = run(capsys, "train", "--resume", folder, "--steps", step + 10, "--quiet")
    assert_one_sentence(code, err, f"--resume {folder}", f"'{name}' holds {np.dtype(dtype)} values, expected float32")


# ---------------------------------------------------------------------------
# MUJOCO_GL set by the user


def test_a_mujoco_gl_mujoco_does_not_know_is_one_sentence(checkpoint, tmp_path, capsys, monkeypatch):
    pytest.importorskip("PIL.Image")
    monkeypatch.setenv("MUJOCO_GL", "nonsense")
    code, _, err = run(capsys, "eval", checkpoint, "--video", tmp_path / "x.gif")
    assert_one_sentence(code, err, "MUJOCO_GL=nonsense is not one of MuJoCo's GL backends")


def test_a_mujoco_gl_that_cannot_render_here_is_one_sentence(checkpoint, tmp_path, capsys, monkeypatch):
    pytest.importorskip("PIL.Image")
    name = next((b for b in ("osmesa", "egl", "glx", "glfw") if not vd.backend_works(b)), None)
    if name is None:
        pytest.skip("every MuJoCo GL backend renders on this machine")
    monkeypatch.setenv("MUJOCO_GL", name)
    monkeypatch.setenv("PYOPENGL_PLATFORM", name)
    code, _, err = run(capsys, "eval", checkpoint, "--video", tmp_path / "x.gif")
    assert_one_sentence(code, err, f"MUJOCO_GL={name} cannot render here")
    assert not (tmp_path / "x.gif").exists()


def test_training_a_mujoco_env_under_a_mujoco_gl_it_does_not_know_is_one_sentence(tmp_path):
    """In a fresh process: MuJoCo reads MUJOCO_GL once, when it is first imported."""
    proc = subprocess.run(
        [sys.executable, "-m", "aced_cli", "train", "--env", "Hopper-v4", "--out", str(tmp_path / "run")],
        env=dict(os.environ, MUJOCO_GL="nonsense"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert_one_sentence(proc.returncode, proc.stderr, "MUJOCO_GL=nonsense is not one of MuJoCo's GL backends")
    assert not (tmp_path / "run").exists()


# ---------------------------------------------------------------------------
# Every command: absurd values end in one sentence


ABSURD = [
    (["train", "--steps", "abc"], "--steps takes an integer, got 'abc'"),
    (["train", "--steps", "1e20"], "--steps takes an integer, got '1e20'"),
    (["train", "--nope"], "No such option: --nope"),
    (["train", "--steps", "0"], "--steps must be at least 1"),
    (["train", "--steps", "100000000000000000000"], "--steps must be at most 9,223,372,036,854,775,807"),
    (["train", "--lr", "inf"], "--lr must be a finite number > 0"),
    (["train", "--lr", "nan"], "--lr must be a finite number > 0"),
    (["train", "--target-std", "inf"], "--target-std must be in (0, 10]"),
    (["train", "--target-std", "1e300"], "--target-std must be in (0, 10]"),
    (["train", "--alpha", "nan"], "--alpha must be 'auto' or a number >= 0"),
    (["train", "--alpha", ""], "--alpha must be 'auto' or a number >= 0"),
    (["train", "--gamma", "nan"], "--gamma must be in [0, 1)"),
    (["train", "--tau", "inf"], "--tau must be in (0, 1]"),
    (["train", "--hidden", ""], "--hidden takes positive layer widths"),
    (["train", "--checkpoint-every", "-1"], "--checkpoint-every must be >= 0"),
    (["train", "--threads", "-1"], "--threads must be >= 0"),
    (["train", "--env", ""], "cannot make environment ''"),
    (["train", "--policy", ""], "unknown policy ''"),
    (["train", "--phi", ""], "unknown phi ''"),
    (["train", "--out", "/dev/null"], "is a file, not a folder"),
    (["eval"], "Missing argument 'checkpoint'"),
    (["eval", "{ckpt}", "--episodes", "0"], "--episodes must be from 1 to 100,000"),
    (["eval", "{ckpt}", "--episodes", "100000000000"], "--episodes must be from 1 to 100,000"),
    (["eval", "{ckpt}", "--env", ""], "--env is empty"),
    (["eval", "{ckpt}", "--seed", "-1"], "--seed must be a non-negative integer"),
    (["eval", "{tmp}"], "is a folder, not a checkpoint file"),
    (["bandit", "--steps", "100000000000000000000000"], "steps must be at least 1 and at most 1,000,000"),
    (["bandit", "--alpha", "inf"], "alpha must be one or more finite numbers"),
    (["bandit", "--smoothing", "nan"], "the smoothing std must be a finite number"),
    (["bandit", "--grid", "100000000"], "the grid takes 2 to 2001 points"),
    (["sweep", "--envs", "", "--dry-run"], "--envs is empty"),
    (["sweep", "--seeds", "", "--dry-run"], "--seeds is empty"),
    (["sweep", "--jobs", "-1", "--dry-run"], "--jobs must be at least 1"),
    (["sweep", "--threads", "0", "--dry-run"], "--threads must be at least 1"),
    (["sweep", "--lr", "nan", "--dry-run"], "--lr must be a finite number > 0"),
    (["sweep", "--ray", "", "--dry-run"], "--ray is empty"),
    (["bench", "--steps", "0"], "--steps must be from 1 to 1,000,000"),
    (["bench", "--steps", "100000000"], "--steps must be from 1 to 1,000,000"),
    (["bench", "--updates", "10000000"], "--updates must be from 1 to 100,000"),
    (["bench", "--threads", "-1"], "--threads must be >= 0"),
    (["bench", "--env", "CartPole-v1"], "ACED needs continuous (Box) actions"),
    (["plot", "{tmp}", "--out", "{tmp}"], "is a folder"),
]


@pytest.mark.parametrize("args, message", ABSURD)
def test_an_absurd_value_is_one_sentence(args, message, checkpoint, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a sweep's default folder, if one were made, lands here
    args = [a.replace("{ckpt}", str(checkpoint)).replace("{tmp}", str(tmp_path)) for a in args]
    code, _, err = run(capsys, *args)
    assert_one_sentence(code, err, message)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, phrases",
    [
        (["--init", "xavier"], ["--init must be one of torch, fanin, got 'xavier'"]),
        (["--bonus", "half"], ["--bonus must be one of plain, centred, got 'half'"]),
        (["--bonus", "centred", "--alpha", "0.2"], ["--bonus centred", "needs --alpha auto"]),
        (["--bonus", "centred", "--target-of", "spread"], ["--bonus centred", "--target-of regularizer"]),
    ],
)
def test_an_init_or_bonus_no_run_can_use_is_one_sentence(args, phrases, tmp_path, capsys):
    code, _, err = run(capsys, "train", "--env", "Pendulum-v1", *args, "--out", tmp_path / "run")
    assert_one_sentence(code, err, *phrases)
    assert not (tmp_path / "run").exists()


def test_init_with_td3_is_a_warning_that_it_means_nothing(tmp_path, capsys):
    code, _, err = run(
        capsys, "train", "--env", "Pendulum-v1", "--algo", "td3", "--init", "fanin", "--steps", "40",
        "--learning-starts", "20", "--eval-every", "0", "--quiet", *TINY, "--out", tmp_path / "run",
    )  # fmt: skip
    assert code == 0, err
    assert "aced: warning: --init is a setting of --algo aced; it means nothing with --algo td3" in err
