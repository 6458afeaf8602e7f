"""The policies of aced_cli.agent.actors (dm, sg, nf, nn, gm): reparameterized and tanh-squashed (docs/maths.md §3).

Every ``backward`` is checked against float64 central finite differences of a
scalar built from the sampled actions with the *same* seed at every evaluation
(so the noise and the atom picks are fixed and the actions are a smooth function
of the parameters). The deterministic modes, the squashed-Gaussian density and the
noisy layer are checked against formulas written out here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import assert_grads_close, fd_param_grads
from hypothesis import given, settings
from hypothesis import strategies as st

from aced_cli import nn
from aced_cli.agent import actors

HIDDEN = (5, 4)
FD_SETTINGS = settings(max_examples=15, deadline=None, derandomize=True, database=None)


# ---------------------------------------------------------------------------
# The float32 normal draws (Box-Muller)


def test_standard_normal_float32_passes_a_kolmogorov_smirnov_test_and_its_pairs_are_independent():
    z = actors.standard_normal(np.random.default_rng(0), (401, 499))  # an odd size: one draw of a pair unused
    assert z.shape == (401, 499) and z.dtype == np.float32
    x = np.sort(z.ravel().astype(np.float64))
    n = x.size
    cdf = np.frompyfunc(lambda v: 0.5 * (1.0 + math.erf(v / math.sqrt(2.0))), 1, 1)(x).astype(np.float64)
    ks = max(np.max(np.arange(1, n + 1) / n - cdf), np.max(cdf - np.arange(n) / n))
    assert ks < 1.63 / math.sqrt(n)  # the 1% critical value
    for power, mean, var in ((1, 0.0, 1.0), (2, 1.0, 2.0), (4, 3.0, 96.0)):  # E z^k and Var z^k
        assert abs(np.mean(x**power) - mean) < 4.0 * math.sqrt(var / n), power
    flat = z.ravel()[: 2 * (n // 2)].astype(np.float64)
    cos_half, sin_half = flat[: n // 2], flat[n // 2 :]  # R cos(theta) and R sin(theta) of the same draws
    assert abs(np.corrcoef(cos_half, sin_half)[0, 1]) < 4.0 / math.sqrt(n // 2)
    assert abs(np.corrcoef(cos_half**2, sin_half**2)[0, 1]) < 4.0 / math.sqrt(n // 2)
    again = actors.standard_normal(np.random.default_rng(0), (401, 499))
    assert np.array_equal(z, again)


class _FixedUniforms:
    """A stand-in Generator whose uniforms are given: the extreme ends of the radius."""

    def __init__(self, u64, u32):
        self.u64, self.u32 = u64, u32

    def random(self, size, dtype=np.float64):
        return np.full(size, self.u64 if dtype == np.float64 else self.u32, dtype=dtype)


def test_standard_normal_reaches_the_tails_of_float64_uniforms():
    largest_u = 1.0 - 2.0**-53  # the largest float64 below 1
    z = actors.standard_normal(_FixedUniforms(largest_u, 0.0), (2,))
    assert z[0] == pytest.approx(math.sqrt(-2.0 * math.log(2.0**-53)), rel=1e-6)  # 8.57 = R cos(0)
    assert z[1] == 0.0  # R sin(0)
    assert np.all(actors.standard_normal(_FixedUniforms(0.0, 0.25), (2,)) == 0.0)  # u = 0: R = 0


def test_standard_normal_of_other_dtypes_is_numpys():
    a = actors.standard_normal(np.random.default_rng(3), (4, 5), np.float64)
    assert np.array_equal(a, np.random.default_rng(3).standard_normal((4, 5)))


# ---------------------------------------------------------------------------
# Helpers


def make(policy, obs_dim, act_dim):
    return actors.make_actor(policy, obs_dim, act_dim, hidden=HIDDEN, dtype=np.float64)


def setup(policy, obs_dim, act_dim, seed):
    actor = make(policy, obs_dim, act_dim)
    rng = np.random.default_rng(seed)
    params = actor.init(rng)
    return actor, params, rng


def relu_mlp(Ws, bs, x):
    """A plain MLP written out: ReLU hidden layers, linear output."""
    h = x
    for i, (W, b) in enumerate(zip(Ws, bs)):
        h = h @ W + b
        if i < len(Ws) - 1:
            h = np.maximum(h, 0.0)
    return h


def mlp_out(params, x):
    n = nn.num_layers(params)
    return relu_mlp([params[f"W{i}"] for i in range(n)], [params[f"b{i}"] for i in range(n)], x)


# ---------------------------------------------------------------------------
# Finite-difference checks of backward, every actor


shapes = st.tuples(
    st.integers(1, 4),  # N
    st.integers(1, 3),  # B
    st.integers(1, 4),  # obs_dim
    st.integers(1, 3),  # act_dim
    st.integers(0, 2**31 - 1),  # seed
)


@pytest.mark.parametrize("policy", actors.POLICIES)
@FD_SETTINGS
@given(shape=shapes)
def test_backward_matches_finite_differences(policy, shape):
    n_samples, batch, obs_dim, act_dim, seed = shape
    actor, params, rng = setup(policy, obs_dim, act_dim, seed)
    obs = rng.normal(size=(batch, obs_dim))
    W = rng.normal(size=(n_samples, batch, act_dim))
    sample_seed = seed + 1

    def loss(p):
        a, _ = actor.sample(p, obs, n_samples, np.random.default_rng(sample_seed))
        return np.sum(W * a)

    a, cache = actor.sample(params, obs, n_samples, np.random.default_rng(sample_seed))
    assert a.shape == (n_samples, batch, act_dim)
    analytic = actor.backward(params, cache, W)
    numeric = fd_param_grads(lambda: loss(params), params)
    assert_grads_close(analytic, numeric)
    # the check is not vacuous: the sampled path does depend on the parameters
    assert max(np.abs(g).max() for g in numeric.values()) > 1e-3


def test_dm_backward_accumulates_samples_that_pick_the_same_atom():
    """With 2 atoms and 8 samples, atoms are picked many times; each pick adds its gradient."""
    obs_dim, act_dim, atoms, n_samples, batch = 3, 2, 2, 8, 2
    actor = actors.DiracMixtureActor(obs_dim=obs_dim, act_dim=act_dim, hidden=HIDDEN, dtype=np.float64, atoms=atoms)
    rng = np.random.default_rng(3)
    params = actor.init(rng)
    obs = rng.normal(size=(batch, obs_dim))
    W = rng.normal(size=(n_samples, batch, act_dim))

    def loss(p):
        a, _ = actor.sample(p, obs, n_samples, np.random.default_rng(11))
        return np.sum(W * a)

    a, cache = actor.sample(params, obs, n_samples, np.random.default_rng(11))
    analytic = actor.backward(params, cache, W)
    assert_grads_close(analytic, fd_param_grads(lambda: loss(params), params))

    # Hand-computed gradient of the output bias: each atom value is matched to its
    # samples by value; every sample that picked it contributes W (1 - a^2).
    out = mlp_out(params, obs).reshape(batch, act_dim, atoms)
    last = f"b{nn.num_layers(params) - 1}"
    expected = np.zeros((act_dim, atoms))
    max_picks = 0
    for d in range(act_dim):
        for k in range(atoms):
            picked = np.isclose(a[:, :, d], np.tanh(out[None, :, d, k]), rtol=0, atol=1e-12)  # (N, B)
            max_picks = max(max_picks, picked[:, 0].sum(), picked[:, 1].sum())
            expected[d, k] = np.sum(W[:, :, d] * (1 - a[:, :, d] ** 2) * picked)
    assert max_picks >= 3  # the case under test: one atom picked by several samples
    np.testing.assert_allclose(analytic[last].reshape(act_dim, atoms), expected, rtol=1e-10, atol=1e-12)


# ---------------------------------------------------------------------------
# SG: density and the d_logp path


def sg_heads(params, obs, act_dim):
    out = mlp_out(params, obs)
    return out[:, :act_dim], np.clip(out[:, act_dim:], -20.0, 2.0)


@pytest.mark.parametrize("seed,obs_dim,act_dim", [(0, 3, 1), (1, 2, 2), (2, 4, 3)])
def test_sg_log_prob_matches_tanh_gaussian_density(seed, obs_dim, act_dim):
    actor, params, rng = setup("sg", obs_dim, act_dim, seed)
    obs = rng.normal(size=(3, obs_dim))
    a, cache = actor.sample(params, obs, 5, rng)
    mu, log_std = sg_heads(params, obs, act_dim)
    std = np.exp(log_std)
    x = np.arctanh(a)  # the pre-squash value, recovered from the action alone
    log_normal = -0.5 * ((x - mu) / std) ** 2 - np.log(std) - 0.5 * math.log(2 * math.pi)
    log_jac = np.log(1.0 - np.tanh(x) ** 2)
    expected = (log_normal - log_jac).sum(axis=-1)
    logp = actor.log_prob(cache)
    assert logp.shape == (5, 3)
    np.testing.assert_allclose(logp, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("seed,n_samples,batch,obs_dim,act_dim", [(0, 1, 1, 1, 1), (1, 3, 2, 3, 2), (2, 4, 3, 2, 3)])
def test_sg_backward_with_d_logp_matches_finite_differences(seed, n_samples, batch, obs_dim, act_dim):
    actor, params, rng = setup("sg", obs_dim, act_dim, seed)
    obs = rng.normal(size=(batch, obs_dim))
    W = rng.normal(size=(n_samples, batch, act_dim))
    V = rng.normal(size=(n_samples, batch))

    def loss(p):
        a, c = actor.sample(p, obs, n_samples, np.random.default_rng(7))
        return np.sum(W * a) + np.sum(V * actor.log_prob(c))

    a, cache = actor.sample(params, obs, n_samples, np.random.default_rng(7))
    analytic = actor.backward(params, cache, W, V)
    assert_grads_close(analytic, fd_param_grads(lambda: loss(params), params))


@pytest.mark.parametrize("raw", [60.0, -60.0])
def test_sg_log_std_clip_passes_no_gradient_outside_its_range(raw):
    obs_dim, act_dim = 3, 2
    actor, params, rng = setup("sg", obs_dim, act_dim, 4)
    last = f"b{nn.num_layers(params) - 1}"
    params[last][act_dim + 0] = raw  # dimension 0's log std far outside [-20, 2]: clipped
    obs = rng.normal(size=(2, obs_dim))
    _, log_std = sg_heads(params, obs, act_dim)
    assert np.all(log_std[:, 0] == (2.0 if raw > 0 else -20.0))
    W = rng.normal(size=(3, 2, act_dim))
    V = rng.normal(size=(3, 2))

    def loss(p):
        a, c = actor.sample(p, obs, 3, np.random.default_rng(9))
        return np.sum(W * a) + np.sum(V * actor.log_prob(c))

    a, cache = actor.sample(params, obs, 3, np.random.default_rng(9))
    analytic = actor.backward(params, cache, W, V)
    numeric = fd_param_grads(lambda: loss(params), params)
    assert_grads_close(analytic, numeric)
    assert analytic[last][act_dim + 0] == 0.0  # the clipped head
    assert abs(analytic[last][act_dim + 1]) > 1e-6  # the unclipped head still learns
    # without d_logp too
    g = actor.backward(params, cache, W)
    assert g[last][act_dim + 0] == 0.0


# ---------------------------------------------------------------------------
# Shapes, range, modes, seeding


@pytest.mark.parametrize("policy", actors.POLICIES)
def test_sample_shapes_range_and_seeding(policy):
    actor, params, rng = setup(policy, 4, 3, 0)
    obs = rng.normal(size=(5, 4))
    a1, _ = actor.sample(params, obs, 6, np.random.default_rng(1))
    a2, _ = actor.sample(params, obs, 6, np.random.default_rng(1))
    a3, _ = actor.sample(params, obs, 6, np.random.default_rng(2))
    assert a1.shape == (6, 5, 3)
    assert a1.dtype == np.float64
    assert np.all(np.abs(a1) < 1.0)
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, a3)
    # the samples of one state are not all equal: the policy is stochastic
    assert np.ptp(a1, axis=0).max() > 1e-3


@pytest.mark.parametrize("policy", actors.POLICIES)
def test_sample_blocks_equals_sampling_each_block_in_turn(policy):
    """s and s' in one call (one forward for dm and sg): the same actions and gradients as two calls."""
    actor, params, rng = setup(policy, 4, 3, 0)
    obs, next_obs = rng.normal(size=(5, 4)), rng.normal(size=(7, 4))
    blocks = actor.sample_blocks(params, (obs, next_obs), 3, np.random.default_rng(4))
    seq_rng = np.random.default_rng(4)
    one_by_one = [actor.sample(params, o, 3, seq_rng) for o in (obs, next_obs)]
    assert len(blocks) == 2
    for (a, cache), (a_ref, cache_ref), o in zip(blocks, one_by_one, (obs, next_obs)):
        assert a.shape == (3, o.shape[0], 3)
        np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-14)
        d_actions = np.random.default_rng(5).normal(size=a.shape)
        assert_grads_close(
            actor.backward(params, cache, d_actions),
            actor.backward(params, cache_ref, d_actions),
            rtol=1e-10,
            atol=1e-12,
        )


