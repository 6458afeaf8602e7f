"""The paper's Theorems 3-5 and Figure 1's qualitative claims, checked on small problems.

Every check is against mathematics written out here: the regularized objective of a
discrete law, the first-order argument of Theorem 4 (docs/maths.md §5), the optimality
inequalities behind Theorem 3, value iteration and exact policy evaluation (a linear
solve) for Theorem 5. The bandit solver of aced_cli.bandit is what is under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import ref_m, ref_phi
from hypothesis import example, given, settings
from hypothesis import strategies as st

from aced_cli import bandit

EPS = 1e-6
THEOREMS = settings(max_examples=20, deadline=None, derandomize=True, database=None)


def bumps(centres, heights, width):
    """A smooth reward on [-1, 1]: a sum of Gaussian bumps."""
    return lambda a: sum(h * np.exp(-0.5 * ((np.asarray(a) - c) / width) ** 2) for c, h in zip(centres, heights))


def lipschitz_reward(L, b, lam, omega, phase):
    """r(a) = L (lam (-|a - b|) + (1 - lam) sin(omega a + phase) / omega): |r(a) - r(a')| <= L |a - a'|."""
    return lambda a: L * (lam * -np.abs(np.asarray(a) - b) + (1 - lam) * np.sin(omega * np.asarray(a) + phase) / omega)


smooth_rewards = st.builds(
    bumps,
    st.lists(st.floats(-1, 1), min_size=1, max_size=3),
    st.lists(st.floats(0.1, 1), min_size=3, max_size=3),
    st.floats(0.05, 0.5),
)
lipschitz_shapes = st.tuples(st.floats(-1, 1), st.floats(0, 1), st.floats(0.5, 10), st.floats(0, 2 * math.pi))


# ---------------------------------------------------------------------------
# Theorem 3: pi*_alpha -> u in d_phi as alpha grows


@THEOREMS
@given(reward=smooth_rewards, phi=st.sampled_from(["power-0.25", "power-0.5", "log"]), grid=st.sampled_from([21, 41]))
def test_thm3_distance_to_uniform_decreases_to_the_grids_minimum(reward, phi, grid):
    problem = bandit.grid_problem(phi, grid, "ged")
    r = reward(problem.x)
    alphas = [0.01, 0.1, 1.0, 10.0, 100.0, 1000.0]
    d2 = np.array([-problem.value(bandit.maximize(problem, r, a).w) for a in alphas])
    # the smallest d^2(w, u) the grid allows: maximize F alone
    w_min = bandit.maximize(problem, np.zeros(grid), 1.0).w
    d2_min = -problem.value(w_min)
    assert d2_min <= -problem.value(np.full(grid, 1.0 / grid)) + 1e-12
    # optimality at alpha and alpha' > alpha gives (alpha' - alpha)(F' - F) >= 0: d^2 never grows
    assert np.all(np.diff(d2) <= 1e-7), d2
    # and optimality against w_min: alpha (F_max - F(pi*_alpha)) <= r(pi*_alpha) - r(w_min) <= max r - min r
    span = r.max() - r.min()
    for alpha, value in zip(alphas, d2):
        assert d2_min - 1e-9 <= value <= d2_min + span / alpha + 1e-7
    assert d2[-1] - d2_min <= span / 1000 + 1e-7


# ---------------------------------------------------------------------------
# Theorem 4: for phi = z^K, K < 1/2 (and log), a Dirac is never optimal


def first_order_move(phi, c, L, alpha, t, eps):
    """The h of docs/maths.md §5: moving mass t from delta_c to c + h (towards the centre) gains
    at least t (2 alpha (1 - t) (phi(h^2 + eps) - phi(eps)) - L h - 2 alpha (m(c + h) - m(c)))
    for ANY L-Lipschitz reward. Returns the largest h = 0.1 / 2^j with a positive bound."""
    direction = -1.0 if c > 0 else 1.0
    for j in range(80):
        h = 0.1 / 2**j
        lower = t * (
            2 * alpha * (1 - t) * (ref_phi(phi, h * h + eps) - ref_phi(phi, eps))
            - L * h
            - 2 * alpha * (ref_m(phi, c + direction * h) - ref_m(phi, c))
        )
        if lower > 0:
            return direction * h, lower
    raise AssertionError(f"no h with a positive first-order gain for {phi}, c={c}, L={L}, alpha={alpha}")


@THEOREMS
@given(
    phi=st.sampled_from(["power-0.1", "power-0.25", "power-0.4", "log"]),
    L=st.floats(0.5, 10),
    alpha=st.floats(0.1, 2),
    c=st.floats(-0.95, 0.95),
    shape=lipschitz_shapes,
    t=st.sampled_from([0.05, 0.3]),
)
def test_thm4_moving_a_little_mass_off_a_dirac_raises_the_objective(phi, L, alpha, c, shape, t):
    reward = lipschitz_reward(L, *shape)
    # z^K is taken exactly (eps = 0, the theorem's phi); log needs the estimator's eps (phi(0) = -inf)
    eps = EPS if phi == "log" else 0.0
    h, lower = first_order_move(phi, c, L, alpha, t, eps)
    dirac = bandit.objective([c], [1.0], reward, alpha, phi, eps=eps)
    moved = bandit.objective([c, c + h], [1 - t, t], reward, alpha, phi, eps=eps)
    assert moved - dirac >= lower - 1e-12 > 0


def grid_alpha_for_no_dirac(phi, grid, L, margin):
    """An alpha at which, on this grid, moving mass from any grid Dirac to its neighbour towards
    the centre has a positive derivative for any L-Lipschitz reward (the first-order argument at
    spacing delta): alpha (2 (phi(delta^2 + eps) - phi(eps)) - 2 max_j (m(x_j') - m(x_j))) = margin L delta."""
    x = np.linspace(-1, 1, grid)
    delta = x[1] - x[0]
    neighbour = np.where(x > 0, x - delta, x + delta)
    dphi = ref_phi(phi, delta**2 + EPS) - ref_phi(phi, EPS)
    dm = np.max(ref_m(phi, neighbour) - ref_m(phi, x))
    denominator = 2 * dphi - 2 * dm
    assert denominator > 0
    return margin * L * delta / denominator


@THEOREMS
@given(
    phi=st.sampled_from(["power-0.1", "power-0.25", "power-0.4", "log"]),
    grid=st.sampled_from([21, 41, 81]),
    L=st.floats(0.5, 5),
    margin=st.floats(1.2, 4),
    shape=lipschitz_shapes,
)
def test_thm4_on_a_fine_enough_grid_the_optimum_is_not_a_dirac(phi, grid, L, margin, shape):
    alpha = grid_alpha_for_no_dirac(phi, grid, L, margin)
    reward = lipschitz_reward(L, *shape)
    sol = bandit.optimal_policy(reward, alpha, phi=phi, grid=grid)
    assert sol.converged
    assert np.count_nonzero(sol.w > 1e-9) >= 2
    best_dirac = max(bandit.objective([x], [1.0], reward, alpha, phi) for x in sol.x)
    assert sol.objective > best_dirac + sol.gap


def test_thm4_needs_k_below_one_half_a_steep_reward_makes_a_dirac_optimal_for_z_to_the_half():
    """The contrast: with phi = z^0.5, 2 alpha sqrt(z) phi'(z) = alpha stays below L, and the
    optimum of a steep tent is the Dirac on its peak; with z^0.25 the same problem spreads."""
    peak = np.linspace(-1, 1, 201)[130]
    tent = lambda a: -5.0 * np.abs(a - peak)  # noqa: E731  (L = 5)
    half = bandit.optimal_policy(tent, 0.5, phi="power-0.5")
    assert half.w.max() == pytest.approx(1.0) and half.x[np.argmax(half.w)] == peak
    quarter = bandit.optimal_policy(tent, 0.5, phi="power-0.25")
    assert np.count_nonzero(quarter.w > 1e-6) >= 3 and quarter.w.max() < 0.9


# ---------------------------------------------------------------------------
# Theorem 5: V* - 2 alpha / (1 - gamma) (phi(U^2) - phi(0)) <= V^{pi*_alpha} <= V*


def evaluate(W, R, P, gamma, bonus=0.0):
    """V of the policy W (S, G) with per-state extra reward ``bonus``: (I - gamma P_W)^-1 (R_W + bonus)."""
    P_W = np.einsum("sk,skt->st", W, P)
    R_W = np.sum(W * R, axis=1) + bonus
    return np.linalg.solve(np.eye(R.shape[0]) - gamma * P_W, R_W)


@THEOREMS
@given(
    n_states=st.integers(2, 4),
    gamma=st.floats(0.3, 0.9),
    alpha=st.floats(0.01, 1.0),
    phi=st.sampled_from(["power-0.25", "power-0.5"]),
    seed=st.integers(0, 2**16),
)
@example(n_states=3, gamma=0.0, alpha=0.5, phi="power-0.25", seed=1)  # the bandit case
@example(n_states=2, gamma=0.0, alpha=0.05, phi="power-0.5", seed=2)
def test_thm5_the_regularized_optimum_loses_at_most_the_bound_in_the_mdp(n_states, gamma, alpha, phi, seed):
    rng = np.random.default_rng(seed)
    problem = bandit.grid_problem(phi, 21, "ged")
    G = problem.x.size
    R = np.stack(
        [bumps(rng.uniform(-1, 1, 2), rng.uniform(0, 1, 3), rng.uniform(0.1, 0.5))(problem.x) for _ in range(n_states)]
    )  # (S, G)
    P = rng.dirichlet(np.ones(n_states), size=(n_states, G))  # (S, G, S)

    # regularized value iteration; the inner max per state is the bandit solver (warm-started)
    V_alpha, W = np.zeros(n_states), None
    for _ in range(2000):
        sol = bandit.maximize(problem, R + gamma * P @ V_alpha, alpha, tol=1e-11, w0=W)
        assert sol.converged
        done = np.max(np.abs(sol.objective - V_alpha)) < 1e-11
        V_alpha, W = sol.objective, sol.w
        if done:
            break
    # plain value iteration on the same grid
    V_star = np.zeros(n_states)
    for _ in range(2000):
        new = np.max(R + gamma * P @ V_star, axis=1)
        done = np.max(np.abs(new - V_star)) < 1e-12
        V_star = new
        if done:
            break
    greedy = np.eye(G)[np.argmax(R + gamma * P @ V_star, axis=1)]

    F_W = problem.value(W)
    assert np.all(F_W <= 0)  # -F = d^2(pi, u) >= 0 on this grid
    # the fixed point is the regularized value of its own policy ...
    np.testing.assert_allclose(evaluate(W, R, P, gamma, alpha * F_W), V_alpha, atol=1e-8)
    # ... and beats the regularized value of the unregularized optimum (optimality of the solver)
    assert np.all(V_alpha >= evaluate(greedy, R, P, gamma, alpha * problem.value(greedy)) - 1e-8)
    V_pi = evaluate(W, R, P, gamma)
    bound = 2 * alpha / (1 - gamma) * (ref_phi(phi, 4.0) - ref_phi(phi, 0.0))  # U = diam [-1, 1] = 2
    assert np.all(V_star - bound - 1e-8 <= V_pi) and np.all(V_pi <= V_star + 1e-8)
    assert np.all(V_pi >= V_alpha - 1e-8)  # the step of the proof: F <= 0


# ---------------------------------------------------------------------------
# Figure 1, qualitatively


def mass(x, w, where):
    return float(w[where(x)].sum())


def test_figure1c_gmd_piles_mass_at_the_boundary():
    edge = lambda x: np.abs(x) >= 0.9  # noqa: E731
    gmd = [mass(*bandit.optimal_policy("unimodal", a, reg="gmd"), edge) for a in (0.5, 1, 2, 5, 20)]
    assert np.all(np.diff(gmd) > 0) and gmd[2] > 0.5 and gmd[-1] > 0.9
    for phi in ("power-0.25", "power-0.5"):  # GED keeps most mass inside at the same alphas
        assert all(mass(*bandit.optimal_policy("unimodal", a, phi=phi), edge) < 0.1 for a in (0.5, 1, 2, 5))


def test_figure1a_ged_power_025_spreads_over_the_interval_as_alpha_grows():
    occupied, peak_mass = [], []
    for alpha in (0.05, 0.5, 1, 2, 5, 20):
        x, w = bandit.optimal_policy("unimodal", alpha)
        cells = np.histogram(x, bins=10, range=(-1, 1), weights=w)[0]
        occupied.append(int(np.count_nonzero(cells >= 0.01)))
        peak_mass.append(mass(x, w, lambda x: np.abs(x - bandit.UNIMODAL_PEAK) < 0.2))
    assert np.all(np.diff(occupied) >= 0) and occupied[0] <= 2 and occupied[-2] == 10
    assert np.all(np.diff(peak_mass) <= 1e-12) and peak_mass[0] == pytest.approx(1.0) and peak_mass[-1] < 0.3


def test_figure1d_both_optimal_modes_keep_substantial_mass():
    for alpha in (0.1, 0.5, 1, 2, 5):
        x, w = bandit.optimal_policy("multimodal", alpha)
        left = mass(x, w, lambda x: np.abs(x + 0.7) <= 0.15)
        right = mass(x, w, lambda x: np.abs(x - 0.7) <= 0.15)
        assert left > 0.3 and right > 0.3 and left == pytest.approx(right, abs=1e-6)
