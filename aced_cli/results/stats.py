"""Intervals over seeds: the 95% interval of a variant's ratio to the baseline that ``aced report``
prints (``ratio_interval``), the bootstrap it printed before, and the Student-t quantile that both
it and ``aced plot --ci`` use (docs/reproduction.md, "How wide the intervals are")."""

from __future__ import annotations

import math

import numpy as np

# Gauss-Legendre on [0, 1], for the t distribution's CDF (as ged.erf does for erf)
_T_NODES, _T_WEIGHTS = np.polynomial.legendre.leggauss(64)
_T_NODES, _T_WEIGHTS = 0.5 * (_T_NODES + 1.0), 0.5 * _T_WEIGHTS


def t_quantile(p: float, df: float) -> float:
    """The p-quantile (1/2 < p < 1) of Student's t with ``df`` >= 1 degrees of freedom, not an integer
    as a rule (Welch's). Newton's method on the CDF, whose density is integrated by Gauss-Legendre
    on [0, x]; from x = 0 it climbs to the root from below, the CDF being concave on x > 0."""
    c = math.exp(math.lgamma((df + 1) / 2) - math.lgamma(df / 2)) / math.sqrt(df * math.pi)

    def density(x):
        return c * (1.0 + x * x / df) ** (-(df + 1) / 2)

    x = 0.0
    for _ in range(100):
        step = (p - 0.5 - x * float(density(x * _T_NODES) @ _T_WEIGHTS)) / density(x)
        x += step
        if step < 1e-12 * x:
            break
    return x


def ratio_interval(a: np.ndarray, b: np.ndarray, level: float = 0.95):
    """100 mean(a)/mean(b) and its ``level`` confidence interval over the seeds a and b: Student's t
    on the log of the ratio, with the delta method's standard error and Welch's degrees of freedom.
    It holds its coverage at 3 seeds a side, where ``bootstrap_ratio`` does not (docs/reproduction.md,
    "How wide the intervals are"). No interval below 2 seeds a side, nor where a mean is not positive."""
    ratio = 100.0 * a.mean() / b.mean()
    if a.size < 2 or b.size < 2 or not (a.mean() > 0 and b.mean() > 0):
        return float(ratio), None, None
    # var(log mean) ~ var(mean) / mean^2: the squared relative standard error of each side's mean
    ra = a.var(ddof=1) / a.size / a.mean() ** 2
    rb = b.var(ddof=1) / b.size / b.mean() ** 2
    if not math.isfinite(ra + rb):  # returns beyond float range
        return float(ratio), None, None
    if ra + rb == 0:
        return float(ratio), float(ratio), float(ratio)
    df = (ra + rb) ** 2 / (ra**2 / (a.size - 1) + rb**2 / (b.size - 1))
    half = t_quantile((1 + level) / 2, df) * math.sqrt(ra + rb)
    return float(ratio), float(ratio * math.exp(-half)), float(ratio * math.exp(half))


# what the printed interval is, in the notes and the JSON
INTERVAL = "95% t interval over seeds (log ratio, delta-method error, Welch df)"


def bootstrap_ratio(a: np.ndarray, b: np.ndarray, resamples: int = 10_000, seed: int = 0):
    """100 mean(a)/mean(b) and its 95% percentile interval, resampling the seeds of a and of b: what
    ``aced report`` printed before ``ratio_interval``, and rliable's stratified bootstrap on one task.
    At 3 seeds it covers far less than 95% (docs/reproduction.md, "How wide the intervals are")."""
    ratio = 100.0 * a.mean() / b.mean()
    if a.size < 2 or b.size < 2:
        return float(ratio), None, None
    rng = np.random.default_rng(seed)
    ma = a[rng.integers(0, a.size, (resamples, a.size))].mean(axis=1)
    mb = b[rng.integers(0, b.size, (resamples, b.size))].mean(axis=1)
    lo, hi = np.percentile(100.0 * ma / mb, [2.5, 97.5])
    return float(ratio), float(lo), float(hi)