@pytest.mark.parametrize("policy", actors.POLICIES)
def test_float32_actor_samples_float32(policy):
    actor = actors.make_actor(policy, 3, 2, hidden=HIDDEN, dtype=np.float32)
    params = actor.init(np.random.default_rng(0))
    assert all(p.dtype == np.float32 for p in params.values())
    a, cache = actor.sample(params, np.zeros((2, 3)), 2, np.random.default_rng(0))
    assert a.dtype == np.float32
    grads = actor.backward(params, cache, np.ones_like(a))
    assert grads.keys() == params.keys()
    assert all(grads[k].shape == params[k].shape for k in params)


@pytest.mark.parametrize("policy", actors.POLICIES)
def test_mode_is_deterministic_with_shape_b_n(policy):
    actor, params, rng = setup(policy, 3, 2, 0)
    obs = rng.normal(size=(4, 3))
    m1, m2 = actor.mode(params, obs), actor.mode(params, obs)
    assert m1.shape == (4, 2)
    np.testing.assert_array_equal(m1, m2)
    assert np.all(np.abs(m1) < 1.0)


def test_dm_mode_is_tanh_of_the_mean_atom_and_samples_are_atoms():
    actor, params, rng = setup("dm", 3, 2, 0)
    obs = rng.normal(size=(2, 3))
    K = actors.DM_ATOMS
    out = mlp_out(params, obs).reshape(2, 2, K)  # (B, n, K): atoms of dimension d of state b
    np.testing.assert_allclose(actor.mode(params, obs), np.tanh(out.mean(axis=-1)), rtol=1e-12, atol=1e-14)
    a, _ = actor.sample(params, obs, 3000, np.random.default_rng(1))
    for b in range(2):
        for d in range(2):
            seen = np.unique(a[:, b, d])
            # every sample is one of the K atoms of its own (state, dimension), and all are used
            np.testing.assert_allclose(np.sort(np.tanh(out[b, d])), seen, rtol=0, atol=1e-14)
    # the exact law, as a public call
    np.testing.assert_allclose(actor.atom_actions(params, obs), np.tanh(out), rtol=1e-12, atol=1e-14)


