"""The bandit (aced_cli.bandit, ``aced bandit``): the rewards, the exact regularized optimum, the learned
policy, the text and PNG plots and the command (modules rewards, regularizer, exact, learned, config,
compare and plots).

References are independent of the code under test: phi, the uniform terms and the pair
constants written out here from docs/maths.md §1; the simplex projection by bisection; the
small QPs by enumerating every support and solving its KKT system; F by Monte Carlo of
the sample-based estimator of ged.py; optimality by the KKT conditions.
"""

from __future__ import annotations

import inspect
import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ref_m, ref_phi
from hypothesis import given, settings
from hypothesis import strategies as st

from aced_cli import bandit, ged
from aced_cli.bandit import config as bandit_config
from aced_cli.cli import main
from aced_cli.cli.bandit import bandit as bandit_command

EPS = 1e-6  # the pair-term eps of docs/maths.md §1
REPO = Path(__file__).resolve().parents[1]
SMALL = settings(max_examples=25, deadline=None, derandomize=True, database=None)


# ---------------------------------------------------------------------------
# Independent references: the kernel, m and C written out (docs/maths.md §1)


def ref_C(name):
    if name == "log":
        return 2 * math.log(2) - 3
    k = float(name.split("-")[1])
    return 2 ** (2 * k + 1) / ((2 * k + 1) * (2 * k + 2))


def ref_problem(x, phi, reg):
    """(Q, lin, const) with F(w) = w'Qw + lin'w + const."""
    d = x[:, None] - x[None, :]
    if reg == "gmd":
        return np.abs(d), np.zeros_like(x), 0.0
    Q = ref_phi(phi, d * d + EPS)
    if reg == "internal":
        return Q, np.zeros_like(x), 0.0
    return Q, -2.0 * ref_m(phi, x), ref_C(phi)


def ref_objective(r, alpha, Q, lin, const, w):
    return r @ w + alpha * (w @ Q @ w + lin @ w + const)


def brute_force_optimum(r, alpha, Q, lin, const):
    """Max over the simplex by enumerating supports: on each support S the stationary point of
    the concave QP solves a linear KKT system; the feasible one of highest value is the optimum."""
    k = r.size
    best_w, best = None, -np.inf
    for size in range(1, k + 1):
        for S in itertools.combinations(range(k), size):
            S = list(S)
            n = len(S)
            M = np.zeros((n + 1, n + 1))
            M[:n, :n] = 2 * alpha * Q[np.ix_(S, S)]
            M[:n, n] = -1.0
            M[n, :n] = 1.0
            rhs = np.concatenate([-r[S] - alpha * lin[S], [1.0]])
            try:
                sol = np.linalg.solve(M, rhs)[:n]
            except np.linalg.LinAlgError:
                continue
            if np.any(sol < -1e-12):
                continue
            w = np.zeros(k)
            w[S] = np.maximum(sol, 0.0)
            w /= w.sum()
            value = ref_objective(r, alpha, Q, lin, const, w)
            if value > best:
                best_w, best = w, value
    return best_w, best


# ---------------------------------------------------------------------------
# Rewards


def test_multimodal_has_optima_at_pm_07_and_a_lesser_peak_at_0():
    x = np.linspace(-1, 1, 20001)
    r = bandit.multimodal(x)
    assert abs(x[np.argmax(r)] - (-0.7)) < 1e-3 or abs(x[np.argmax(r)] - 0.7) < 1e-3
    np.testing.assert_allclose(bandit.multimodal(np.array([-0.7, 0.7])), 1.0, atol=1e-9)
    # 0 is a strict local maximum, below the optima, with valleys on both sides
    assert 0.5 < bandit.multimodal(0.0) < 0.9
    assert bandit.multimodal(0.0) > bandit.multimodal(0.02) and bandit.multimodal(0.0) > bandit.multimodal(-0.02)
    assert bandit.multimodal(0.35) < 0.1 and bandit.multimodal(-0.35) < 0.1
    # exactly three local maxima on the interval
    interior = (r[1:-1] > r[:-2]) & (r[1:-1] > r[2:])
    np.testing.assert_allclose(x[1:-1][interior], [-0.7, 0.0, 0.7], atol=1e-3)


