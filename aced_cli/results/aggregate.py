"""Across tasks (``aced report --aggregate``, ``aced plot --profile``): scores normalised per task, and
rliable's aggregates of them.

A run's score on a task is its metric (by default its best evaluation return within the horizon) over
the baseline variant's mean of that metric on the task: 1 is the baseline's mean, and a variant's mean
score on a task is Table 3's ratio there, over 100. rliable (Agarwal et al., "Deep Reinforcement
Learning at the Edge of the Statistical Precipice", NeurIPS 2021, https://arxiv.org/abs/2108.13264)
computes, over the tasks, each variant's interquartile mean, median, mean and optimality gap with
stratified bootstrap 95% intervals (the runs resampled within each task), the probability of
improvement of each variant over the baseline with its interval, and the performance profiles. The
statistics are rliable's own functions, called here, not rewritten.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..errors import AcedError

if TYPE_CHECKING:  # the command reads REPS at start-up: nothing of the report loads before it runs
    from .report import Report

REPS = 2000  # bootstrap resamples: rliable's default for its profiles, and its examples' for P(X > Y)
SEED = 0  # of NumPy's global generator, which rliable draws its resamples from: a report reads the same twice
INSTALL = "pip install 'aced-cli[stats]'"
AGGREGATES = ("iqm", "median", "mean", "optimality_gap")


class StatsError(AcedError, ValueError):
    """An aggregate that cannot be computed: rliable missing, or no task to aggregate over."""


def require(flag: str) -> None:
    """Refuse ``flag`` without rliable, in one sentence saying how to install it."""
    try:
        import rliable.library  # noqa: F401
        import rliable.metrics  # noqa: F401
    except ImportError:
        raise StatsError(f"{flag} needs rliable, which is not installed: {INSTALL}") from None


@dataclass
class Estimate:
    value: float
    lo: float
    hi: float


@dataclass
class Scores:
    """The normalised scores: per variant, a (runs, tasks) matrix, as rliable takes them."""

    metric: str
    baseline: str
    horizon: int
    tasks: list[str]
    matrices: dict[str, np.ndarray]
    seeds: dict[str, dict[str, list[int]]]  # variant -> task -> the seeds of its rows, in order
    left_out: list[str] = field(default_factory=list)  # what is not in the matrices, and why, in sentences


@dataclass
class Aggregate:
    scores: Scores
    reps: int
    estimates: dict[str, dict[str, Estimate]]  # variant -> AGGREGATES -> estimate
    improvement: dict[str, Estimate]  # variant -> P(variant > baseline), the baseline itself left out
    version: str


def normalised(report: Report) -> Scores:
    """Each run's ``report.metric`` over the baseline's mean on its task, for the tasks where every variant
    of the report has runs and the baseline's mean is positive. rliable's matrices are rectangular: a
    variant with more runs on some task than on others keeps, there, those of its lowest seeds."""
    metric, baseline = report.metric, report.baseline
    cells = {(g.label, g.env): g for g in report.groups}
    labels = report.labels
    if baseline not in labels:
        raise StatsError(f"no '{baseline}' runs to normalise by (--baseline names another variant)")
    tasks, left_out = [], []
    for env in report.envs:
        base = cells.get((baseline, env))
        b = base.values(metric) if base is not None else np.empty(0)
        missing = [lab for lab in labels if (lab, env) not in cells or cells[(lab, env)].values(metric).size == 0]
        if missing:
            left_out.append(f"{env}: no {metric} of {', '.join(missing)} there")
        elif not b.mean() > 0:
            left_out.append(f"{env}: {baseline}'s mean {metric} is {b.mean():,.4g}, not a positive yardstick")
        else:
            tasks.append(env)
    if not tasks:
        raise StatsError(
            f"no task where every variant has a {metric} and {baseline}'s mean is positive: " + "; ".join(left_out)
        )
    matrices, seeds = {}, {}
    for lab in labels:
        runs = {env: sorted((s.run.config.seed, getattr(s, metric)) for s in cells[(lab, env)].scores) for env in tasks}
        runs = {env: [(seed, v) for seed, v in pairs if v is not None] for env, pairs in runs.items()}
        n = min(len(pairs) for pairs in runs.values())
        dropped = {env: [seed for seed, _ in pairs[n:]] for env, pairs in runs.items() if len(pairs) > n}
        if dropped:
            left_out.append(
                f"{lab}: {n} run{'s' * (n > 1)} on every task, its lowest seeds; not "
                + ", ".join(f"{env} seed{'s' * (len(d) > 1)} {', '.join(map(str, d))}" for env, d in dropped.items())
            )
        means = {env: cells[(baseline, env)].values(metric).mean() for env in tasks}
        matrices[lab] = np.array([[runs[env][i][1] / means[env] for env in tasks] for i in range(n)])
        seeds[lab] = {env: [seed for seed, _ in runs[env][:n]] for env in tasks}
    return Scores(metric, baseline, report.horizon, tasks, matrices, seeds, left_out)


@contextlib.contextmanager
def seeded(seed: int = SEED):
    """NumPy's global generator seeded for rliable (its bootstrap calls np.random.choice), and put back after."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _aggregates(scores: np.ndarray) -> np.ndarray:
    from rliable import metrics

    return np.array(
        [
            metrics.aggregate_iqm(scores),
            metrics.aggregate_median(scores),
            metrics.aggregate_mean(scores),
            metrics.aggregate_optimality_gap(scores),  # its gamma is 1: the baseline's mean
        ]
    )


def aggregate(report: Report, reps: int = REPS) -> Aggregate:
    """rliable's interval estimates of the aggregates of ``normalised(report)``, and P(X > baseline)."""
    require("--aggregate")
    from importlib.metadata import version

    from rliable import library, metrics

    scores = normalised(report)
    with seeded():
        points, intervals = library.get_interval_estimates(scores.matrices, _aggregates, reps=reps)
        pairs = {
            lab: (m, scores.matrices[scores.baseline]) for lab, m in scores.matrices.items() if lab != scores.baseline
        }
        p_points, p_intervals = (
            library.get_interval_estimates(pairs, metrics.probability_of_improvement, reps=reps) if pairs else ({}, {})
        )
    estimates = {
        lab: {
            name: Estimate(float(points[lab][i]), *map(float, intervals[lab][:, i]))
            for i, name in enumerate(AGGREGATES)
        }
        for lab in scores.matrices
    }
    improvement = {lab: Estimate(float(p_points[lab]), *map(float, np.ravel(p_intervals[lab]))) for lab in pairs}
    return Aggregate(scores, reps, estimates, improvement, version("rliable"))


def profiles(scores: Scores, taus: np.ndarray, reps: int = REPS) -> tuple[dict, dict]:
    """rliable's performance profiles: per variant, the fraction of runs (over all tasks) scoring above each
    tau, and its 95% stratified bootstrap band (2, len(taus))."""
    require("--profile")
    from rliable import library

    with seeded():
        return library.create_performance_profile(scores.matrices, taus, reps=reps)