def test_make_actor_passes_architecture_options():
    dm = actors.make_actor("dm", 3, 2, hidden=HIDDEN, atoms=5)
    assert dm.atoms == 5 and dm.atom_actions(dm.init(np.random.default_rng(0)), np.zeros((4, 3))).shape == (4, 2, 5)
    gm = actors.make_actor("gm", 3, 2, hidden=HIDDEN, noise_dim=7)
    assert gm.z_dim == 7 and gm.init(np.random.default_rng(0))["W0"].shape == (10, HIDDEN[0])
    with pytest.raises(TypeError):
        actors.make_actor("sg", 3, 2, atoms=5)


def test_dm_picks_atoms_uniformly_and_independently_per_dimension():
    actor = actors.DiracMixtureActor(obs_dim=2, act_dim=2, hidden=HIDDEN, dtype=np.float64, atoms=2)
    params = actor.init(np.random.default_rng(0))
    obs = np.array([[0.5, -0.5]])
    out = mlp_out(params, obs).reshape(2, 2)
    n = 40000
    a, _ = actor.sample(params, obs, n, np.random.default_rng(1))
    first = np.isclose(a[:, 0, :], np.tanh(out[:, 0]), atol=1e-12)  # picked atom 0, per dimension
    joint = np.array([np.mean((first[:, 0] == bool(i0)) & (first[:, 1] == bool(i1))) for i0 in (0, 1) for i1 in (0, 1)])
    # each of the 4 combinations has probability 1/4 (sd of the estimate 0.0022)
    np.testing.assert_allclose(joint, 0.25, atol=0.012)