def test_unimodal_has_one_peak_off_centre():
    x = np.linspace(-1, 1, 20001)
    r = bandit.unimodal(x)
    peak = x[np.argmax(r)]
    assert 0.2 < abs(peak) < 0.8
    assert np.all(np.diff(r[x < peak]) > 0) and np.all(np.diff(r[x > peak]) < 0)


@pytest.mark.parametrize("name", ["unimodal", "multimodal"])
def test_reward_gradients_match_finite_differences(name):
    reward = bandit.get_reward(name)
    a = np.linspace(-0.99, 0.99, 41).reshape(41, 1, 1)
    h = 1e-6
    np.testing.assert_allclose(reward.gradient(a), (reward(a + h) - reward(a - h)) / (2 * h), atol=1e-6)


def test_a_callable_reward_gets_a_numerical_gradient_and_is_checked():
    reward = bandit.get_reward(lambda a: np.sin(3 * a))
    a = np.array([-1.0, -0.3, 0.2, 1.0])
    np.testing.assert_allclose(reward.gradient(a), 3 * np.cos(3 * a), atol=1e-4)
    with pytest.raises(ValueError, match="shape"):
        bandit.get_reward(lambda a: np.ones(3))(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        bandit.get_reward(lambda a: np.full(a.shape, np.inf))(np.zeros(2))
    with pytest.raises(ValueError, match="unknown reward 'bimodal'"):
        bandit.get_reward("bimodal")


# ---------------------------------------------------------------------------
# F on a grid


def bisection_projection(y):
    """argmin_w ||w - y|| on the simplex: w = max(y - theta, 0), theta by bisection on sum = 1."""
    lo, hi = y.min() - 1.0, y.max()
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.maximum(y - mid, 0).sum() > 1.0:
            lo = mid
        else:
            hi = mid
    return np.maximum(y - 0.5 * (lo + hi), 0.0)


@SMALL
@given(st.lists(st.floats(-5, 5), min_size=1, max_size=12), st.integers(0, 3))
def test_project_simplex_matches_bisection(values, batch_seed):
    y = np.array(values)
    np.testing.assert_allclose(bandit.project_simplex(y), bisection_projection(y), atol=1e-10)
    # rows are projected independently
    Y = np.random.default_rng(batch_seed).normal(size=(3, y.size)) * 3
    np.testing.assert_allclose(
        bandit.project_simplex(Y), np.array([bisection_projection(row) for row in Y]), atol=1e-10
    )


@pytest.mark.parametrize(
    "reg,phi", [("ged", "power-0.25"), ("ged", "log"), ("internal", "power-0.5"), ("gmd", "power-0.25")]
)
def test_grid_F_is_the_expectation_of_the_sample_based_estimator(reg, phi):
    """The exact solver and the learned policy optimize the same F: the mean of ged.py's
    unbiased estimator over iid samples from w is w'Qw + lin'w + const."""
    rng = np.random.default_rng(3)
    problem = bandit.grid_problem(phi, 9, reg)
    w = rng.dirichlet(np.ones(9))
    n, batch = 4, 40_000
    actions = rng.choice(problem.x, size=(n, batch, 1), p=w)
    if reg == "ged":
        values, _ = ged.regularizer_value_and_grad(actions, phi)
    elif reg == "internal":
        values, _ = ged.internal_energy_value_and_grad(actions, phi)
    else:
        values, _ = ged.gmd_value_and_grad(actions)
    se = values.std() / math.sqrt(batch)
    exact = float(problem.value(w))
    assert abs(values.mean() - exact) < 5 * se, (values.mean(), exact, se)
    # and the grid problem is the formula written out here
    Q, lin, const = ref_problem(problem.x, phi, reg)
    assert exact == pytest.approx(w @ Q @ w + lin @ w + const, rel=1e-12, abs=1e-12)
    assert bandit.regularizer_value(problem.x, w, phi, reg) == pytest.approx(exact, rel=1e-12, abs=1e-12)


def test_minus_F_is_the_squared_distance_to_the_uniform():
    """-F(w) = d^2(w, u) with the exact uniform terms; compare with ged.energy_distance2 against
    a fine midpoint discretization of u (close, not equal: that reference puts eps in every term)."""
    x = np.linspace(-1, 1, 7)
    w = np.random.default_rng(0).dirichlet(np.ones(7))
    u = np.linspace(-1, 1, 2001)[:-1] + 1 / 2000
    d2 = ged.energy_distance2(x, w, u, np.full(u.size, 1 / u.size), "power-0.5")
    assert -bandit.regularizer_value(x, w, "power-0.5") == pytest.approx(d2, abs=2e-3)
    assert bandit.distance_to_uniform(x, w, "power-0.5") == pytest.approx(math.sqrt(d2), abs=2e-3)
    # a point mass is far from u, a spread law close
    assert bandit.distance_to_uniform([0.0], [1.0]) > 0.7
    assert bandit.distance_to_uniform(np.linspace(-1, 1, 201), np.full(201, 1 / 201)) < 0.01


# ---------------------------------------------------------------------------
# The exact optimum


@SMALL
@given(
    r0=st.floats(-1, 1),
    r1=st.floats(-1, 1),
    alpha=st.floats(0.01, 5),
    phi=st.sampled_from(["power-0.25", "power-0.5", "power-0.75", "log"]),
    reg=st.sampled_from(bandit.REGULARIZERS),
)
def test_two_actions_match_the_closed_form(r0, r1, alpha, phi, reg):
    """Two grid points (-1, 1): w = (t, 1 - t), the objective a concave parabola in t."""
    x = np.array([-1.0, 1.0])
    Q, lin, const = ref_problem(x, phi, reg)
    a, b = Q[0, 0], Q[0, 1]
    c2 = alpha * (2 * a - 2 * b)
    c1 = r0 - r1 + alpha * (-2 * a + 2 * b + lin[0] - lin[1])
    t = float(np.clip(-c1 / (2 * c2), 0.0, 1.0))
    sol = bandit.optimal_policy(lambda act: np.where(act < 0, r0, r1), alpha, phi=phi, grid=2, reg=reg)
    np.testing.assert_allclose(sol.w, [t, 1 - t], atol=1e-9)
    assert sol.objective == pytest.approx(
        ref_objective(np.array([r0, r1]), alpha, Q, lin, const, np.array([t, 1 - t])), abs=1e-12
    )


@SMALL
@given(
    grid=st.integers(3, 7),
    data=st.data(),
    alpha=st.floats(0.01, 5),
    phi=st.sampled_from(["power-0.25", "power-0.5", "log"]),
    reg=st.sampled_from(bandit.REGULARIZERS),
)
def test_small_grids_match_the_enumeration_of_supports(grid, data, alpha, phi, reg):
    r = np.array(data.draw(st.lists(st.floats(-1, 1), min_size=grid, max_size=grid)))
    x = np.linspace(-1, 1, grid)
    Q, lin, const = ref_problem(x, phi, reg)
    w_ref, best = brute_force_optimum(r, alpha, Q, lin, const)
    sol = bandit.optimal_policy(lambda a: np.interp(a, x, r), alpha, phi=phi, grid=grid, reg=reg)
    assert sol.converged
    value = ref_objective(r, alpha, Q, lin, const, sol.w)
    assert value == pytest.approx(best, abs=1e-9)
    assert best - value <= sol.gap + 1e-12  # the reported gap is a valid certificate
    np.testing.assert_allclose(sol.w, w_ref, atol=1e-5)


@pytest.mark.parametrize("reward", ["unimodal", "multimodal"])
@pytest.mark.parametrize(
    "reg,phi",
    [("ged", "power-0.25"), ("ged", "power-0.5"), ("ged", "log"), ("gmd", "power-0.25"), ("internal", "power-0.25")],
)
def test_the_default_grid_optimum_satisfies_the_kkt_conditions(reward, reg, phi):
    x = np.linspace(-1, 1, 201)
    Q, lin, _ = ref_problem(x, phi, reg)
    r = bandit.get_reward(reward)(x)
    for alpha in (0.05, 0.5, 5.0):
        sol = bandit.optimal_policy(reward, alpha, phi=phi, reg=reg)
        assert sol.converged and sol.gap <= bandit.GAP_TOL
        w = sol.w
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0, abs=1e-12)
        g = r + alpha * (2 * Q @ w + lin)
        lam = g @ w
        assert g.max() - lam <= 1e-8  # no action is better than the policy's average
        assert np.all(np.abs(g[w > 1e-9] - lam) <= 1e-6)  # every action it uses is as good


