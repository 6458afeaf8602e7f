"""Tests of aced_cli.ged: the phi family, the uniform terms, the estimator and its gradient,
the internal-energy and GMD baselines, and the automatic-alpha target.

References are independent of the code under test: phi written out here, the uniform
terms by Gauss-Legendre quadrature of their defining integrals, the estimator by
explicit loops, gradients by finite differences, expectations by Monte Carlo with
tolerances derived from the sample variance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import numerical_grad
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from aced_cli import ged

EPS = 1e-6  # the pair-term eps of docs/maths.md §1 (the authors' value)

# phi written out independently of the code, for every family
REF_PHI = {
    "power-0.25": lambda z: np.asarray(z, dtype=float) ** 0.25,
    "power-0.5": lambda z: np.sqrt(z),
    "log": lambda z: np.log(z),
    "log1p-2": lambda z: np.log(1.0 + 2.0 * np.asarray(z, dtype=float)),
    "frac-1": lambda z: np.asarray(z, dtype=float) / (np.asarray(z, dtype=float) + 1.0),
    "exp-0.5": lambda z: 1.0 - np.exp(-0.5 * np.asarray(z, dtype=float)),
}
PHIS = list(REF_PHI)

# ---------------------------------------------------------------------------
# Quadrature (numpy only)

_T, _W = np.polynomial.legendre.leggauss(200)
_T, _W = 0.5 * (_T + 1.0), 0.5 * _W  # Gauss-Legendre on [0, 1]
_TH, _WH = np.polynomial.legendre.leggauss(64)
_TH, _WH = 0.5 * (_TH + 1.0), 0.5 * _WH


def int0(g, L):
    """int_0^L g(s) ds for g smooth on (0, L] with an integrable singularity allowed at 0.

    s = L t^4 clusters the nodes at 0 (phi(s^2) ~ log s or s^(2K) there)."""
    if L <= 0.0:
        return 0.0
    return float(np.sum(_W * 4.0 * L * _T**3 * g(L * _T**4)))


def m_quad(ref_phi, x):
    """m(x) = E_{y~U[-1,1]} phi((x - y)^2) = 1/2 int_{-1}^{1} phi((x-y)^2) dy, split at y = x."""
    g = lambda s: ref_phi(s * s)  # noqa: E731
    return 0.5 * (int0(g, 1.0 + x) + int0(g, 1.0 - x))


def pair_const_quad(ref_phi):
    """C = E phi((y - y')^2): |y - y'| has density (2 - t)/2 on [0, 2]."""
    return int0(lambda t: ref_phi(t * t) * (2.0 - t) / 2.0, 2.0)


def pair_const_nested(ref_phi):
    """C = E_y m(y), the outer integral split at 0 with nodes clustered at the ends."""
    mq = np.vectorize(lambda y: m_quad(ref_phi, y))
    return 0.5 * (int0(lambda s: mq(-1.0 + s), 1.0) + int0(lambda s: mq(1.0 - s), 1.0))


def polar_box(f, w, h):
    """int_0^w int_0^h f(r, theta) ds dt in polar coordinates about the corner (0, 0)."""
    if w <= 0.0 or h <= 0.0:
        return 0.0
    split = math.atan2(h, w)
    total = 0.0
    for lo, hi, rmax in ((0.0, split, lambda th: w / np.cos(th)), (split, math.pi / 2, lambda th: h / np.sin(th))):
        th = lo + (hi - lo) * _TH
        R = rmax(th)[:, None]
        r = R * _T[None, :] ** 4
        total += float(
            np.sum((hi - lo) * _WH[:, None] * _W[None, :] * f(r, th[:, None]) * r * 4.0 * R * _T[None, :] ** 3)
        )
    return total


def uniform_term_2d(ref_phi, x):
    """E_{y~U([-1,1]^2)} phi(||x - y||^2): four rectangles with a corner at x."""
    return 0.25 * sum(
        polar_box(lambda r, th: ref_phi(r * r), w, h) for w in (1 + x[0], 1 - x[0]) for h in (1 + x[1], 1 - x[1])
    )


def pair_const_2d(ref_phi, power=1):
    """E phi(||y - y'||^2)^power on [-1,1]^2: y - y' has density prod_d (2 - |t_d|)/4."""
    return 4.0 * polar_box(
        lambda r, th: ref_phi(r * r) ** power * (2 - r * np.cos(th)) * (2 - r * np.sin(th)) / 16.0, 2.0, 2.0
    )


def exact_F_per_dim(ref_phi, marginals):
    """-d~^2(q, u) of a product of discrete marginals [(atoms, weights), ...], pair term at z + eps."""
    total = 0.0
    for atoms, w in marginals:
        atoms, w = np.asarray(atoms, float), np.asarray(w, float)
        pair = sum(
            w[k] * w[j] * float(ref_phi((atoms[k] - atoms[j]) ** 2 + EPS)) for k in range(len(w)) for j in range(len(w))
        )
        uni = sum(w[k] * m_quad(ref_phi, atoms[k]) for k in range(len(w)))
        total += pair - 2.0 * uni + pair_const_quad(ref_phi)
    return total


def sample_per_dim(rng, marginals, N, B):
    out = np.empty((N, B, len(marginals)))
    for d, (atoms, w) in enumerate(marginals):
        out[..., d] = np.asarray(atoms)[rng.choice(len(w), size=(N, B), p=w)]
    return out


def mean_and_se(values):
    values = np.asarray(values)
    return float(values.mean()), float(values.std(ddof=1) / math.sqrt(values.size))


# ---------------------------------------------------------------------------
# The phi family


@pytest.mark.parametrize("name", PHIS)
def test_get_phi_parses_every_family(name):
    phi = ged.get_phi(name)
    assert isinstance(phi, ged.Phi)
    assert phi.name == name
    assert repr(phi) == f"Phi('{name}')"
    z = np.array([0.0, 1e-6, 0.01, 0.3, 1.0, 2.5, 4.0, 12.0])
    with np.errstate(divide="ignore"):
        np.testing.assert_allclose(phi(z), REF_PHI[name](z), rtol=1e-13, atol=1e-15)
    assert ged.get_phi(phi) is phi
    assert ged.get_phi(f"  {name.upper()} ") == phi


def test_phi_values_by_hand():
    assert ged.get_phi("power-0.25")(16.0) == pytest.approx(2.0, rel=1e-15)
    assert ged.get_phi("power-0.5")(9.0) == pytest.approx(3.0, rel=1e-15)
    assert ged.get_phi("log")(math.e) == pytest.approx(1.0, rel=1e-15)
    assert ged.get_phi("log1p-2")(1.0) == pytest.approx(math.log(3.0), rel=1e-15)
    assert ged.get_phi("frac-1")(1.0) == pytest.approx(0.5, rel=1e-15)
    assert ged.get_phi("exp-0.5")(2.0) == pytest.approx(1.0 - math.exp(-1.0), rel=1e-15)


@pytest.mark.parametrize(
    "bad", ["foo", "power", "power-1.5", "power-1", "power-0", "exp--1", "log1p-0", "frac-0", "log-2", ""]
)
def test_get_phi_rejects_unknown_names_listing_valid_forms(bad):
    with pytest.raises(ValueError) as err:
        ged.get_phi(bad)
    msg = str(err.value)
    for form in ("power-K", "log", "log1p-K", "frac-K", "exp-K"):
        assert form in msg, (bad, msg)


@pytest.mark.parametrize("name", PHIS)
def test_phi_deriv_matches_finite_differences(name):
    phi = ged.get_phi(name)
    z = np.array([0.01, 0.05, 0.2, 0.7, 1.0, 2.0, 3.9, 8.0])
    fd = numerical_grad(lambda v: np.sum(phi(v)), z, h=1e-7)
    np.testing.assert_allclose(phi.deriv(z), fd, rtol=1e-6, atol=1e-8)


def test_erf_matches_math_erf():
    x = np.concatenate([np.linspace(-7.0, 7.0, 2801), [0.0, 5.99, 6.0, 6.01, -6.0, 25.0, -40.0]])
    ref = np.array([math.erf(v) for v in x])
    np.testing.assert_allclose(ged.erf(x), ref, rtol=0, atol=1e-14)
    tiny = np.array([1e-12, -3e-9, 1e-5, -2e-4, 1e-3])
    np.testing.assert_allclose(ged.erf(tiny), [math.erf(v) for v in tiny], rtol=1e-13, atol=0)
    grid = x[:20].reshape(4, 5)
    assert ged.erf(grid).shape == (4, 5)
    assert float(ged.erf(0.5)) == pytest.approx(math.erf(0.5), rel=1e-14)


# ---------------------------------------------------------------------------
# Uniform terms against quadrature

X_POINTS = [-1.0, -0.999999, -0.98, -0.6, 0.0, 0.25, 0.7, 0.98, 1.0]


@pytest.mark.parametrize("name", PHIS)
def test_uniform_mean_matches_quadrature(name):
    phi = ged.get_phi(name)
    ref = np.array([m_quad(REF_PHI[name], x) for x in X_POINTS])
    got = phi.uniform_mean(np.array(X_POINTS))
    assert got.shape == (len(X_POINTS),)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(got))  # also at the ends, where log is singular


def test_uniform_mean_by_hand():
    # power-K: ((1+x)^(2K+1) + (1-x)^(2K+1)) / (2(2K+1)); log: (1+x)log(1+x) + (1-x)log(1-x) - 2
    p = ged.get_phi("power-0.25")
    assert float(p.uniform_mean(0.0)) == pytest.approx(1.0 / 1.5, rel=1e-14)
    assert float(p.uniform_mean(1.0)) == pytest.approx(2.0**1.5 / 3.0, rel=1e-14)
    lg = ged.get_phi("log")
    assert float(lg.uniform_mean(0.0)) == pytest.approx(-2.0, rel=1e-14)
    assert float(lg.uniform_mean(-1.0)) == pytest.approx(2 * math.log(2) - 2, rel=1e-14)
    assert float(lg.uniform_mean(0.5)) == pytest.approx(1.5 * math.log(1.5) + 0.5 * math.log(0.5) - 2, rel=1e-14)


@pytest.mark.parametrize("name", PHIS)
def test_uniform_mean_deriv_matches_derivative_of_quadrature(name):
    phi = ged.get_phi(name)
    h = 1e-5
    for x in (-0.98, -0.5, 0.0, 0.3, 0.97):
        fd = (m_quad(REF_PHI[name], x + h) - m_quad(REF_PHI[name], x - h)) / (2 * h)
        assert float(phi.uniform_mean_deriv(x)) == pytest.approx(fd, rel=1e-6, abs=1e-7), x


@pytest.mark.parametrize("name", PHIS)
def test_uniform_mean_and_deriv_at_once_match_quadrature_in_both_precisions(name):
    """The closed forms of the hot path (power, log) against quadrature and its central differences."""
    phi, h = ged.get_phi(name), 1e-5
    x = np.array([-0.999999, -0.98, -0.5, 0.0, 0.3, 0.97, 0.999999])
    ref = np.array([m_quad(REF_PHI[name], v) for v in x])
    ref_d = np.array([(m_quad(REF_PHI[name], v + h) - m_quad(REF_PHI[name], v - h)) / (2 * h) for v in x[1:-1]])
    mean, deriv = phi.uniform_mean_and_deriv(x)
    np.testing.assert_allclose(mean, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(deriv[1:-1], ref_d, rtol=1e-6, atol=1e-7)
    mean32, deriv32 = phi.uniform_mean_and_deriv(x.astype(np.float32))
    assert mean32.dtype == np.float32 or name not in ("power-0.25", "log")
    np.testing.assert_allclose(mean32, ref, rtol=2e-5, atol=2e-5)
    np.testing.assert_allclose(deriv32[1:-1], ref_d, rtol=2e-5, atol=2e-5)
    assert phi.uniform_mean_and_deriv(x, need_deriv=False)[1] is None


@pytest.mark.parametrize("name", PHIS)
def test_uniform_pair_mean_matches_quadrature(name):
    c = ged.get_phi(name).uniform_pair_mean()
    assert isinstance(c, float)
    assert c == pytest.approx(pair_const_quad(REF_PHI[name]), rel=1e-12, abs=1e-12)
    assert c == pytest.approx(pair_const_nested(REF_PHI[name]), rel=1e-11, abs=1e-11)


def test_uniform_pair_mean_hand_constants():
    assert ged.get_phi("power-0.25").uniform_pair_mean() == pytest.approx(0.754247, abs=1e-6)
    assert ged.get_phi("power-0.5").uniform_pair_mean() == pytest.approx(2.0 / 3.0, abs=1e-12)
    assert ged.get_phi("log").uniform_pair_mean() == pytest.approx(2 * math.log(2) - 3, abs=1e-12)
    assert ged.get_phi("log").uniform_pair_mean() == pytest.approx(-1.613706, abs=1e-6)
    for k in (0.1, 0.25, 0.5, 0.9):  # power-K: 2^(2K+1) / ((2K+1)(2K+2))
        expected = 2 ** (2 * k + 1) / ((2 * k + 1) * (2 * k + 2))
        assert ged.get_phi(f"power-{k}").uniform_pair_mean() == pytest.approx(expected, rel=1e-13)


# ---------------------------------------------------------------------------
# The estimator: gradient, shapes, errors


@st.composite
def estimator_case(draw):
    N, B, n = draw(st.integers(2, 5)), draw(st.integers(1, 3)), draw(st.integers(1, 3))
    a = draw(hnp.arrays(np.float64, (N, B, n), elements=st.floats(-0.98, 0.98, allow_nan=False, width=64)))
    weights = draw(hnp.arrays(np.float64, (B,), elements=st.floats(0.5, 2.0, width=64)))
    return a, weights


def check_fd(f, a, grad):
    # Richardson-extrapolated central differences, error O(h^4): the joint form's Monte Carlo
    # uniform draws can land within 1e-3 of a sample, where log's third derivative is ~1e10
    # and plain central differences at h = 1e-6 are off by a few parts in 1e6.
    fd = (4.0 * numerical_grad(f, a, h=1e-6) - numerical_grad(f, a, h=2e-6)) / 3.0
    scale = 1.0 + np.abs(fd).max()
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-7 * scale)


@pytest.mark.parametrize("name", PHIS)
@given(case=estimator_case())
def test_regularizer_gradient_per_dim_matches_finite_differences(name, case):
    a, w = case
    values, grads = ged.regularizer_value_and_grad(a, name, per_dim=True)
    assert values.shape == (a.shape[1],) and grads.shape == a.shape
    assert values.dtype == np.float64 and grads.dtype == np.float64
    # A weighted sum over states also checks that state b's value depends on state b's samples only.
    f = lambda v: float(ged.regularizer_value_and_grad(v, name, per_dim=True)[0] @ w)  # noqa: E731
    check_fd(f, a, grads * w[None, :, None])


@pytest.mark.parametrize("name", PHIS)
@given(case=estimator_case(), seed=st.integers(0, 2**31 - 1))
def test_regularizer_gradient_joint_matches_finite_differences(name, case, seed):
    a, w = case

    def run(v):  # a fresh generator with the same seed: identical uniform draws on every call
        return ged.regularizer_value_and_grad(v, name, per_dim=False, n_uniform=8, rng=np.random.default_rng(seed))

    values, grads = run(a)
    assert values.shape == (a.shape[1],) and grads.shape == a.shape
    check_fd(lambda v: float(run(v)[0] @ w), a, grads * w[None, :, None])


def test_regularizer_shapes_and_dtype():
    a = np.random.default_rng(0).uniform(-1, 1, size=(4, 7, 3)).astype(np.float32)
    v, g = ged.regularizer_value_and_grad(a, "power-0.25")
    assert v.shape == (7,) and g.shape == (4, 7, 3)
    assert v.dtype == np.float64 and g.dtype == np.float64
    v2, g2 = ged.regularizer_value_and_grad(a, "log", per_dim=False, n_uniform=5, rng=np.random.default_rng(1))
    assert v2.shape == (7,) and g2.shape == (4, 7, 3)
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(g2))


def test_regularizer_errors():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="N >= 2"):
        ged.regularizer_value_and_grad(np.zeros((1, 3, 2)), "power-0.25")
    for shape in [(4, 2), (4,), (2, 3, 2, 1)]:
        with pytest.raises(ValueError, match=r"\(N, B, n\)"):
            ged.regularizer_value_and_grad(np.zeros(shape), "power-0.25")
    with pytest.raises(ValueError, match="rng"):
        ged.regularizer_value_and_grad(np.zeros((2, 3, 2)), "power-0.25", per_dim=False)
    with pytest.raises(ValueError):
        ged.regularizer_value_and_grad(np.zeros((2, 3, 2)), "power-0.25", per_dim=False, n_uniform=0, rng=rng)
    with pytest.raises(ValueError):
        ged.regularizer_value_and_grad(np.zeros((2, 3, 2)), "power-2")
    with pytest.raises(ValueError, match="N >= 2"):
        ged.internal_energy_value_and_grad(np.zeros((1, 3, 2)), "log")
    with pytest.raises(ValueError, match="N >= 2"):
        ged.gmd_value_and_grad(np.zeros((1, 3, 2)))
    with pytest.raises(ValueError, match=r"\(N, B, n\)"):
        ged.gmd_value_and_grad(np.zeros((3, 2)))


# ---------------------------------------------------------------------------
# The estimator's value against explicit loops

FIXED_ACTIONS = np.array(
    [
        [[0.1, -0.5], [0.9, 0.0]],
        [[-0.3, -0.5], [0.95, 0.2]],
        [[0.7, 0.4], [-0.98, 0.2]],
    ]
)  # (N=3, B=2, n=2), with ties within a dimension


@pytest.mark.parametrize("name", PHIS)
def test_regularizer_value_matches_brute_force_loops(name):
    a = FIXED_ACTIONS
    N, B, n = a.shape
    phi = REF_PHI[name]
    C = pair_const_quad(phi)
    expected = np.zeros(B)
    for b in range(B):
        for d in range(n):
            pair = 0.0
            for i in range(N):
                for j in range(N):
                    if i != j:
                        pair += float(phi((a[i, b, d] - a[j, b, d]) ** 2 + EPS))
            f = sum(-2.0 * m_quad(phi, a[i, b, d]) for i in range(N))
            expected[b] += pair / (N * (N - 1)) + f / N + C
    values, _ = ged.regularizer_value_and_grad(a, name, per_dim=True)
    np.testing.assert_allclose(values, expected, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("name", ["power-0.25", "log", "exp-0.5"])
def test_regularizer_joint_value_matches_quadrature_with_many_uniform_draws(name):
    a = FIXED_ACTIONS
    N, B, n = a.shape
    phi = REF_PHI[name]
    M = 100_000
    values, _ = ged.regularizer_value_and_grad(a, name, per_dim=False, n_uniform=M, rng=np.random.default_rng(3))
    # standard error of the uniform term, estimated from independent draws of the same law
    u = np.random.default_rng(4).uniform(-1, 1, size=(M, n))
    se_const = math.sqrt((pair_const_2d(phi, 2) - pair_const_2d(phi) ** 2) / 2**21)  # joint_pair_constant's MC
    for b in range(B):
        pair = sum(float(phi(np.sum((a[i, b] - a[j, b]) ** 2) + EPS)) for i in range(N) for j in range(N) if i != j) / (
            N * (N - 1)
        )
        uniform = -2.0 / N * sum(uniform_term_2d(phi, a[i, b]) for i in range(N))
        exact = pair + uniform + pair_const_2d(phi)
        per_draw = -2.0 / N * sum(phi(np.sum((a[i, b] - u) ** 2, axis=1)) for i in range(N))
        se = per_draw.std() / math.sqrt(M)
        assert abs(values[b] - exact) < 5 * se + 5 * se_const, (b, values[b], exact, se)


@pytest.mark.parametrize("name", ["power-0.25", "log", "frac-1"])
def test_joint_pair_constant_matches_quadrature(name):
    phi = ged.get_phi(name)
    assert ged.joint_pair_constant(phi, 1) == pytest.approx(pair_const_quad(REF_PHI[name]), rel=1e-12, abs=1e-12)
    c2 = pair_const_2d(REF_PHI[name])
    se = math.sqrt((pair_const_2d(REF_PHI[name], 2) - c2**2) / 2**21)
    assert abs(ged.joint_pair_constant(phi, 2) - c2) < 5 * se


def test_regularizer_at_a_point_mass_matches_design_numbers():
    # All samples equal: F^ = phi(eps) - 2 m(a) + C per dimension (docs/maths.md §2: -0.5475, -11.43 at 0).
    a = np.zeros((3, 1, 2))
    v_pow, g_pow = ged.regularizer_value_and_grad(a, "power-0.25")
    by_hand = EPS**0.25 - 2.0 / 1.5 + 2**1.5 / (1.5 * 2.5)
    assert v_pow[0] == pytest.approx(2 * by_hand, rel=1e-12)
    assert by_hand == pytest.approx(-0.5475, abs=1e-4)
    v_log, _ = ged.regularizer_value_and_grad(a, "log")
    by_hand = math.log(EPS) + 4.0 + 2 * math.log(2) - 3
    assert v_log[0] == pytest.approx(2 * by_hand, rel=1e-12)
    assert by_hand == pytest.approx(-11.43, abs=5e-3)
    np.testing.assert_allclose(g_pow, 0.0, atol=1e-12)  # symmetric: m'(0) = 0 and no pair pull


# ---------------------------------------------------------------------------
# Unbiasedness

MARGINALS = [([-0.6, 0.1, 0.75], [0.2, 0.5, 0.3]), ([-0.9, 0.3], [0.35, 0.65])]


@pytest.mark.parametrize(
    "name,N,n",
    [("power-0.25", 2, 1), ("power-0.25", 5, 2), ("log", 2, 2), ("log", 5, 1), ("frac-1", 2, 2), ("exp-0.5", 5, 2)],
)
def test_estimator_is_unbiased_per_dim(name, N, n):
    marginals = MARGINALS[:n]
    rng = np.random.default_rng(100 + N + 10 * n)
    a = sample_per_dim(rng, marginals, N, 20000)
    values, _ = ged.regularizer_value_and_grad(a, name, per_dim=True)
    mean, se = mean_and_se(values)
    exact = exact_F_per_dim(REF_PHI[name], marginals)
    assert abs(mean - exact) < 4.5 * se, (mean, exact, se)
    assert exact < 0


JOINT_ATOMS = np.array([[-0.5, 0.2], [0.6, 0.6], [0.1, -0.8]])
JOINT_W = np.array([0.3, 0.45, 0.25])


@pytest.mark.parametrize("name,N", [("power-0.25", 2), ("power-0.25", 5), ("log", 2), ("log", 5)])
def test_estimator_is_unbiased_joint_2d(name, N):
    phi = REF_PHI[name]
    K = len(JOINT_W)
    pair = sum(
        JOINT_W[k] * JOINT_W[j] * float(phi(np.sum((JOINT_ATOMS[k] - JOINT_ATOMS[j]) ** 2) + EPS))
        for k in range(K)
        for j in range(K)
    )
    uniform = sum(JOINT_W[k] * uniform_term_2d(phi, JOINT_ATOMS[k]) for k in range(K))
    exact = pair - 2.0 * uniform + pair_const_2d(phi)
    rng = np.random.default_rng(200 + N)
    B = 20000
    a = JOINT_ATOMS[rng.choice(K, size=(N, B), p=JOINT_W)]  # (N, B, 2), a non-product law
    values, _ = ged.regularizer_value_and_grad(a, name, per_dim=False, n_uniform=16, rng=rng)
    mean, se = mean_and_se(values)
    se_const = math.sqrt((pair_const_2d(phi, 2) - pair_const_2d(phi) ** 2) / 2**21)
    assert abs(mean - exact) < 4.5 * se + 5 * se_const, (mean, exact, se)
    assert exact < 0


# ---------------------------------------------------------------------------
# Internal energy and GMD


@pytest.mark.parametrize("per_dim", [True, False])
@pytest.mark.parametrize("name", ["power-0.25", "log", "exp-0.5"])
def test_internal_energy_value_matches_brute_force(name, per_dim):
    a = FIXED_ACTIONS
    N, B, n = a.shape
    phi = REF_PHI[name]
    expected = np.zeros(B)
    for b in range(B):
        for i in range(N):
            for j in range(N):
                if i == j:
                    continue
                if per_dim:
                    expected[b] += sum(float(phi((a[i, b, d] - a[j, b, d]) ** 2 + EPS)) for d in range(n))
                else:
                    expected[b] += float(phi(np.sum((a[i, b] - a[j, b]) ** 2) + EPS))
    expected /= N * (N - 1)
    values, grads = ged.internal_energy_value_and_grad(a, name, per_dim=per_dim)
    assert grads.shape == a.shape
    np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("per_dim", [True, False])
@given(case=estimator_case(), name=st.sampled_from(PHIS))
def test_internal_energy_gradient_matches_finite_differences(case, name, per_dim):
    a, w = case
    values, grads = ged.internal_energy_value_and_grad(a, name, per_dim=per_dim)
    assert values.shape == (a.shape[1],)
    f = lambda v: float(ged.internal_energy_value_and_grad(v, name, per_dim=per_dim)[0] @ w)  # noqa: E731
    check_fd(f, a, grads * w[None, :, None])


@pytest.mark.parametrize("per_dim", [True, False])
def test_gmd_value_matches_brute_force(per_dim):
    a = FIXED_ACTIONS
    N, B, n = a.shape
    expected = np.zeros(B)
    for b in range(B):
        for i in range(N):
            for j in range(N):
                if i != j:
                    if per_dim:
                        expected[b] += sum(abs(a[i, b, d] - a[j, b, d]) for d in range(n))
                    else:
                        expected[b] += math.sqrt(sum((a[i, b, d] - a[j, b, d]) ** 2 for d in range(n)))
    expected /= N * (N - 1)
    values, _ = ged.gmd_value_and_grad(a, per_dim=per_dim)
    np.testing.assert_allclose(values, expected, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("per_dim", [True, False])
@given(seed=st.integers(0, 2**31 - 1), N=st.integers(2, 5), B=st.integers(1, 3), n=st.integers(1, 3))
def test_gmd_gradient_matches_finite_differences(per_dim, seed, N, B, n):
    a = np.random.default_rng(seed).uniform(-0.98, 0.98, size=(N, B, n))
    diffs = a[:, None] - a[None, :]  # (N, N, B, n)
    off = ~np.eye(N, dtype=bool)
    gaps = np.abs(diffs)[off] if per_dim else np.sqrt((diffs**2).sum(-1))[off]
    assume(gaps.min() > 1e-3)  # |.| is differentiable only away from ties
    w = np.random.default_rng(seed + 1).uniform(0.5, 2.0, size=B)
    _, grads = ged.gmd_value_and_grad(a, per_dim=per_dim)
    f = lambda v: float(ged.gmd_value_and_grad(v, per_dim=per_dim)[0] @ w)  # noqa: E731
    np.testing.assert_allclose(grads * w[None, :, None], numerical_grad(f, a, h=1e-7), rtol=1e-6, atol=1e-8)


def test_gmd_tie_has_zero_subgradient():
    a = np.array([[[0.3]], [[0.3]], [[-0.2]]])  # samples 0 and 1 tie
    v, g = ged.gmd_value_and_grad(a)
    # 1/(N(N-1)) sum_{i!=j} |a_i - a_j| = (0 + 0.5 + 0.5) * 2 / 6
    assert v[0] == pytest.approx(1.0 / 3.0, rel=1e-14)
    np.testing.assert_allclose(g[:, 0, 0], [1.0 / 3.0, 1.0 / 3.0, -2.0 / 3.0], rtol=1e-14)
    v2, g2 = ged.gmd_value_and_grad(np.zeros((2, 1, 2)), per_dim=False)
    assert v2[0] == 0.0 and np.all(g2 == 0.0) and np.all(np.isfinite(g2))


# ---------------------------------------------------------------------------
# The automatic-alpha target


@pytest.mark.parametrize("name", ["power-0.25", "log", "frac-1"])
def test_target_value_matches_monte_carlo(name):
    rng = np.random.default_rng(7)
    a = np.tanh(0.09 * rng.standard_normal((2, 2_000_000, 1)))
    values, _ = ged.regularizer_value_and_grad(a, name)
    mean, se = mean_and_se(values)
    assert abs(ged.target_value(name, 1) - mean) < 4 * se, (ged.target_value(name, 1), mean, se)


@pytest.mark.parametrize("reg", ["internal", "gmd"])
def test_target_value_of_the_baselines_matches_monte_carlo(reg):
    rng = np.random.default_rng(8)
    a = np.tanh(0.09 * rng.standard_normal((2, 1_000_000, 1)))
    if reg == "internal":
        values, _ = ged.internal_energy_value_and_grad(a, "power-0.25")
    else:
        values = np.abs(a[0, :, 0] - a[1, :, 0])  # E|a - a'| written out
    mean, se = mean_and_se(values)
    t = ged.target_value("power-0.25", 1, reg=reg)
    assert abs(t - mean) < 4 * se, (t, mean, se)
    assert ged.target_value("log", 3, reg=reg) == pytest.approx(3 * ged.target_value("log", 1, reg=reg), rel=1e-13)
    if reg == "gmd":  # phi is unused by GMD
        assert ged.target_value("log", 1, reg="gmd") == pytest.approx(t, rel=1e-13)


def test_target_value_rejects_unknown_regularizer():
    with pytest.raises(ValueError):
        ged.target_value("power-0.25", 1, reg="entropy")


def test_target_value_reference_numbers():
    # 2e7-sample Monte Carlo figures: -0.29051 +- 0.00003 (power-0.25), -3.0142 +- 0.0006 (log); 5 SE allowed
    assert ged.target_value("power-0.25", 1) == pytest.approx(-0.29051, abs=1.5e-4)
    assert ged.target_value("log", 1) == pytest.approx(-3.0142, abs=3e-3)
    assert ged.target_value("power-0.5", 1) == pytest.approx(-0.2404, abs=5e-4)  # design card, 2e6 samples
    assert ged.target_value("power-0.25", 1, std=0.09) == ged.target_value("power-0.25", 1)


@pytest.mark.parametrize("name", ["power-0.25", "log", "exp-0.5"])
def test_target_value_scales_linearly_with_n(name):
    t1 = ged.target_value(name, 1)
    for n in (2, 3, 6, 17):
        assert ged.target_value(name, n) == pytest.approx(n * t1, rel=1e-13)


@pytest.mark.parametrize("std", [0.0, -0.09, float("nan")])
def test_target_value_rejects_non_positive_std(std):
    with pytest.raises(ValueError):
        ged.target_value("power-0.25", 2, std=std)


@pytest.mark.parametrize("name", ["power-0.25", "log", "frac-1"])
def test_target_value_grows_towards_zero_with_std(name):
    stds = [0.01, 0.05, 0.09, 0.2, 0.5, 0.9]  # (beyond std ~ 1, tanh piles mass at +-1 and F falls again)
    t = [ged.target_value(name, 1, std=s) for s in stds]
    assert all(x < 0 for x in t)
    assert all(lo < hi for lo, hi in zip(t[:-1], t[1:])), t


# ---------------------------------------------------------------------------
# The sign and shape of F


def _laws(rng, N, B):
    return {
        "dirac": np.full((N, B, 1), 0.3),
        "two-point": rng.choice([-0.5, 0.5], size=(N, B, 1)),
        "narrow-uniform": rng.uniform(-0.5, 0.5, size=(N, B, 1)),
        "tanh-gauss": np.tanh(0.3 * rng.standard_normal((N, B, 1))),
        "edges": rng.choice([-1.0, 1.0], size=(N, B, 1)),
        "beta": 2 * rng.beta(0.7, 0.7, size=(N, B, 1)) - 1,
    }


@pytest.mark.parametrize("name", ["power-0.25", "log", "frac-1"])
def test_F_is_non_positive_up_to_noise(name):
    rng = np.random.default_rng(11)
    for label, a in _laws(rng, 2, 20000).items():
        mean, se = mean_and_se(ged.regularizer_value_and_grad(a, name)[0])
        assert mean < 4 * se, (label, mean, se)


@pytest.mark.parametrize("name", PHIS)
@pytest.mark.parametrize("N", [2, 5])
def test_F_of_uniform_is_zero(name, N):
    rng = np.random.default_rng(12 + N)
    a = rng.uniform(-1, 1, size=(N, 20000, 2))
    mean, se = mean_and_se(ged.regularizer_value_and_grad(a, name)[0])
    assert abs(mean) < 4 * se, (mean, se)


@pytest.mark.parametrize("name", ["power-0.25", "log"])
def test_F_increases_as_tanh_gaussian_spreads(name):
    rng = np.random.default_rng(13)
    z = rng.standard_normal((2, 40000, 1))
    means, ses = [], []
    for sigma in (0.05, 0.2, 0.5, 1.0):
        m, s = mean_and_se(ged.regularizer_value_and_grad(np.tanh(sigma * z), name)[0])
        assert abs(m - ged.target_value(name, 1, std=sigma)) < 4.5 * s  # the target at other stds too
        means.append(m)
        ses.append(s)
    for k in range(3):
        assert means[k] < means[k + 1], means


@pytest.mark.parametrize("name", ["power-0.25", "log", "frac-1"])
def test_float32_computation_agrees_with_float64(name):
    """The agent computes the regularizer in float32: same values and gradients to float32 precision."""
    a = np.tanh(np.random.default_rng(3).normal(scale=0.6, size=(32, 64, 3)))
    a[1] = a[0]  # exact ties, as a Dirac mixture produces
    v64, g64 = ged.regularizer_value_and_grad(a, name)
    v32, g32 = ged.regularizer_value_and_grad(a.astype(np.float32), name, dtype=np.float32)
    assert v32.dtype == np.float32 and g32.dtype == np.float32
    np.testing.assert_allclose(v32, v64, rtol=2e-5, atol=2e-5)
    np.testing.assert_allclose(g32, g64, rtol=1e-3, atol=1e-3 * np.abs(g64).max())
    vi32, gi32 = ged.internal_energy_value_and_grad(a, name, dtype=np.float32)
    np.testing.assert_allclose(vi32, ged.internal_energy_value_and_grad(a, name)[0], rtol=2e-5)
    vg32, gg32 = ged.gmd_value_and_grad(a, dtype=np.float32)
    np.testing.assert_allclose(vg32, ged.gmd_value_and_grad(a)[0], rtol=2e-5)


def policy_spread_example():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "policy_spread.py"
    spec = importlib.util.spec_from_file_location("policy_spread", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    return example


@pytest.mark.long
def test_the_policy_spread_example_finds_the_std_at_which_f_reaches_the_target():
    """examples/policy_spread.py: at the centre, the target law itself (tanh(0.09 Z): std 0.0898);
    towards the bounds a narrow law's F falls, so reaching T takes a wider one."""
    example = policy_spread_example()
    target = ged.target_value("power-0.25", 1, 0.09)
    rng = np.random.default_rng(0)
    at_centre = example.std_reaching(target, "power-0.25", 0.0, rng)
    assert at_centre == pytest.approx(np.tanh(0.09 * rng.standard_normal(200_000)).std(), rel=0.05)
    widths = [example.std_reaching(target, "power-0.25", c, rng) for c in (0.3, 0.6, 0.9)]
    assert at_centre < widths[0] < widths[1] < widths[2] and widths[2] > 5 * at_centre


def test_the_policy_spread_example_reads_a_run_folder_and_bins_every_state_and_dimension(tmp_path, capsys):
    """The example end to end on a real run folder: its step and alpha are the checkpoint's, and the bins
    of |median action| share out all (state, dimension) pairs (those of a bin under 10 are not shown)."""
    import re

    import aced_cli
    from aced_cli.training import checkpoint

    run = tmp_path / "run"
    aced_cli.train(
        env="Pendulum-v1", steps=400, learning_starts=200, eval_every=0, hidden=(16, 16), out=run, quiet=True
    )
    policy_spread_example().main([str(run)])
    out = capsys.readouterr().out
    agent, meta = checkpoint.load_algorithm_checkpoint(run / "checkpoint.npz")
    assert out.startswith(f"{run}: step 400, dm ged, alpha {agent.alpha:.2f}, action std per state and dimension")
    shares = [int(share) for share in re.findall(r"\):\s+(\d+)% of them", out)]
    # the 500 buffer states of Pendulum's one dimension: each share rounded, each bin left out under 2%
    assert shares and 100 - 2 * (5 - len(shares)) - len(shares) / 2 <= sum(shares) <= 100 + len(shares) / 2
    assert all(float(std) > 0 for std in re.findall(r"F reaches T there at std ([0-9.]+)", out))
