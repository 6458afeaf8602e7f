"""Shared test helpers: a float64 central finite-difference gradient and the hypothesis profile."""

from __future__ import annotations

import os

# Single-threaded BLAS for the tests (set before numpy loads): the 2-core CI machine is
# often busy, and threaded LAPACK (ged.target_value's Gauss-Legendre nodes come from an
# eigenvalue solve on every call) then slows from ~25 ms to over a second per call.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

# Deterministic by default (same examples every run, no example database on disk);
# HYPOTHESIS_PROFILE=explore draws fresh examples for a deeper local search.
settings.register_profile(
    "ci",
    max_examples=30,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("explore", max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def numerical_grad(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences (f(x + h e_k) - f(x - h e_k)) / 2h of a scalar f, in float64.

    ``x`` is not modified: f is called on perturbed copies.
    """
    x = np.array(x, dtype=np.float64)
    grad = np.empty_like(x)
    for idx in np.ndindex(x.shape):
        xp = x.copy()
        xp[idx] += h
        xm = x.copy()
        xm[idx] -= h
        grad[idx] = (float(f(xp)) - float(f(xm))) / (2.0 * h)
    return grad
