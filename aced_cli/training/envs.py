"""Gymnasium environments: making them (``module:EnvId`` too), checking spaces, the env's own errors
as one sentence (``call_env``), and the one affine map between the agent's [-1, 1] actions and the env's bounds."""

from __future__ import annotations

import contextlib
import importlib
import os
import traceback
import warnings
from pathlib import Path

import numpy as np

from ..errors import AcedError, warn

# MuJoCo 4's compiler warns of a deprecated attribute in a model file Gymnasium ships (HalfCheetah's
# settotalmass), once per env made: nothing a user can act on, so it is dropped
SHIPPED_MODEL_DEPRECATIONS = ("compiler attribute 'settotalmass' is deprecated",)


class EnvError(AcedError, ValueError):
    """An environment that cannot be used, with a sentence saying why."""


class EnvFailure(EnvError):
    """The env's own code raised (its module's import, its constructor, reset or step): the sentence
    names the env and the error; ``details`` is the env's traceback, which ``aced`` prints below it."""

    def __init__(self, message: str, details: str = ""):
        super().__init__(message)
        self.details = details


# what the env's own code may raise that becomes an EnvFailure: all but KeyboardInterrupt, which stops
# a command as Ctrl-C does (a run's loop sees SIGINT as a flag, never as this exception)
ENV_CODE_ERRORS = (Exception, SystemExit)
# the frames above the env's own in its traceback: ours and importlib's (and Gymnasium's: see env_failure)
_CALLERS = (f"{Path(__file__).parents[1]}{os.sep}", f"{Path(importlib.__file__).parent}{os.sep}", "<frozen importlib")


def env_failure(env_id: str, call: str, exc: BaseException) -> EnvFailure:
    """The EnvFailure of ``exc``, raised by the env's code in ``call`` ("step()", "gymnasium.make()", ...): the
    error's first line in the sentence, and below it its traceback from the env's first frame."""
    import gymnasium

    if isinstance(exc, SystemExit):
        what = "called sys.exit()" if exc.code is None else f"called sys.exit({exc.code!r})"
    else:
        first = next(iter(str(exc).strip().splitlines()), "")
        what = f"raised {type(exc).__name__}" + (f": {first}" if first else "")
    tb = exc.__traceback__
    # Gymnasium's frames go too where the env's own follow: they stay if the error is Gymnasium's (its checker)
    for callers in (_CALLERS, (*_CALLERS, f"{Path(gymnasium.__file__).parent}{os.sep}")):
        below = tb
        while below is not None and below.tb_frame.f_code.co_filename.startswith(callers):
            below = below.tb_next
        if below is None:
            break
        tb = below
    details = "".join(traceback.format_exception(type(exc), exc, tb))
    return EnvFailure(f"environment '{env_id}': {call} {what}", details)


def call_env(env_id: str, method, *args, **kwargs):
    """``method(*args, **kwargs)``, a method of the env (reset, step, render); what its code raises is an EnvFailure."""
    try:
        return method(*args, **kwargs)
    except ENV_CODE_ERRORS as exc:
        raise env_failure(env_id, f"{method.__name__}()", exc) from None


def reset_env(env_id: str, env, **kwargs):
    """``env.reset(**kwargs)`` as an EnvFailure when it fails or returns what Gymnasium's API does not: an
    ``(observation, info)`` pair, the observation of the env's own shape."""
    out = call_env(env_id, env.reset, **kwargs)
    if not (isinstance(out, tuple) and len(out) == 2):
        raise EnvFailure(f"environment '{env_id}': reset() returned {_shown(out)}, not Gymnasium's (observation, info)")
    _check_observation(env_id, env, "reset()", out[0])
    return out


def step_env(env_id: str, env, action):
    """``env.step(action)`` as an EnvFailure when it fails or returns what Gymnasium's API does not: five
    values, the observation of the env's own shape, a reward that is one number."""
    out = call_env(env_id, env.step, action)
    if not (isinstance(out, tuple) and len(out) == 5):
        raise EnvFailure(
            f"environment '{env_id}': step() returned {_shown(out)}, not Gymnasium's (observation, reward, "
            "terminated, truncated, info)"
        )
    _check_observation(env_id, env, "step()", out[0])
    if not _is_number(out[1]):
        raise EnvFailure(f"environment '{env_id}': step() returned the reward {out[1]!r}, not a number")
    return out


