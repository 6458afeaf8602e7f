"""ACED's and SAC's update (aced_cli.agent.aced, paper Algorithm 1) and the critics it shares with TD3 and DDPG.

Gradients of the critic loss and of the actor objective are checked end to end
against float64 central finite differences of the returned losses; the losses and
the Bellman target against recomputations written here (explicit per-critic MLPs,
a brute-force GED estimator); alpha, Polyak and the state dict against their
definitions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import assert_grads_close, fd_param_grads, numerical_grad

from aced_cli import ged, nn
from aced_cli.agent import actors
from aced_cli.agent.aced import ACED
from aced_cli.agent.base import SettingsError
from aced_cli.agent.buffer import Batch
from aced_cli.agent.regularizers import REGULARIZERS
from aced_cli.training.config import TrainConfig

OBS_DIM, ACT_DIM = 3, 2
ALPHA = 0.7


# ---------------------------------------------------------------------------
# Helpers: ACED in float64, a batch, and references written out here


def make_aced(seed=0, obs_dim=OBS_DIM, act_dim=ACT_DIM, **cfg) -> ACED:
    """ACED built directly from its own settings and the shared sizes, those of a TrainConfig of ``cfg``."""
    cfg.setdefault("hidden", (6, 5))
    config = TrainConfig(**cfg)
    sizes = dict(hidden=config.hidden, lr=config.lr, gamma=config.gamma, tau=config.tau)
    return ACED(config.algorithm_settings(), obs_dim, act_dim, np.random.default_rng(seed), np.float64, **sizes)


def make_batch(seed=0, batch=4, obs_dim=OBS_DIM, act_dim=ACT_DIM, terminated=None, dtype=np.float64) -> Batch:
    rng = np.random.default_rng(seed)
    term = (rng.random(batch) < 0.5) if terminated is None else np.asarray(terminated)
    return Batch(
        rng.normal(size=(batch, obs_dim)).astype(dtype),
        rng.uniform(-1, 1, size=(batch, act_dim)).astype(dtype),
        rng.normal(size=batch).astype(dtype),
        rng.normal(size=(batch, obs_dim)).astype(dtype),
        term.astype(dtype),
    )


def q_ref(params, obs, actions):
    """Both critics written out member by member: (2, R) for obs (R, m), actions (R, n)."""
    x = np.concatenate([obs, actions], axis=1).astype(np.float64)
    L = nn.num_layers(params)
    out = []
    for k in range(2):
        h = x
        for i in range(L):
            h = h @ params[f"W{i}"][k] + params[f"b{i}"][k, 0]
            if i < L - 1:
                h = np.maximum(h, 0.0)
        out.append(h[:, 0])
    return np.stack(out)


def q_min_ref(params, obs, a):
    """min(Q1, Q2) at each of N sampled actions a (N, B, n) of the states obs (B, m): (N, B)."""
    n_samples, batch, _ = a.shape
    rows = np.tile(obs, (n_samples, 1))
    return q_ref(params, rows, a.reshape(n_samples * batch, -1)).min(axis=0).reshape(n_samples, batch)


def ged_power_brute(a, k=0.25):
    """F^ of paper eq. (4) for phi = z^k, by explicit loops over pairs, closed-form m and C."""
    n_samples, batch, n = a.shape
    p = 2 * k + 1
    C = 2**p / (p * (p + 1))
    out = np.zeros(batch)
    for b in range(batch):
        total = 0.0
        for i in range(n_samples):
            for j in range(n_samples):
                if i != j:
                    total += sum(((a[i, b, d] - a[j, b, d]) ** 2 + ged.EPS) ** k for d in range(n))
        total /= n_samples * (n_samples - 1)
        for i in range(n_samples):
            for d in range(n):
                x = a[i, b, d]
                total -= (2.0 / n_samples) * ((1 + x) ** p + (1 - x) ** p) / (2 * p)
        out[b] = total + n * C
    return out


def internal_power_brute(a, k=0.25):
    n_samples, batch, n = a.shape
    return np.array(
        [
            sum(
                ((a[i, b, d] - a[j, b, d]) ** 2 + ged.EPS) ** k
                for i in range(n_samples)
                for j in range(n_samples)
                if i != j
                for d in range(n)
            )
            / (n_samples * (n_samples - 1))
            for b in range(batch)
        ]
    )


def gmd_brute(a):
    n_samples, batch, n = a.shape
    return np.array(
        [
            sum(
                abs(a[i, b, d] - a[j, b, d])
                for i in range(n_samples)
                for j in range(n_samples)
                if i != j
                for d in range(n)
            )
            / (n_samples * (n_samples - 1))
            for b in range(batch)
        ]
    )


def sg_entropy_brute(agent, obs, a):
    """-mean_i log pi(a^i|s) of the tanh-squashed Gaussian, from the density formula."""
    out = nn.forward(agent.actor_params, obs)[0]
    mu, log_std = out[:, :ACT_DIM], np.clip(out[:, ACT_DIM:], -20, 2)
    x = np.arctanh(a)
    std = np.exp(log_std)
    logp = (-0.5 * ((x - mu) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi) - np.log(1 - np.tanh(x) ** 2)).sum(-1)
    return -logp.mean(axis=0)


def regularizer_ref(agent, obs, a):
    reg = agent.options.reg
    if reg == "ged":
        return ged_power_brute(a)
    if reg == "internal":
        return internal_power_brute(a)
    if reg == "gmd":
        return gmd_brute(a)
    if reg == "entropy":
        return sg_entropy_brute(agent, obs, a)
    return np.zeros(a.shape[1])


VALID = [(p, r) for p in actors.POLICIES for r in REGULARIZERS if r != "entropy" or p in actors.DENSITY_POLICIES]


# ---------------------------------------------------------------------------
# Critic loss


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_critic_loss_and_grads_match_finite_differences(seed):
    agent = make_aced(seed)
    batch = make_batch(seed + 10, batch=3)
    y = np.random.default_rng(seed + 20).normal(size=3)
    loss, grads, q = agent.critic_loss_and_grads(batch, y)

    q_expected = q_ref(agent.qf_params, batch.obs, batch.actions)
    np.testing.assert_allclose(q, q_expected, rtol=1e-12, atol=1e-14)
    assert loss == pytest.approx(0.5 * ((q_expected - y) ** 2).mean(axis=1).sum(), rel=1e-12)

    numeric = fd_param_grads(lambda: agent.critic_loss_and_grads(batch, y)[0], agent.qf_params)
    assert_grads_close(grads, numeric)


# ---------------------------------------------------------------------------
# Actor objective, end to end


ACTOR_CASES = [
    ("dm", "ged"),
    ("sg", "ged"),
    ("nf", "ged"),
    ("gm", "ged"),
    ("nn", "ged"),
    ("dm", "internal"),
    ("gm", "internal"),
    ("sg", "gmd"),
    ("gm", "gmd"),
    ("sg", "entropy"),
    ("dm", "none"),
    ("nn", "none"),
]


def actor_objective(agent, obs, n_samples, seed):
    """J_pi and its grads from fresh samples with a fixed seed (the same noise on every call)."""
    a_pi, cache = agent.actor.sample(agent.actor_params, obs, n_samples, np.random.default_rng(seed))
    f = agent.regularizer.estimate(a_pi, cache)
    return agent.actor_loss_and_grads(obs, a_pi, cache, f, ALPHA), a_pi


@pytest.mark.parametrize("policy,reg", ACTOR_CASES)
def test_actor_loss_and_grads_match_finite_differences(policy, reg):
    agent = make_aced(1, policy=policy, reg=reg, n_samples=3)
    obs = np.random.default_rng(5).normal(size=(2, OBS_DIM))
    objective = lambda: actor_objective(agent, obs, 3, 42)  # noqa: E731

    (loss, grads), a_pi = objective()

    # the loss, recomputed: -mean_b [mean_i min(Q1, Q2)(s, a^i) + alpha F^(s)]
    if reg == "gmd":
        assert np.abs(a_pi[0] - a_pi[1]).min() > 1e-3 and np.abs(a_pi[1] - a_pi[2]).min() > 1e-3
    f_ref = regularizer_ref(agent, obs, a_pi)
    alpha = ALPHA  # "none" gives F = 0, so alpha does not matter there
    expected = -np.mean(q_min_ref(agent.qf_params, obs, a_pi).mean(axis=0) + alpha * f_ref)
    assert loss == pytest.approx(expected, rel=1e-10, abs=1e-12)

    numeric = fd_param_grads(lambda: objective()[0][0], agent.actor_params)
    assert_grads_close(grads, numeric)
    assert max(np.abs(g).max() for g in numeric.values()) > 1e-4


@pytest.mark.parametrize("policy,reg", [("dm", "ged"), ("sg", "entropy"), ("gm", "ged")])
def test_n_q_scores_a_subset_of_the_samples(policy, reg):
    """--n-q 2 of N = 4: the critics see the first 2 samples, the regularizer all 4."""
    agent = make_aced(4, policy=policy, reg=reg, n_samples=4, n_q=2)
    obs = np.random.default_rng(6).normal(size=(3, OBS_DIM))
    objective = lambda: actor_objective(agent, obs, 4, 9)  # noqa: E731

    (loss, grads), a_pi = objective()
    expected = -np.mean(
        q_min_ref(agent.qf_params, obs, a_pi[:2]).mean(axis=0) + ALPHA * regularizer_ref(agent, obs, a_pi)
    )
    assert loss == pytest.approx(expected, rel=1e-10, abs=1e-12)
    assert_grads_close(grads, fd_param_grads(lambda: objective()[0][0], agent.actor_params))
    # the target averages the target critics over the first 2 of the 4 next-state samples
    batch = make_batch(5, batch=3, terminated=[0, 0, 0])
    y = agent.critic_target(batch, ALPHA, np.random.default_rng(3))
    a_next, _ = agent.actor.sample(agent.actor_params, batch.next_obs, 4, np.random.default_rng(3))
    v_next = q_min_ref(agent.qf_target_params, batch.next_obs, a_next[:2]).mean(axis=0) + ALPHA * regularizer_ref(
        agent, batch.next_obs, a_next
    )
    np.testing.assert_allclose(y, batch.rewards + agent.gamma * v_next, rtol=1e-10)


def test_actor_regularizer_gradient_is_weighted_by_alpha():
    """Only the alpha F^ part differs between two alphas: grads(a1) - grads(a2) is (a1 - a2) dF-part."""
    agent = make_aced(2, policy="gm", reg="ged", n_samples=3)
    obs = np.random.default_rng(1).normal(size=(2, OBS_DIM))
    a_pi, cache = agent.actor.sample(agent.actor_params, obs, 3, np.random.default_rng(0))
    f = agent.regularizer.estimate(a_pi, cache)
    l0, g0 = agent.actor_loss_and_grads(obs, a_pi, cache, f, 0.0)
    l1, g1 = agent.actor_loss_and_grads(obs, a_pi, cache, f, 1.0)
    l2, g2 = agent.actor_loss_and_grads(obs, a_pi, cache, f, 2.0)
    assert l2 - l1 == pytest.approx(l1 - l0, rel=1e-10)
    assert l1 - l0 == pytest.approx(-np.mean(f.value), rel=1e-10)
    for k in g0:
        np.testing.assert_allclose(g2[k] - g1[k], g1[k] - g0[k], rtol=1e-8, atol=1e-12)
    assert any(np.abs(g1[k] - g0[k]).max() > 1e-6 for k in g0)


# ---------------------------------------------------------------------------
# The Bellman target


@pytest.mark.parametrize("policy,reg", [("dm", "ged"), ("gm", "gmd"), ("sg", "entropy"), ("nn", "none")])
@pytest.mark.parametrize("alpha", [ALPHA, 0.0])
def test_critic_target_stops_only_at_termination(policy, reg, alpha):
    agent = make_aced(3, policy=policy, reg=reg, n_samples=3, gamma=0.9)
    # make the targets differ from the online critics, so using the wrong ones is seen
    noise = np.random.default_rng(8)
    for v in agent.qf_target_params.values():
        v += 0.3 * noise.normal(size=v.shape)
    batch = make_batch(4, batch=5, terminated=[1, 0, 1, 0, 0])
    y = agent.critic_target(batch, alpha, np.random.default_rng(17))
    assert y.shape == (5,)

    term = batch.terminated == 1
    np.testing.assert_array_equal(y[term], batch.rewards[term])  # no bootstrap at all

    a_next, _ = agent.actor.sample(agent.actor_params, batch.next_obs, 3, np.random.default_rng(17))
    v_next = q_min_ref(agent.qf_target_params, batch.next_obs, a_next).mean(axis=0)
    if reg != "none":
        v_next = v_next + alpha * regularizer_ref(agent, batch.next_obs, a_next)
    expected = batch.rewards + 0.9 * v_next
    np.testing.assert_allclose(y[~term], expected[~term], rtol=1e-10, atol=1e-12)
    assert np.all(np.abs(y[~term] - batch.rewards[~term]) > 1e-6)  # it did bootstrap


@pytest.mark.parametrize("policy,reg", [("dm", "ged"), ("sg", "entropy")])
def test_the_centred_bonus_subtracts_the_alpha_target_from_f_in_the_critics_target(policy, reg):
    """y = r + gamma (1 - terminated) (mean_i Qtarget_min(s', a'^i) + alpha (F(s') - T)), by hand."""
    n = 1 if reg == "entropy" else 3
    agent = make_aced(3, policy=policy, reg=reg, n_samples=n, gamma=0.9, bonus="centred")
    batch = make_batch(4, batch=5, terminated=[1, 0, 1, 0, 0])
    y = agent.critic_target(batch, ALPHA, np.random.default_rng(17))
    a_next, _ = agent.actor.sample(agent.actor_params, batch.next_obs, n, np.random.default_rng(17))
    T = ged.target_value("power-0.25", ACT_DIM, 0.09) if reg == "ged" else -ACT_DIM  # SAC's target entropy
    assert agent.alpha_target == pytest.approx(T, rel=1e-12)
    f_next = regularizer_ref(agent, batch.next_obs, a_next)
    v_next = q_min_ref(agent.qf_target_params, batch.next_obs, a_next).mean(axis=0) + ALPHA * (f_next - T)
    expected = batch.rewards + 0.9 * (1.0 - batch.terminated) * v_next
    np.testing.assert_allclose(y, expected, rtol=1e-10, atol=1e-12)
    plain = make_aced(3, policy=policy, reg=reg, n_samples=n, gamma=0.9)
    y_plain = plain.critic_target(batch, ALPHA, np.random.default_rng(17))
    shift = -0.9 * (1.0 - batch.terminated) * ALPHA * T  # T < 0: the centred target is higher where it bootstraps
    np.testing.assert_allclose(y - y_plain, shift, rtol=1e-9, atol=1e-12)
    assert np.all(shift[batch.terminated == 0] > 0.0)


def test_the_centred_bonus_leaves_the_actors_gradient_and_alphas_step_as_they_were():
    batch = make_batch(6, batch=7)

    def steps_of(agent):
        a_pi, cache = agent.actor.sample(agent.actor_params, batch.obs, 4, np.random.default_rng(1))
        f_s = agent.regularizer.estimate(a_pi, cache, np.random.default_rng(2))
        loss, grads = agent.actor_loss_and_grads(batch.obs, a_pi, cache, f_s, ALPHA)
        return loss, grads, agent.alpha_step(f_s.value), agent.log_alpha["log_alpha"].copy()

    plain = steps_of(make_aced(5, n_samples=4))
    centred = steps_of(make_aced(5, n_samples=4, bonus="centred"))
    assert plain[0] == centred[0] and plain[2] == centred[2] and plain[3] == centred[3]
    assert plain[3] != 0.0  # alpha did step
    for k, g in plain[1].items():
        np.testing.assert_array_equal(centred[1][k], g, err_msg=k)


@pytest.mark.parametrize("settings", [dict(alpha="0.2"), dict(target_of="spread")])
def test_the_centred_bonus_is_refused_without_the_target_it_subtracts(settings):
    with pytest.raises(SettingsError, match="^bonus centred .* needs alpha auto and target_of regularizer$"):
        make_aced(0, bonus="centred", **settings)


@pytest.mark.parametrize("policy", actors.POLICIES)
def test_fanin_init_reaches_every_network_of_every_policy(policy):
    """Same seed, same uniforms: the authors' scheme widens each hidden layer's weights by sqrt(2) sqrt(3)
    and the output layer's by sqrt(3), in the actor (the noisy net's mean) and in both critics."""
    reg = "entropy" if policy in actors.DENSITY_POLICIES else "ged"
    torch_, fanin = make_aced(2, policy=policy, reg=reg), make_aced(2, policy=policy, reg=reg, init="fanin")
    prefix = "mu_" if policy == "nn" else ""
    for params_of in (lambda a: a.actor_params, lambda a: a.qf_params):
        t, f = params_of(torch_), params_of(fanin)
        for i, scale in ((0, math.sqrt(6.0)), (1, math.sqrt(6.0)), (2, math.sqrt(3.0))):
            np.testing.assert_allclose(f[f"{prefix}W{i}"], t[f"{prefix}W{i}"] * scale, rtol=1e-12)
            np.testing.assert_array_equal(f[f"{prefix}b{i}"], t[f"{prefix}b{i}"])
        prefix = ""  # the critics are plain MLPs


def test_td3_and_ddpg_keep_pytorchs_init_whatever_init_says():
    from aced_cli import agent as agents

    for algo in ("td3", "ddpg"):
        built = [
            agents.make_algorithm(
                TrainConfig(algo=algo, hidden=(6, 5), init=init), OBS_DIM, ACT_DIM, np.random.default_rng(0), np.float64
            )
            for init in ("torch", "fanin")
        ]
        for k, v in built[0].state_dict().items():
            np.testing.assert_array_equal(built[1].state_dict()[k], v, err_msg=k)


# ---------------------------------------------------------------------------
# update()


@pytest.mark.parametrize("policy,reg", VALID)
def test_update_runs_for_every_valid_combination(policy, reg):
    agent = make_aced(0, policy=policy, reg=reg)
    batch = make_batch(1, batch=6, dtype=np.float32)  # what the replay buffer hands out
    before_actor = {k: v.copy() for k, v in agent.actor_params.items()}
    before_q = {k: v.copy() for k, v in agent.qf_params.items()}
    rng = np.random.default_rng(2)
    for _ in range(3):
        metrics = agent.update(batch, rng)
        assert set(metrics) >= {"q_loss", "actor_loss", "alpha", "alpha_loss", "regularizer", "q_mean"}
        assert all(isinstance(v, float) and math.isfinite(v) for v in metrics.values()), metrics
    assert any(not np.array_equal(before_actor[k], agent.actor_params[k]) for k in before_actor)
    assert any(not np.array_equal(before_q[k], agent.qf_params[k]) for k in before_q)
    assert all(v.dtype == np.float64 for v in agent.actor_params.values())
    if reg == "none":
        assert metrics["alpha"] == 0.0 and metrics["regularizer"] == 0.0


def test_fixed_alpha_never_moves_log_alpha():
    agent = make_aced(0, alpha="0.3")
    assert agent.alpha_target is None
    batch = make_batch(1, batch=6)
    rng = np.random.default_rng(0)
    for _ in range(4):
        m = agent.update(batch, rng)
        assert m["alpha"] == 0.3
        assert m["alpha_loss"] == 0.0
    assert agent.log_alpha["log_alpha"][0] == 0.0
    assert agent.alpha == 0.3


@pytest.mark.parametrize("alpha", ["auto", "0.5"])
def test_reg_none_has_alpha_zero(alpha):
    agent = make_aced(0, reg="none", alpha=alpha)
    batch = make_batch(1, batch=6)
    rng = np.random.default_rng(0)
    for _ in range(3):
        m = agent.update(batch, rng)
        assert m["alpha"] == 0.0
    assert agent.log_alpha["log_alpha"][0] == 0.0


@pytest.mark.parametrize(
    "policy,reg,target_std,direction",
    [
        ("dm", "ged", 1e-3, -1),  # T ~ F of a point mass: the policy is more spread, alpha falls
        ("dm", "ged", 1.0, +1),  # T ~ F of tanh(Z), close to uniform: the policy is narrower, alpha rises
        ("gm", "internal", 1e-3, -1),
        ("gm", "gmd", 1.0, +1),
    ],
)
def test_automatic_alpha_moves_towards_the_target(policy, reg, target_std, direction):
    agent = make_aced(0, policy=policy, reg=reg, target_std=target_std, n_samples=3, lr=1e-3)
    assert agent.alpha_target == pytest.approx(ged.target_value(agent.options.phi, ACT_DIM, target_std, reg=reg))
    batch = make_batch(1, batch=6)
    params_before = {k: v.copy() for k, v in agent.actor_params.items()}
    m = agent.update(batch, np.random.default_rng(5))

    # the step-1 samples are the first draws of the update's generator
    a, _ = agent.actor.sample(params_before, batch.obs, 3, np.random.default_rng(5))
    f_mean = float(np.mean(regularizer_ref(agent, batch.obs, a)))
    assert m["regularizer"] == pytest.approx(f_mean, rel=1e-10)
    gap = f_mean - agent.alpha_target
    assert np.sign(-gap) == direction
    # Adam's first step on d(log_alpha * gap)/d(log_alpha) = gap moves by lr * gap / (|gap| + eps)
    log_alpha = agent.log_alpha["log_alpha"][0]
    assert log_alpha == pytest.approx(-1e-3 * gap / (abs(gap) + 1e-8), rel=1e-9)
    assert np.sign(log_alpha) == direction
    assert m["alpha"] == 1.0  # this step's alpha was taken before its own update

    for _ in range(5):
        agent.update(batch, np.random.default_rng(6))
    previous = float(agent.log_alpha["log_alpha"][0])
    m = agent.update(batch, np.random.default_rng(7))
    assert m["alpha"] == pytest.approx(math.exp(previous), rel=1e-12)
    assert np.sign(agent.log_alpha["log_alpha"][0]) == direction


def test_automatic_alpha_follows_an_explicit_target():
    agent = make_aced(0, reg="ged")
    batch = make_batch(1, batch=6)
    agent.alpha_target = 10.0  # far above any F (F <= 0 in expectation): alpha must grow
    agent.update(batch, np.random.default_rng(0))
    up = agent.log_alpha["log_alpha"][0]
    assert up > 0
    agent.alpha_target = -100.0  # far below: alpha must shrink
    agent.update(batch, np.random.default_rng(0))
    assert agent.log_alpha["log_alpha"][0] < up


def test_entropy_target_is_minus_action_dim():
    agent = make_aced(0, policy="sg", reg="entropy")
    assert agent.alpha_target == -ACT_DIM


def test_polyak_after_one_update():
    tau = 0.25
    agent = make_aced(0, tau=tau)
    noise = np.random.default_rng(3)
    for v in agent.qf_target_params.values():
        v += 0.1 * noise.normal(size=v.shape)
    old_target = {k: v.copy() for k, v in agent.qf_target_params.items()}
    old_online = {k: v.copy() for k, v in agent.qf_params.items()}
    agent.update(make_batch(1, batch=6), np.random.default_rng(0))
    for k in old_target:
        assert not np.allclose(agent.qf_params[k], old_online[k])  # the critics did move
        expected = (1 - tau) * old_target[k] + tau * agent.qf_params[k]
        np.testing.assert_allclose(agent.qf_target_params[k], expected, rtol=1e-13, atol=1e-15)


def test_many_updates_reduce_the_critic_loss():
    agent = make_aced(1, hidden=(32, 32), lr=1e-3, gamma=0.9)
    batch = make_batch(2, batch=8)
    rng = np.random.default_rng(3)
    losses = [agent.update(batch, rng)["q_loss"] for _ in range(300)]
    assert losses[0] > 0.5
    assert np.mean(losses[-10:]) < 0.3 * losses[0]


# ---------------------------------------------------------------------------
# State dict (its round trip, for every algorithm and policy: tests/test_algorithms.py)


def test_load_state_dict_weights_only_loads_the_actor():
    a, b = make_aced(0), make_aced(1)
    b_qf = {k: v.copy() for k, v in b.qf_params.items()}
    b.load_state_dict(a.state_dict(), weights_only=True)
    for k in a.actor_params:
        np.testing.assert_array_equal(b.actor_params[k], a.actor_params[k])
    for k in b_qf:
        np.testing.assert_array_equal(b.qf_params[k], b_qf[k])


@pytest.mark.parametrize("key", ["actor/W0", "qf/b1", "qf_target/W2", "actor_opt/m/W1"])
def test_load_state_dict_rejects_a_wrong_shape(key):
    a, b = make_aced(0), make_aced(1)
    state = {k: np.array(v) for k, v in a.state_dict().items()}
    assert key in state
    state[key] = np.zeros(state[key].shape + (2,))
    with pytest.raises(ValueError, match="shape"):
        b.load_state_dict(state)


def test_load_state_dict_rejects_other_networks():
    a = make_aced(0, hidden=(6, 5))
    b = make_aced(1, hidden=(6, 5, 4))  # one more layer: other array names
    with pytest.raises(ValueError):
        b.load_state_dict(a.state_dict())
    c = make_aced(1, policy="sg")
    with pytest.raises(ValueError):
        c.load_state_dict(a.state_dict())


# ---------------------------------------------------------------------------
# Settings the agent passes on: the joint form, the atoms of dm, the noise of gm


def test_joint_makes_the_agent_use_the_joint_regularizer_and_its_target():
    agent = make_aced(0, joint=True, joint_samples=5, n_samples=3)
    per_dim = make_aced(0, n_samples=3)
    a = np.random.default_rng(1).uniform(-0.9, 0.9, size=(3, 4, ACT_DIM))
    values, grads, _ = agent.regularizer.estimate(a, None, rng=np.random.default_rng(7))
    ref_v, ref_g = ged.regularizer_value_and_grad(
        a, "power-0.25", per_dim=False, n_uniform=5, rng=np.random.default_rng(7)
    )
    np.testing.assert_array_equal(values, ref_v)
    np.testing.assert_array_equal(grads, ref_g)
    assert not np.allclose(values, per_dim.regularizer.estimate(a, None).value)
    assert agent.alpha_target == ged.joint_target_value("power-0.25", ACT_DIM, 0.09) != per_dim.alpha_target
    # an update draws the Monte Carlo uniforms from the run's Generator: same seed, same update
    batch = make_batch(2, batch=5, dtype=np.float32)
    twin = make_aced(0, joint=True, joint_samples=5, n_samples=3)
    m1, m2 = agent.update(batch, np.random.default_rng(3)), twin.update(batch, np.random.default_rng(3))
    assert m1 == m2 and math.isfinite(m1["actor_loss"])


def test_the_joint_target_is_the_per_dimension_one_in_one_dimension():
    for reg in ("ged", "internal", "gmd"):
        for phi in ("power-0.25", "log", "power-0.5"):
            assert ged.joint_target_value(phi, 1, reg=reg) == pytest.approx(ged.target_value(phi, 1, reg=reg), abs=2e-3)
    assert make_aced(0, reg="gmd", joint=True).alpha_target == ged.joint_target_value("power-0.5", ACT_DIM, reg="gmd")


def test_atoms_and_noise_dim_reach_the_actor():
    dm = make_aced(0, policy="dm", atoms=4)
    assert dm.actor.atoms == 4 and dm.actor_params["W2"].shape == (5, ACT_DIM * 4)
    gm = make_aced(0, policy="gm", noise_dim=7)
    assert gm.actor.z_dim == 7 and gm.actor_params["W0"].shape == (OBS_DIM + 7, 6)


def test_action_grad_ratio_is_the_regularizers_pull_over_the_critics_by_finite_differences():
    agent = make_aced(3, n_samples=2)
    obs = np.random.default_rng(8).normal(size=(3, OBS_DIM))
    a_pi, cache = agent.actor.sample(agent.actor_params, obs, 2, np.random.default_rng(4))
    f = agent.regularizer.estimate(a_pi, cache)
    diagnostics = {}
    agent.actor_loss_and_grads(obs, a_pi, cache, f, ALPHA, diagnostics)
    # the two parts of d J_pi / d a^i_b, each from its own reference by central differences
    dq = numerical_grad(lambda a: q_min_ref(agent.qf_params, obs, a).mean(axis=0).sum(), a_pi) / 3
    df = numerical_grad(lambda a: ged_power_brute(a).sum(), a_pi) * ALPHA / 3
    expected = np.median(np.linalg.norm(df, axis=-1) / np.linalg.norm(dq, axis=-1))
    assert diagnostics["action_grad_ratio"] == pytest.approx(expected, rel=1e-5)
    # an update reports it; SAC's entropy does not act on the actions, so there it is absent
    batch = make_batch(1, batch=6, dtype=np.float32)
    assert agent.update(batch, np.random.default_rng(0), diagnostics=True)["action_grad_ratio"] > 0
    assert "action_grad_ratio" not in agent.update(batch, np.random.default_rng(0))  # only when asked
    sac = make_aced(0, policy="sg", reg="entropy")
    assert "action_grad_ratio" not in sac.update(batch, np.random.default_rng(0), diagnostics=True)


@pytest.mark.parametrize("policy,reg", [("dm", "ged"), ("sg", "entropy"), ("nf", "ged")])
def test_param_grad_ratio_splits_the_actor_gradient_into_its_critic_and_regularizer_parts(policy, reg):
    agent = make_aced(2, policy=policy, reg=reg, n_samples=3)
    obs = np.random.default_rng(6).normal(size=(2, OBS_DIM))

    def sample():
        return agent.actor.sample(agent.actor_params, obs, 3, np.random.default_rng(11))[0]

    a_pi, cache = agent.actor.sample(agent.actor_params, obs, 3, np.random.default_rng(11))
    f = agent.regularizer.estimate(a_pi, cache)
    diagnostics = {}
    _, grads = agent.actor_loss_and_grads(obs, a_pi, cache, f, ALPHA, diagnostics)
    # each part of J_pi's gradient w.r.t. the actor's parameters, by central differences of its reference
    critic = fd_param_grads(lambda: -q_min_ref(agent.qf_params, obs, sample()).mean(), agent.actor_params)
    reg_part = fd_param_grads(lambda: -ALPHA * regularizer_ref(agent, obs, sample()).mean(), agent.actor_params)
    norm = lambda g: math.sqrt(sum(float((v**2).sum()) for v in g.values()))  # noqa: E731
    assert diagnostics["param_grad_ratio"] == pytest.approx(norm(reg_part) / norm(critic), rel=1e-5)
    # asking for the split leaves the gradient itself as it was
    _, plain = agent.actor_loss_and_grads(obs, a_pi, cache, f, ALPHA)
    for k in grads:
        np.testing.assert_array_equal(grads[k], plain[k])


def test_target_of_spread_holds_the_pair_term_which_stays_put_where_f_drops_towards_the_bounds():
    agent = make_aced(0, target_of="spread", n_samples=3)
    assert agent.alpha_target == ged.target_value("power-0.25", ACT_DIM, 0.09, reg="internal")
    # the held value is the pair term of F^ on the update's samples; by default F^ itself
    a = np.random.default_rng(3).uniform(-0.5, 0.5, size=(3, 4, ACT_DIM))
    f_s = agent.regularizer.estimate(a, None).value
    pair = ged.internal_energy_value_and_grad(a, "power-0.25", need_grad=False)[0]
    np.testing.assert_allclose(agent.regularizer.held_value(a, f_s), pair, rtol=1e-6)
    assert make_aced(0, n_samples=3).regularizer.held_value(a, f_s) is f_s
    # why: the same narrow law (action std 0.05) at 0 and at 0.8: F^ drops, the pair term stays
    z = np.random.default_rng(4).standard_normal((64, 500, 1))
    at = {c: np.clip(c + 0.05 * z, -1, 1) for c in (0.0, 0.8)}
    f = {c: ged.regularizer_value_and_grad(x, "power-0.25", need_grad=False)[0].mean() for c, x in at.items()}
    p = {c: ged.internal_energy_value_and_grad(x, "power-0.25", need_grad=False)[0].mean() for c, x in at.items()}
    assert f[0.8] < f[0.0] - 0.3 and p[0.8] == pytest.approx(p[0.0], rel=0.01)
    # alpha falls when the samples are more spread than the target law, and rises when less
    for width, direction in ((0.9, -1), (0.01, 1)):
        agent = make_aced(0, target_of="spread", n_samples=3, lr=1e-2)
        wide = np.random.default_rng(5).uniform(-width, width, size=(3, 8, ACT_DIM))
        before = agent.alpha
        agent.alpha_step(agent.regularizer.held_value(wide, agent.regularizer.estimate(wide, None).value))
        assert np.sign(agent.alpha - before) == direction


@pytest.mark.parametrize("settings", [dict(reg="entropy", policy="sg"), dict(alpha="0.2"), dict(reg="gmd")])
def test_target_of_spread_is_refused_where_it_means_nothing(settings):
    from aced_cli.training.config import ConfigError, validate

    with pytest.raises(ConfigError, match="--target-of spread tunes alpha on the pair term"):
        validate(TrainConfig(target_of="spread", **settings))
    with pytest.raises(ConfigError, match="--target-of must be one of regularizer, spread"):
        validate(TrainConfig(target_of="width"))


def test_action_std_is_the_spread_of_the_policy_and_leaves_the_runs_stream_alone():
    agent = make_aced(0, policy="sg", reg="entropy", n_samples=1)
    obs = np.random.default_rng(2).normal(size=(40, OBS_DIM))
    a = agent.actor.sample(agent.actor_params, obs, 16, np.random.default_rng(0))[0]
    assert agent.action_std(obs) == pytest.approx(float(np.median(a.std(axis=0, ddof=1))))
    # a squashed Gaussian at 0 with log_std -> std s has action std about s for small s
    agent.actor_params[f"W{nn.num_layers(agent.actor_params) - 1}"][:] = 0.0
    agent.actor_params[f"b{nn.num_layers(agent.actor_params) - 1}"][:] = [0.0] * ACT_DIM + [np.log(0.05)] * ACT_DIM
    assert agent.action_std(obs, samples=400) == pytest.approx(0.05, rel=0.1)
    # an update with diagnostics reports it, and draws from the run's Generator as one without
    batch = make_batch(1, batch=6)
    r1, r2 = np.random.default_rng(9), np.random.default_rng(9)
    assert make_aced(0).update(batch, r1, diagnostics=True)["action_std"] > 0
    make_aced(0).update(batch, r2)
    assert r1.bit_generator.state == r2.bit_generator.state


# ---------------------------------------------------------------------------
# The algorithm registry and what the loop reads of an algorithm (the contracts of every entry:
# tests/test_algorithms.py)


def test_an_unknown_algorithm_is_one_sentence():
    from aced_cli import agent

    with pytest.raises(agent.SettingsError) as info:
        agent.algorithm_class("ppo")
    assert str(info.value) == "unknown algorithm 'ppo': choose one of aced, td3, ddpg"


def test_progress_logs_the_current_alpha_and_the_declared_columns():
    sac = make_aced(0, policy="sg", reg="entropy")
    assert sac.progress({}) == dict.fromkeys((*sac.logged, *sac.diagnostics))
    metrics = sac.update(make_batch(1, batch=6), np.random.default_rng(0), diagnostics=True)
    row = sac.progress(metrics)
    assert list(row) == ["alpha", "regularizer", "q_loss", "actor_loss", *sac.diagnostics]
    # the alpha the next update uses, after this update's alpha step; the metrics hold the one this one used
    assert row["alpha"] == sac.alpha != metrics["alpha"] == 1.0
    assert row["regularizer"] == metrics["regularizer"] and row["action_grad_ratio"] is None
    assert set(sac.shown) <= set(sac.logged)
    assert sac.facts() == {"alpha_target": -ACT_DIM}
    assert make_aced(0, alpha="0.2").facts() == {"alpha_target": None}


def test_the_state_dict_keeps_the_names_and_order_of_older_checkpoints():
    names = list(make_aced(0, hidden=(4,)).state_dict())
    layers = ["W0", "b0", "W1", "b1"]
    adam = lambda prefix: [f"{prefix}/t", *(f"{prefix}/{m}/{k}" for m in "mv" for k in layers)]  # noqa: E731
    assert names == [
        *(f"actor/{k}" for k in layers),
        *(f"qf/{k}" for k in layers),
        *(f"qf_target/{k}" for k in layers),
        "log_alpha",
        *adam("actor_opt"),
        *adam("qf_opt"),
        "alpha_opt/t",
        "alpha_opt/m/log_alpha",
        "alpha_opt/v/log_alpha",
    ]


def test_a_wrong_log_alpha_is_refused_before_anything_is_overwritten():
    a, b = make_aced(0), make_aced(1)
    state = {k: np.array(v) for k, v in a.state_dict().items()}
    state["log_alpha"] = np.zeros(2)
    before = {k: v.copy() for k, v in b.state_dict().items()}
    with pytest.raises(ValueError, match=r"'log_alpha' has shape \(2,\), expected \(1,\)"):
        b.load_state_dict(state)
    for k, v in b.state_dict().items():
        np.testing.assert_array_equal(v, before[k], err_msg=k)


# ---------------------------------------------------------------------------
# The shared critics


def test_the_critics_draw_after_the_actor_as_the_agent_always_did():
    from aced_cli.agent.critics import Critics

    rng = np.random.default_rng(4)
    actor = actors.make_actor("dm", OBS_DIM, ACT_DIM, (6, 5), np.float64)
    actor.init(rng)
    expected = nn.init_mlp(rng, (OBS_DIM + ACT_DIM, 6, 5, 1), ensemble=2, dtype=np.float64)
    agent = make_aced(4)
    for k, v in expected.items():
        np.testing.assert_array_equal(agent.critics.params[k], v)
        np.testing.assert_array_equal(agent.critics.target_params[k], v)
    assert agent.qf_params is agent.critics.params and agent.qf_target_params is agent.critics.target_params
    assert isinstance(agent.critics, Critics)


@pytest.mark.parametrize("members", [1, 2, 3])
def test_the_critics_minimum_and_its_action_gradient_match_finite_differences(members):
    """min_k Q_k at sampled actions against the members written out, and the input gradient through
    the member attaining it against central differences, in float64, for K = 1 (DDPG), 2, 3."""
    from aced_cli.agent.critics import Critics

    critics = Critics(OBS_DIM, ACT_DIM, (6, 5), np.random.default_rng(members), 1e-3, members, np.float64)
    rng = np.random.default_rng(0)
    obs, a = rng.normal(size=(4, OBS_DIM)), rng.uniform(-1, 1, size=(3, 4, ACT_DIM))

    def q_min(actions):
        rows = np.tile(obs, (3, 1))
        x = np.concatenate([rows, actions.reshape(12, ACT_DIM)], axis=1)
        out = []
        for k in range(members):
            h = x
            for i in range(3):
                h = h @ critics.params[f"W{i}"][k] + critics.params[f"b{i}"][k, 0]
                h = np.maximum(h, 0.0) if i < 2 else h
            out.append(h[:, 0])
        return np.min(out, axis=0).reshape(3, 4)

    value, selected = critics.min_at_samples(obs, a)
    np.testing.assert_allclose(value, q_min(a), rtol=1e-12, atol=1e-14)
    weights = rng.normal(size=(3, 4))
    grad = critics.action_grad(selected, weights.reshape(12, 1)).reshape(3, 4, ACT_DIM)
    np.testing.assert_allclose(
        grad, numerical_grad(lambda x: float((q_min(x) * weights).sum()), a), rtol=1e-5, atol=1e-8
    )
    # the targets answer with their own parameters
    for v in critics.target_params.values():
        v += 0.5
    assert not np.allclose(critics.min_at_samples(obs, a, target=True)[0], value)


def test_the_critics_step_and_polyak_update():
    from aced_cli.agent.critics import Critics

    critics = Critics(OBS_DIM, ACT_DIM, (6, 5), np.random.default_rng(0), 1e-2, 2, np.float64)
    batch = make_batch(2, batch=5)
    y = np.random.default_rng(3).normal(size=5)
    loss, grads, _ = critics.loss_and_grads(batch.obs, batch.actions, y)
    assert_grads_close(
        grads, fd_param_grads(lambda: critics.loss_and_grads(batch.obs, batch.actions, y)[0], critics.params)
    )
    before = {k: v.copy() for k, v in critics.params.items()}
    assert critics.step(batch.obs, batch.actions, y)[0] == loss
    assert critics.loss_and_grads(batch.obs, batch.actions, y)[0] < loss  # one Adam step down the loss
    target = {k: v.copy() for k, v in critics.target_params.items()}
    critics.polyak_update(0.1)
    for k in target:
        assert not np.array_equal(critics.params[k], before[k])
        np.testing.assert_allclose(critics.target_params[k], 0.9 * target[k] + 0.1 * critics.params[k], rtol=1e-13)
    assert list(critics.networks()) == ["qf", "qf_target"] and list(critics.optimizers()) == ["qf_opt"]
