"""``aced report``: the paper's Table 3 from run folders, beside the paper's own ratios.

Per env and variant: the best evaluation return within the horizon (the paper's metric),
the final one and the normalized area under the curve, mean and std over seeds; then the
ratio of each variant to the baseline (SAC) in percent with a 95% interval over seeds
(``stats.ratio_interval``), and the paper's ratio for the same cell. ``build`` makes these
figures; ``tables`` prints them (rich, markdown, CSV, JSON).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..runs.folders import Run, algorithmic_settings
from ..runs.variants import Variant, label
from ..training.config import DEFAULTS
from .stats import ratio_interval

# Table 3 of the paper: best evaluation return within 200k steps of ACED over SAC's, in percent,
# 6 seeds each, on the MuJoCo -v2 envs (ours are -v4: same bodies, another simulator version).
PAPER_TABLE3 = {
    "dm-log": {
        "HalfCheetah": 119.8,
        "Ant": 128.6,
        "Walker2d": 109.6,
        "Swimmer": 76.3,
        "Hopper": 96.3,
        "Humanoid": 117.5,
        "average": 108.0,
    },
    "sg-log": {
        "HalfCheetah": 121.2,
        "Ant": 125.4,
        "Walker2d": 102.8,
        "Swimmer": 91.9,
        "Hopper": 97.8,
        "Humanoid": 123.1,
        "average": 110.4,
    },
    "dm-power-0.25": {
        "HalfCheetah": 116.7,
        "Ant": 122.2,
        "Walker2d": 94.9,
        "Swimmer": 97.5,
        "Hopper": 113.4,
        "Humanoid": 118.7,
        "average": 110.6,
    },
    "sg-power-0.25": {
        "HalfCheetah": 108.5,
        "Ant": 135.2,
        "Walker2d": 101.5,
        "Swimmer": 100.1,
        "Hopper": 103.6,
        "Humanoid": 123.3,
        "average": 112.0,
    },
    "average": {
        "HalfCheetah": 116.6,
        "Ant": 127.8,
        "Walker2d": 102.2,
        "Swimmer": 91.4,
        "Hopper": 102.8,
        "Humanoid": 120.6,
        "average": 110.2,
    },
}
PAPER_HORIZON = 200_000  # the steps within which Table 3 takes the best return
PAPER_SOURCE = (
    f"Zhou et al., NeurIPS 2020, Table 3: best return within {PAPER_HORIZON // 1000}k steps, ACED / SAC, "
    "6 seeds, MuJoCo -v2 envs"
)

METRICS = {
    "best": "best evaluation return within the horizon (the paper's metric)",
    "final": "last evaluation return within the horizon",
    "auc": "area under the evaluation curve up to the horizon, divided by its length (mean return over training)",
}


def env_family(env_id: str) -> str:
    """``Hopper-v4`` -> ``Hopper`` (the paper's column names; it used -v2)."""
    return re.sub(r"-v\d+$", "", env_id.split(":")[-1])


PAPER_BASELINE = "sac"  # Table 3 divides by SAC


def paper_ratio(label_: str, env: str, baseline: str = PAPER_BASELINE) -> float | None:
    """The paper's Table 3 ratio of a variant on an env over ``baseline`` (None where the paper has no
    such cell: every cell of its Table 3 is over SAC)."""
    if baseline != PAPER_BASELINE:
        return None
    return PAPER_TABLE3.get(label_, {}).get(env_family(env))


@dataclass
class RunScore:
    run: Run
    label: str
    best: float | None
    final: float | None
    auc: float | None
    reached: int  # the last evaluated step within the horizon
    evaluations: int
    horizon: int
    hours: float | None = None  # wall time of the run up to its last evaluation within the horizon
    best_step: int | None = None  # the step of the best evaluation (the first, on a tie)

    @property
    def best_untrained(self) -> bool:
        """Its best evaluation came before the first update (within the random warm-up): the untrained policy's."""
        return self.best_step is not None and self.best_step <= self.run.config.learning_starts

    @property
    def short(self) -> bool:
        """Evaluated for fewer steps than the horizon asks."""
        return self.reached < self.horizon


def score(run: Run, horizon: int, name: str) -> RunScore:
    evals = [(s, r) for s, r in run.evals if s <= horizon]
    if not evals:
        return RunScore(run, name, None, None, None, 0, 0, horizon)
    steps = np.array([s for s, _ in evals], dtype=float)
    rets = np.array([r for _, r in evals], dtype=float)
    if len(evals) > 1:
        auc = float(np.sum((rets[1:] + rets[:-1]) / 2 * np.diff(steps)) / (steps[-1] - steps[0]))
    else:
        auc = float(rets[0])
    times = [r["time"] for r in run.rows if r.get("time") is not None and int(r["step"]) == int(steps[-1])]
    hours = times[-1] / 3600.0 if times else None
    best_step = int(steps[int(np.argmax(rets))])
    return RunScore(
        run, name, float(rets.max()), float(rets[-1]), auc, int(steps[-1]), len(evals), horizon, hours, best_step
    )


@dataclass
class Group:
    env: str
    label: str
    scores: list[RunScore] = field(default_factory=list)

    def values(self, metric: str) -> np.ndarray:
        return np.array([getattr(s, metric) for s in self.scores if getattr(s, metric) is not None], dtype=float)

    def stats(self, metric: str) -> tuple[float | None, float | None, int]:
        v = self.values(metric)
        if v.size == 0:
            return None, None, 0
        return float(v.mean()), (float(v.std(ddof=1)) if v.size > 1 else None), int(v.size)

    @property
    def seeds(self) -> list[int]:
        return sorted(s.run.config.seed for s in self.scores)

    @property
    def marks(self) -> str:
        m = ""
        if any(s.evaluations and s.short for s in self.scores):
            m += "†"
        if any(not s.run.finished for s in self.scores):
            m += "*"
        if any(s.evaluations == 0 for s in self.scores):
            m += "∅"
        return m


@dataclass
class Report:
    horizon: int
    metric: str
    baseline: str
    groups: list[Group]
    ratios: dict  # (label, env) -> (ratio, lo, hi)
    shared: dict = field(default_factory=dict)  # settings all runs share that are not the defaults

    @property
    def envs(self) -> list[str]:
        return sorted({g.env for g in self.groups})

    @property
    def labels(self) -> list[str]:
        order = list(PAPER_TABLE3)
        return sorted({g.label for g in self.groups}, key=lambda n: (order.index(n) if n in order else 99, n))


def group_runs(runs: list[Run], known: list[Variant] | None = None) -> tuple[dict, dict]:
    """Runs grouped by env and variant (the same settings but the seed): {(env, name): [runs]},
    and the settings that every run shares and that are not the defaults (noted once, not in names).
    Each seed of a cell counts once (``one_run_per_seed``)."""
    from ..runs.variants import PRESETS

    settings = [algorithmic_settings(r.config) for r in runs]
    defaults = algorithmic_settings(DEFAULTS)
    # a setting that some variant sets names the variant; the others (protocol: --eval-every, ...) may be shared
    naming = {k for v in list(PRESETS.values()) + list(known or []) for k in v.overrides}
    shared = (
        {
            k: v
            for k, v in settings[0].items()
            if k not in naming and all(s[k] == v for s in settings) and v != defaults[k]
        }
        if runs
        else {}
    )
    names: dict[tuple, str] = {}
    groups: dict[tuple, list[Run]] = {}
    for run, mine in zip(runs, settings):
        key = tuple(sorted((k, str(v)) for k, v in mine.items()))
        if key not in names:
            name = label(run.config, known, ignore=tuple(shared))
            taken = set(names.values())
            names[key] = name if name not in taken else f"{name} #{sum(n.startswith(name) for n in taken) + 1}"
        groups.setdefault((run.config.env, names[key]), []).append(run)
    return {k: one_run_per_seed(k, members) for k, members in sorted(groups.items())}, shared


def one_run_per_seed(cell: tuple[str, str], runs: list[Run]) -> list[Run]:
    """The runs of one env and variant with each seed once: a seed found in two folders (two sweeps
    holding the same run, a copy) counts once, from the folder that got furthest (the first in path
    order on a tie), with a warning naming every folder."""
    from ..errors import warn

    by_seed: dict[int, list[Run]] = {}
    for run in runs:
        by_seed.setdefault(run.config.seed, []).append(run)
    kept = []
    for seed, copies in by_seed.items():
        best = max(copies, key=lambda r: r.step)  # the first of the furthest: runs come in path order
        kept.append(best)
        if len(copies) > 1:
            why = (
                "the one that got furthest"
                if all(r.step < best.step for r in copies if r is not best)
                else "the first in path order of those that got furthest"
            )
            warn(
                f"{cell[0]} {cell[1]} seed {seed} is in {len(copies)} folders "
                f"({', '.join(str(r.path) for r in copies)}): counted once, from {best.path}, "
                f"{why} (step {best.step:,})"
            )
    return kept


def build(
    runs: list[Run],
    horizon: int = PAPER_HORIZON,
    metric: str = "best",
    baseline: str = "sac",
    known: list[Variant] | None = None,
    select=None,
) -> Report:
    """The report of ``runs``: their groups, scored up to ``horizon``, and each group's ratio over
    the ``baseline`` of its env. ``select`` (the groups {(env, label): runs} -> the groups to report,
    ``cli.results.select_variants``) keeps some variants; the baseline's groups stay in for the ratios."""
    if metric not in METRICS:
        raise ValueError(f"unknown metric '{metric}': choose one of {', '.join(METRICS)}")
    grouped, shared = group_runs(runs, known)
    if select is not None:
        kept = select(grouped)
        grouped = {k: v for k, v in grouped.items() if k in kept or k[1] == baseline}
    ordered = [Group(env, name, [score(r, horizon, name) for r in members]) for (env, name), members in grouped.items()]
    ratios = {}
    for g in ordered:
        base = next((b for b in ordered if b.env == g.env and b.label == baseline), None)
        if base is None or g is base:
            continue
        a, b = g.values(metric), base.values(metric)
        if a.size and b.size and b.mean() != 0:
            ratios[(g.label, g.env)] = ratio_interval(a, b)
    return Report(horizon, metric, baseline, ordered, ratios, shared)


def average_over_shared_tasks(report: Report, label_: str) -> tuple[float | None, float | None, list[str]]:
    """A variant's mean ratio over the envs where both we and the paper have one, the paper's mean
    over the same envs, and those envs. The paper's six-task average would compare unlike sets; a
    variant the paper does not have gets our mean over all our envs and no paper figure."""
    ours = {e: report.ratios[(label_, e)][0] for e in report.envs if (label_, e) in report.ratios}
    shared = [e for e in ours if paper_ratio(label_, e, report.baseline) is not None]
    if shared:
        return (
            float(np.mean([ours[e] for e in shared])),
            float(np.mean([paper_ratio(label_, e, report.baseline) for e in shared])),
            shared,
        )
    return (float(np.mean(list(ours.values()))) if ours else None), None, []
