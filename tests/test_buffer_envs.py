"""Tests of aced_cli.agent.buffer (the replay ring) and aced_cli.training.envs (making envs, space checks,
the [-1, 1] <-> env-bounds map). The env tests use Pendulum-v1, CartPole-v1 and the toy
envs of tests/toy_envs.py, made through the ``module:EnvId`` form."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from aced_cli.agent.buffer import Batch, ReplayBuffer
from aced_cli.errors import AcedWarning
from aced_cli.training import envs

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # so that `toy_envs` is importable

LOW = np.array([-3.0, 0.0])
HIGH = np.array([1.0, 5.0])


# ---------------------------------------------------------------------------
# ReplayBuffer


def transition(i, obs_dim=3, act_dim=2):
    """Transition number i, every field derived from i so rows can be told apart and matched."""
    return (
        np.full(obs_dim, i + 1.0),
        np.full(act_dim, (i + 1.0) / 100.0),
        10.0 * (i + 1),
        np.full(obs_dim, -(i + 1.0)),
        i % 3 == 0,
    )


def filled(capacity, count, obs_dim=3, act_dim=2):
    buf = ReplayBuffer(capacity, obs_dim, act_dim)
    for i in range(count):
        buf.add(*transition(i, obs_dim, act_dim))
    return buf


def ids(state_or_buf_obs):
    """The transition numbers of the rows of an obs array."""
    return [int(round(x)) - 1 for x in np.asarray(state_or_buf_obs)[:, 0]]


def test_ring_wraps_around():
    buf = ReplayBuffer(4, 3, 2)
    assert len(buf) == 0 and buf.pos == 0 and not buf.full
    for i in range(10):
        buf.add(*transition(i))
        assert buf.pos == (i + 1) % 4
        assert len(buf) == min(i + 1, 4)
        assert buf.full == (i + 1 >= 4)
    # 10 transitions in a ring of 4: rows hold 8, 9, 6, 7 (pos = 2 is the oldest)
    assert ids(buf.obs) == [8, 9, 6, 7]
    assert list(buf.rewards) == [90.0, 100.0, 70.0, 80.0]


def test_add_stores_every_field_and_terminated_as_given():
    buf = ReplayBuffer(5, 3, 2)
    flags = [True, False, 1, 0, np.bool_(True)]
    for i, flag in enumerate(flags):
        obs, act, rew, nxt, _ = transition(i)
        buf.add(obs, act, rew, nxt, flag)
    np.testing.assert_array_equal(buf.terminated, [1.0, 0.0, 1.0, 0.0, 1.0])
    np.testing.assert_array_equal(buf.obs[2], [3.0, 3.0, 3.0])
    np.testing.assert_array_equal(buf.next_obs[2], [-3.0, -3.0, -3.0])  # the true next obs, kept apart
    np.testing.assert_allclose(buf.actions[2], [0.03, 0.03], rtol=1e-6)
    assert buf.rewards[2] == 30.0


def test_sample_returns_float32_batch_of_filled_rows_only():
    buf = filled(10, 3, obs_dim=3, act_dim=2)
    batch = buf.sample(600, np.random.default_rng(0))
    assert isinstance(batch, Batch)
    assert batch.obs.shape == (600, 3) and batch.next_obs.shape == (600, 3)
    assert batch.actions.shape == (600, 2)
    assert batch.rewards.shape == (600,) and batch.terminated.shape == (600,)
    for field in batch:
        assert field.dtype == np.float32
    rows = ids(batch.obs)
    assert set(rows) == {0, 1, 2}  # the 7 empty rows are never drawn, all filled rows are
    # every field of a sampled row comes from the same transition
    for r, obs, act, rew, nxt, term in zip(rows, *batch):
        o, a, rw, n, t = transition(r)
        np.testing.assert_array_equal(obs, o)
        np.testing.assert_allclose(act, a, rtol=1e-6)
        assert rew == rw and term == float(t)
        np.testing.assert_array_equal(nxt, n)


def test_sample_after_wrap_uses_the_whole_ring_and_is_seeded():
    buf = filled(4, 7)
    b1 = buf.sample(400, np.random.default_rng(1))
    b2 = buf.sample(400, np.random.default_rng(1))
    assert set(ids(b1.obs)) == {3, 4, 5, 6}
    for x, y in zip(b1, b2):
        np.testing.assert_array_equal(x, y)


def test_state_dict_is_the_filled_part_oldest_first():
    buf = filled(6, 4)
    state = buf.state_dict()
    assert ids(state["obs"]) == [0, 1, 2, 3]
    assert set(state) >= {"obs", "actions", "rewards", "next_obs", "terminated"}
    for name in ("obs", "actions", "rewards", "next_obs", "terminated"):
        assert state[name].shape[0] == 4
    np.testing.assert_array_equal(state["terminated"], [1.0, 0.0, 0.0, 1.0])

    wrapped = filled(4, 7)  # rows hold 4, 5, 6, 3
    state = wrapped.state_dict()
    assert ids(state["obs"]) == [3, 4, 5, 6]
    np.testing.assert_array_equal(state["rewards"], [40.0, 50.0, 60.0, 70.0])
    np.testing.assert_array_equal(ids(state["next_obs"] * -1), [3, 4, 5, 6])


@pytest.mark.parametrize("capacity,count", [(6, 4), (4, 4), (4, 7), (5, 13)])
def test_load_state_dict_restores_and_continues_the_ring(capacity, count):
    original = filled(capacity, count)
    restored = ReplayBuffer(capacity, 3, 2)
    restored.load_state_dict(original.state_dict())
    assert len(restored) == len(original)
    assert restored.full == original.full
    for name, arr in original.state_dict().items():
        np.testing.assert_array_equal(restored.state_dict()[name], arr, err_msg=name)
    # both rings then evolve alike: the next adds overwrite the same (oldest) transitions
    for i in range(count, count + capacity + 2):
        original.add(*transition(i))
        restored.add(*transition(i))
        assert ids(restored.state_dict()["obs"]) == ids(original.state_dict()["obs"])
        assert len(restored) == len(original)


def test_load_state_dict_into_a_larger_buffer():
    original = filled(4, 7)
    bigger = ReplayBuffer(10, 3, 2)
    bigger.load_state_dict(original.state_dict())
    assert len(bigger) == 4 and not bigger.full and bigger.pos == 4
    assert ids(bigger.state_dict()["obs"]) == [3, 4, 5, 6]
    bigger.add(*transition(7))
    assert ids(bigger.state_dict()["obs"]) == [3, 4, 5, 6, 7]


def test_load_state_dict_rejects_too_many_rows_and_wrong_shapes():
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(3, 3, 2).load_state_dict(filled(5, 5).state_dict())
    with pytest.raises(ValueError):
        ReplayBuffer(5, 4, 2).load_state_dict(filled(5, 3).state_dict())  # other obs_dim


def test_state_dict_is_a_snapshot():
    buf = filled(4, 2)
    state = buf.state_dict()
    buf.add(*transition(2))
    buf.obs[0] = 99.0
    assert ids(state["obs"]) == [0, 1]


def test_nbytes_for_matches_the_arrays():
    buf = ReplayBuffer(7, 5, 3)
    total = sum(getattr(buf, f).nbytes for f in ("obs", "actions", "rewards", "next_obs", "terminated"))
    assert ReplayBuffer.nbytes_for(7, 5, 3) == total


# ---------------------------------------------------------------------------
# make_env and the space checks


def test_make_env_pendulum():
    env = envs.make_env("Pendulum-v1")
    try:
        sig = envs.space_signature(env)
        assert sig == {"obs_dim": 3, "act_dim": 1, "act_low": [-2.0], "act_high": [2.0]}
        obs, _ = env.reset(seed=0)
        assert obs.shape == (3,)
        obs, reward, terminated, truncated, _ = env.step(np.array([0.5], dtype=np.float32))
        assert np.isfinite(reward)
    finally:
        env.close()


def test_the_deprecation_in_gymnasiums_halfcheetah_model_is_not_printed(capfd):
    """MuJoCo 4 prints a line on compiling HalfCheetah's model (its settotalmass attribute): a
    user can do nothing about it, so making the env prints nothing, and MuJoCo's handler is back."""
    import warnings

    import mujoco

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nor does it become a warning of ours
        envs.make_env("HalfCheetah-v4").close()
    out, err = capfd.readouterr()
    assert "settotalmass" not in out + err and mujoco.get_mju_user_warning() is None


