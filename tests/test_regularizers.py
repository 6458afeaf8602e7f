"""Tests of aced_cli.agent.regularizers: the family of regularizers F and its registry.

Each regularizer's estimate is checked bit for bit against the ged.py function it wraps (or,
for SAC's entropy, against -mean log pi), its gradient through the actor against float64 central
finite differences of its value, its automatic-alpha target against ged.target_value and
ged.joint_target_value, and the registry's answers against the settings checks they drive.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import assert_grads_close, fd_param_grads

from aced_cli import agent, ged
from aced_cli.agent import actors, regularizers
from aced_cli.agent.regularizers import REGULARIZERS, make_regularizer
from aced_cli.training.config import ConfigError, TrainConfig, flag_of, validate

OBS_DIM, ACT_DIM = 3, 2


def build(reg: str, policy: str = "sg", **settings):
    config = TrainConfig(reg=reg, policy=policy, hidden=(5,), **settings)
    actor = actors.make_actor(policy, OBS_DIM, ACT_DIM, config.hidden, np.float64)
    return make_regularizer(config.algorithm_settings(), actor, np.float64), actor


def samples(seed=0, n_samples=3, batch=4):
    return np.random.default_rng(seed).uniform(-0.9, 0.9, size=(n_samples, batch, ACT_DIM))


# ---------------------------------------------------------------------------
# The registry


def test_the_registry_names_every_regularizer_once_in_the_order_the_help_lists():
    assert tuple(REGULARIZERS) == ("ged", "internal", "gmd", "entropy", "none")
    for name, cls in REGULARIZERS.items():
        assert cls.name == name and cls.title
        policy = "sg" if cls.needs_density else "dm"
        reg, _ = build(name, policy)
        assert isinstance(reg, cls)


def test_an_unknown_regularizer_is_one_sentence():
    with pytest.raises(agent.SettingsError) as info:
        regularizers.regularizer_class("l2")
    assert str(info.value) == "unknown regularizer 'l2': choose one of ged, internal, gmd, entropy, none"
    assert isinstance(info.value, ValueError)
    with pytest.raises(ConfigError, match="^unknown regularizer 'l2': choose one of ged, internal"):
        validate(TrainConfig(reg="l2"))


def test_what_each_regularizer_declares():
    declared = {
        name: (cls.weighted, cls.needs_density, cls.needs_pairs, cls.has_kernel, cls.has_joint_form, cls.has_pair_term)
        for name, cls in REGULARIZERS.items()
    }
    assert declared == {
        "ged": (True, False, True, True, True, True),
        "internal": (True, False, True, True, True, True),
        "gmd": (True, False, True, False, True, False),
        "entropy": (True, True, False, False, False, False),
        "none": (False, False, False, False, False, False),
    }


@pytest.mark.parametrize(
    "settings, sentence",
    [
        (dict(reg="entropy", policy="dm"), "the entropy regularizer (SAC) needs a density: use it with --policy "
         "sg or nf"),
        (dict(reg="entropy", policy="sg", joint=True), "--joint is a form of the ged, internal and gmd regularizers, "
         "not of 'entropy'"),
        (dict(reg="gmd", n_samples=1), "--n must be at least 2 (the regularizer needs a pair of samples per state), "
         "got 1"),
        (dict(reg="internal", phi="power-2"), "phi 'power-2' needs 0 < K < 1"),
        (dict(reg="gmd", target_of="spread"), "--target-of spread tunes alpha on the pair term of the GED regularizer"),
        (dict(alpha="-1"), "--alpha must be 'auto' or a number >= 0, got -1"),
        (dict(policy="xy"), "unknown policy 'xy': choose one of dm, sg, nf, nn, gm"),
    ],
)  # fmt: skip
def test_the_agents_settings_check_is_one_sentence_that_validate_passes_on(settings, sentence):
    """agent/ names the settings as the library does (``n_samples``), validate by their flags (``--n``)."""
    config = TrainConfig(**settings)
    with pytest.raises(agent.SettingsError) as info:
        agent.check_settings(config)
    assert info.value.render(flag_of).startswith(sentence)
    assert "--" not in str(info.value) and str(info.value) == info.value.render()
    with pytest.raises(ConfigError) as passed_on:
        validate(config)
    assert str(passed_on.value) == info.value.render(flag_of)


def test_settings_the_regularizer_does_not_read_pass_the_check():
    agent.check_settings(TrainConfig(reg="gmd", phi="log"))  # gmd has no kernel
    agent.check_settings(TrainConfig(reg="entropy", policy="nf", n_samples=1))  # no pairs needed
    agent.check_settings(TrainConfig(reg="none", n_samples=1))


def test_a_wrong_value_is_refused_even_where_nothing_reads_it():
    with pytest.raises(agent.SettingsError, match="unknown phi 'nonsense'"):
        agent.check_settings(TrainConfig(reg="gmd", phi="nonsense"))


# ---------------------------------------------------------------------------
# The estimates against the ged functions they wrap


@pytest.mark.parametrize("joint", [False, True])
def test_ged_estimate_is_ged_regularizer_value_and_grad(joint):
    reg, _ = build("ged", phi="log", joint=joint, joint_samples=5)
    a = samples(1)
    est = reg.estimate(a, None, np.random.default_rng(7))
    ref = ged.regularizer_value_and_grad(a, "log", per_dim=not joint, n_uniform=5, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(est.value, ref[0])
    np.testing.assert_array_equal(est.d_actions, ref[1])
    assert est.d_log_prob is None
    # the critic target asks for the value alone
    no_grad = reg.estimate(a, None, np.random.default_rng(7), need_grad=False)
    np.testing.assert_array_equal(no_grad.value, ref[0])
    assert no_grad.d_actions is None and no_grad.d_log_prob is None


@pytest.mark.parametrize("joint", [False, True])
def test_internal_and_gmd_estimates_are_their_ged_functions(joint):
    a = samples(2)
    internal, _ = build("internal", phi="power-0.5", joint=joint)
    est = internal.estimate(a, None)
    ref = ged.internal_energy_value_and_grad(a, "power-0.5", per_dim=not joint)
    np.testing.assert_array_equal(est.value, ref[0])
    np.testing.assert_array_equal(est.d_actions, ref[1])
    gmd, _ = build("gmd", joint=joint)
    est = gmd.estimate(a, None)
    ref = ged.gmd_value_and_grad(a, per_dim=not joint)
    np.testing.assert_array_equal(est.value, ref[0])
    np.testing.assert_array_equal(est.d_actions, ref[1])
    assert est.d_log_prob is None and gmd.estimate(a, None, need_grad=False).d_actions is None


@pytest.mark.parametrize("policy", actors.DENSITY_POLICIES)
def test_entropy_estimate_is_minus_the_mean_log_prob_and_acts_through_it(policy):
    reg, actor = build("entropy", policy)
    params = actor.init(np.random.default_rng(0))
    obs = np.random.default_rng(1).normal(size=(4, OBS_DIM))
    a, cache = actor.sample(params, obs, 3, np.random.default_rng(2))
    est = reg.estimate(a, cache)
    np.testing.assert_array_equal(est.value, -actor.log_prob(cache).mean(axis=0))
    assert est.d_actions is None
    np.testing.assert_array_equal(est.d_log_prob, np.full((3, 4), -1.0 / 3))


def test_none_is_zero_and_never_weighted():
    reg, _ = build("none", "dm")
    est = reg.estimate(samples(), None)
    np.testing.assert_array_equal(est.value, np.zeros(4))
    assert est.d_actions is None and est.d_log_prob is None
    assert not reg.weighted and reg.target_value(ACT_DIM, 0.09) == 0.0


@pytest.mark.parametrize(
    "policy, reg, settings",
    [("gm", "ged", {}), ("dm", "ged", dict(joint=True)), ("sg", "internal", {}), ("gm", "gmd", {}),
     ("sg", "entropy", {}), ("nf", "entropy", {})],
)  # fmt: skip
def test_the_estimates_gradient_through_the_actor_matches_finite_differences(policy, reg, settings):
    """d mean_b F^(s) / d(actor params) by backpropagating the estimate's gradient along its path
    (the actions, or log pi for the entropy) against central differences of the value, in float64."""
    regularizer, actor = build(reg, policy, **settings)
    params = actor.init(np.random.default_rng(3))
    obs = np.random.default_rng(4).normal(size=(2, OBS_DIM))

    def estimate():  # the same noise (and Monte Carlo uniforms) on every call
        a, cache = actor.sample(params, obs, 3, np.random.default_rng(5))
        return regularizer.estimate(a, cache, np.random.default_rng(6)), cache, a

    est, cache, a = estimate()
    d_actions = est.d_actions / 2 if est.d_actions is not None else np.zeros_like(a)
    if est.d_log_prob is None:
        grads = actor.backward(params, cache, d_actions)
    else:
        grads = actor.backward(params, cache, d_actions, est.d_log_prob / 2)
    numeric = fd_param_grads(lambda: float(estimate()[0].value.mean()), params)
    assert_grads_close(grads, numeric)
    assert max(np.abs(g).max() for g in numeric.values()) > 1e-4


# ---------------------------------------------------------------------------
# Automatic alpha: the target T and the held value


@pytest.mark.parametrize("joint", [False, True])
def test_targets_are_the_ged_target_values(joint):
    target = ged.joint_target_value if joint else ged.target_value
    std = 0.2
    assert build("ged", phi="log", joint=joint)[0].target_value(ACT_DIM, std) == target("log", ACT_DIM, std)
    assert build("internal", joint=joint)[0].target_value(ACT_DIM, std) == target(
        "power-0.25", ACT_DIM, std, reg="internal"
    )
    spread = build("ged", joint=joint, target_of="spread")[0]
    assert spread.target_value(ACT_DIM, std) == target("power-0.25", ACT_DIM, std, reg="internal")
    # gmd's value E|a - a'| uses no kernel: its target is the same whatever kernel ged.py is handed
    gmd = build("gmd", joint=joint)[0]
    assert gmd.target_value(ACT_DIM, std) == target(regularizers.GiniMeanDifference.target_phi, ACT_DIM, std, reg="gmd")
    assert gmd.target_value(ACT_DIM, std) == pytest.approx(target("log", ACT_DIM, std, reg="gmd"), abs=1e-12)
    assert build("entropy")[0].target_value(ACT_DIM, std) == -ACT_DIM


def test_the_held_value_is_the_estimate_except_for_the_spread_target():
    a = samples(3)
    for reg in ("ged", "internal", "gmd"):
        regularizer = build(reg)[0]
        value = regularizer.estimate(a, None).value
        assert regularizer.held_value(a, value) is value
    spread = build("ged", target_of="spread")[0]
    value = spread.estimate(a, None).value
    pair = ged.internal_energy_value_and_grad(a, "power-0.25", need_grad=False)[0]
    np.testing.assert_array_equal(spread.held_value(a, value), pair)
    internal = build("internal", target_of="spread")[0]  # its value is the pair term already
    value = internal.estimate(a, None).value
    assert internal.held_value(a, value) is value
