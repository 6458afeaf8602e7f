"""aced sweep: real runs of the grid in a local pool and on a real Ray instance, skipped,
resumed and isolated as promised; the variant and flag parsing."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aced_cli.cli import main
from aced_cli.runs.folders import read_run
from aced_cli.runs.variants import PRESETS, VariantError, parse_train_flags, parse_variants
from aced_cli.sweeps import launch, plan, status
from aced_cli.sweeps import sweep as sw

TESTS = Path(__file__).parent
# tiny runs: 600 steps of Pendulum with 16x16 networks, an evaluation every 200 steps
TINY = (
    "--steps 600 --learning-starts 200 --eval-every 200 --eval-episodes "
    "1 --hidden 16,16 --batch-size 32 --buffer-size 5000"
).split()


@pytest.fixture(autouse=True)
def _fast_children(monkeypatch):
    # the runs are separate processes: pure NumPy (no numba load) and the toy envs importable
    monkeypatch.setenv("ACED_NUMBA", "0")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))


def _sweep(out, *args):
    return main(["sweep", "--envs", "Pendulum-v1", "--out", str(out), "--quiet", *args, *TINY])


@pytest.mark.long
def test_a_sweep_runs_the_grid_then_skips_it_then_resumes_it_longer(tmp_path, capsys):
    out = tmp_path / "sw"
    assert _sweep(out, "--variants", "dm-power-0.25,sac", "--seeds", "2", "--jobs", "2") == 0
    runs = {(v, s): read_run(out / "Pendulum-v1" / v / f"s{s}") for v in ("dm-power-0.25", "sac") for s in (0, 1)}
    for (_variant, seed), run in runs.items():
        assert run.finished and run.step == 600
        assert run.config.seed == seed and run.config.hidden == (16, 16)
        assert [r["step"] for r in run.rows] == [200, 400, 600]
    assert runs[("sac", 0)].config.reg == "entropy" and runs[("sac", 0)].config.n_samples == 1
    assert runs[("dm-power-0.25", 1)].config.policy == "dm"
    # seeds are seeds: the two seeds of one variant learned differently
    assert runs[("dm-power-0.25", 0)].rows[-1]["q_loss"] != runs[("dm-power-0.25", 1)].rows[-1]["q_loss"]
    grid = json.loads((out / "sweep.json").read_text())
    assert grid["variants"]["sac"] == {"reg": "entropy", "policy": "sg", "n_samples": 1}
    assert grid["common"]["steps"] == 600

    logs = {p: p.read_text() for p in (out / "logs").iterdir()}
    mtimes = {p: (p / "checkpoint.npz").stat().st_mtime_ns for p in (r.path for r in runs.values())}
    capsys.readouterr()
    assert _sweep(out, "--variants", "dm-power-0.25,sac", "--seeds", "2") == 0
    assert capsys.readouterr().out.count("skipped") == 4
    assert {p: p.read_text() for p in (out / "logs").iterdir()} == logs  # nothing ran
    assert {p: (p / "checkpoint.npz").stat().st_mtime_ns for p in mtimes} == mtimes

    # a longer total resumes every run from its checkpoint
    steps = TINY.index("--steps") + 1
    TINY[steps] = "800"
    try:
        assert _sweep(out, "--variants", "dm-power-0.25,sac", "--seeds", "2", "--jobs", "2") == 0
    finally:
        TINY[steps] = "600"
    for run in runs.values():
        again = read_run(run.path)
        assert again.step == 800 and [r["step"] for r in again.rows] == [200, 400, 600, 800]
        assert again.rows[:3] == run.rows  # the first 600 steps' rows are kept as they were
        assert (
            "--resume"
            in (out / "logs" / f"Pendulum-v1__{again.path.parent.name}__s{again.config.seed}.log").read_text()
        )


def test_a_failed_run_is_reported_and_the_others_finish(tmp_path, capsys):
    out = tmp_path / "sw"
    code = main(
        [
            *(
                "sweep --envs toy_envs:AcedNanReward-v0,Pendulum-v1 --variants dm-power-0.25 --seeds 1 --jobs 1 --out"
            ).split(),
            str(out),
            *TINY,
        ]
    )
    text = capsys.readouterr().out
    assert code == 1
    assert read_run(out / "Pendulum-v1" / "dm-power-0.25" / "s0").finished
    assert "failed" in text and "training diverged" in text and "Traceback" not in text
    log = (out / "logs" / "toy_envs_AcedNanReward-v0__dm-power-0.25__s0.log").read_text()
    assert "aced: error: training diverged" in log


def test_a_folder_holding_another_run_is_left_alone(tmp_path, capsys):
    out = tmp_path / "sw"
    other = out / "Pendulum-v1" / "sac" / "s0"
    assert main(["train", "--env", "Pendulum-v1", "--phi", "log", "--out", str(other), "--quiet", *TINY]) == 0
    before = (other / "checkpoint.npz").read_bytes()
    assert _sweep(out, "--variants", "sac", "--seeds", "1") == 1
    assert (other / "checkpoint.npz").read_bytes() == before
    assert read_run(other).config.phi == "log"
    assert "holds a run with other settings" in capsys.readouterr().out


def _wait_for(predicate, timeout=90.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return True
        time.sleep(0.2)
    return False


@pytest.mark.long
def test_ctrl_c_saves_every_run_and_the_same_command_finishes_the_sweep(tmp_path):
    out = tmp_path / "sw"
    cmd = [
        sys.executable,
        *"-m aced_cli sweep --envs Pendulum-v1 --variants dm-power-0.25 --seeds 2 --jobs 1 --out".split(),
        str(out),
        *(
            "--steps 200000 --learning-starts 100 --eval-every 0 --hidden 16,16 --batch-size 32 --buffer-size 5000"
        ).split(),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log = out / "logs" / "Pendulum-v1__dm-power-0.25__s0.log"
    assert _wait_for(lambda: log.exists() and "step " in log.read_text())
    proc.send_signal(signal.SIGINT)
    text, _ = proc.communicate(timeout=90)
    assert proc.returncode == 130, text
    assert "run the same command again" in text and "Traceback" not in text
    first = out / "Pendulum-v1" / "dm-power-0.25" / "s0"
    saved = read_run(first).step
    assert 100 < saved < 200_000
    assert not (out / "Pendulum-v1" / "dm-power-0.25" / "s1").exists()  # never started
    # the same command with a total the saved run has nearly reached
    cmd[cmd.index("200000")] = str(saved + 300)
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"resume    Pendulum-v1/dm-power-0.25/s0 at step {saved:,}" in done.stdout
    assert read_run(first).step == saved + 300
    assert read_run(out / "Pendulum-v1" / "dm-power-0.25" / "s1").finished


@pytest.mark.long
def test_a_sweep_runs_on_a_real_ray_instance(tmp_path, capsys):
    pytest.importorskip("ray")
    out = tmp_path / "sw"
    code = _sweep(out, "--variants", "dm-power-0.25,sac", "--seeds", "1", "--jobs", "2", "--ray", "local")
    assert code == 0, capsys.readouterr().out
    for variant in ("dm-power-0.25", "sac"):
        run = read_run(out / "Pendulum-v1" / variant / "s0")
        assert run.finished and len(run.rows) == 3
    import ray

    assert not ray.is_initialized()  # the throwaway instance is gone


def test_without_ray_the_flag_says_how_to_install_it(tmp_path):
    code = (
        "import sys; sys.modules['ray'] = None; from aced_cli.cli import main; "
        f"sys.exit(main(['sweep', '--ray', 'local', '--envs', 'Pendulum-v1', '--seeds', '1', "
        f"'--variants', 'sac', '--out', {str(tmp_path / 'sw')!r}]))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "aced: error: --ray needs Ray: pip install 'aced-cli[ray]'"


def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "sw"
    with sw.lock(out):
        assert _sweep(out, "--variants", "sac", "--seeds", "1") == 2
    assert "another aced sweep is running into" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--variants", "dm-pwer-0.25"], "unknown variant 'dm-pwer-0.25' (did you mean dm-power-0.25?)"),
        (["--seeds", "two"], "--seeds takes a count"),
        (["--seeds", "0,0"], "seeds must be distinct"),
        (["--phii", "log"], "unknown aced train option --phii in the options for every run (did you mean --phi?)"),
        (["--seed", "3"], "--seed in the options for every run: the sweep sets it"),
        (["--variants", "sac", "--n", "2"], "--n 2 contradicts variant 'sac'"),
        (["--variants", "x=--n", "--seeds", "1"], "--n in variant 'x' needs a value"),
        (["--n", "many"], "--n takes an integer, got 'many'"),
        (["--variants", "sac", "--learning-starts", "900"], "--learning-starts (900) must be between 0 and --steps"),
        (["--jobs", "-1"], "--jobs must be at least 1"),
    ],
)
def test_bad_sweep_input_is_one_sentence(args, message, tmp_path, capsys):
    assert main(["sweep", "--envs", "Pendulum-v1", "--out", str(tmp_path / "sw"), "--steps", "600", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "sw").exists()  # nothing was started


def test_variants_presets_groups_and_inline():
    got = parse_variants(["table3", "mine=--n 32 --n-q=2 --hidden 64,64"])
    assert [v.name for v in got] == ["dm-log", "sg-log", "dm-power-0.25", "sg-power-0.25", "sac", "mine"]
    mine = got[-1].config(steps=1000)
    assert (mine.n_samples, mine.n_q, mine.hidden, mine.steps, mine.policy) == (32, 2, (64, 64), 1000, "dm")
    assert PRESETS["sac"].config().reg == "entropy"
    assert parse_variants(["sac,sac", "sac"]) == [PRESETS["sac"]]  # the same variant twice is one
    with pytest.raises(VariantError, match="given twice with different settings"):
        parse_variants(["a=--n 4", "a=--n 8"])
    with pytest.raises(VariantError, match="is a preset"):
        parse_variants(["sac=--n 4"])
    # a preset written out inline with its own settings is the preset (sweeps run before it was one)
    assert parse_variants(["dm-spread=--target-of spread"]) == [PRESETS["dm-spread"]]
    assert PRESETS["dm-spread"].config().target_of == "spread"
    with pytest.raises(VariantError, match="names a folder"):
        parse_variants(["a/b=--n 4"])
    assert parse_train_flags(["--alpha", "AUTO", "--lr=1e-3"]) == {"alpha": "auto", "lr": 1e-3}


def test_seeds_and_the_order_of_the_grid(tmp_path):
    assert plan.parse_seeds("3") == [0, 1, 2]
    assert plan.parse_seeds("0,4,7") == [0, 4, 7]
    assert plan.parse_seeds("4,") == [4]  # one seed alone
    specs = plan.plan(tmp_path, ["Hopper-v4", "Pendulum-v1"], parse_variants(["dm-power-0.25,sac"]), [0, 1], {})
    # seed-major: a sweep stopped early has every env and variant of its first seeds
    assert [s.name for s in specs[:4]] == [
        "Hopper-v4/dm-power-0.25/s0",
        "Hopper-v4/sac/s0",
        "Pendulum-v1/dm-power-0.25/s0",
        "Pendulum-v1/sac/s0",
    ]
    assert specs[0].path == tmp_path / "Hopper-v4" / "dm-power-0.25" / "s0"
    assert launch.command(specs[1], threads=1)[3:9] == ["train", "--env", "Hopper-v4", "--algo", "aced", "--policy"]


def test_the_rate_and_eta_come_from_the_steps_runs_report(tmp_path, monkeypatch):
    specs = plan.plan(
        tmp_path, ["Pendulum-v1"], parse_variants(["sac"]), [0, 1], {"steps": 1000, "learning_starts": 100}
    )
    specs[0].status, specs[1].status = "running", "queued"
    clock = iter([0.0, 100.0])
    monkeypatch.setattr(sw.time, "monotonic", lambda: next(clock))
    history = []
    steps = iter([200, 700])
    monkeypatch.setattr(sw, "current_step", lambda s: next(steps) if s is specs[0] else 0)
    assert sw.totals(specs, history).rate == 0.0
    t = sw.totals(specs, history)
    # 500 steps in 100 s; 2,000 - 700 steps to go
    assert (t.rate, t.eta_s, t.running, t.queued) == (5.0, 260.0, 1, 1)
    assert "700/2,000 steps  5 steps/s  ETA 0:04:20" in status.status_line(t)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--variants", 'x=--n "4'], "cannot read the flags in variant 'x' (--n \"4): a quote is not closed"),
        (["--variants", "x=--n 4\\"], "cannot read the flags in variant 'x' (--n 4\\): it ends in a backslash"),
        (["--variants", "x=--n 4 --n 5"], "--n in variant 'x' is given twice; give it once"),
        (["--variants", "x=--joint --joint"], "--joint in variant 'x' is given twice; give it once"),
        (["--steps", "700", "--steps", "800"], "--steps in the options for every run is given twice; give it once"),
        (["--variants", "x=--threads 2"], "--threads in variant 'x': the sweep sets it (use aced sweep --threads)"),
        (["--variants", "x=--out elsewhere"], "--out in variant 'x': the sweep sets it (use aced sweep --out)"),
        (["--variants", ".=--n 4"], "variant name '.' names this folder, not a folder of its own: start it with"),
        (["--variants", "..=--n 4"], "variant name '..' names the folder above, not a folder of its own"),
        (["--variants", "-x=--n 4"], "variant name '-x' must start with a letter or a digit, not '-'"),
        (["--variants", "a b=--n 4"], "variant name 'a b' holds ' ': a name is letters, digits and . _ + -"),
        (["--variants", "=--n 4"], "an inline variant needs a name before '=': NAME='--flag value ...'"),
    ],
)
def test_an_inline_variant_or_flag_not_run_as_written_is_one_sentence(args, message, tmp_path, capsys):
    """Refused, not a traceback (an unclosed quote), a value dropped (a flag given twice) or one the
    sweep overrides (--threads, which every run gets from aced sweep --threads)."""
    assert main(["sweep", "--envs", "Pendulum-v1", "--out", str(tmp_path / "sw"), "--dry-run", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"aced: error: {message}") and err.count("\n") == 1
    assert not (tmp_path / "sw").exists()


def test_jobs_with_a_ray_cluster_changes_nothing_and_is_said_to(tmp_path, capsys):
    """The pool of --jobs is this machine's; a cluster's tasks run as its CPUs allow (--ray local takes
    --jobs x --threads CPUs, so there it counts)."""
    args = ["sweep", "--envs", "Pendulum-v1", "--variants", "sac", "--seeds", "1", "--dry-run"]
    assert main([*args, "--out", str(tmp_path / "a"), "--ray", "auto", "--jobs", "1"]) == 0
    assert capsys.readouterr().err == (
        "aced: warning: --jobs changes nothing with --ray auto: the cluster runs as many runs at once as its "
        "CPUs hold at --threads each (ignored)\n"
    )
    assert main([*args, "--out", str(tmp_path / "b"), "--ray", "local", "--jobs", "1"]) == 0
    assert main([*args, "--out", str(tmp_path / "c"), "--ray", "auto"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_sweep_into_a_run_folder_and_a_run_into_a_sweep_folder_are_refused(tmp_path, capsys):
    """Each would nest one inside the other: the sweep's runs inside a run, or a run's files beside a
    sweep's runs, which its report then reads as one more run."""
    out = tmp_path / "sw"
    assert _sweep(out, "--variants", "sac", "--seeds", "1") == 0
    run = out / "Pendulum-v1" / "sac" / "s0"
    before = {p: p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    capsys.readouterr()
    for dry in ([], ["--dry-run"]):  # a dry run too: it would show runs the sweep refuses to start
        assert _sweep(run, "--variants", "sac", "--seeds", "1", *dry) == 2
        err = capsys.readouterr().err
        assert err == (
            f"aced: error: --out {run} is a run folder (it holds the config.json of aced train), not a sweep "
            "folder: give the sweep a folder of its own\n"
        )
    for force in ([], ["--force"]):
        assert main(["train", "--env", "Pendulum-v1", *TINY, "--out", str(out), "--quiet", *force]) == 2
        err = capsys.readouterr().err
        assert err == (
            f"aced: error: {out} is a sweep folder (it holds a sweep.json), not a run folder: train into a folder "
            "of its own (the sweep's runs are the folders below it)\n"
        )
    assert {p: p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()} == before