def test_alpha_zero_is_the_best_action_and_symmetry_is_kept():
    x, w = bandit.optimal_policy("unimodal", 0.0)
    assert w.max() == 1.0 and x[np.argmax(w)] == pytest.approx(bandit.UNIMODAL_PEAK, abs=1e-9)
    # mirrored reward, mirrored optimum (the optimum is unique: F is strictly concave)
    for alpha in (0.1, 1.0):
        _, w1 = bandit.optimal_policy(bandit.unimodal, alpha)
        _, w2 = bandit.optimal_policy(lambda a: bandit.unimodal(-a), alpha)
        np.testing.assert_allclose(w2, w1[::-1], atol=1e-7)


def test_optimal_policy_reports_its_numbers_and_refuses_bad_input():
    sol = bandit.optimal_policy("multimodal", 0.5, grid=51)
    x, w = sol
    assert x.shape == w.shape == (51,) and np.allclose(x, np.linspace(-1, 1, 51))
    assert sol.expected_reward == pytest.approx(w @ bandit.multimodal(x))
    assert sol.F == pytest.approx(bandit.regularizer_value(x, w))
    assert sol.objective == pytest.approx(sol.expected_reward + 0.5 * sol.F)
    assert sol.iterations >= 1 and 0 <= sol.gap <= bandit.GAP_TOL
    for kwargs, message in (
        ({"reg": "entropy"}, "unknown regularizer"),
        ({"phi": "power-2"}, "0 < K < 1"),
        ({"grid": 1}, "at least 2"),
        ({"alpha": -1.0}, "alpha"),
    ):
        args = {"reward": "unimodal", "alpha": 0.5, **kwargs}
        with pytest.raises(ValueError, match=message):
            bandit.optimal_policy(**args)


