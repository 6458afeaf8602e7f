"""The sample-based GED regularizer (paper Sec. 3; docs/maths.md §1).

Actions live in the normalized box [-1, 1]^n and ``u`` is the uniform law on it.
ACED maximizes ``F(q) = -d~_phi^2(q, u)``, the per-dimension squared generalized
energy distance to the uniform, estimated from N >= 2 samples per state with the
unbiased estimator of the paper's eq. (4):

    F^ = 1/(N(N-1)) sum_{i != j} g(a^i, a^j) + 1/N sum_i f(a^i) + const
    g(a, a') = sum_d phi((a_d - a'_d)^2 + eps),  f(a) = -2 sum_d m(a_d),
    m(x) = E_{y~U[-1,1]} phi((x - y)^2),  const = n E_{y,y'~U[-1,1]} phi((y - y')^2).

Everything here is vectorised over samples and states, in float64 unless a ``dtype`` says
otherwise (the agent computes in its networks' float32). The authors' values and choices used here
(eps = 1e-6 in the pair term, the target of ``target_value``) are those of their trainer,
``mbrl/trainers/aceb_trainer.py`` of https://github.com/MIRALab-USTC/RL-ACED.

This is plain NumPy and the reference. With numba installed, ``aced_cli/fast.py`` replaces one
function of this module at import (``fast.install``, run by ``aced_cli/__init__.py``):
``pair_term``, by a dispatcher that sends float32 C-contiguous samples with phi power-0.25 or
power-0.5, per dimension, to a compiled loop with the same results bit for bit, and anything else
to the function here. (The "kernel" of this module is always phi.)
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

EPS = 1e-6  # added to z in the pair term only (the authors' value): equal samples stay finite
ACTION_CLIP = 1.0 - 1e-6  # actions are clipped to +-this before m and m' (log is singular at the ends)

PHI_FORMS = "power-K (0 < K < 1), log, log1p-K, frac-K, exp-K (K > 0); e.g. power-0.25"


# ---------------------------------------------------------------------------
# erf without scipy


_ERF_NODES, _ERF_WEIGHTS = np.polynomial.legendre.leggauss(64)
_ERF_NODES = 0.5 * (_ERF_NODES + 1.0)  # Gauss-Legendre on [0, 1]
_ERF_WEIGHTS = 0.5 * _ERF_WEIGHTS


def erf(x: np.ndarray) -> np.ndarray:
    """Elementwise erf(x) = 2/sqrt(pi) int_0^x exp(-t^2) dt, to double precision.

    The integrand is entire, so 64-point Gauss-Legendre on [0, x] is exact to
    rounding for |x| <= 6; beyond, erf is +-1 to within 2e-17.
    """
    x = np.asarray(x, dtype=np.float64)
    xc = np.clip(x, -6.0, 6.0)
    t = xc[..., None] * _ERF_NODES
    return (2.0 / math.sqrt(math.pi)) * xc * (np.exp(-t * t) @ _ERF_WEIGHTS)


def _float(z) -> np.ndarray:
    """z as a float array, keeping float32 as float32 (the agent's precision) and the rest float64."""
    z = np.asarray(z)
    return z if z.dtype in (np.float32, np.float64) else z.astype(np.float64)


def _xlogx(x: np.ndarray) -> np.ndarray:
    """x log x with 0 log 0 = 0."""
    x = np.asarray(x, dtype=np.float64)
    safe = np.where(x > 0, x, 1.0)
    return np.where(x > 0, x * np.log(safe), 0.0)


# ---------------------------------------------------------------------------
# The phi family


@dataclass(frozen=True)
class Phi:
    """phi(z) on squared distances z >= 0, with what the regularizer needs of it.

    Subclasses give phi, phi', ``G(t) = int_0^t phi(s^2) ds`` and
    ``H(z) = int_0^z phi(s) ds``; the uniform terms follow from those in closed form.
    """

    name: str

    def __call__(self, z):
        raise NotImplementedError

    def deriv(self, z):
        raise NotImplementedError

    def value_and_deriv(self, z):
        """(phi(z), phi'(z)) at once; families override it where one reuses the other."""
        return self(z), self.deriv(z)

    def G(self, t):
        raise NotImplementedError

    def H(self, z):
        raise NotImplementedError

    def uniform_mean(self, x):
        """m(x) = E_{y~U[-1,1]} phi((x - y)^2) for x in [-1, 1], elementwise, exact."""
        x = np.clip(np.asarray(x, dtype=np.float64), -1.0, 1.0)
        return 0.5 * (self.G(x + 1.0) - self.G(x - 1.0))

    def uniform_mean_deriv(self, x):
        """m'(x) = (phi((1+x)^2) - phi((1-x)^2)) / 2."""
        x = np.asarray(x, dtype=np.float64)
        return 0.5 * (self((1.0 + x) ** 2) - self((1.0 - x) ** 2))

    def uniform_mean_and_deriv(self, x, need_deriv: bool = True):
        """(m(x), m'(x)) at once, in x's precision where a family has a closed form on [-1, 1]
        (power and log: the regularizer's hot path); m'(x) is None unless ``need_deriv``."""
        return self.uniform_mean(x), self.uniform_mean_deriv(x) if need_deriv else None

    def uniform_pair_mean(self) -> float:
        """C = E_{y,y'~U[-1,1]} phi((y - y')^2) = 1/2 int_0^2 phi(t^2)(2 - t) dt = G(2) - H(4)/4."""
        return float(self.G(2.0) - self.H(4.0) / 4.0)

    def __repr__(self) -> str:
        return f"Phi('{self.name}')"


@dataclass(frozen=True, repr=False)
class PowerPhi(Phi):
    k: float

    def __call__(self, z):
        if self.k == 0.5:  # z^(1/2) and z^(1/4) by square roots, cheaper than a general power
            return np.sqrt(z)
        if self.k == 0.25:
            return np.sqrt(np.sqrt(z))
        return np.power(z, self.k)

    def deriv(self, z):
        return self.k * np.power(z, self.k - 1.0)

    def value_and_deriv(self, z):
        value = self(z)
        return value, value / z * self.k  # phi'(z) = k z^(k-1) = k phi(z) / z: no second power

    def uniform_mean_and_deriv(self, x, need_deriv: bool = True):
        # m = ((1+x)^(2K+1) + (1-x)^(2K+1)) / (2(2K+1)), m' = ((1+x)^(2K) - (1-x)^(2K)) / 2
        x = _float(x)
        plus, minus = 1.0 + x, 1.0 - x
        if self.k == 0.25:  # powers 1.5 and 0.5 from one sqrt each
            root_plus, root_minus = np.sqrt(plus), np.sqrt(minus)
            mean = (plus * root_plus + minus * root_minus) / 3.0
            return mean, 0.5 * (root_plus - root_minus) if need_deriv else None
        p = 2.0 * self.k
        mean = (np.power(plus, p + 1.0) + np.power(minus, p + 1.0)) / (2.0 * (p + 1.0))
        return mean, 0.5 * (np.power(plus, p) - np.power(minus, p)) if need_deriv else None

    def G(self, t):
        p = 2.0 * self.k + 1.0
        abs_t = np.abs(t)
        powered = abs_t * np.sqrt(abs_t) if self.k == 0.25 else np.power(abs_t, p)  # |t|^1.5 without pow
        return np.sign(t) * powered / p

    def H(self, z):
        return np.power(z, self.k + 1.0) / (self.k + 1.0)


@dataclass(frozen=True, repr=False)
class LogPhi(Phi):
    def __call__(self, z):
        with np.errstate(divide="ignore"):
            return np.log(z)

    def deriv(self, z):
        return 1.0 / _float(z)

    def uniform_mean_and_deriv(self, x, need_deriv: bool = True):
        # m = (1+x) log(1+x) + (1-x) log(1-x) - 2, m' = log(1+x) - log(1-x); |x| < 1 here
        x = _float(x)
        plus, minus = 1.0 + x, 1.0 - x
        log_plus, log_minus = np.log(plus), np.log(minus)
        mean = plus * log_plus + minus * log_minus - 2.0
        return mean, log_plus - log_minus if need_deriv else None

    def G(self, t):
        # int_0^t 2 log|s| ds = 2 (t log|t| - t)
        return 2.0 * (np.sign(t) * _xlogx(np.abs(t)) - t)

    def H(self, z):
        return _xlogx(z) - z


@dataclass(frozen=True, repr=False)
class Log1pPhi(Phi):
    k: float

    def __call__(self, z):
        return np.log1p(self.k * _float(z))

    def deriv(self, z):
        return self.k / (1.0 + self.k * _float(z))

    def G(self, t):
        r = math.sqrt(self.k)
        return t * np.log1p(self.k * t * t) - 2.0 * t + (2.0 / r) * np.arctan(r * t)

    def H(self, z):
        return (1.0 + self.k * z) * np.log1p(self.k * z) / self.k - z


@dataclass(frozen=True, repr=False)
class FracPhi(Phi):
    k: float

    def __call__(self, z):
        z = _float(z)
        return z / (z + self.k)

    def deriv(self, z):
        return self.k / (_float(z) + self.k) ** 2

    def G(self, t):
        r = math.sqrt(self.k)
        return t - r * np.arctan(t / r)

    def H(self, z):
        return z - self.k * np.log1p(z / self.k)


@dataclass(frozen=True, repr=False)
class ExpPhi(Phi):
    k: float

    def __call__(self, z):
        return -np.expm1(-self.k * _float(z))

    def deriv(self, z):
        return self.k * np.exp(-self.k * _float(z))

    def G(self, t):
        r = math.sqrt(self.k)
        return t - math.sqrt(math.pi) / (2.0 * r) * erf(r * np.asarray(t, dtype=np.float64))

    def H(self, z):
        return z + np.expm1(-self.k * z) / self.k


_FAMILIES = {"power": PowerPhi, "log1p": Log1pPhi, "frac": FracPhi, "exp": ExpPhi}


def get_phi(name: str | Phi) -> Phi:
    """The phi named ``power-K`` (0<K<1), ``log``, ``log1p-K``, ``frac-K`` or ``exp-K`` (K>0)."""
    if isinstance(name, Phi):
        return name
    text = str(name).strip().lower()
    if text == "log":
        return LogPhi("log")
    match = re.fullmatch(r"(power|log1p|frac|exp)-([0-9]*\.?[0-9]+(?:e[-+]?[0-9]+)?)", text)
    if not match:
        raise ValueError(f"unknown phi '{name}': valid forms are {PHI_FORMS}")
    family, k = match.group(1), float(match.group(2))
    if family == "power" and not 0.0 < k < 1.0:
        raise ValueError(
            f"phi '{name}' needs 0 < K < 1 (power-K with K >= 1 is not a valid GED kernel); valid forms are {PHI_FORMS}"
        )
    if k <= 0.0 or not math.isfinite(k):
        raise ValueError(f"phi '{name}' needs K > 0; valid forms are {PHI_FORMS}")
    return _FAMILIES[family](f"{family}-{match.group(2)}", k)


# ---------------------------------------------------------------------------
# Pairs of samples


def _offset_blocks(n_samples: int):
    """The pairs i < j in blocks of equal offset k = j - i: yields (k, rows), where ``rows``
    slices the block's pairs (0, k), (1, k + 1), ..., (N-k-1, N-1) out of the P pairs.
    The one pair order that ``_pair_differences`` and ``_to_samples`` share."""
    start = 0
    for k in range(1, n_samples):
        yield k, slice(start, start + n_samples - k)
        start += n_samples - k


def _pair_differences(a: np.ndarray) -> np.ndarray:
    """a^i - a^j for every pair i < j of (N, B, n) samples: (P, B, n), in ``_offset_blocks`` order
    (each block one subtraction of two slices of a, with no gathered copies)."""
    n_samples = a.shape[0]
    diff = np.empty((n_samples * (n_samples - 1) // 2,) + a.shape[1:], dtype=a.dtype)
    for k, rows in _offset_blocks(n_samples):
        np.subtract(a[:-k], a[k:], out=diff[rows])
    return diff


def _to_samples(pair_grads: np.ndarray, n_samples: int, factor: float) -> np.ndarray:
    """factor * (g_ij to sample i, -g_ij to sample j) summed per sample: (P, ...) -> (N, ...),
    for ``pair_grads`` in ``_offset_blocks`` order."""
    grad = np.zeros((n_samples,) + pair_grads.shape[1:], dtype=pair_grads.dtype)
    for k, rows in _offset_blocks(n_samples):
        block = pair_grads[rows]  # the pairs (i, i + k), i = 0 .. N-k-1
        grad[:-k] += block
        grad[k:] -= block
    grad *= factor
    return grad


def _check_actions(actions, dtype=np.float64) -> np.ndarray:
    a = np.asarray(actions, dtype=dtype)
    if a.ndim != 3:
        raise ValueError(f"actions must have shape (N, B, n), got {a.shape}")
    if a.shape[0] < 2:
        raise ValueError(
            f"the sample-based regularizer needs N >= 2 samples per state (there is no pair), got N = {a.shape[0]}"
        )
    return a


def _sum_samples(x: np.ndarray, per_dim: bool = True) -> np.ndarray:
    """Sum of (P or N, B, n) over the first and last axes (or (P, B) over the first): (B,),
    as two single-axis sums (NumPy's one reduction over axes (0, 2) is much slower)."""
    x = x.sum(axis=0)
    return x.sum(axis=-1) if per_dim else x


def pair_term(a: np.ndarray, phi: Phi, per_dim: bool = True, need_grad: bool = True):
    """1/(N(N-1)) sum_{i != j} g(a^i, a^j) over (N, B, n) samples, (B,), and its gradient
    (N, B, n) (or None): each unordered pair once, sending +grad to a^i and -grad to a^j."""
    n_samples = a.shape[0]
    scale = 2.0 / (n_samples * (n_samples - 1))
    diff = _pair_differences(a)  # (P, B, n)
    z = (diff * diff if per_dim else np.einsum("pbd,pbd->pb", diff, diff)) + EPS
    if not need_grad:
        return scale * _sum_samples(phi(z), per_dim), None
    values, derivs = phi.value_and_deriv(z)
    # d g / d a^i = phi'(z) 2 (a^i - a^j), and -that for a^j
    pair_grads = derivs * diff if per_dim else derivs[..., None] * diff
    return scale * _sum_samples(values, per_dim), _to_samples(pair_grads, n_samples, 2.0 * scale)


def uniform_term(a: np.ndarray, phi: Phi, need_grad: bool = True):
    """Per dimension: sum_i m(a^i_d) over the N samples, (B, n), and m'(a^i_d), (N, B, n)
    (or None), with the actions clipped to +-ACTION_CLIP first."""
    means, derivs = phi.uniform_mean_and_deriv(np.clip(a, -ACTION_CLIP, ACTION_CLIP), need_grad)
    return means.sum(axis=0), derivs


# ---------------------------------------------------------------------------
# The regularizer and its exact gradient


def regularizer_value_and_grad(
    actions: np.ndarray,
    phi: str | Phi,
    per_dim: bool = True,
    n_uniform: int = 16,
    rng: np.random.Generator | None = None,
    need_grad: bool = True,
    dtype=np.float64,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Unbiased estimate of F = -d~_phi^2(q, u) per state and its gradient.

    actions: (N, B, n) samples in [-1, 1], N >= 2 per state.
    Returns values (B,) and grads (N, B, n) = dF^/d actions, in ``dtype``.
    ``per_dim=False`` gives the joint form -d_phi^2(q, u) instead, whose uniform
    term E_{a'~u} phi(||a - a'||^2) is estimated from ``n_uniform`` uniform draws
    per state taken from ``rng`` (required then). ``need_grad=False`` skips the
    gradient (returned as None), e.g. for the critic target. ``dtype`` is the precision
    of the computation: float64 by default; the agent passes its networks' float32,
    which is cheaper for the O(N^2) pair term.
    """
    a = _check_actions(actions, dtype)
    phi = get_phi(phi)
    n_samples, batch, n_dim = a.shape
    value, grad = pair_term(a, phi, per_dim, need_grad)
    if per_dim:
        mean_sums, derivs = uniform_term(a, phi, need_grad)
        value += (-2.0 / n_samples) * mean_sums.sum(axis=-1)
        if need_grad:
            grad += (-2.0 / n_samples) * derivs
        value += n_dim * phi.uniform_pair_mean()
    else:
        if rng is None:
            raise ValueError(
                "the joint regularizer (per_dim=False) estimates its uniform term by Monte Carlo: pass rng"
            )
        if n_uniform < 1:
            raise ValueError(f"n_uniform must be >= 1, got {n_uniform}")
        u = rng.uniform(-1.0, 1.0, size=(n_uniform, batch, n_dim))
        du = a[:, None] - u[None]  # (N, M, B, n)
        zu = np.einsum("nmbd,nmbd->nmb", du, du)
        value += (-2.0 / n_samples) * phi(zu).mean(axis=1).sum(axis=0)
        if need_grad:
            grad += (-4.0 / (n_samples * n_uniform)) * np.einsum("nmb,nmbd->nbd", phi.deriv(zu), du)
        value += joint_pair_constant(phi, n_dim)
    return value, grad


def internal_energy_value_and_grad(
    actions: np.ndarray, phi: str | Phi, per_dim: bool = True, need_grad: bool = True, dtype=np.float64
) -> tuple[np.ndarray, np.ndarray | None]:
    """The pair term alone, E_{a,a'~q} g(a, a') ("internal energy", paper Sec. 5.3).

    actions: (N, B, n). Returns values (B,), grads (N, B, n) (None if not need_grad).
    """
    return pair_term(_check_actions(actions, dtype), get_phi(phi), per_dim, need_grad)


def gmd_value_and_grad(actions: np.ndarray, per_dim: bool = True, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
    """Gini mean difference E|a - a'| (paper Sec. 3.5): sum_d |a_d - a'_d|, or ||a - a'|| jointly.

    actions: (N, B, n). Returns values (B,), grads (N, B, n); the subgradient at a tie is 0.
    """
    a = _check_actions(actions, dtype)
    n_samples = a.shape[0]
    diff = _pair_differences(a)
    scale = 2.0 / (n_samples * (n_samples - 1))
    if per_dim:
        value = scale * _sum_samples(np.abs(diff))
        dpair = np.sign(diff)
    else:
        norm = np.sqrt(np.einsum("pbd,pbd->pb", diff, diff))
        value = scale * norm.sum(axis=0)
        dpair = diff / np.where(norm > 0, norm, 1.0)[..., None]
    return value, _to_samples(dpair, n_samples, scale)


@cache
def joint_pair_constant(phi: Phi, n_dim: int) -> float:
    """E_{y,y'~u} phi(||y - y'||^2) on [-1, 1]^n: exact for n = 1, else a fixed-seed
    Monte Carlo over 2^21 pairs (standard error below 1e-3 of the value), computed once."""
    if n_dim == 1:
        return phi.uniform_pair_mean()
    rng = np.random.default_rng(20200612)
    total, count = 0.0, 0
    for _ in range(32):
        t = rng.uniform(-1, 1, size=(65536, n_dim)) - rng.uniform(-1, 1, size=(65536, n_dim))
        total += float(phi(np.einsum("kd,kd->k", t, t)).sum())
        count += t.shape[0]
    return total / count


# ---------------------------------------------------------------------------
# Exact distances between discrete distributions


def _as_points(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return x[:, None] if x.ndim == 1 else x


def _check_weights(w, k: int, label: str) -> np.ndarray:
    w = np.asarray(w, dtype=np.float64)
    if w.shape != (k,):
        raise ValueError(f"weights {label} must have shape ({k},), got {w.shape}")
    if np.any(w < 0) or not np.isclose(w.sum(), 1.0, atol=1e-8):
        raise ValueError(f"weights {label} must be non-negative and sum to 1")
    return w


def energy_distance2(x, wx, y, wy, phi: str | Phi, per_dim: bool = False) -> float:
    """Exact squared GED between sum_k wx_k delta(x_k) and sum_l wy_l delta(y_l).

    x: (K, n) or (K,), wx: (K,); y: (L, n) or (L,), wy: (L,).
    d^2 = 2 E_{x,y} phi - E_{x,x'} phi - E_{y,y'} phi over all pairs, i = j included
    (phi is taken at z + eps throughout, so d(p, p) = 0 exactly). ``per_dim=True``
    gives d~^2, the sum over dimensions of the squared GED of the marginals.
    """
    phi = get_phi(phi)
    x, y = _as_points(x), _as_points(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"points have {x.shape[1]} and {y.shape[1]} dimensions")
    wx, wy = _check_weights(wx, x.shape[0], "wx"), _check_weights(wy, y.shape[0], "wy")

    def cross(p, wp, q, wq):
        d = p[:, None, :] - q[None, :, :]
        z = d * d if per_dim else np.einsum("kld,kld->kl", d, d)[..., None]
        return float(np.einsum("k,kld,l->", wp, phi(z + EPS), wq))

    return 2.0 * cross(x, wx, y, wy) - cross(x, wx, x, wx) - cross(y, wy, y, wy)


# ---------------------------------------------------------------------------
# The automatic-alpha target


def target_value(phi: str | Phi, n: int, std: float = 0.09, reg: str = "ged") -> float:
    """T = F of the law of tanh(std Z), Z ~ N(0, I_n) (the authors' heuristic, docs/maths.md §2).

    Deterministic quadrature (no sampling); the per-dimension value times n.
    ``reg`` names the regularizer whose value is taken: ``ged`` (F = -d~^2(q, u)),
    ``internal`` (the pair term alone) or ``gmd`` (sum_d E|a_d - a'_d|; phi unused).
    """
    if not std > 0:
        raise ValueError(f"the target std must be > 0, got {std}")
    if reg not in ("ged", "internal", "gmd"):
        raise ValueError(f"target_value knows the regularizers ged, internal and gmd, not '{reg}'")
    return n * _target_value_1d(get_phi(phi), float(std), reg)


@cache
def joint_target_value(phi: str | Phi, n: int, std: float = 0.09, reg: str = "ged") -> float:
    """T of the joint forms, for the law of tanh(std Z), Z ~ N(0, I_n): ``ged`` -d_phi^2(q, u) =
    E phi(||a - a'||^2 + eps) - 2 E phi(||a - y||^2) + C_joint (y ~ u); ``internal`` its first term;
    ``gmd`` E ||a - a'|| (phi unused). A fixed-seed Monte Carlo over 2^20 draws (deterministic);
    for n = 1 each equals ``target_value``.
    """
    if not std > 0:
        raise ValueError(f"the target std must be > 0, got {std}")
    if reg not in ("ged", "internal", "gmd"):
        raise ValueError(f"joint_target_value knows the regularizers ged, internal and gmd, not '{reg}'")
    phi = get_phi(phi)
    rng = np.random.default_rng(20201206)
    pair = cross = 0.0
    chunks, size = 16, 65536
    for _ in range(chunks):
        a = np.tanh(std * rng.standard_normal((size, n)))
        b = np.tanh(std * rng.standard_normal((size, n)))
        y = rng.uniform(-1.0, 1.0, (size, n))
        z = np.einsum("kd,kd->k", a - b, a - b)
        pair += float((np.sqrt(z) if reg == "gmd" else phi(z + EPS)).sum())
        if reg == "ged":
            cross += float(phi(np.einsum("kd,kd->k", a - y, a - y)).sum())
    if reg != "ged":
        return pair / (chunks * size)
    return (pair - 2.0 * cross) / (chunks * size) + joint_pair_constant(phi, n)


@lru_cache(maxsize=1)
def _target_nodes():
    """Gauss-Hermite nodes for N(0, 1) and Gauss-Legendre nodes on [0, 1], computed once."""
    zs, wz = np.polynomial.hermite_e.hermegauss(120)
    tl, wl = np.polynomial.legendre.leggauss(400)
    return zs, wz / math.sqrt(2.0 * math.pi), 0.5 * (tl + 1.0), 0.5 * wl


@cache
def _target_value_1d(phi: Phi, std: float, reg: str = "ged") -> float:
    """One dimension: E phi((a - a')^2 + eps) - 2 E m(a) + C for a, a' iid tanh(std Z).

    With u = (z - z')/sqrt2, v = (z + z')/sqrt2 (independent standard normals),
    a - a' = sinh(sqrt2 std u) / (cosh(std z) cosh(std z')). The pair expectation
    is 2 int_0^inf N(u) E_v k(D^2) du; the substitution u = 10 t^4 smooths the
    singularity of phi at D = 0 for Gauss-Legendre in t, Gauss-Hermite in v.
    """
    zs, wz, t, wt = _target_nodes()
    u = 10.0 * t**4
    du_dt = 40.0 * t**3
    z1 = (zs[None, :] + u[:, None]) / math.sqrt(2.0)
    z2 = (zs[None, :] - u[:, None]) / math.sqrt(2.0)
    d = np.sinh(math.sqrt(2.0) * std * u)[:, None] / (np.cosh(std * z1) * np.cosh(std * z2))
    kernel = np.abs(d) if reg == "gmd" else phi(d * d + EPS)  # eps as in the estimator's pair term
    normal_u = np.exp(-0.5 * u * u) / math.sqrt(2.0 * math.pi)
    pair = 2.0 * float(np.sum(wt * du_dt * normal_u * (kernel @ wz)))
    if reg != "ged":
        return pair
    a = np.clip(np.tanh(std * zs), -ACTION_CLIP, ACTION_CLIP)
    uniform = float(phi.uniform_mean(a) @ wz)
    return pair - 2.0 * uniform + phi.uniform_pair_mean()
