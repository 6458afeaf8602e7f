"""Optional fused kernels: the update's largest elementwise passes, compiled by numba.

NumPy runs every elementwise operation as its own pass over memory: Adam is 12
passes over each parameter array, a hidden layer's bias and ReLU are 2, the ReLU's
backward mask 2 plus a boolean temporary, the regularizer's pair term about 10 over
(P, B, n) pair arrays (496 pairs per state at N = 32). Here each becomes one loop. With
``pip install "aced-cli[fast]"`` (numba) the networks and the regularizer use them;
without numba, or with ``ACED_NUMBA=0`` in the environment, the NumPy code runs.

``nn.py`` and ``ged.py`` stay the reference: every kernel does the same float32
operations in the same order as the NumPy code it replaces, so the two give
bit-identical results (the tests check this on whole updates), and the same seed gives
the same run with or without numba. Only float32 arrays take this path; float64 work
(the gradient checks, the bandit) always runs the NumPy code and never loads numba.

numba is imported on first use, not with the package, so ``aced --help`` stays fast.
Compiled code is cached on disk (``cache=True``): the first run on a machine
compiles for about a second, later ones load in about 0.3 s. numba and LLVM add
about 110 MiB to the resident memory of a run.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from types import SimpleNamespace

import numpy as np

ENV_SWITCH = "ACED_NUMBA"  # "0" turns the kernels off

_loaded: SimpleNamespace | None = None
_tried = False
_enabled = os.environ.get(ENV_SWITCH, "1").strip().lower() not in ("0", "false", "no", "off")


def get() -> SimpleNamespace | None:
    """The compiled kernels, or None when numba is missing or the kernels are switched off."""
    if not _enabled:
        return None
    if not _tried:
        _load()
    return _loaded


def for_arrays(*arrays: np.ndarray) -> SimpleNamespace | None:
    """The kernels if they take these arrays, else None. They take plain float32 C-contiguous
    ndarrays (so that reshapes are views, and writes land in the arrays themselves); this is
    checked first, so float64 work (the bandit, the gradient checks) never loads numba."""
    if all(type(a) is np.ndarray and a.dtype == np.float32 and a.flags.c_contiguous for a in arrays):
        return get()
    return None


def backend() -> str:
    """What runs the elementwise passes: "numba X.Y.Z (fused kernels)" or "numpy"."""
    k = get()
    return f"numba {k.version} (fused kernels)" if k is not None else "numpy"


def enabled() -> bool:
    """Whether the kernels are switched on (they run only if numba is installed too)."""
    return _enabled


def available() -> bool:
    """Whether numba is installed (whether or not the kernels are switched on)."""
    with use(True):
        return get() is not None


@contextlib.contextmanager
def use(enabled: bool):
    """Switch the kernels on or off inside a block (tests and ``aced bench`` compare both)."""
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
    signatures = {"adam": (_adam, numba.void(vec, vec, vec, vec, f4, f4, f4, f4)),
                  "bias_relu": (_bias_relu, numba.void(cube, cube)),
                  "relu_backward": (_relu_backward, numba.void(vec, vec)),
                  "relu_backward_rows": (_relu_backward_rows, numba.void(mat, numba.intp[::1], mat)),
                  "outer_relu_rows": (_outer_relu_rows, numba.void(vec, vec, mat, numba.intp[::1], mat)),
                  "polyak": (_polyak, numba.void(vec, vec, f4)),
                  "power_pairs": (_power_pairs, numba.void(mat, numba.boolean, f4, f4, f4, numba.boolean,
                                                           vec, mat, mat)),
                  "quarter_uniform": (_quarter_uniform, numba.void(mat, f4, f4, numba.boolean, vec, mat))}
    try:
        # compiled here, at the first use, for the one signature each (or loaded from the disk cache);
        # error_model="numpy": IEEE division as in NumPy, instead of Python's ZeroDivisionError check
        # per element, which kept Adam's loop from vectorizing (4x slower)
        compiled = {name: numba.njit(sig, cache=True, nogil=True, error_model="numpy")(fn)
                    for name, (fn, sig) in signatures.items()}
    except Exception as exc:  # a numba that cannot compile here: the NumPy code still can
        warnings.warn(f"numba {numba.__version__} could not compile the fused kernels ({exc}); "
                      "using NumPy instead", RuntimeWarning, stacklevel=3)
        return
    _loaded = SimpleNamespace(version=numba.__version__, **compiled)


# ---------------------------------------------------------------------------
# The kernels, as plain Python loops (numba compiles them). Arrays are C-contiguous
# float32; the scalars are float32 too, so that no operation is done in float64.


def _adam(p, g, m, v, c1, c2, step_size, eps_hat):
    """nn.Adam.step on flat (P,) arrays: c1 = 1 - beta1, c2 = 1 - beta2, bias corrections folded."""
    for i in range(p.size):
        gi = g[i]
        mi = m[i] + (gi - m[i]) * c1
        vi = v[i] + (gi * gi - v[i]) * c2
        m[i] = mi
        v[i] = vi
        p[i] -= (mi / (np.sqrt(vi) + eps_hat)) * step_size


def _bias_relu(y, b):
    """y = max(y + b, 0) in place; y (E, R, C), b (E, 1, C). NaN stays NaN, as in np.maximum."""
    for e in range(y.shape[0]):
        for r in range(y.shape[1]):
            for c in range(y.shape[2]):
                t = y[e, r, c] + b[e, 0, c]
                y[e, r, c] = 0.0 if t < 0 else t


def _relu_backward(h, d):
    """d *= (h > 0) in place, on flat arrays of equal size."""
    for i in range(d.size):
        if not h[i] > 0:
            d[i] *= 0.0  # not "= 0": a NaN stays NaN and -x gives -0, as in the NumPy product


def _relu_backward_rows(h, rows, d):
    """d *= (h[rows] > 0) in place, without gathering h[rows]; h (R, C), rows (S,), d (S, C)."""
    for s in range(rows.size):
        r = rows[s]
        for c in range(d.shape[1]):
            if not h[r, c] > 0:
                d[s, c] *= 0.0


def _outer_relu_rows(dy, w, h, rows, out):
    """out = (dy w^T) * (h[rows] > 0): dy (S,), w (C,), h (R, C), rows (S,), out (S, C).
    The input gradient of a one-output layer through the ReLU below it."""
    for s in range(rows.size):
        r, g = rows[s], dy[s]
        for c in range(w.size):
            v = g * w[c]
            out[s, c] = v if h[r, c] > 0 else v * 0.0


def _polyak(t, p, keep):
    """t = (t - p) * keep + p in place (keep = 1 - tau), on flat arrays."""
    for i in range(t.size):
        t[i] = (t[i] - p[i]) * keep + p[i]


def _power_pairs(a, quarter, eps, k, factor, need_grad, sums, grad, block):
    """ged._pair_term for phi = power-0.25 (``quarter``) or power-0.5, per dimension.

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


def _quarter_uniform(a, clip, weight, need_grad, sums, grad):
    """The uniform term of ged.regularizer_value_and_grad for power-0.25, per dimension.

    a (N, M) clipped to +-clip; m(x) = ((1+x)^1.5 + (1-x)^1.5) / 3 summed over the N
    samples into sums (M,); grad (N, M) += weight * m'(x), m'(x) = ((1+x)^0.5 - (1-x)^0.5) / 2.
    """
    one, half, three = np.float32(1.0), np.float32(0.5), np.float32(3.0)
    n, m = a.shape
    for c in range(m):
        sums[c] = 0.0
    for i in range(n):
        for c in range(m):
            x = a[i, c]
            if x < -clip:  # as np.clip, which keeps a NaN
                x = -clip
            elif x > clip:
                x = clip
            plus, minus = one + x, one - x
            root_plus, root_minus = np.sqrt(plus), np.sqrt(minus)
            sums[c] += (plus * root_plus + minus * root_minus) / three
            if need_grad:
                grad[i, c] += weight * (half * (root_plus - root_minus))
