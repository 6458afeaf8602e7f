"""aced report: Table 3 from run folders, against figures computed by hand."""

import csv
import io
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import SAC, write_run

from aced_cli.cli import main
from aced_cli.results import report as rp
from aced_cli.results import stats, tables
from aced_cli.runs.folders import find_runs


@pytest.fixture
def table(tmp_path):
    """Hopper: ACED defaults and SAC, 2 seeds each; HalfCheetah: ACED defaults, 1 seed, unfinished."""
    root = tmp_path / "results"
    write_run(root / "a0", [(100, 10.0), (200, 30.0), (300, 20.0)], env="Hopper-v4", seed=0)
    write_run(root / "a1", [(100, 50.0), (200, 40.0), (300, 70.0)], env="Hopper-v4", seed=1)
    write_run(root / "s0", [(100, 20.0), (200, 60.0), (300, 40.0)], env="Hopper-v4", seed=0, **SAC)
    write_run(root / "s1", [(100, 30.0), (200, 40.0), (300, 40.0)], env="Hopper-v4", seed=1, **SAC)
    write_run(root / "c0", [(100, 5.0)], env="HalfCheetah-v4", seed=0, steps=300)
    write_run(root / "c1", [(100, 8.0)], env="HalfCheetah-v4", seed=0, steps=300, **SAC)
    return root


def test_cells_and_the_ratio_against_hand_computed_figures(table):
    report = rp.build(find_runs([table]), horizon=300)
    cells = {(g.env, g.label): g for g in report.groups}
    aced, sac = cells[("Hopper-v4", "dm-power-0.25")], cells[("Hopper-v4", "sac")]
    assert aced.seeds == [0, 1] and sac.seeds == [0, 1]
    # best: 30 and 70; final: 20 and 70; AUC: trapezoids over [100, 300] / 200
    assert aced.stats("best") == pytest.approx((50.0, np.std([30, 70], ddof=1), 2))
    assert aced.stats("final")[0] == pytest.approx(45.0)
    auc0 = ((10 + 30) / 2 * 100 + (30 + 20) / 2 * 100) / 200
    auc1 = ((50 + 40) / 2 * 100 + (40 + 70) / 2 * 100) / 200
    assert aced.stats("auc")[0] == pytest.approx((auc0 + auc1) / 2)
    assert aced.stats("hours")[0] == pytest.approx(3.0 / 3600)  # the rows' time at step 300: 300 / 100 s
    ratio, lo, hi = report.ratios[("dm-power-0.25", "Hopper-v4")]
    assert ratio == pytest.approx(100 * 50 / 50)  # SAC's best: 60 and 40
    # the interval is ratio_interval's over the bests (tests/test_report_interval.py checks it by hand)
    assert (ratio, lo, hi) == stats.ratio_interval(np.array([30.0, 70.0]), np.array([60.0, 40.0]))
    # the bootstrap printed before: with 2 seeds a side, the resampled ratio takes 16 equally likely
    # values (each 6.25% > 2.5%), so its 95% interval runs from the smallest to the largest
    outcomes = [
        100 * np.mean(a) / np.mean(b)
        for a in itertools.product([30, 70], repeat=2)
        for b in itertools.product([60, 40], repeat=2)
    ]
    _, lo, hi = stats.bootstrap_ratio(np.array([30.0, 70.0]), np.array([60.0, 40.0]))
    assert (lo, hi) == pytest.approx((min(outcomes), max(outcomes)))
    assert (min(outcomes), max(outcomes)) == pytest.approx((100 * 30 / 60, 100 * 70 / 40))


def test_the_horizon_cuts_the_curve(table):
    report = rp.build(find_runs([table]), horizon=200)
    aced = next(g for g in report.groups if g.env == "Hopper-v4" and g.label == "dm-power-0.25")
    assert aced.stats("hours")[0] == pytest.approx(2.0 / 3600)  # the wall time at the horizon's last evaluation
    assert aced.stats("best")[0] == pytest.approx((30 + 50) / 2)
    assert aced.stats("final")[0] == pytest.approx((30 + 40) / 2)