def _is_number(x) -> bool:
    """One real number: a scalar that ``float`` reads, not text ("1.5" would read)."""
    if isinstance(x, (str, bytes)) or np.ndim(x) != 0:
        return False
    try:
        float(x)
    except (TypeError, ValueError):
        return False
    return True


def _check_observation(env_id: str, env, call: str, obs) -> None:
    shape, space = np.shape(obs), env.observation_space.shape
    if shape != space:
        raise EnvFailure(
            f"environment '{env_id}': {call} returned an observation of shape {shape}, where its observation "
            f"space has shape {space}"
        )


def _shown(out) -> str:
    """What a reset or a step returned, in a few words: "a tuple of 4 values", "an ndarray"."""
    if isinstance(out, tuple):
        return f"a tuple of {len(out)} value{'s' * (len(out) != 1)}"
    name = type(out).__name__
    return f"{'an' if name[0] in 'aeiou' or name == 'ndarray' else 'a'} {name}"  # "an ndarray", as it is read


def make_env(env_id: str, render_mode: str | None = None, **kwargs):
    """gymnasium.make, with ``module:EnvId`` importing the module that registers EnvId;
    ``kwargs`` go to the env (e.g. ``width``, ``height`` of a MuJoCo env's frames).

    An env that takes none of ``kwargs`` raises their TypeError as it is, for the caller to make it
    without them; any other error of the env's own code is an EnvFailure."""
    import gymnasium as gym

    if ":" in env_id:
        module, _, name = env_id.partition(":")
        _import_env_module(module, env_id)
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
    except ENV_CODE_ERRORS as exc:
        if (isinstance(exc, TypeError) and kwargs) or _stopped_by_mujoco_gl(exc):
            raise
        raise env_failure(env_id, "gymnasium.make()", exc) from None
    check_spaces(env, env_id)
    return env


def _import_env_module(module: str, env_id: str) -> None:
    """Import the module of ``module:EnvId``, which registers EnvId."""
    if not module.strip():
        raise EnvError(
            f"environment '{env_id}' names no module before ':'; give module:EnvId (mypkg.envs:MyEnv-v0) "
            "or a registered id (Pendulum-v1)"
        )
    if module.startswith("."):
        raise EnvError(f"environment '{env_id}': '{module}' is a relative module name; give its full name")
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (module == exc.name or module.startswith(f"{exc.name}.")):
            raise env_failure(env_id, f"importing '{module}'", exc) from None  # a module it imports
        raise EnvError(f"cannot import module '{module}' for environment '{env_id}': {exc}") from None
    except ENV_CODE_ERRORS as exc:
        if _stopped_by_mujoco_gl(exc):
            raise
        raise env_failure(env_id, f"importing '{module}'", exc) from None


def _stopped_by_mujoco_gl(exc: BaseException) -> bool:
    """MuJoCo's import stopped by a MUJOCO_GL it does not know: ``video.mujoco_gl_errors`` says so."""
    return isinstance(exc, RuntimeError) and "MUJOCO_GL" in str(exc)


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
    if len(env.action_space.shape) != 1 or env.action_space.shape[0] == 0:
        raise EnvError(
            f"environment '{env_id}' has action space {env.action_space}; ACED needs a flat Box of at least one action"
        )
    if not (np.all(np.isfinite(env.action_space.low)) and np.all(np.isfinite(env.action_space.high))):
        raise EnvError(f"environment '{env_id}' has unbounded actions; ACED needs finite Box bounds")
    obs_space = env.observation_space
    if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1 or obs_space.shape[0] == 0:
        raise EnvError(
            f"environment '{env_id}' has observation space {obs_space}; "
            "ACED needs a flat Box of at least one observation"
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
        call_env(env_id, env.close)


def env_rng_state(env) -> dict:
    """The state of the env's own Generator (which its resets after the first continue): a checkpoint holds it."""
    return env.unwrapped.np_random.bit_generator.state


def set_env_rng_state(env, state: dict) -> None:
    env.unwrapped.np_random.bit_generator.state = state
