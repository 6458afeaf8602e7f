"""The fast loops: optional compiled versions of the hot primitives of ``nn.py`` and ``ged.py`` (numba).

What the ``aced-cli[fast]`` extra installs numba for. ``nn.py`` and ``ged.py`` are plain NumPy
and the reference; this module is the one place that knows about numba. ``install()`` (run
once, by ``aced_cli/__init__.py``) replaces the primitives listed in ``PRIMITIVES``
(``nn.bias_relu``, ``nn.relu_backward_rows``, ``nn.adam_update``, ``nn.polyak_array`` and
``ged.pair_term``) with dispatchers: float32 C-contiguous arrays go to a compiled loop,
anything else (float64 work, views) to the NumPy function. Each loop does the same float32
operations in the same order as the NumPy function it stands for, so the results are the
same bits (the tests check this on whole updates) and the same seed gives the same run with
or without numba. NumPy runs each elementwise operation as its own pass over memory; a loop
here makes one pass. In this package "kernel" means the GED kernel phi of ``ged.py`` (and
OpenBLAS's kernel sets), never these loops; only the words a user has already seen keep
"kernels": ``backend()``'s "fused kernels" (recorded in config.json), the warning of a numba
that cannot compile, and ``switch_problem()``'s sentence.

numba is imported at the first float32 call, not with the package, so ``aced --help``
stays fast, and float64 work never loads it. Compiled code is cached on disk
(``cache=True``). Without numba, or with ``ACED_NUMBA=0`` in the environment, the
NumPy functions run.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from types import SimpleNamespace

import numpy as np

from .ged import EPS, PowerPhi

ENV_SWITCH = "ACED_NUMBA"  # "0" turns the fast loops off
_OFF, _ON = ("0", "false", "no", "off"), ("", "1", "true", "yes", "on")

_loaded: SimpleNamespace | None = None
_tried = False
_switch = os.environ.get(ENV_SWITCH, "1")
_enabled = _switch.strip().lower() not in _OFF


def get() -> SimpleNamespace | None:
    """The compiled loops, or None when numba is missing or the fast loops are switched off."""
    if not _enabled:
        return None
    if not _tried:
        _load()
    return _loaded


def for_arrays(*arrays: np.ndarray) -> SimpleNamespace | None:
    """The compiled loops if they take these arrays, else None. They take plain float32 C-contiguous
    ndarrays (so that reshapes are views, and writes land in the arrays themselves); this is
    checked first, so float64 work (the bandit, the gradient checks) never loads numba."""
    if all(type(a) is np.ndarray and a.dtype == np.float32 and a.flags.c_contiguous for a in arrays):
        return get()
    return None


def backend() -> str:
    """What runs the elementwise passes: "numba X.Y.Z (fused kernels)" or "numpy".

    The string is recorded in every run's config.json (its versions' "kernels") and printed by
    ``aced bench``, so it keeps the words it was first written with."""
    loops = get()
    return f"numba {loops.version} (fused kernels)" if loops is not None else "numpy"


def enabled() -> bool:
    """Whether the fast loops are switched on (they run only if numba is installed too)."""
    return _enabled


def switch_problem() -> str | None:
    """The sentence for an ACED_NUMBA that was neither on nor off when the package loaded (read as on), else None."""
    if _switch.strip().lower() in _OFF + _ON:
        return None
    return (
        f"{ENV_SWITCH}={_switch} is neither off ({', '.join(_OFF)}) nor on ({', '.join(_ON[1:])}): read as on, "
        "the numba kernels running where numba is installed"
    )


def available() -> bool:
    """Whether numba is installed (whether or not the fast loops are switched on)."""
    with use(True):
        return get() is not None


@contextlib.contextmanager
def use(enabled: bool):
    """Switch the fast loops on or off inside a block (tests and ``aced bench`` compare both)."""
    global _enabled
    before, _enabled = _enabled, bool(enabled)
    try:
        yield
    finally:
        _enabled = before


def _load() -> None:
    global _loaded, _tried
    _tried = True
    try:
        import numba
    except ImportError:  # not installed, or an installed numba that refuses this NumPy
        return
    f4, vec, mat, cube = numba.float32, numba.float32[::1], numba.float32[:, ::1], numba.float32[:, :, ::1]
    signatures = {
        "adam": (_adam, numba.void(vec, vec, vec, vec, f4, f4, f4, f4, f4, f4, f4, f4)),
        "bias_relu": (_bias_relu, numba.void(cube, cube)),
        "relu_backward_rows": (_relu_backward_rows, numba.void(mat, numba.intp[::1], mat)),
        "polyak": (_polyak, numba.void(vec, vec, f4, f4)),
        "power_pairs": (_power_pairs, numba.void(mat, numba.boolean, f4, f4, f4, numba.boolean, vec, mat, mat)),
    }
    try:
        # compiled here, at the first use, for the one signature each (or loaded from the disk cache);
        # error_model="numpy": IEEE division as in NumPy, with no per-element zero check in the loops
        compiled = {
            name: numba.njit(sig, cache=True, nogil=True, error_model="numpy")(fn)
            for name, (fn, sig) in signatures.items()
        }
    except Exception as exc:  # a numba that cannot compile here: the NumPy code still can
        warnings.warn(
            f"numba {numba.__version__} could not compile the fused kernels ({exc}); using NumPy instead",
            RuntimeWarning,
            stacklevel=3,
        )
        return
    _loaded = SimpleNamespace(version=numba.__version__, **compiled)


# ---------------------------------------------------------------------------
# The seam: dispatchers that stand in for the NumPy primitives


_reference: dict[str, object] = {}  # "module.name" -> the NumPy function a dispatcher stands in for
_f32 = np.float32


def _members(y: np.ndarray) -> int:
    return y.shape[0] if y.ndim == 3 else 1


def bias_relu(y, b):
    loops = for_arrays(y, b)
    if loops is None or b.size != _members(y) * y.shape[-1]:
        return _reference["nn.bias_relu"](y, b)
    loops.bias_relu(y.reshape((_members(y),) + y.shape[-2:]), b.reshape(_members(y), 1, y.shape[-1]))
    return y


def relu_backward_rows(h, rows, d):
    loops = for_arrays(h, d) if h.ndim == 2 and rows.dtype == np.intp and rows.flags.c_contiguous else None
    if loops is None:
        return _reference["nn.relu_backward_rows"](h, rows, d)
    loops.relu_backward_rows(h, rows, d)
    return d


def adam_update(p, g, m, v, t, lr, beta1, beta2, eps):
    loops = for_arrays(p, g, m, v) if p.shape == g.shape else None
    if loops is None:
        return _reference["nn.adam_update"](p, g, m, v, t, lr, beta1, beta2, eps)
    loops.adam(
        p.reshape(-1),
        g.reshape(-1),
        m.reshape(-1),
        v.reshape(-1),
        _f32(beta1),
        _f32(1 - beta1),
        _f32(beta2),
        _f32(1 - beta2),
        _f32(1 - beta1**t),
        _f32(1 - beta2**t),
        _f32(lr),
        _f32(eps),
    )


def polyak_array(target, online, tau):
    loops = for_arrays(target, online) if target.shape == online.shape else None
    if loops is None:
        return _reference["nn.polyak_array"](target, online, tau)
    loops.polyak(target.reshape(-1), online.reshape(-1), _f32(tau), _f32(1 - tau))


_EMPTY = np.empty((0, 0), dtype=np.float32)


def pair_term(a, phi, per_dim=True, need_grad=True):
    sqrt_power = isinstance(phi, PowerPhi) and phi.k in (0.5, 0.25)  # phi by square roots only
    loops = for_arrays(a) if per_dim and sqrt_power else None
    if loops is None:
        return _reference["ged.pair_term"](a, phi, per_dim, need_grad)
    n_samples, batch, n_dim = a.shape
    scale = 2.0 / (n_samples * (n_samples - 1))
    flat = a.reshape(n_samples, batch * n_dim)
    sums = np.empty(batch * n_dim, dtype=np.float32)  # phi summed over the pairs, per (state, dimension)
    grad = np.empty_like(flat) if need_grad else _EMPTY
    block = np.empty((n_samples - 1, flat.shape[1]), dtype=np.float32) if need_grad else _EMPTY
    loops.power_pairs(flat, phi.k == 0.25, _f32(EPS), _f32(phi.k), _f32(2.0 * scale), need_grad, sums, grad, block)
    value = scale * sums.reshape(batch, n_dim).sum(axis=-1)
    return value, grad.reshape(a.shape) if need_grad else None


# the primitives whose compiled loop pays for itself (docs/performance.md has the measurements)
PRIMITIVES = {"nn": ("bias_relu", "relu_backward_rows", "adam_update", "polyak_array"), "ged": ("pair_term",)}


def install() -> None:
    """Put the dispatchers in place of the NumPy primitives of ``nn`` and ``ged`` (once)."""
    from . import ged, nn

    for module in (nn, ged):
        short = module.__name__.rsplit(".", 1)[-1]
        for name in PRIMITIVES[short]:
            key = f"{short}.{name}"
            if key not in _reference:
                _reference[key] = getattr(module, name)
                setattr(module, name, globals()[name])


# ---------------------------------------------------------------------------
# The loops, as plain Python (numba compiles them). Arrays are C-contiguous
# float32; the scalars are float32 too, so that no operation is done in float64.


def _adam(p, g, m, v, beta1, c1, beta2, c2, bc1, bc2, lr, eps):
    """nn.adam_update on flat (P,) arrays: c1 = 1 - beta1, c2 = 1 - beta2, bc1 = 1 - beta1^t,
    bc2 = 1 - beta2^t; each line the NumPy formula for one element."""
    for i in range(p.size):
        gi = g[i]
        mi = beta1 * m[i] + c1 * gi
        vi = beta2 * v[i] + c2 * gi * gi
        m[i] = mi
        v[i] = vi
        p[i] -= lr * (mi / bc1) / (np.sqrt(vi / bc2) + eps)


def _bias_relu(y, b):
    """y = max(y + b, 0) in place; y (E, R, C), b (E, 1, C). NaN stays NaN, as in np.maximum."""
    for e in range(y.shape[0]):
        for r in range(y.shape[1]):
            for c in range(y.shape[2]):
                t = y[e, r, c] + b[e, 0, c]
                y[e, r, c] = 0.0 if t < 0 else t


def _relu_backward_rows(h, rows, d):
    """d *= (h[rows] > 0) in place, without gathering h[rows]; h (R, C), rows (S,), d (S, C)."""
    for s in range(rows.size):
        r = rows[s]
        for c in range(d.shape[1]):
            if not h[r, c] > 0:
                d[s, c] *= 0.0


def _polyak(t, p, tau, keep):
    """nn.polyak_array on flat arrays: t = tau p + keep t in place (keep = 1 - tau)."""
    for i in range(t.size):
        t[i] = tau * p[i] + keep * t[i]


def _power_pairs(a, quarter, eps, k, factor, need_grad, sums, grad, block):
    """``ged.pair_term`` for phi = power-0.25 (``quarter``) or power-0.5, per dimension.

    a (N, M): the N samples of M = B n (state, dimension) columns. Pairs i < j in the
    offset-block order of ``ged._offset_blocks``. sums (M,) gets sum over pairs of
    phi(z), z = (a_i - a_j)^2 + eps; grad (N, M) gets factor * sum over pairs of
    +-phi'(z) 2 (a_i - a_j) / 2 as ``ged._to_samples`` adds them; block (N-1, M) is scratch.
    """
    n, m = a.shape
    for c in range(m):
        sums[c] = 0.0
    if need_grad:
        for i in range(n):
            for c in range(m):
                grad[i, c] = 0.0
    for off in range(1, n):
        for i in range(n - off):
            for c in range(m):
                d = a[i, c] - a[i + off, c]
                z = d * d + eps
                v = np.sqrt(z)
                if quarter:
                    v = np.sqrt(v)
                sums[c] += v
                if need_grad:
                    block[i, c] = ((v / z) * k) * d  # phi'(z) (a_i - a_j), phi' = k phi / z
        if need_grad:
            # as in _to_samples, where sample j gets +g(j, j + off) before -g(j - off, j):
            # visiting i downwards keeps that order in one pass
            for i in range(n - off - 1, -1, -1):
                for c in range(m):
                    grad[i, c] += block[i, c]
                    grad[i + off, c] -= block[i, c]
    if need_grad:
        for i in range(n):
            for c in range(m):
                grad[i, c] *= factor