def test_any_other_mujoco_warning_is_one_warning_of_ours():
    with pytest.warns(AcedWarning, match=r"^MuJoCo: Nan, Inf or huge value in QACC$"):
        envs.relay_mujoco_warning("Nan, Inf or huge value in QACC")


def test_make_env_rejects_discrete_actions():
    with pytest.raises(envs.EnvError, match="Box") as info:
        envs.make_env("CartPole-v1")
    assert "CartPole-v1" in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("env_id", ["NoSuchEnvAtAll-v0", "toy_envs:NoSuchToy-v0"])
def test_make_env_rejects_unknown_ids(env_id):
    with pytest.raises(envs.EnvError):
        envs.make_env(env_id)


def test_make_env_rejects_a_module_that_does_not_import():
    with pytest.raises(envs.EnvError, match="no_such_module_for_aced"):
        envs.make_env("no_such_module_for_aced:Foo-v0")


def test_make_env_module_form_imports_and_registers():
    env = envs.make_env("toy_envs:AcedToy-v0")
    try:
        np.testing.assert_array_equal(env.action_space.low, LOW)
        np.testing.assert_array_equal(env.action_space.high, HIGH)
        assert envs.space_signature(env) == {"obs_dim": 3, "act_dim": 2, "act_low": [-3.0, 0.0], "act_high": [1.0, 5.0]}
        env.reset(seed=0)
        scaler = envs.ActionScaler(env.action_space.low, env.action_space.high)
        _, reward, _, _, _ = env.step(scaler.to_env(np.zeros(2)))
        assert reward == pytest.approx(0.0, abs=1e-9)  # a = 0 is the midpoint of the box
    finally:
        env.close()