def test_maximize_solves_a_batch_and_warm_starts():
    problem = bandit.grid_problem("power-0.25", 31, "ged")
    R = np.stack([bandit.unimodal(problem.x), bandit.multimodal(problem.x), np.zeros(31)])
    batch = bandit.maximize(problem, R, 0.3)
    for b in range(3):
        one = bandit.maximize(problem, R[b], 0.3)
        np.testing.assert_allclose(batch.w[b], one.w, atol=1e-8)
    warm = bandit.maximize(problem, R, 0.3, w0=batch.w)
    assert warm.iterations <= 1 and np.all(warm.gap <= bandit.GAP_TOL)


# ---------------------------------------------------------------------------
# The learned policy


def d_learned_exact(learned, exact, phi="power-0.25"):
    return math.sqrt(max(ged.energy_distance2(learned.points, learned.weights, exact.x, exact.w, phi), 0.0))


def test_the_default_generator_finds_both_optimal_modes():
    exact = bandit.optimal_policy("multimodal", 0.5)
    learned = bandit.learn_policy("multimodal", 0.5, rng=np.random.default_rng(0))
    assert learned.policy == "gm" and learned.points.size == bandit.LAW_SAMPLES
    assert d_learned_exact(learned, exact) < 0.1
    a = learned.points
    assert 0.35 < np.mean(a < -0.35) < 0.65 and 0.35 < np.mean(a > 0.35) < 0.65
    assert np.mean(np.abs(a) < 0.2) < 0.05  # and leaves the suboptimal peak, as the exact optimum does


def test_without_smoothing_a_dirac_mixture_stays_at_the_suboptimal_peak():
    """Why the reward is smoothed early: gradient steps cannot carry atoms over a valley, and
    d_phi(learned, exact) sees it."""
    exact = bandit.optimal_policy("multimodal", 0.5)
    stuck = bandit.learn_policy("multimodal", 0.5, policy="dm", smoothing=0.0, steps=1500, rng=np.random.default_rng(0))
    assert np.mean(np.abs(stuck.points) < 0.2) > 0.15
    assert d_learned_exact(stuck, exact) > 0.25