def test_sg_mode_and_sample_moments():
    actor, params, rng = setup("sg", 3, 2, 0)
    obs = rng.normal(size=(2, 3))
    mu, log_std = sg_heads(params, obs, 2)
    np.testing.assert_allclose(actor.mode(params, obs), np.tanh(mu), rtol=1e-12)
    n = 20000
    a, _ = actor.sample(params, obs, n, np.random.default_rng(1))
    x = np.arctanh(a)
    std = np.exp(log_std)
    # pre-squash samples are N(mu, std^2): mean within 5 standard errors, std within 5%
    assert np.all(np.abs(x.mean(axis=0) - mu) < 5 * std / math.sqrt(n))
    np.testing.assert_allclose(x.std(axis=0), std, rtol=0.05)


def test_gm_mode_is_the_net_at_z_zero():
    actor, params, rng = setup("gm", 3, 2, 0)
    obs = rng.normal(size=(4, 3))
    expected = np.tanh(mlp_out(params, np.concatenate([obs, np.zeros((4, actor.z_dim))], axis=1)))
    np.testing.assert_allclose(actor.mode(params, obs), expected, rtol=1e-12, atol=1e-14)
    assert params["W0"].shape[0] == 3 + 2  # [s, z] with z of the action dimension


def test_nn_mode_is_the_mean_weights():
    actor, params, rng = setup("nn", 3, 2, 0)
    obs = rng.normal(size=(4, 3))
    L = len(HIDDEN) + 1
    expected = np.tanh(relu_mlp([params[f"mu_W{i}"] for i in range(L)], [params[f"mu_b{i}"] for i in range(L)], obs))
    np.testing.assert_allclose(actor.mode(params, obs), expected, rtol=1e-12, atol=1e-14)
    # and zero noise scales make sampling collapse to the mode
    quiet = {k: (np.zeros_like(v) if k.startswith("sigma") else v) for k, v in params.items()}
    a, _ = actor.sample(quiet, obs, 3, np.random.default_rng(1))
    np.testing.assert_allclose(a, np.broadcast_to(expected, a.shape), rtol=1e-12, atol=1e-14)


