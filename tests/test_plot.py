"""aced plot and aced info: curves against hand-computed means, a PNG read back, the terminal view."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ACED_COLUMNS, SAC, write_run

from aced_cli.cli import main
from aced_cli.results import plot as pl
from aced_cli.runs.folders import find_runs, read_run
from aced_cli.training.display import sparkline


def test_the_mean_and_band_over_seeds_by_hand(tmp_path):
    write_run(tmp_path / "a", [(100, 10.0), (200, 20.0), (300, 60.0)], env="Hopper-v4", seed=0)
    write_run(tmp_path / "b", [(100, 30.0), (200, 40.0)], env="Hopper-v4", seed=1)  # shorter
    write_run(tmp_path / "c", [(150, 20.0), (250, 40.0)], env="Hopper-v4", seed=2)  # another interval
    c = pl.curve("Hopper-v4", "x", find_runs([tmp_path]))
    assert list(c.x) == [100, 150, 200, 250, 300]
    # at 150: a and b interpolated (15, 35) and c's own 20; at 300 only a
    at150 = [15.0, 35.0, 20.0]
    assert c.mean[1] == pytest.approx(np.mean(at150))
    assert c.hi[1] - c.mean[1] == pytest.approx(np.std(at150, ddof=1))
    assert list(c.seeds) == [2, 3, 3, 2, 1]
    assert c.mean[-1] == c.lo[-1] == c.hi[-1] == 60.0  # one seed: no band
    ci = pl.curve("Hopper-v4", "x", find_runs([tmp_path]), band="ci")
    # the 95% t interval of the mean: 3 seeds, t(2) = 4.302653 (tests/test_report_interval.py)
    half = 4.302653 * np.std(at150, ddof=1) / np.sqrt(3)
    assert (ci.lo[1], ci.hi[1]) == pytest.approx((np.mean(at150) - half, np.mean(at150) + half), rel=1e-6)


def test_time_axis_and_other_metrics(tmp_path):
    write_run(tmp_path / "a", [(3600, 1.0), (7200, 3.0)], env="Hopper-v4")  # write_run: time = step / 100
    c = pl.curve("Hopper-v4", "x", find_runs([tmp_path]), x="time", points=3)
    assert c.x == pytest.approx([0.01, 0.015, 0.02]) and c.mean == pytest.approx([1.0, 2.0, 3.0])
    assert pl.curve("Hopper-v4", "x", find_runs([tmp_path]), metric="alpha") is None  # no alpha column values


def _two_envs(tmp_path):
    for seed in (0, 1):
        write_run(
            tmp_path / f"h{seed}", [(100, 10.0 + seed), (200, 50.0), (300, 80.0 - seed)], env="Hopper-v4", seed=seed
        )
        write_run(
            tmp_path / f"s{seed}", [(100, 5.0), (200, 20.0 + seed), (300, 30.0)], env="Hopper-v4", seed=seed, **SAC
        )
        write_run(tmp_path / f"c{seed}", [(100, 1.0), (200, 9.0 + seed)], env="HalfCheetah-v4", seed=seed)
    return tmp_path


def test_the_png_has_one_drawn_panel_per_env(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from matplotlib.image import imread

    root = _two_envs(tmp_path / "runs")
    out = tmp_path / "curves.png"
    assert main(["plot", str(root), "--out", str(out), "--title", "test"]) == 0
    assert "2 panels, 3 curves" in capsys.readouterr().out
    img = imread(out)[..., :3]
    assert img.shape == (360, 920, 3)  # figsize 4.6 x 3.6 inches per panel at 100 dpi, two panels
    for half in (img[:, :460], img[:, 460:]):  # each panel holds ink and the first colour (C0 = #1f77b4)
        assert half.std() > 0.05
        blue = np.all(np.abs(half - np.array([0x1F, 0x77, 0xB4]) / 255) < 0.06, axis=-1)
        assert blue.sum() > 50


def test_the_terminal_plot_without_a_file_or_without_matplotlib(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "120")
    root = _two_envs(tmp_path / "runs")
    assert main(["plot", str(root)]) == 0
    text = capsys.readouterr().out
    assert "HalfCheetah-v4: evaluation return against environment steps" in text
    assert "● dm-power-0.25 (2 seeds)" in text and "■ sac (2 seeds)" in text
    hopper = text[text.index("Hopper-v4:") :]
    assert "80" in hopper.splitlines()[1] and "●" in hopper and "·" in hopper  # top tick, line, band
    code = (
        "import sys; sys.modules['matplotlib'] = None; from aced_cli.cli import main; "
        f"sys.exit(main(['plot', {str(root)!r}, '--out', {str(tmp_path / 'x.png')!r}]))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Hopper-v4: evaluation return" in proc.stdout
    assert (
        proc.stderr.strip()
        == "aced: error: --out needs matplotlib: pip install 'aced-cli[plot]' (the curves are above)"
    )
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--metric", "loss"], "unknown --metric 'loss'"),
        (["--x", "episodes"], "unknown --x 'episodes'"),
        (["--out", "/nonexistent/dir/x.png"], "the folder '/nonexistent/dir' does not exist"),
        (["--metric", "alpha"], "no run has a 'alpha' value"),
    ],
)
def test_bad_plot_input_is_one_sentence(args, message, tmp_path, capsys):
    write_run(tmp_path / "a", [(100, 1.0)], env="Hopper-v4")
    assert main(["plot", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_info_and_the_train_summary_show_the_run_at_a_glance(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    run = tmp_path / "run"
    assert (
        main(
            [
                *(
                    "train --env Pendulum-v1 --steps 600 --learning-starts 200 --eval-every "
                    "200 --eval-episodes 1 --hidden 16,16 --batch-size 32 --out"
                ).split(),
                str(run),
            ]
        )
        == 0
    )
    summary = capsys.readouterr().out
    evals = [e for _, e in read_run(run).evals]
    curve = sparkline(evals)
    assert len(curve) == 3 and "eval curve" in summary and curve in summary
    assert main(["info", str(run)]) == 0
    text = capsys.readouterr().out
    best = max(evals)
    assert f"{best:,.1f} at step {200 * (evals.index(best) + 1):,}" in text
    assert "600 of 600 (finished)" in text and curve in text
    assert f"aced train --resume {run} --steps N" in text and "--hidden 16,16" in text
    write_run(tmp_path / "fresh", [], steps=1000, env="Hopper-v4")
    assert main(["info", str(tmp_path / "fresh")]) == 0
    text = capsys.readouterr().out
    assert "none yet" in text and "no: no checkpoint.npz and buffer.npz saved yet" in text and "the defaults" in text
    assert main(["info", str(tmp_path / "nothing")]) == 2


def test_sparkline_by_hand():
    assert sparkline([0, 7, 3.5, 1]) == "▁█▅▂"  # (v - min) / span * 7, rounded: 0, 7, 3.5 -> 4, 1
    assert sparkline([2, 2]) == "▁▁" and sparkline([]) == ""
    assert len(sparkline(range(100), width=10)) == 10


def test_envs_picks_the_panels(tmp_path, capsys):
    root = _two_envs(tmp_path / "runs")
    assert main(["plot", str(root), "--envs", "HalfCheetah-v4"]) == 0
    out = capsys.readouterr().out
    assert "HalfCheetah-v4: evaluation return" in out and "Hopper-v4" not in out
    if importlib.util.find_spec("matplotlib") is not None:
        from matplotlib.image import imread

        png = tmp_path / "one.png"
        assert main(["plot", str(root), "--envs", "HalfCheetah-v4", "--out", str(png)]) == 0
        assert capsys.readouterr().out == f"plot: {png} (1 panel, 1 curve)\n"
        assert imread(png).shape[:2] == (360, 460)  # one panel of 4.6 x 3.6 inches at 100 dpi
    assert main(["plot", str(root), "--envs", "Ant-v4"]) == 2
    err = capsys.readouterr().err
    assert err == f"aced: error: no runs of Ant-v4 in {root} (they hold HalfCheetah-v4, Hopper-v4)\n"


def test_variants_picks_the_curves_by_name_or_group(tmp_path, capsys):
    root = _two_envs(tmp_path / "runs")
    write_run(root / "t0", [(100, 7.0), (200, 12.0)], env="Hopper-v4", seed=0, algo="td3")
    write_run(root / "n0", [(100, 3.0), (200, 4.0)], env="Hopper-v4", seed=0, policy="nf")  # not in figure2
    assert main(["plot", str(root), "--variants", "figure2"]) == 0
    out = capsys.readouterr()
    legend = [line.split(maxsplit=1)[1] for line in out.out.splitlines() if "seed" in line]
    # HalfCheetah's panel, then Hopper's: no nf curve
    assert legend == ["dm-power-0.25 (2 seeds)", "dm-power-0.25 (2 seeds)", "sac (2 seeds)", "td3 (1 seed)"]
    assert out.err == f"aced: warning: no runs of ddpg in {root}\n"  # figure2's DDPG is not there
    assert main(["plot", str(root), "--variants", "td3,nf"]) == 0
    assert "td3 (1 seed)" in capsys.readouterr().out
    # the legend, the markers and the colours follow the order of --variants
    assert main(["plot", str(root), "--variants", "td3,sac,dm-power-0.25"]) == 0
    legend = [line.split() for line in capsys.readouterr().out.splitlines() if "seed" in line]
    assert [(marker, name) for marker, name, *_ in legend] == [
        ("▲", "dm-power-0.25"),
        ("●", "td3"),
        ("■", "sac"),
        ("▲", "dm-power-0.25"),
    ]
    assert main(["plot", str(root), "--variants", "ddpg"]) == 2
    assert capsys.readouterr().err == (
        f"aced: error: no runs of ddpg in {root} (they hold dm-power-0.25, nf, sac, td3)\n"
    )


def test_an_empty_selection_is_refused_not_read_as_every_one(tmp_path, capsys):
    root = _two_envs(tmp_path / "runs")
    for args, message in (
        (["--envs", ""], "--envs '' names no env"),
        (["--variants", ""], "--variants '' names no variant"),
    ):
        assert main(["plot", str(root), *args]) == 2
        out = capsys.readouterr()
        assert out.err == f"aced: error: {message}\n" and out.out == ""


def test_a_metric_the_runs_algorithm_never_logs_is_said_so_not_awaited(tmp_path, capsys, monkeypatch):
    """A real TD3 run's progress.csv has no alpha column: not "no value yet" but why there never is one."""
    import csv

    import aced_cli

    monkeypatch.setenv("ACED_NUMBA", "0")
    monkeypatch.setenv("COLUMNS", "200")  # the terminal panel whole, whatever the terminal
    tiny = dict(steps=400, learning_starts=200, eval_every=200, eval_episodes=1, hidden=(16, 16), batch_size=32)
    aced_cli.train(env="Pendulum-v1", algo="td3", out=tmp_path / "runs" / "td3", quiet=True, **tiny)
    assert "alpha" not in (tmp_path / "runs" / "td3" / "progress.csv").read_text().splitlines()[0]
    assert main(["plot", str(tmp_path / "runs"), "--metric", "alpha"]) == 2
    assert capsys.readouterr().err == (
        "aced: error: --metric alpha: td3 runs never log 'alpha' (only --algo aced runs do)\n"
    )
    # beside an ACED run that logs it: its curve is drawn, and the td3 run's absence is said
    aced = write_run(tmp_path / "runs" / "aced", [], env="Pendulum-v1")
    with open(aced / "progress.csv", "a", newline="") as f:
        csv.DictWriter(f, fieldnames=ACED_COLUMNS).writerows(
            {"step": s, "time": s / 100, "eval_return_mean": -1e3, "alpha": 0.2} for s in (200, 400)
        )
    assert main(["plot", str(tmp_path / "runs"), "--metric", "alpha"]) == 0
    out = capsys.readouterr()
    assert "Pendulum-v1: alpha" in out.out and "dm-power-0.25 (1 seed)" in out.out
    assert out.err == (
        "aced: warning: --metric alpha: td3 runs never log 'alpha' (only --algo aced runs do); "
        "their curves are not drawn\n"
    )


def test_a_column_older_runs_never_wrote_is_said_so_and_an_empty_one_is_awaited(tmp_path, capsys):
    """The committed SAC runs predate the gradient-ratio columns: "yet" would promise a value that never comes."""
    import shutil

    older = tmp_path / "older" / "sac" / "s0"
    shutil.copytree(Path(__file__).resolve().parents[1] / "results" / "table3" / "Hopper-v4" / "sac" / "s0", older)
    assert "action_grad_ratio" not in (older / "progress.csv").read_text().splitlines()[0]
    assert main(["plot", str(tmp_path / "older"), "--metric", "grad-ratio"]) == 2
    assert capsys.readouterr().err == (
        "aced: error: no run has a 'action_grad_ratio' column in its progress.csv: these runs were made by a "
        "version that did not log it\n"
    )
    # a run of today's columns with no value in them yet (evaluated before its first logged update)
    write_run(tmp_path / "new" / "aced", [(200, -1e3)], steps=10_000, env="Pendulum-v1")
    assert main(["plot", str(tmp_path / "new"), "--metric", "grad-ratio"]) == 2
    assert capsys.readouterr().err == "aced: error: no run has a 'action_grad_ratio' value in its progress.csv yet\n"