def test_zero_spread_gives_a_point_interval(tmp_path):
    for seed in (0, 1, 2):
        write_run(tmp_path / f"a{seed}", [(100, 30.0)], env="Hopper-v4", seed=seed)
        write_run(tmp_path / f"s{seed}", [(100, 20.0)], env="Hopper-v4", seed=seed, **SAC)
    ratio, lo, hi = rp.build(find_runs([tmp_path]), horizon=100).ratios[("dm-power-0.25", "Hopper-v4")]
    assert ratio == lo == hi == pytest.approx(150.0)


def test_the_marks_column_is_there_only_where_a_cell_has_a_mark(tmp_path, capsys):
    for seed in (0, 1):
        write_run(tmp_path / f"a{seed}", [(100, 30.0)], env="Hopper-v4", seed=seed)
        write_run(tmp_path / f"s{seed}", [(100, 20.0)], env="Hopper-v4", seed=seed, **SAC)
    assert main(["report", str(tmp_path), "--horizon", "100", "--markdown"]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0] == "| env | variant | seeds | best | final | AUC | evaluated to | hours |"
    assert all(ln.count("|") == 9 for ln in text.splitlines()[:4])  # no empty column after the hours
    assert not any(ln.startswith(("† ", "* ", "∅ ", "- † ", "- * ", "- ∅ ")) for ln in text.splitlines())
    write_run(tmp_path / "a2", [(100, 40.0)], steps=1000, env="Hopper-v4", seed=2)  # unfinished
    assert main(["report", str(tmp_path), "--horizon", "100", "--markdown"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].endswith("| hours | marks |")
    assert lines[2].endswith("| * |") and lines[3].endswith("|  |")  # dm-power-0.25 holds the unfinished run
    assert "- * a run of this cell is unfinished (still running, or stopped: aced sweep resumes it)." in lines


def test_short_unfinished_and_empty_runs_are_marked_not_raised(tmp_path, capsys):
    write_run(tmp_path / "short", [(100, 10.0)], env="Hopper-v4", seed=0)  # finished at 100 < horizon
    write_run(tmp_path / "going", [(100, 12.0)], steps=1000, env="Hopper-v4", seed=1)  # unfinished
    write_run(tmp_path / "empty", [], steps=1000, env="Hopper-v4", seed=2)  # no evaluation yet
    assert main(["report", str(tmp_path), "--horizon", "500", "--markdown"]) == 0
    text = capsys.readouterr().out
    row = next(ln for ln in text.splitlines() if ln.startswith("| Hopper-v4 | dm-power-0.25"))
    assert "| 3 (0,1,2) |" in row and "| 11 ± 1 |" in row and row.endswith("| †*∅ |")
    for note in (
        "† a run of this cell was evaluated for fewer steps",
        "* a run of this cell is unfinished",
        "∅ a run of this cell has no evaluation yet",
        "no 'sac' runs found",
    ):
        assert note in text


def test_names_preset_inline_and_shared_settings(tmp_path):
    write_run(tmp_path / "log", [(100, 1.0)], env="Hopper-v4", phi="log", policy="sg", eval_episodes=3)
    write_run(tmp_path / "n32", [(100, 1.0)], env="Hopper-v4", n_samples=32, n_q=2, eval_episodes=3)
    report = rp.build(find_runs([tmp_path]), horizon=100)
    assert sorted(g.label for g in report.groups) == ["dm-power-0.25 n=32 n-q=2", "sg-log"]
    assert report.shared == {"eval_episodes": 3}


def test_the_init_bonus_and_authors_presets_name_their_runs(tmp_path):
    cells = {
        "fanin": dict(init="fanin"),
        "sacf": dict(SAC, init="fanin"),
        "centred": dict(bonus="centred"),
        "authors": dict(init="fanin", n_samples=32),
        "authors-nq": dict(init="fanin", n_samples=32, n_q=8),
        "sac": SAC,
    }
    for name, settings in cells.items():
        write_run(tmp_path / name, [(100, 1.0)], env="Hopper-v4", **settings)
    report = rp.build(find_runs([tmp_path]), horizon=100)
    assert sorted(g.label for g in report.groups) == [
        "authors",
        "authors n-q=8",
        "dm-centred",
        "dm-fanin",
        "sac",
        "sac-fanin",
    ]


def test_markdown_csv_and_json_carry_the_same_figures(table, capsys, monkeypatch):
    assert main(["report", str(table), "--horizon", "300", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    hopper = next(g for g in data["groups"] if g["env"] == "Hopper-v4" and g["variant"] == "dm-power-0.25")
    assert hopper["best"]["mean"] == pytest.approx(50.0) and hopper["ratio"]["pct"] == pytest.approx(100.0)
    assert hopper["paper_ratio_pct"] == 113.4  # Table 3, DM + power-0.25, Hopper
    assert len(data["runs"]) == 6 and {r["seed"] for r in data["runs"]} == {0, 1}

    assert main(["report", str(table), "--horizon", "300", "--csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    cheetah = next(r for r in rows if r["env"] == "HalfCheetah-v4" and r["variant"] == "dm-power-0.25")
    assert float(cheetah["ratio_best_pct"]) == pytest.approx(100 * 5 / 8)
    assert cheetah["ratio_lo"] == "" and float(cheetah["paper_ratio_pct"]) == 116.7
    assert cheetah["marks"] == "†*"  # evaluated to 100 of its 300 steps: short of the horizon and unfinished

    assert main(["report", str(table), "--horizon", "300", "--markdown"]) == 0
    md = capsys.readouterr().out
    assert "| dm-power-0.25 | 62%†* / 116.7% | 100% [" in md  # the short, unfinished cells mark their ratio
    assert "| 81% / 115.1% |" in md  # the average of 62.5% and 100%; the paper's over the same two tasks
    # the paper's figures are at 200k steps: a shorter horizon says so in the header and the notes
    assert "Hopper-v4: ours / paper at 200k" in md
    assert "the paper's ratios are at 200,000 steps, ours at 300" in md
    # another metric than the paper's: the header and the notes say which is which
    assert main(["report", str(table), "--horizon", "300", "--metric", "auc", "--markdown"]) == 0
    md = capsys.readouterr().out
    assert "Hopper-v4: ours (auc) / paper (best) at 200k" in md and "ours / paper" not in md
    assert (
        "the paper's ratios are of the best return, ours of the area under the curve; at 200,000 steps, ours at 300"
        in md
    )

    monkeypatch.setenv("COLUMNS", "300")  # a wide terminal: no wrapped cells
    assert main(["report", str(table), "--horizon", "300", "--metric", "final", "--runs"]) == 0
    text = capsys.readouterr().out
    assert "Table 3: each variant / sac, final" in text and str(table / "a0") in text


@pytest.mark.parametrize(
    "args, message",
    [
        (["nowhere"], "nowhere: no such folder"),
        (["{empty}"], "no run folders"),
        (["{empty}", "--metric", "median"], "unknown --metric 'median'"),
        (["{empty}", "--csv", "--json"], "choose one of --markdown, --csv and --json"),
    ],
)
def test_bad_report_input_is_one_sentence(args, message, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    args = [a.replace("{empty}", str(tmp_path / "empty")) for a in args]
    assert main(["report", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_lone_variant_keeps_its_name(tmp_path):
    """Settings all runs share are noted once, but never those that name a variant (SAC's reg, policy, n)."""
    write_run(tmp_path / "s", [(100, 1.0)], env="Hopper-v4", eval_episodes=3, **SAC)
    report = rp.build(find_runs([tmp_path]), horizon=100)
    assert [g.label for g in report.groups] == ["sac"] and report.shared == {"eval_episodes": 3}


def test_the_committed_table3_runs_read_as_they_were_written(tmp_path):
    """results/table3 was written before the sample count was named n_samples (config.json's "n",
    sweep.json's {"n": 1}): its runs still read with their settings and their variants' names."""
    results = Path(__file__).resolve().parents[1] / "results" / "table3"
    if not results.is_dir():
        pytest.skip("no results/table3 in this checkout")
    runs = find_runs([results])
    assert runs and {r.config.n_samples for r in runs} == {1, 2}
    report = rp.build(runs, horizon=200_000)
    # Table 3's two variants, and the Figure 2 baselines (the TD3 and DDPG runs) as their runs land
    assert {"dm-power-0.25", "sac"} <= {g.label for g in report.groups} <= {"dm-power-0.25", "sac", "td3", "ddpg"}
    assert all(r.config.n_samples == 1 for r in runs if r.config.reg == "entropy")


def test_the_committed_figure2_runs_are_every_cell_with_three_seeds_and_regenerate_the_docs():
    """results/table3 holds Figure 2 on five tasks: ACED, SAC, TD3 and DDPG, seeds 0-2 each, finished at
    200k; the last evaluations docs/reproduction.md ("Figure 2 on five tasks") quotes regenerate from them."""
    results = Path(__file__).resolve().parents[1] / "results" / "table3"
    if not results.is_dir():
        pytest.skip("no results/table3 in this checkout")
    report = rp.build(find_runs([results]), horizon=200_000, metric="final", baseline="dm-power-0.25")
    cells = {(g.env, g.label): g for g in report.groups}
    tasks = ("HalfCheetah-v4", "Hopper-v4", "Walker2d-v4", "Ant-v4", "Swimmer-v4")
    variants = ("dm-power-0.25", "sac", "td3", "ddpg")
    assert set(cells) == {(env, v) for env in tasks for v in variants}
    assert all(sorted(s.run.config.seed for s in g.scores) == [0, 1, 2] and g.marks == "" for g in cells.values())
    final = {key: round(g.stats("final")[0]) for key, g in cells.items()}
    assert final[("Swimmer-v4", "ddpg")] == 58 and final[("Swimmer-v4", "dm-power-0.25")] == 51
    assert final[("Walker2d-v4", "sac")] == 1040 and final[("Ant-v4", "td3")] == 951
    assert round(report.ratios[("ddpg", "Swimmer-v4")][0]) == 113


def test_the_committed_spread_runs_are_the_preset_finished_at_200k():
    """results/spread: Hopper's and HalfCheetah's 100k runs resumed to 200k, whose config.json says
    so (what a resume now writes), and Walker2d's 200k runs; no cell is short or unfinished, and the
    docs' ratios regenerate from them."""
    results = Path(__file__).resolve().parents[1] / "results"
    if not (results / "spread").is_dir() or not (results / "table3").is_dir():
        pytest.skip("no results/spread or results/table3 in this checkout")
    runs = find_runs([results / "spread", results / "table3"])
    assert {r.config.steps for r in runs} == {200_000}
    report = rp.build(runs, horizon=200_000)
    tasks, variants = ("HalfCheetah-v4", "Hopper-v4", "Walker2d-v4"), ("dm-power-0.25", "sac")
    spread = [g for g in report.groups if g.label == "dm-spread"]
    assert sorted(g.env for g in spread) == list(tasks)
    # the cells beside the spread runs (results/table3 grows by more tasks and variants as runs land)
    beside = [g for g in report.groups if g.env in tasks and g.label in variants]
    assert len(beside) == 6 and all(len(g.scores) == 3 and g.marks == "" for g in beside + spread)
    assert round(report.ratios[("dm-spread", "Hopper-v4")][0]) == 104  # docs/reproduction.md
    assert round(report.ratios[("dm-spread", "Walker2d-v4")][0]) == 66
    assert round(report.ratios[("dm-power-0.25", "Hopper-v4")][0]) == 60


def test_the_average_is_over_the_tasks_and_variants_both_sides_have(tmp_path, capsys):
    """Ours over the tasks the paper also has, the paper's over the same tasks (not its six-task
    average); a task the paper lacks (Pendulum) is left out and said so."""
    root = tmp_path / "results"
    for env, aced, sac in (("Hopper-v4", (60.0, 40.0), 100.0), ("Walker2d-v4", (90.0, 110.0), 50.0)):
        for seed, ret in enumerate(aced):
            write_run(root / f"{env}-a{seed}", [(100, ret)], env=env, seed=seed)
            write_run(root / f"{env}-s{seed}", [(100, sac)], env=env, seed=seed, **SAC)
    for seed in (0, 1):
        write_run(root / f"p-a{seed}", [(100, 10.0)], env="Pendulum-v1", seed=seed)
        write_run(root / f"p-s{seed}", [(100, 10.0)], env="Pendulum-v1", seed=seed, **SAC)
    report = rp.build(find_runs([root]), horizon=100)
    ours, paper, envs = rp.average_over_shared_tasks(report, "dm-power-0.25")
    # Hopper 50 / 100 = 50%, Walker2d 100 / 50 = 200%; Pendulum's 100% is left out
    assert envs == ["Hopper-v4", "Walker2d-v4"] and ours == pytest.approx(125.0)
    assert paper == pytest.approx((113.4 + 94.9) / 2)  # the paper's Hopper and Walker2d, not 110.6
    assert main(["report", str(root), "--horizon", "100", "--markdown"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("| dm-power-0.25 |"))
    assert row.endswith("| 125% / 104.2% |") and "/ - |" in row  # Pendulum has no paper figure
    assert "not its own average over its six" in out and "Pendulum-v1: not a task of the paper" in out
    assert json.loads(json.dumps(tables.to_json(report)))["averages"]["dm-power-0.25"] == {
        "pct": pytest.approx(125.0),
        "paper_pct": pytest.approx(104.15),
        "envs": ["Hopper-v4", "Walker2d-v4"],
    }


def test_a_setting_that_changes_nothing_never_splits_a_variant(tmp_path):
    """--atoms means nothing to SAC's squashed Gaussian: a seed run with it is a seed of sac."""
    root = tmp_path / "results"
    write_run(root / "s0", [(100, 10.0)], env="Hopper-v4", seed=0, **SAC)
    write_run(root / "s1", [(100, 20.0)], env="Hopper-v4", seed=1, atoms=64, **SAC)
    report = rp.build(find_runs([root]), horizon=100)
    assert [(g.label, g.seeds) for g in report.groups] == [("sac", [0, 1])]


def test_a_td3_baseline_divides_by_td3_and_shows_no_paper_figure(table, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "300")
    write_run(table / "t0", [(100, 20.0), (200, 25.0), (300, 30.0)], env="Hopper-v4", seed=0, algo="td3")
    write_run(table / "t1", [(100, 40.0), (200, 50.0), (300, 45.0)], env="Hopper-v4", seed=1, algo="td3")
    report = rp.build(find_runs([table]), horizon=300, baseline="td3")
    # the bests: ACED 30 and 70, SAC 60 and 40, TD3 30 and 50
    assert report.ratios[("dm-power-0.25", "Hopper-v4")][0] == pytest.approx(100 * 50 / 40)
    assert report.ratios[("sac", "Hopper-v4")][0] == pytest.approx(100 * 50 / 40)
    assert rp.paper_ratio("dm-power-0.25", "Hopper-v4", "td3") is None
    assert rp.paper_ratio("dm-power-0.25", "Hopper-v4") == 113.4
    rows = {row[0]: row for row in tables.table3_rows(report)}
    assert rows["dm-power-0.25"][2].endswith(" / -") and "td3" not in rows  # no paper cell beside it
    assert main(["report", str(table), "--horizon", "300", "--baseline", "td3"]) == 0
    out = capsys.readouterr().out
    assert "Table 3: each variant / td3" in out and "no paper figure beside ratios over td3." in out


def test_variants_keeps_the_named_variants_and_the_baseline(table, capsys):
    write_run(table / "t0", [(100, 20.0), (200, 25.0), (300, 30.0)], env="Hopper-v4", seed=0, algo="td3")
    assert main(["report", str(table), "--horizon", "300", "--variants", "td3", "--json"]) == 0
    cells = {(c["env"], c["variant"]) for c in json.loads(capsys.readouterr().out)["groups"]}
    # td3, and sac for its ratio; not ACED
    assert cells == {("Hopper-v4", "td3"), ("Hopper-v4", "sac"), ("HalfCheetah-v4", "sac")}
    assert main(["report", str(table), "--horizon", "300", "--variants", "figure2", "--json"]) == 0
    out = capsys.readouterr()
    assert {c["variant"] for c in json.loads(out.out)["groups"]} == {"dm-power-0.25", "sac", "td3"}
    assert out.err == f"aced: warning: no runs of ddpg in {table}\n"
    assert main(["report", str(table), "--variants", "ddpg"]) == 2
    assert capsys.readouterr().err == f"aced: error: no runs of ddpg in {table} (they hold dm-power-0.25, sac, td3)\n"


def test_envs_keeps_the_named_tasks_and_their_average(table, capsys):
    assert main(["report", str(table), "--horizon", "300", "--json"]) == 0
    whole = json.loads(capsys.readouterr().out)
    assert {c["env"] for c in whole["groups"]} == {"Hopper-v4", "HalfCheetah-v4"}
    assert main(["report", str(table), "--horizon", "300", "--envs", "Hopper-v4,Humanoid-v4", "--json"]) == 0
    out = capsys.readouterr()
    kept = json.loads(out.out)
    assert {(c["env"], c["variant"]) for c in kept["groups"]} == {("Hopper-v4", "dm-power-0.25"), ("Hopper-v4", "sac")}
    # the bests: ACED 30 and 70, SAC 60 and 40; the average is over Hopper alone
    assert kept["averages"]["dm-power-0.25"]["envs"] == ["Hopper-v4"]
    assert kept["averages"]["dm-power-0.25"]["pct"] == pytest.approx(100.0)
    assert kept["averages"]["dm-power-0.25"]["paper_pct"] == pytest.approx(113.4)
    assert out.err == f"aced: warning: no runs of Humanoid-v4 in {table}\n"
    assert main(["report", str(table), "--envs", "hopper"]) == 2
    assert capsys.readouterr().err == (
        f"aced: error: no runs of hopper in {table} (they hold HalfCheetah-v4, Hopper-v4)\n"
    )
    assert main(["report", str(table), "--envs", " , "]) == 2
    assert capsys.readouterr().err == "aced: error: --envs ' , ' names no env\n"


def test_a_best_from_before_the_first_update_is_named(tmp_path, capsys):
    """Ant's SAC seed 0 in results/table3: its best is the warm-up's evaluation at 5k; the note says so
    under the best metric only, and names no run whose best came after its first update."""
    root = tmp_path / "r"
    # the default --learning-starts 10,000: the evaluations at 5k and 10k are of the untrained policy
    write_run(root / "early", [(5_000, 990.0), (10_000, 980.0), (15_000, 700.0), (20_000, 900.0)], seed=0)
    write_run(root / "late", [(5_000, 990.0), (10_000, 980.0), (15_000, 700.0), (20_000, 1_500.0)], seed=1)
    write_run(root / "tie", [(5_000, 800.0), (10_000, 800.0), (15_000, 800.0), (20_000, 700.0)], seed=2)
    assert main(["report", str(root), "--markdown", "--horizon", "20000"]) == 0
    note = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("- best before any update"))
    assert "seed 0 (step 5,000, before its first update at 10,001)" in note
    assert "seed 2 (step 5,000," in note  # a tie counts from its first evaluation
    assert "seed 1" not in note
    assert main(["report", str(root), "--markdown", "--horizon", "20000", "--metric", "final"]) == 0
    assert "before any update" not in capsys.readouterr().out
    assert main(["report", str(root), "--json", "--horizon", "20000"]) == 0
    runs = {r["seed"]: r["best_step"] for r in json.loads(capsys.readouterr().out)["runs"]}
    assert runs == {0: 5_000, 1: 20_000, 2: 5_000}


@pytest.mark.parametrize(
    "args, message",
    [
        (["--envs", ""], "--envs '' names no env"),
        (["--variants", ""], "--variants '' names no variant"),
        (["--baseline", "td3"], "no runs of td3 in {table} (they hold dm-power-0.25, sac)"),
        (
            ["--baseline", "sac-typo", "--variants", "sac"],
            "no runs of sac-typo in {table} (they hold dm-power-0.25, sac)",
        ),
    ],
)
def test_a_selection_naming_nothing_is_one_sentence(args, message, table, capsys):
    """An empty --envs or --variants is refused as ',,,' is, not read as every one; a --baseline given
    with no runs is refused as a --variants naming none is (the default baseline absent is a note)."""
    assert main(["report", str(table), "--horizon", "300", *args]) == 2
    out = capsys.readouterr()
    assert out.err == f"aced: error: {message.format(table=table)}\n" and out.out == ""


def test_the_default_baseline_absent_is_a_note_not_an_error(tmp_path, capsys):
    root = tmp_path / "r"
    write_run(root / "t0", [(100, 20.0), (200, 30.0)], env="Hopper-v4", seed=0, algo="td3")
    assert main(["report", str(root), "--horizon", "200", "--markdown"]) == 0
    assert "no 'sac' runs found: no ratios (--baseline names another variant)." in capsys.readouterr().out
