"""How often the intervals that ``aced report`` and ``aced plot --ci`` print hold the true value, on
simulated seeds (docs/reproduction.md, "How wide the intervals are").

    python benchmarks/interval_coverage.py [TRIALS]

Each cell draws TRIALS (2000) pairs of samples: n seeds of a variant and n of the baseline from one
law, the variant's mean the true ratio times the baseline's. Coverage is the share of trials whose
interval holds the true ratio (for a mean, the true mean). Compared, per trial:

- ``stats.ratio_interval``: what ``aced report`` prints (Student's t on the log ratio);
- the percentile bootstrap of the ratio, each side's seeds resampled: ``stats.bootstrap_ratio``, what
  ``aced report`` printed before, which is also rliable's stratified bootstrap on one task (its
  default ``method='percentile'``); batched here over trials, with 2000 resamples, for speed;
- for ``aced plot --ci``, the interval of the variant's mean: Student's t (what it draws now) and the
  percentile bootstrap of the mean (what it drew before).

Seeded: the same table on every run. About a minute on one core.
"""

import sys

import numpy as np

from aced_cli.results.stats import ratio_interval, t_quantile

RESAMPLES = 2000


def draw(rng, law: str, mean: float, cv: float, shape) -> np.ndarray:
    """Seeds' scores: normal or lognormal with this mean and coefficient of variation, or Hopper's
    stall-or-solve (``mean`` is the chance to solve: 3000 if it does, 1000 if it stalls, CV 0.05)."""
    if law == "normal":
        return rng.normal(mean, cv * mean, shape)
    if law == "lognormal":
        s2 = np.log1p(cv**2)
        return rng.lognormal(np.log(mean) - s2 / 2, np.sqrt(s2), shape)
    level = np.where(rng.random(shape) < mean, 3000.0, 1000.0)
    return level * rng.normal(1.0, 0.05, shape)


def true_mean(law: str, mean: float) -> float:
    return mean * 3000.0 + (1 - mean) * 1000.0 if law == "stall-or-solve" else mean


def percentile_bootstrap(rng, a: np.ndarray, b: np.ndarray | None = None, chunk: int = 250) -> np.ndarray:
    """(lo, hi) of the 95% percentile interval of 100 mean(a) / mean(b) (of mean(a) without b), one
    row per trial (a row of a), resampling each side's seeds; ``chunk`` trials at a time to bound memory."""
    out = []
    for i in range(0, len(a), chunk):
        stat = _resampled_means(rng, a[i : i + chunk])
        if b is not None:
            stat = 100.0 * stat / _resampled_means(rng, b[i : i + chunk])
        out.append(np.percentile(stat, [2.5, 97.5], axis=1).T)
    return np.concatenate(out)


def _resampled_means(rng, x: np.ndarray) -> np.ndarray:
    """(trials, RESAMPLES): the means of the seeds of each trial, resampled with replacement."""
    pick = rng.integers(0, x.shape[1], (x.shape[0], RESAMPLES, x.shape[1]))
    return np.take_along_axis(x[:, None, :], pick, axis=2).mean(axis=2)


def cell(rng, law: str, cv: float, n: int, ratio: float, trials: int, base: float = 1000.0) -> list[str]:
    if law == "stall-or-solve":  # the variant solves with chance 1/3, the baseline always (our Hopper)
        a, b = draw(rng, law, 1 / 3, cv, (trials, n)), draw(rng, law, 1.0, cv, (trials, n))
        truth_a = true_mean(law, 1 / 3)
        truth = 100.0 * truth_a / true_mean(law, 1.0)
    else:
        a, b = draw(rng, law, ratio * base, cv, (trials, n)), draw(rng, law, base, cv, (trials, n))
        truth_a, truth = ratio * base, 100.0 * ratio
    printed = np.array([ratio_interval(x, y)[1:] for x, y in zip(a, b)], dtype=float)
    boot = percentile_bootstrap(rng, a, b)
    half = t_quantile(0.975, n - 1) * a.std(axis=1, ddof=1) / np.sqrt(n)
    t_mean = np.stack([a.mean(axis=1) - half, a.mean(axis=1) + half], axis=1)
    boot_mean = percentile_bootstrap(rng, a)

    def covers(iv, value, width=True):
        share = np.mean((iv[:, 0] <= value) & (value <= iv[:, 1]))
        return f"{100 * share:.1f}%" + (f" ({np.median(iv[:, 1] / iv[:, 0]):.1f}x)" if width else "")

    return [
        law,
        "-" if law == "stall-or-solve" else f"{cv:.1f}",
        str(n),
        f"{truth:.0f}%",
        covers(printed, truth),
        covers(boot, truth),
        covers(t_mean, truth_a, width=False),
        covers(boot_mean, truth_a, width=False),
    ]


def main(trials: int) -> None:
    rng = np.random.default_rng(2020)
    header = [
        "law",
        "CV",
        "seeds a side",
        "true ratio",
        "report: t interval (hi/lo)",
        "percentile bootstrap, rliable's (hi/lo)",
        "plot --ci: t interval of a mean",
        "bootstrap of a mean",
    ]
    rows = [
        cell(rng, law, cv, n, ratio, trials)
        for law in ("normal", "lognormal")
        for cv in (0.2, 0.4)
        for n in (3, 5)
        for ratio in (1.0, 1.2)
    ]
    rows += [cell(rng, "stall-or-solve", 0.05, n, 0.0, trials) for n in (3, 5)]
    print(f"coverage of the 95% intervals, {trials:,} trials a cell (median width: hi / lo of the ratio)\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)