@pytest.mark.parametrize(
    "policy,reward,alpha,reg,bound",
    [
        ("dm", "unimodal", 2.0, "ged", 0.06),
        ("sg", "unimodal", 0.5, "ged", 0.08),
        ("gm", "unimodal", 2.0, "gmd", 0.08),
    ],
)
def test_learned_policies_approach_the_exact_optimum(policy, reward, alpha, reg, bound):
    exact = bandit.optimal_policy(reward, alpha, reg=reg)
    learned = bandit.learn_policy(reward, alpha, reg=reg, policy=policy, steps=2000, rng=np.random.default_rng(1))
    assert d_learned_exact(learned, exact) < bound
    j_exact = exact.objective
    j_learned = learned.weights @ bandit.get_reward(reward)(learned.points) + alpha * bandit.regularizer_value(
        learned.points, learned.weights, reg=reg
    )
    assert j_learned == pytest.approx(j_exact, abs=0.02)
    if reg == "gmd":  # GMD piles mass at the boundary, learned as exactly
        assert np.mean(np.abs(learned.points) > 0.9) > 0.3 and exact.w[np.abs(exact.x) > 0.9].sum() > 0.3


def test_learning_is_deterministic_given_the_seed():
    runs = [
        bandit.learn_policy("unimodal", 0.5, policy=p, steps=50, rng=np.random.default_rng(s))
        for p, s in (("dm", 7), ("dm", 7), ("dm", 8))
    ]
    np.testing.assert_array_equal(runs[0].samples, runs[1].samples)
    assert not np.array_equal(runs[0].samples, runs[2].samples)
    assert runs[0].points.size == 64 and np.all(np.abs(runs[0].samples) < 1)
    with pytest.raises(ValueError, match="choose one of dm, gm, sg"):
        bandit.learn_policy("unimodal", 0.5, policy="nn", rng=np.random.default_rng(0))


# ---------------------------------------------------------------------------
# Text plot


def test_bar_rows_draw_eighth_blocks():
    assert bandit.bar_rows([0.0, 0.5, 1.0, 1 / 16], rows=2) == ["  █ ", " ██▁"]
    mass = bandit.column_mass([0.0, 1.0], [0.25, 0.75], width=4)
    np.testing.assert_allclose(mass, [0, 0, 0.25, 0.75])


def test_text_panel_fits_80_columns_and_puts_the_mass_where_it_is():
    config = bandit.BanditConfig(reward="multimodal", alphas=(0.5,), steps=10, grid=201)
    panel = bandit.run(config)[0]
    lines = bandit.text_panel(panel, "multimodal")
    assert lines[0] == "alpha = 0.5" and len(lines) == 2 + 3 * bandit.PLOT_ROWS
    assert all(len(line) <= 80 for line in lines)
    exact_base = lines[2 * bandit.PLOT_ROWS][11:]  # bottom row of the exact density
    cols = [i for i, c in enumerate(exact_base) if c != " "]
    centres = -1 + (np.array(cols) + 0.5) * 2 / bandit.PLOT_WIDTH
    assert cols and np.all(np.abs(np.abs(centres) - 0.7) < 0.1)  # only at the two optima


# ---------------------------------------------------------------------------
# The command


FAST = ["--steps", "200", "--grid", "51"]


