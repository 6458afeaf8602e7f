"""Tiny Gymnasium environments that tests/test_buffer_envs.py and tests/test_user_envs.py make through
``toy_envs:EnvId``, broken ones among them.

Importing this module registers them (that is what the ``module:EnvId`` form relies on).
"""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

TOY_LOW = np.array([-3.0, 0.0], dtype=np.float32)  # non-unit, asymmetric bounds
TOY_HIGH = np.array([1.0, 5.0], dtype=np.float32)


class AcedToyEnv(gym.Env):
    """Observation: 3 numbers; action in [-3, 1] x [0, 5]; reward -|a - midpoint|^2."""

    metadata = {"render_modes": []}

    def __init__(self, action_low=TOY_LOW, action_high=TOY_HIGH, obs_shape=(3,), render_mode=None):
        self.action_space = spaces.Box(
            np.asarray(action_low, np.float32), np.asarray(action_high, np.float32), dtype=np.float32
        )
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=obs_shape, dtype=np.float32)
        self._t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self.np_random.normal(size=self.observation_space.shape).astype(np.float32), {}

    def step(self, action):
        self._t += 1
        mid = 0.5 * (self.action_space.low + self.action_space.high)
        reward = -float(np.sum((np.asarray(action) - mid) ** 2))
        obs = self.np_random.normal(size=self.observation_space.shape).astype(np.float32)
        return obs, reward, False, False, {}


def _register(env_id, **kwargs):
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=AcedToyEnv, max_episode_steps=5, kwargs=kwargs)


_register("AcedToy-v0")
_register("AcedToyUnbounded-v0", action_low=[-np.inf], action_high=[np.inf])
_register("AcedToyImageObs-v0", obs_shape=(2, 2))


class AcedNanRewardEnv(AcedToyEnv):
    """AcedToy whose reward turns NaN after 300 steps of the process: a run on it diverges."""

    total = 0

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        AcedNanRewardEnv.total += 1
        return obs, (float("nan") if AcedNanRewardEnv.total > 300 else reward), terminated, truncated, info


if "AcedNanReward-v0" not in gym.registry:
    gym.register(id="AcedNanReward-v0", entry_point=AcedNanRewardEnv, max_episode_steps=5)


# ---------------------------------------------------------------------------
# Broken envs: the user's own code failing (tests/test_user_envs.py)


class AcedBrokenInitEnv(AcedToyEnv):
    """An env whose constructor raises, as one missing its hardware would."""

    def __init__(self, **kwargs):
        raise ValueError("no robot is attached to /dev/robot0")


class AcedFailingEnv(AcedToyEnv):
    """AcedToy whose ``step`` raises from the ``fail_at``-th step of the process on (counted over every
    instance, the evaluation env's too), while the file ``flag`` exists: a run on it fails mid-run, and
    resumes once the file is gone. The test sets ``fail_at`` and ``flag`` and zeroes ``steps``."""

    steps = 0
    fail_at = 1
    flag = None

    def step(self, action):
        AcedFailingEnv.steps += 1
        if AcedFailingEnv.steps >= AcedFailingEnv.fail_at and os.path.exists(AcedFailingEnv.flag):
            raise RuntimeError(f"the simulator lost its robot\n(on step call {AcedFailingEnv.steps})")
        return super().step(action)


class AcedBrokenCloseEnv(AcedToyEnv):
    """An env whose ``close`` raises."""

    def close(self):
        raise OSError("the robot's port is already closed")


for _id, _entry in (
    ("AcedBrokenInit-v0", AcedBrokenInitEnv),
    ("AcedFailing-v0", AcedFailingEnv),
    ("AcedBrokenClose-v0", AcedBrokenCloseEnv),
):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=5)
_register("AcedToyMatrixActions-v0", action_low=-np.ones((2, 2)), action_high=np.ones((2, 2)))
_register("AcedToyNoActions-v0", action_low=np.zeros(0), action_high=np.zeros(0))
