"""pytest's set-up of the suite: one BLAS thread, the hypothesis profile and the order of the tests.

The helpers the test files share are in tests/helpers.py (``from helpers import ...``): under pytest's
default "prepend" import mode this folder (no __init__.py) goes at the front of sys.path, in the main
process and in every pytest-xdist worker alike.
"""

from __future__ import annotations

import os

# Single-threaded BLAS for the tests (set before numpy loads): the 2-core CI machine is
# often busy, and threaded LAPACK (ged.target_value's Gauss-Legendre nodes come from an
# eigenvalue solve on every call) then slows from ~25 ms to over a second per call.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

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


def pytest_collection_modifyitems(items):
    """The tests marked ``long`` (ten seconds or more: the learning runs, a real Ray) first, the others
    in their order: the suite runs on a pytest-xdist worker per core (pyproject's addopts), which then
    share the long ones from the start and finish together, instead of one taking the last one alone."""
    items.sort(key=lambda item: item.get_closest_marker("long") is None)  # a stable sort