@pytest.mark.parametrize(
    "env_id,word", [("toy_envs:AcedToyUnbounded-v0", "unbounded"), ("toy_envs:AcedToyImageObs-v0", "flat")]
)
def test_make_env_rejects_unbounded_actions_and_non_flat_observations(env_id, word):
    with pytest.raises(envs.EnvError, match=word):
        envs.make_env(env_id)


# ---------------------------------------------------------------------------
# ActionScaler


def test_action_scaler_endpoints_and_midpoint():
    s = envs.ActionScaler(LOW, HIGH)
    np.testing.assert_allclose(s.to_env([-1.0, -1.0]), LOW)
    np.testing.assert_allclose(s.to_env([1.0, 1.0]), HIGH)
    np.testing.assert_allclose(s.to_env([0.0, 0.0]), [-1.0, 2.5])
    np.testing.assert_allclose(s.to_env([-1.0, 1.0]), [-3.0, 5.0])
    np.testing.assert_allclose(s.to_env([0.5, -0.5]), [0.0, 1.25])  # -3 + 1.5 * 2, 0 + 0.5 * 2.5
    np.testing.assert_allclose(s.from_env(LOW), [-1.0, -1.0])
    np.testing.assert_allclose(s.from_env(HIGH), [1.0, 1.0])
    np.testing.assert_allclose(s.from_env([-1.0, 2.5]), [0.0, 0.0], atol=1e-15)


def test_action_scaler_round_trips_batches():
    s = envs.ActionScaler(LOW.astype(np.float32), HIGH.astype(np.float32))
    a = np.random.default_rng(0).uniform(-1, 1, size=(50, 2))
    x = s.to_env(a)
    assert x.shape == (50, 2)
    assert np.all(x >= LOW) and np.all(x <= HIGH)
    np.testing.assert_allclose(s.from_env(x), a, rtol=1e-12, atol=1e-12)
    env_actions = np.random.default_rng(1).uniform(LOW, HIGH, size=(50, 2))
    np.testing.assert_allclose(s.to_env(s.from_env(env_actions)), env_actions, rtol=1e-12, atol=1e-12)
