"""aced report --aggregate and aced plot --profile: scores normalised per task and rliable's statistics
of them, on hand-made runs, against figures computed by hand and by rliable's own functions."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ACED_COLUMNS
from rliable import library, metrics

from aced_cli.cli import main
from aced_cli.results import aggregate as ag
from aced_cli.results import report as rp
from aced_cli.runs.folders import find_runs
from aced_cli.runs.variants import PRESETS
from aced_cli.training.config import TrainConfig

SAC = dict(PRESETS["sac"].overrides)
RESULTS = Path(__file__).parents[1] / "results" / "table3"

# best returns per task and seed; over SAC's mean (Hopper 20, HalfCheetah 200) the scores are
# ACED: Hopper 0.5, 1.5, 2.5; HalfCheetah 0.5, 0.5, 2.0. SAC: 0.5, 1.0, 1.5 on both
BESTS = {
    ("Hopper-v4", "aced"): [10.0, 30.0, 50.0],
    ("Hopper-v4", "sac"): [10.0, 20.0, 30.0],
    ("HalfCheetah-v4", "aced"): [100.0, 100.0, 400.0],
    ("HalfCheetah-v4", "sac"): [100.0, 200.0, 300.0],
}
ACED_SCORES = {"HalfCheetah-v4": [0.5, 0.5, 2.0], "Hopper-v4": [0.5, 1.5, 2.5]}


def write_run(path, best, env, seed, **settings):
    """A finished run folder as aced train writes it (config.json, progress.csv): one evaluation, its best."""
    path.mkdir(parents=True)
    config = TrainConfig(env=env, seed=seed, steps=100, **settings)
    (path / "config.json").write_text(json.dumps({"config": config.to_dict(), "spaces": {}}))
    row = dict.fromkeys(ACED_COLUMNS, "") | {"step": 100, "time": 1.0, "eval_return_mean": best, "eval_return_std": 0}
    (path / "progress.csv").write_text(",".join(ACED_COLUMNS) + "\n" + ",".join(str(row[c]) for c in ACED_COLUMNS))
    return path


@pytest.fixture
def runs(tmp_path):
    root = tmp_path / "runs"
    for (env, who), bests in BESTS.items():
        for seed, best in enumerate(bests):
            write_run(root / env / who / f"s{seed}", best, env, seed, **(SAC if who == "sac" else {}))
    return root


def report_of(root, **kw):
    return rp.build(find_runs([root]), horizon=100, **kw)


def test_the_scores_are_each_runs_best_over_the_baselines_mean_on_its_task(runs):
    scores = ag.normalised(report_of(runs))
    assert scores.tasks == ["HalfCheetah-v4", "Hopper-v4"] and list(scores.matrices) == ["dm-power-0.25", "sac"]
    assert scores.matrices["dm-power-0.25"].T.tolist() == [ACED_SCORES["HalfCheetah-v4"], ACED_SCORES["Hopper-v4"]]
    assert scores.matrices["sac"].T.tolist() == [[0.5, 1.0, 1.5], [0.5, 1.0, 1.5]]
    assert scores.seeds["sac"] == {"HalfCheetah-v4": [0, 1, 2], "Hopper-v4": [0, 1, 2]} and scores.left_out == []


def test_the_aggregates_by_hand_and_the_intervals_by_rliable_itself(runs):
    agg = ag.aggregate(report_of(runs), reps=300)
    aced, sac = agg.estimates["dm-power-0.25"], agg.estimates["sac"]
    # IQM: the 6 scores sorted, 0.5 0.5 0.5 1.5 2.0 2.5, without the lowest and the highest (a quarter of 6, floored)
    assert aced["iqm"].value == pytest.approx((0.5 + 0.5 + 1.5 + 2.0) / 4)
    assert aced["median"].value == pytest.approx(1.25) and aced["mean"].value == pytest.approx(1.25)  # of 1.0, 1.5
    assert aced["optimality_gap"].value == pytest.approx(1 - (0.5 + 0.5 + 1 + 0.5 + 1 + 1) / 6)
    assert sac["iqm"].value == pytest.approx(1.0) and sac["optimality_gap"].value == pytest.approx(1 / 6)
    # P(ACED > SAC): on Hopper 6 of the 9 pairs (a tie counts a half), on HalfCheetah 4 of 9
    assert agg.improvement["dm-power-0.25"].value == pytest.approx((6 / 9 + 4 / 9) / 2)
    assert "sac" not in agg.improvement
    # the intervals: rliable's stratified bootstrap from the same seed, called here directly
    m = ag.normalised(report_of(runs)).matrices

    def four(x):
        return np.array(
            [f(x) for f in (metrics.aggregate_iqm, metrics.aggregate_median, metrics.aggregate_mean)]
            + [metrics.aggregate_optimality_gap(x)]
        )

    np.random.seed(0)
    _, ci = library.get_interval_estimates(m, four, reps=300)
    _, pci = library.get_interval_estimates(
        {"x": (m["dm-power-0.25"], m["sac"])}, metrics.probability_of_improvement, reps=300
    )
    for lab in m:
        for i, name in enumerate(ag.AGGREGATES):
            est = agg.estimates[lab][name]
            assert (est.lo, est.hi) == (ci[lab][0, i], ci[lab][1, i]), (lab, name)
    assert (agg.improvement["dm-power-0.25"].lo, agg.improvement["dm-power-0.25"].hi) == tuple(np.ravel(pci["x"]))
    # a resample of each task's runs: the interval of ACED's mean runs within what resampling can reach
    lo_reach = np.mean([min(v) for v in ACED_SCORES.values()])
    hi_reach = np.mean([max(v) for v in ACED_SCORES.values()])
    assert lo_reach <= aced["mean"].lo < aced["mean"].value < aced["mean"].hi <= hi_reach
    assert ag.aggregate(report_of(runs), reps=300).estimates == agg.estimates  # the same twice


def test_a_task_without_a_variant_and_extra_seeds_are_said_not_hidden(runs):
    write_run(runs / "Hopper-v4" / "aced" / "s7", 60.0, "Hopper-v4", 7)  # a fourth ACED seed on Hopper
    write_run(runs / "Walker2d-v4" / "sac" / "s0", 500.0, "Walker2d-v4", 0, **SAC)  # no ACED run there
    scores = ag.normalised(report_of(runs))
    assert scores.tasks == ["HalfCheetah-v4", "Hopper-v4"]
    assert scores.matrices["dm-power-0.25"].shape == (3, 2) and scores.seeds["dm-power-0.25"]["Hopper-v4"] == [0, 1, 2]
    assert scores.left_out == [
        "Walker2d-v4: no best of dm-power-0.25 there",
        "dm-power-0.25: 3 runs on every task, its lowest seeds; not Hopper-v4 seed 7",
    ]
    other = runs.parent / "negative"  # a task whose baseline's mean is no yardstick
    write_run(other / "sac", -5.0, "Walker2d-v4", 0, **SAC)
    write_run(other / "aced", 3.0, "Walker2d-v4", 0)
    with pytest.raises(ag.StatsError) as err:
        ag.normalised(report_of(other))
    assert str(err.value) == (
        "no task where every variant has a best and sac's mean is positive: "
        "Walker2d-v4: sac's mean best is -5, not a positive yardstick"
    )


def test_the_json_and_the_markdown_carry_the_aggregate(runs, capsys):
    assert main(["report", str(runs), "--horizon", "100", "--aggregate", "--reps", "200", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)["aggregate"]
    assert data["baseline"] == "sac" and data["metric"] == "best" and data["reps"] == 200
    assert data["normalised_by"] == "sac's mean best on each task" and data["tasks"] == ["HalfCheetah-v4", "Hopper-v4"]
    aced = data["variants"]["dm-power-0.25"]
    assert aced["scores"]["Hopper-v4"] == [{"seed": s, "score": v} for s, v in enumerate(ACED_SCORES["Hopper-v4"])]
    assert aced["iqm"]["value"] == pytest.approx(1.125) and aced["runs_per_task"] == 3
    assert set(aced["probability_of_improvement"]) == {"value", "lo", "hi"}
    assert data["variants"]["sac"]["probability_of_improvement"] is None
    assert main(["report", str(runs), "--horizon", "100", "--aggregate", "--reps", "200", "--markdown"]) == 0
    md = capsys.readouterr().out
    header = "| variant | runs x tasks | IQM | median | mean | optimality gap | P(variant > sac) |"
    assert header in md and "| dm-power-0.25 | 3 x 2 | 1.12 [" in md
    assert (
        "- normalised score: each run's best (as above, within 100 steps) over sac's mean best on the same task" in md
    )
    assert "200 resamples" in md


def test_the_profile_png_is_rliables_profile_drawn(runs, tmp_path, capsys):
    scores = ag.normalised(report_of(runs))
    taus = np.array([0.0, 0.5, 1.0, 2.0])
    curves, bands = ag.profiles(scores, taus, reps=100)
    # the fraction of all 6 runs above each tau: ACED 0.5 0.5 0.5 1.5 2.0 2.5, SAC 0.5 0.5 1 1 1.5 1.5
    assert curves["dm-power-0.25"].tolist() == pytest.approx([1, 3 / 6, 3 / 6, 1 / 6])
    assert curves["sac"].tolist() == pytest.approx([1, 4 / 6, 2 / 6, 0])
    assert bands["sac"].shape == (2, 4)
    out = tmp_path / "profile"
    assert (
        main(
            [
                "plot",
                str(runs),
                "--profile",
                "--horizon",
                "100",
                "--variants",
                "sac,dm-power-0.25",
                "--reps",
                "100",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert capsys.readouterr().out.strip() == f"plot: {out}.png (performance profiles of 2 variants over 2 tasks)"
    from matplotlib.image import imread

    image = imread(out.with_suffix(".png"))[..., :3]
    assert image.shape == (440, 700, 3)
    # both lines are drawn, in the order of --variants: sac in C0 (#1f77b4), ACED in C1 (#ff7f0e)
    for rgb in ((0x1F, 0x77, 0xB4), (0xFF, 0x7F, 0x0E)):
        assert (np.abs(image - np.array(rgb) / 255).max(axis=-1) < 0.02).sum() > 200, rgb


@pytest.mark.parametrize(
    "args, message",
    [
        (["--aggregate", "--csv"], "--csv is one row per env and variant; --aggregate goes with"),
        (["--reps", "100"], "--reps goes with --aggregate"),
        (["--aggregate", "--reps", "0"], "--reps must be at least 1, got 0"),
        (["--aggregate", "--baseline", "td3"], "no 'td3' runs to normalise by"),
    ],
)
def test_bad_aggregate_input_is_one_sentence(args, message, runs, capsys):
    assert main(["report", str(runs), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("aced: error: ") and message in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "args, message",
    [
        (["--profile"], "--profile draws a figure: give --out FILE.png"),
        (["--profile", "--metric", "alpha", "--out", "p.png"], "--metric is for curves"),
        (["--baseline", "td3"], "--baseline goes with --profile"),
        (["--profile", "--reps", "0", "--out", "p.png"], "--reps must be at least 1, got 0"),
    ],
)
def test_bad_profile_input_is_one_sentence(args, message, runs, capsys):
    assert main(["plot", str(runs), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("aced: error: ") and message in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", [["report", "--aggregate"], ["plot", "--profile", "--out", "p.png"]])
def test_without_rliable_the_option_says_how_to_install_it(command, runs, tmp_path):
    code = (
        "import sys; sys.modules['rliable'] = None; from aced_cli.cli import main; "
        f"sys.exit(main({[command[0], str(runs), *command[1:]]!r}))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2 and proc.stdout == ""
    flag = command[1]
    assert (
        proc.stderr.strip()
        == f"aced: error: {flag} needs rliable, which is not installed: pip install 'aced-cli[stats]'"
    )
    assert not (tmp_path / "p.png").exists()


def test_the_docs_figures_are_those_of_the_committed_table3_runs():
    """docs/reproduction.md, "Across tasks": the point estimates (the intervals are rliable's bootstrap)."""
    report = rp.build(find_runs([RESULTS]), select=lambda g: {k: v for k, v in g.items() if k[1] == "dm-power-0.25"})
    scores = ag.normalised(report)
    aced, sac = scores.matrices["dm-power-0.25"], scores.matrices["sac"]
    assert scores.tasks == ["Ant-v4", "HalfCheetah-v4", "Hopper-v4", "Swimmer-v4", "Walker2d-v4"] and aced.shape == (
        3,
        5,
    )
    assert round(metrics.aggregate_iqm(aced), 2) == 0.90 and round(metrics.aggregate_mean(aced), 2) == 1.00
    assert round(metrics.aggregate_median(aced), 2) == 0.92 and round(metrics.aggregate_optimality_gap(aced), 2) == 0.20
    assert round(metrics.probability_of_improvement(aced, sac), 2) == 0.49
    # the mean of the normalised scores is the average of Table 3's ratios
    assert metrics.aggregate_mean(aced) * 100 == pytest.approx(
        np.mean([report.ratios[("dm-power-0.25", e)][0] for e in scores.tasks])
    )