def test_noisy_dense_forward_equals_explicit_per_row_weights():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 3))
    layer = {
        "mu_W": rng.normal(size=(3, 2)),
        "mu_b": rng.normal(size=2),
        "sigma_W": rng.normal(size=(3, 2)),
        "sigma_b": rng.normal(size=2),
    }
    f_in, f_out = rng.normal(size=(4, 3)), rng.normal(size=(4, 2))
    y = actors.noisy_dense_forward(layer, x, f_in, f_out)
    for r in range(4):
        W_r = layer["mu_W"] + layer["sigma_W"] * np.outer(f_in[r], f_out[r])
        b_r = layer["mu_b"] + layer["sigma_b"] * f_out[r]
        np.testing.assert_allclose(y[r], x[r] @ W_r + b_r, rtol=1e-12)


def test_noisy_net_init_sigma_is_sigma0_over_sqrt_fan_in():
    actor, params, _ = setup("nn", 4, 2, 0)
    for i, fan_in in enumerate((4, *HIDDEN)):
        np.testing.assert_allclose(params[f"sigma_W{i}"], actors.NOISY_SIGMA0 / math.sqrt(fan_in))
        np.testing.assert_allclose(params[f"sigma_b{i}"], actors.NOISY_SIGMA0 / math.sqrt(fan_in))


# ---------------------------------------------------------------------------
# Errors


def test_make_actor_rejects_unknown_policy_naming_the_valid_ones():
    with pytest.raises(ValueError) as info:
        actors.make_actor("flow", 3, 2)
    msg = str(info.value)
    assert "flow" in msg
    for name in ("dm", "sg", "nn", "gm"):
        assert name in msg


@pytest.mark.parametrize("policy", actors.POLICIES)
@pytest.mark.parametrize("bad", [(2, 4), (3,), (1, 2, 3)])
def test_wrong_observation_shape_raises(policy, bad):
    actor, params, _ = setup(policy, 3, 2, 0)
    with pytest.raises(ValueError, match=r"\(B, 3\)"):
        actor.sample(params, np.zeros(bad), 2, np.random.default_rng(0))
    with pytest.raises(ValueError):
        actor.mode(params, np.zeros(bad))