def run_cli(capsys, *args):
    code = main(["bandit", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_json_for_one_alpha(capsys):
    code, out, _ = run_cli(capsys, "--alpha", "0.5", "--json", *FAST)
    assert code == 0
    obj = json.loads(out)
    assert {"alpha", "phi", "reward", "x", "weights", "learned_samples", "mean_reward"} <= obj.keys()
    assert obj["alpha"] == 0.5 and obj["phi"] == "power-0.25" and obj["reward"] == "multimodal"
    x, w = np.array(obj["x"]), np.array(obj["weights"])
    assert x.size == 51 and w.sum() == pytest.approx(1.0)
    assert obj["mean_reward"] == pytest.approx(w @ bandit.multimodal(x))
    assert len(obj["learned_samples"]) == bandit.SHOWN_SAMPLES and max(map(abs, obj["learned_samples"])) < 1


def test_cli_json_for_a_comma_list_gives_one_object_per_alpha(capsys):
    code, out, _ = run_cli(
        capsys, "--alpha", "0.1,2", "--json", "--reward", "unimodal", "--reg", "gmd", "--policy", "dm", *FAST
    )
    assert code == 0
    objs = json.loads(out)
    assert [o["alpha"] for o in objs] == [0.1, 2.0]
    # more regularization, farther from the best action in reward
    assert objs[0]["mean_reward"] > objs[1]["mean_reward"]


def test_cli_text_output(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    code, out, _ = run_cli(capsys, "--alpha", "0.5,1", "--phi", "power-0.5", *FAST)
    assert code == 0
    assert "reward=multimodal reg=ged phi=power-0.5" in out.replace("\n", " ")
    assert "alpha = 0.5" in out and "alpha = 1" in out and "learned gm" in out
    for header in ("E r", "d_phi(pi, u)", "d_phi(learned, exact)"):
        assert header in out
    assert "Frank-Wolfe gap" in out and "█" in out
    assert all(len(line) <= 80 for line in out.splitlines())


@pytest.mark.parametrize(
    "args,message",
    [
        (["--reward", "bimodal"], "unknown reward 'bimodal'"),
        (["--policy", "nn"], "choose one of dm, gm, sg"),
        (["--reg", "entropy"], "unknown regularizer 'entropy'"),
        (["--phi", "power-2"], "0 < K < 1"),
        (["--alpha", "-1"], "alpha must be"),
        (["--alpha", "big"], "--alpha takes a number"),
        (["--steps", "0"], "steps must be at least 1"),
        (["--grid", "1"], "the grid takes"),
        (["--smoothing", "-0.1"], "smoothing"),
    ],
)
def test_cli_user_errors_are_one_sentence_and_exit_2(capsys, args, message):
    code, out, err = run_cli(capsys, *args)
    assert code == 2 and out == ""
    assert err.startswith("aced: error: ") and message in err and err.count("\n") == 1


def test_cli_plot_without_matplotlib_says_how_to_get_it(capsys, monkeypatch, tmp_path):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises ImportError
    code, out, err = run_cli(capsys, "--plot", str(tmp_path / "p.png"), *FAST)
    assert code == 2 and out == ""
    assert err == "aced: error: --plot needs matplotlib: pip install 'aced-cli[plot]'\n"
    assert not (tmp_path / "p.png").exists()


def test_cli_plot_writes_a_png(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    import matplotlib.image

    path = tmp_path / "bandit.png"
    code, out, _ = run_cli(capsys, "--alpha", "0.2,1", "--plot", str(path), *FAST)
    assert code == 0 and str(path) in out
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width, _ = matplotlib.image.imread(path).shape
    assert width > height > 100  # two panels side by side
    code, _, err = run_cli(capsys, "--plot", str(tmp_path / "missing" / "p.png"), *FAST)
    assert code == 2 and "does not exist" in err


def test_cli_defaults_are_the_configs():
    options = inspect.signature(bandit_command).parameters
    defaults = {name: p.default.default for name, p in options.items()}
    config = bandit.BanditConfig()
    assert bandit.parse_alphas(defaults["alpha"]) == config.alphas
    assert options["alpha"].default.help == bandit_config.help_of("alphas")
    for name in ("reward", "phi", "reg", "policy", "steps", "seed", "grid", "smoothing"):
        assert defaults[name] == getattr(config, name), name
        assert options[name].default.help == bandit_config.help_of(name), name


def test_the_cli_reads_the_bandit_defaults_without_loading_the_solver_or_the_learner():
    code = (
        "import sys; import aced_cli.cli\n"
        "print(sorted(m for m in sys.modules if m.startswith(('aced_cli.bandit', 'aced_cli.agent.actors'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['aced_cli.bandit', 'aced_cli.bandit.config']"


def test_every_public_name_of_the_bandit_is_its_own_and_no_module_hides_one():
    # importing a submodule sets an attribute of its package: a module named like a public name would replace it
    import pkgutil

    modules = {m.name for m in pkgutil.iter_modules(bandit.__path__)}
    assert not modules & set(bandit.__all__)
    for name in bandit.__all__:
        assert getattr(bandit, name) is not None
    assert callable(bandit.run) and callable(bandit.optimal_policy)


def test_figure1_example_writes_its_png(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "figure1.png"
    subprocess.run(
        [sys.executable, str(REPO / "examples" / "figure1.py"), str(out)],
        check=True,
        cwd=tmp_path,
        capture_output=True,
        timeout=120,
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
