"""Metric axioms of the generalized energy distance (paper Theorem 2, Table 1) via
ged.energy_distance2 on hypothesis-drawn discrete distributions in [-1, 1]^n.

d_phi (per_dim=False) is a metric on all distributions for every Table-1 phi (and log,
which with the pair eps is log1p-(1/eps) up to a constant); d~_phi (per_dim=True) is a
metric on product distributions and only sees the marginals.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from aced_cli import ged

EPS = 1e-6

# ---------------------------------------------------------------------------
# Strategies


def _fmt(family):
    return lambda k: f"{family}-{k:.4f}"


TABLE1_PHIS = st.one_of(
    st.floats(0.05, 0.95).map(_fmt("power")),
    st.floats(0.1, 10.0).map(_fmt("log1p")),
    st.floats(0.1, 10.0).map(_fmt("frac")),
    st.floats(0.1, 10.0).map(_fmt("exp")),
    st.just("log"),
)

coord = st.floats(-1.0, 1.0, allow_nan=False, width=64)
weight = st.floats(0.1, 1.0, allow_nan=False, width=64)


@st.composite
def discrete(draw, n, max_atoms=5):
    """(points (K, n), weights (K,)) with K in 1..max_atoms, positive weights summing to 1."""
    k = draw(st.integers(1, max_atoms))
    x = draw(hnp.arrays(np.float64, (k, n), elements=coord))
    w = draw(hnp.arrays(np.float64, (k,), elements=weight))
    return x, w / w.sum()


@st.composite
def marginals(draw, n, max_atoms=4):
    """n one-dimensional discrete laws [(atoms (K,), weights (K,)), ...]."""
    out = []
    for _ in range(n):
        x, w = draw(discrete(1, max_atoms))
        out.append((x[:, 0], w))
    return out


def product(margs):
    """The product law of 1-D marginals: the full grid of atoms with product weights."""
    atoms = np.array(list(itertools.product(*[m[0] for m in margs])), dtype=np.float64)
    w = np.array([math.prod(ws) for ws in itertools.product(*[m[1] for m in margs])])
    return atoms, w / w.sum()


@st.composite
def shifted(draw, law):
    """The same law with one atom moved by delta in [0.05, 0.5] along one axis: always a different law."""
    x, w = law
    x = x.copy()
    j = draw(st.integers(0, x.shape[0] - 1))
    c = draw(st.integers(0, x.shape[1] - 1))
    delta = draw(st.floats(0.05, 0.5))
    x[j, c] = x[j, c] + delta if x[j, c] + delta <= 1.0 else x[j, c] - delta
    return x, w


def d2(p, q, phi, per_dim):
    return ged.energy_distance2(p[0], p[1], q[0], q[1], phi, per_dim=per_dim)


def dist(p, q, phi, per_dim):
    return math.sqrt(max(d2(p, q, phi, per_dim), 0.0))


# ---------------------------------------------------------------------------
# The value itself, against explicit loops


REF_PHI = {
    "power-0.25": lambda z: z**0.25,
    "log": math.log,
    "frac-1": lambda z: z / (z + 1.0),
    "exp-0.5": lambda z: 1 - math.exp(-0.5 * z),
}


@pytest.mark.parametrize("per_dim", [False, True])
@pytest.mark.parametrize("name", list(REF_PHI))
def test_energy_distance2_matches_brute_force(name, per_dim):
    x = np.array([[0.1, -0.4], [0.8, 0.3], [0.1, -0.4]])
    wx = np.array([0.5, 0.3, 0.2])
    y = np.array([[-0.7, 0.9], [0.2, 0.2]])
    wy = np.array([0.6, 0.4])
    phi = REF_PHI[name]

    def e(p, wp, q, wq):
        total = 0.0
        for k in range(len(wp)):
            for j in range(len(wq)):
                if per_dim:
                    total += wp[k] * wq[j] * sum(phi((p[k, d] - q[j, d]) ** 2 + EPS) for d in range(p.shape[1]))
                else:
                    total += wp[k] * wq[j] * phi(sum((p[k, d] - q[j, d]) ** 2 for d in range(p.shape[1])) + EPS)
        return total

    expected = 2 * e(x, wx, y, wy) - e(x, wx, x, wx) - e(y, wy, y, wy)
    got = ged.energy_distance2(x, wx, y, wy, name, per_dim=per_dim)
    assert isinstance(got, float)
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-14)


def test_energy_distance2_one_dimensional_points_and_per_dim_sum():
    # 1-D points as (K,) arrays; d~^2 is the sum over dimensions of the 1-D squared distances.
    x = np.array([[0.1, -0.4], [0.8, 0.3]])
    y = np.array([[-0.7, 0.9], [0.2, 0.2], [0.0, -1.0]])
    wx, wy = np.array([0.25, 0.75]), np.array([0.2, 0.3, 0.5])
    per_dim = ged.energy_distance2(x, wx, y, wy, "power-0.25", per_dim=True)
    one_d = [ged.energy_distance2(x[:, d], wx, y[:, d], wy, "power-0.25") for d in range(2)]
    assert per_dim == pytest.approx(sum(one_d), rel=1e-13)
    assert one_d[0] == pytest.approx(ged.energy_distance2(x[:, :1], wx, y[:, :1], wy, "power-0.25"), rel=1e-14)


def test_energy_distance2_validates_input():
    x, w = np.zeros((2, 2)), np.array([0.5, 0.5])
    with pytest.raises(ValueError):
        ged.energy_distance2(x, w, np.zeros((2, 3)), w, "log")  # dimensions differ
    with pytest.raises(ValueError):
        ged.energy_distance2(x, np.array([0.5, 0.5, 0.0]), x, w, "log")  # weight shape
    with pytest.raises(ValueError):
        ged.energy_distance2(x, np.array([1.5, -0.5]), x, w, "log")  # negative weight
    with pytest.raises(ValueError):
        ged.energy_distance2(x, np.array([0.5, 0.6]), x, w, "log")  # does not sum to 1
    with pytest.raises(ValueError):
        ged.energy_distance2(x, w, x, w, "power-1.5")


# ---------------------------------------------------------------------------
# The joint distance d_phi: a metric on all distributions

n_dims = st.integers(1, 3)


@given(data=st.data(), n=n_dims, phi=TABLE1_PHIS)
def test_joint_non_negative_and_symmetric(data, n, phi):
    p, q = data.draw(discrete(n)), data.draw(discrete(n))
    a, b = d2(p, q, phi, False), d2(q, p, phi, False)
    assert a >= -1e-12
    assert abs(a - b) <= 1e-12 * (1.0 + abs(a))


@given(data=st.data(), n=n_dims, phi=TABLE1_PHIS)
def test_joint_identity_of_indiscernibles(data, n, phi):
    p = data.draw(discrete(n))
    assert d2(p, p, phi, False) == 0.0
    # the same law written differently: atoms permuted, one atom split in two halves
    perm = np.random.default_rng(0).permutation(len(p[1]))
    x, w = p[0][perm], p[1][perm]
    split = (np.vstack([x, x[:1]]), np.concatenate([w[:1] / 2, w[1:], w[:1] / 2]))
    assert abs(d2(p, (x, w), phi, False)) < 1e-12
    assert abs(d2(p, split, phi, False)) < 1e-12
    # and a genuinely different law is at a positive distance
    q = data.draw(shifted(p))
    assert d2(p, q, phi, False) > 1e-12


@given(data=st.data(), n=n_dims, phi=TABLE1_PHIS)
def test_joint_triangle_inequality(data, n, phi):
    p, q, r = data.draw(discrete(n)), data.draw(discrete(n)), data.draw(discrete(n))
    assert dist(p, r, phi, False) <= dist(p, q, phi, False) + dist(q, r, phi, False) + 1e-9


@given(data=st.data(), n=n_dims, phi=TABLE1_PHIS)
def test_joint_triangle_inequality_through_a_nearby_law(data, n, phi):
    # q is p with one atom moved: a tighter triangle than three independent draws
    p, r = data.draw(discrete(n)), data.draw(discrete(n))
    q = data.draw(shifted(p))
    assert dist(p, r, phi, False) <= dist(p, q, phi, False) + dist(q, r, phi, False) + 1e-9
    assert dist(q, r, phi, False) <= dist(q, p, phi, False) + dist(p, r, phi, False) + 1e-9


# ---------------------------------------------------------------------------
# The per-dimension distance d~_phi: a metric on product distributions


@given(data=st.data(), n=n_dims, phi=TABLE1_PHIS)
def test_per_dim_metric_axioms_on_product_laws(data, n, phi):
    mp, mq, mr = data.draw(marginals(n)), data.draw(marginals(n)), data.draw(marginals(n))
    p, q, r = product(mp), product(mq), product(mr)
    a, b = d2(p, q, phi, True), d2(q, p, phi, True)
    assert a >= -1e-12
    assert abs(a - b) <= 1e-12 * (1.0 + abs(a))
    assert d2(p, p, phi, True) == 0.0
    assert dist(p, r, phi, True) <= dist(p, q, phi, True) + dist(q, r, phi, True) + 1e-9


@given(data=st.data(), n=n_dims, phi=TABLE1_PHIS)
def test_per_dim_positive_between_different_product_laws(data, n, phi):
    mp = data.draw(marginals(n))
    d = data.draw(st.integers(0, n - 1))  # move one atom of one marginal
    x, w = data.draw(shifted((mp[d][0][:, None], mp[d][1])))
    mq = list(mp)
    mq[d] = (x[:, 0], w)
    p, q = product(mp), product(mq)
    assert d2(p, q, phi, True) > 1e-12
    r = product(data.draw(marginals(n)))
    assert dist(p, r, phi, True) <= dist(p, q, phi, True) + dist(q, r, phi, True) + 1e-9


@given(data=st.data(), n=n_dims, phi=TABLE1_PHIS)
def test_per_dim_depends_only_on_the_marginals(data, n, phi):
    x, w = data.draw(discrete(n))  # any joint law, usually not a product
    p_prod = product([(x[:, d], w) for d in range(n)])  # the product of its marginals
    r = data.draw(discrete(n))
    a, b = d2((x, w), r, phi, True), d2(p_prod, r, phi, True)
    assert abs(a - b) <= 1e-11 * (1.0 + abs(a))
    assert abs(d2((x, w), p_prod, phi, True)) < 1e-11


def test_per_dim_is_blind_to_dependence_but_joint_is_not():
    # 1/2 delta(-.5,-.5) + 1/2 delta(.5,.5) against the product of its marginals:
    # same marginals (d~ = 0), different laws (d > 0). Theorem 2 needs product laws.
    p = (np.array([[-0.5, -0.5], [0.5, 0.5]]), np.array([0.5, 0.5]))
    q = product([(np.array([-0.5, 0.5]), np.array([0.5, 0.5]))] * 2)
    for phi in ("power-0.25", "log", "exp-1"):
        assert abs(d2(p, q, phi, True)) < 1e-13
        assert d2(p, q, phi, False) > 1e-3
