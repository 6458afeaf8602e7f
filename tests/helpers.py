"""Helpers the test files share: float32 closeness, finite-difference gradients, reference phi and m,
the progress.csv header of an ACED run, calling ``aced`` in this process, and a run folder written by hand.

Imported as ``from helpers import ...``, as tests/toy_envs.py is imported: under pytest's default
"prepend" import mode, tests/ (the folder of conftest.py, with no __init__.py) goes at the front of
sys.path, in the main process and in every pytest-xdist worker. conftest.py keeps only pytest's set-up.
"""

from __future__ import annotations

import csv
import json

import numpy as np

from aced_cli.runs.variants import PRESETS
from aced_cli.training.config import TrainConfig

# What is exact and what is not. The same calls on the same machine (same shapes, same BLAS kernel,
# same numba or NumPy pass) give the same bits: determinism, resume and numba against NumPy are
# tested with exact equality. A one-row call against the same row inside a batch, or one BLAS kernel
# against another (another CPU, OPENBLAS_CORETYPE), may round the last float32 bits differently
# (OpenBLAS picks other kernels for one row and for many, 3e-7 relative seen on an AMD EPYC): those
# agree only to float32 rounding, and are tested with FLOAT32_CLOSE.
FLOAT32_CLOSE = dict(rtol=1e-5, atol=1e-6)


def assert_float32_close(actual, desired, err_msg: str = "") -> None:
    """Equal up to the rounding of float32 arithmetic done in another order (see FLOAT32_CLOSE)."""
    np.testing.assert_allclose(actual, desired, err_msg=err_msg, **FLOAT32_CLOSE)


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


def fd_param_grads(loss, params: dict, h: float = 1e-6) -> dict:
    """Central differences of the scalar ``loss()`` w.r.t. every entry of every array of
    ``params``, perturbed in place one entry at a time and restored exactly."""
    grads = {}
    for name, p in params.items():
        g = np.zeros(p.shape, dtype=np.float64)
        for idx in np.ndindex(p.shape):
            orig = p[idx]
            p[idx] = orig + h
            up = float(loss())
            p[idx] = orig - h
            down = float(loss())
            p[idx] = orig
            g[idx] = (up - down) / (2.0 * h)
        grads[name] = g
    return grads


def assert_grads_close(analytic: dict, numeric: dict, rtol=1e-5, atol=1e-7):
    assert analytic.keys() == numeric.keys()
    for k in numeric:
        assert np.shape(analytic[k]) == numeric[k].shape, k
        np.testing.assert_allclose(analytic[k], numeric[k], rtol=rtol, atol=atol, err_msg=f"gradient of {k}")


# Independent references for power-K and log, written out from docs/maths.md §1


def ref_phi(name, z):
    if name == "log":
        return np.log(z)
    return np.asarray(z, dtype=float) ** float(name.split("-")[1])


def ref_m(name, x):
    """m(x) = E_{y~U[-1,1]} phi((x-y)^2) in closed form."""
    x = np.asarray(x, dtype=float)
    if name == "log":
        xlx = lambda t: np.where(t > 0, t * np.log(np.where(t > 0, t, 1.0)), 0.0)  # noqa: E731
        return xlx(1 + x) + xlx(1 - x) - 2.0
    k = float(name.split("-")[1])
    return ((1 + x) ** (2 * k + 1) + (1 - x) ** (2 * k + 1)) / (2 * (2 * k + 1))


# the header of an ACED run's progress.csv, written out: the file format the readers and results/ rely on
ACED_COLUMNS = (
    "step",
    "time",
    "eval_return_mean",
    "eval_return_std",
    "train_return",
    "alpha",
    "regularizer",
    "q_loss",
    "actor_loss",
    "steps_per_s",
    "action_grad_ratio",
    "param_grad_ratio",
    "action_std",
)


def run(capsys, *args):
    """``aced ARGS`` in this process: its exit code, stdout and stderr."""
    from aced_cli.cli import main

    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_sentence(code, err, *phrases):
    """Exit code 2 and one line on stderr, ``aced: error: ...``, holding each of ``phrases``."""
    assert code == 2, err
    assert err.startswith("aced: error: ") and err.count("\n") == 1, err
    for phrase in phrases:
        assert phrase in err


def assert_bit_identical(a: dict, b: dict, what: str = "") -> None:
    """Two dicts of arrays (a state_dict, a checkpoint's arrays) equal bit for bit: names, dtypes, shapes, values."""
    assert a.keys() == b.keys(), what
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, (what, k)
        assert np.array_equal(a[k], b[k]), (what, k)


def write_run(path, evals, steps=None, done=None, **settings):
    """A run folder as aced train writes it: config.json and progress.csv (no checkpoint), its
    evaluations ``evals`` a list of (step, return)."""
    config = TrainConfig(**settings, steps=steps or (evals[-1][0] if evals else 10_000))
    path.mkdir(parents=True)
    (path / "config.json").write_text(json.dumps({"config": config.to_dict(), "spaces": {}}))
    with open(path / "progress.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=ACED_COLUMNS)
        w.writeheader()
        for step, ret in evals:
            w.writerow({"step": step, "time": step / 100, "eval_return_mean": ret, "eval_return_std": 1.0})
    return path


SAC = dict(PRESETS["sac"].overrides)  # the settings of the sac preset, for write_run
