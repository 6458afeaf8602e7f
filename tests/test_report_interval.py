"""The ratio interval of aced report and the band of aced plot --ci: Student's t, checked by hand,
and its coverage on simulated seeds against the percentile bootstrap it replaced."""

import json
import math

import numpy as np
import pytest
from helpers import SAC, write_run

from aced_cli.cli import main
from aced_cli.results import plot as pl
from aced_cli.results import stats
from aced_cli.runs.folders import find_runs

# Student's t 0.975-quantiles, as a printed table of Student's t gives them
T_975 = {1: 12.706205, 2: 4.302653, 3: 3.182446, 4: 2.776445, 5: 2.570582, 10: 2.228139, 30: 2.042272}


def test_t_quantiles_match_the_table_and_grow_as_the_degrees_of_freedom_fall():
    for df, t in T_975.items():
        assert stats.t_quantile(0.975, df) == pytest.approx(t, abs=1e-6)
    assert stats.t_quantile(0.975, 1e6) == pytest.approx(1.959966, abs=1e-5)  # the normal's
    welch = [stats.t_quantile(0.975, df) for df in (1.0, 1.5, 2.0, 2.7, 3.0)]  # Welch's are not whole
    assert welch == sorted(welch, reverse=True) and T_975[2] < stats.t_quantile(0.975, 1.5) < T_975[1]
    assert stats.t_quantile(0.5 + 0.68269 / 2, 1e6) == pytest.approx(1.0, abs=1e-4)  # one sigma


def test_the_interval_by_hand_with_welch_degrees_of_freedom():
    # a: mean 100, var 200; b: mean 50, var 50; 2 seeds each. Relative variances of the means:
    # 200 / 2 / 100^2 = 0.01 and 50 / 2 / 50^2 = 0.01, so Welch's df = 0.02^2 / (2 * 0.01^2) = 2
    ratio, lo, hi = stats.ratio_interval(np.array([90.0, 110.0]), np.array([45.0, 55.0]))
    half = T_975[2] * math.sqrt(0.02)
    assert ratio == pytest.approx(200.0)
    assert (lo, hi) == pytest.approx((200 * math.exp(-half), 200 * math.exp(half)), rel=1e-6)
    assert lo * hi == pytest.approx(ratio**2)  # symmetric on the log scale
    # one side without spread: df is the other side's n - 1 (here 2), se its relative error
    ratio, lo, hi = stats.ratio_interval(np.array([100.0, 100.0, 100.0]), np.array([40.0, 50.0, 60.0]))
    half = T_975[2] * math.sqrt(100 / 3 / 50**2)
    assert (lo, hi) == pytest.approx((200 * math.exp(-half), 200 * math.exp(half)), rel=1e-6)


def test_no_interval_below_two_seeds_or_where_a_mean_is_not_positive():
    assert stats.ratio_interval(np.array([6.0]), np.array([4.0, 6.0])) == (120.0, None, None)
    ratio, lo, hi = stats.ratio_interval(np.array([-150.0, -170.0]), np.array([-100.0, -120.0]))  # Pendulum's returns
    assert ratio == pytest.approx(100 * 160 / 110) and lo is None and hi is None


def test_the_interval_holds_its_coverage_at_three_seeds_where_the_bootstrap_did_not():
    """Seeds from lognormal laws with CV 0.4, 3 a side, true ratio 120%: the t interval holds the
    truth about 96% of the time, the percentile bootstrap printed before about 80%
    (benchmarks/interval_coverage.py measures more laws with more trials)."""
    rng = np.random.default_rng(7)
    s2 = math.log(1 + 0.4**2)  # the lognormal's log-variance for a CV of 0.4
    a = rng.lognormal(math.log(1200.0) - s2 / 2, math.sqrt(s2), (300, 3))
    b = rng.lognormal(math.log(1000.0) - s2 / 2, math.sqrt(s2), (300, 3))

    def coverage(interval):
        return np.mean([lo <= 120.0 <= hi for _, lo, hi in (interval(x, y) for x, y in zip(a, b))])

    assert coverage(stats.ratio_interval) >= 0.93
    assert coverage(lambda x, y: stats.bootstrap_ratio(x, y, resamples=1000)) <= 0.87


def test_the_report_says_which_interval_it_prints_and_keeps_its_keys(tmp_path, capsys):
    for seed, (mine, theirs) in enumerate([(30.0, 60.0), (70.0, 40.0), (50.0, 50.0)]):
        write_run(tmp_path / f"a{seed}", [(100, mine)], env="Hopper-v4", seed=seed)
        write_run(tmp_path / f"s{seed}", [(100, theirs)], env="Hopper-v4", seed=seed, **SAC)
    expected = stats.ratio_interval(np.array([30.0, 70.0, 50.0]), np.array([60.0, 40.0, 50.0]))
    assert main(["report", str(tmp_path), "--horizon", "100", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert "t interval" in data["ratio_interval"] and "Welch" in data["ratio_interval"]
    cell = next(g for g in data["groups"] if g["variant"] == "dm-power-0.25")
    assert (cell["ratio"]["pct"], cell["ratio"]["lo"], cell["ratio"]["hi"]) == pytest.approx(expected)
    assert main(["report", str(tmp_path), "--horizon", "100", "--markdown"]) == 0
    md = capsys.readouterr().out
    assert f"100% [{expected[1]:.0f}, {expected[2]:.0f}]" in md
    assert "95% t interval over seeds (log ratio, delta-method error, Welch df)" in md and "bootstrap" not in md
    assert main(["report", str(tmp_path), "--horizon", "100", "--csv"]) == 0
    assert "ratio_best_pct,ratio_lo,ratio_hi" in capsys.readouterr().out


def test_the_plot_band_is_the_t_interval_of_the_mean(tmp_path):
    write_run(tmp_path / "a", [(100, 10.0), (200, 15.0)], env="Hopper-v4", seed=0)
    write_run(tmp_path / "b", [(100, 30.0), (200, 35.0)], env="Hopper-v4", seed=1)
    write_run(tmp_path / "c", [(100, 20.0)], steps=200, env="Hopper-v4", seed=2)
    c = pl.curve("Hopper-v4", "x", find_runs([tmp_path]), band="ci")
    at100 = [10.0, 30.0, 20.0]  # 3 seeds: t with 2 degrees of freedom
    half = T_975[2] * np.std(at100, ddof=1) / math.sqrt(3)
    assert (c.lo[0], c.hi[0]) == pytest.approx((20.0 - half, 20.0 + half), rel=1e-6)
    half = T_975[1] * np.std([15.0, 35.0], ddof=1) / math.sqrt(2)  # 2 seeds at 200: t with 1
    assert (c.lo[1], c.hi[1]) == pytest.approx((25.0 - half, 25.0 + half), rel=1e-6)
