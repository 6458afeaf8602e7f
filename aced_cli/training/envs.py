"""Gymnasium environments: making them (``module:EnvId`` too), checking spaces, and the
one affine map between the agent's [-1, 1] actions and the env's bounds."""

from __future__ import annotations

import contextlib
import importlib
import warnings

import numpy as np

from ..errors import AcedError, warn

# MuJoCo 4's compiler warns of a deprecated attribute in a model file Gymnasium ships (HalfCheetah's
# settotalmass), once per env made: nothing a user can act on, so it is dropped
SHIPPED_MODEL_DEPRECATIONS = ("compiler attribute 'settotalmass' is deprecated",)


class EnvError(AcedError, ValueError):
    """An environment that cannot be used, with a sentence saying why."""


def make_env(env_id: str, render_mode: str | None = None, **kwargs):
    """gymnasium.make, with ``module:EnvId`` importing the module that registers EnvId;
    ``kwargs`` go to the env (e.g. ``width``, ``height`` of a MuJoCo env's frames)."""
    import gymnasium as gym

    if ":" in env_id:
        module, _, name = env_id.partition(":")
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise EnvError(f"cannot import module '{module}' for environment '{env_id}': {exc}") from None
    else:
        name = env_id
    try:
        with warnings.catch_warnings(), _mujoco_warnings(name):
            warnings.simplefilter("ignore", DeprecationWarning)  # v4 MuJoCo ids are the paper's
            env = gym.make(name, **({"render_mode": render_mode} if render_mode else {}), **kwargs)
    except gym.error.Error as exc:
        raise EnvError(f"cannot make environment '{env_id}': {exc}") from None
    except ImportError as exc:
        raise EnvError(f"environment '{env_id}' needs a package that is not installed: {exc}") from None
    check_spaces(env, env_id)
    return env


def relay_mujoco_warning(message: str) -> None:
    """A warning of MuJoCo's as one AcedWarning, but for the deprecations of the shipped models."""
    if not message.startswith(SHIPPED_MODEL_DEPRECATIONS):
        warn(f"MuJoCo: {message}")


@contextlib.contextmanager
def _mujoco_warnings(name: str):
    """While a MuJoCo env is made, MuJoCo's warnings go through ``relay_mujoco_warning`` instead of
    its own lines on stdout; the handler before is put back after (warnings while stepping, such as
    an unstable simulation, keep MuJoCo's own)."""
    import gymnasium as gym

    try:
        mujoco_env = "mujoco" in str(gym.spec(name).entry_point)
    except gym.error.Error:  # an unknown id: gym.make says so
        mujoco_env = False
    if not mujoco_env:
        yield
        return
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(relay_mujoco_warning)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def check_spaces(env, env_id: str) -> None:
    from gymnasium import spaces

    if not isinstance(env.action_space, spaces.Box):
        raise EnvError(
            f"environment '{env_id}' has a {type(env.action_space).__name__} action space; "
            "ACED needs continuous (Box) actions"
        )
    if not (np.all(np.isfinite(env.action_space.low)) and np.all(np.isfinite(env.action_space.high))):
        raise EnvError(f"environment '{env_id}' has unbounded actions; ACED needs finite Box bounds")
    if not isinstance(env.observation_space, spaces.Box) or len(env.observation_space.shape) != 1:
        raise EnvError(
            f"environment '{env_id}' has observation space {env.observation_space}; "
            "ACED needs a flat Box of observations"
        )


def space_signature(env) -> dict:
    """What a checkpoint must agree on with an env: dimensions and action bounds."""
    return {
        "obs_dim": int(env.observation_space.shape[0]),
        "act_dim": int(env.action_space.shape[0]),
        "act_low": [float(x) for x in env.action_space.low],
        "act_high": [float(x) for x in env.action_space.high],
    }


class ActionScaler:
    """a_env = low + (a + 1) (high - low) / 2 for a in [-1, 1]^n, and its inverse."""

    def __init__(self, low, high):
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        self.half_range = 0.5 * (self.high - self.low)

    def to_env(self, a: np.ndarray) -> np.ndarray:
        return self.low + (np.asarray(a, dtype=np.float64) + 1.0) * self.half_range

    def from_env(self, a_env: np.ndarray) -> np.ndarray:
        return (np.asarray(a_env, dtype=np.float64) - self.low) / self.half_range - 1.0


def env_spaces(env_id: str) -> dict:
    """The ``space_signature`` of an env id (its dimensions and bounds), from an env made and closed at once:
    for checks that must come before a run makes its own envs."""
    env = make_env(env_id)
    try:
        return space_signature(env)
    finally:
        env.close()


def env_rng_state(env) -> dict:
    """The state of the env's own Generator (which its resets after the first continue): a checkpoint holds it."""
    return env.unwrapped.np_random.bit_generator.state


def set_env_rng_state(env, state: dict) -> None:
    env.unwrapped.np_random.bit_generator.state = state
