"""The agent layer: the algorithms (``base.Algorithm``), their actors, critics, regularizers and replay buffer.

``make_agent`` is the one place an algorithm is built, ``check_settings`` the one place its settings
are checked. A new algorithm is one class implementing ``base.Algorithm`` and one entry in
``ALGORITHMS``. Nothing here imports the layers above (training, experiments, cli): a TrainConfig
comes in as an argument.
"""

from __future__ import annotations

import numpy as np

from .aced import ACED, Agent  # Agent: ACED's older name, which scripts import
from .base import Algorithm, SettingsError
from .deterministic import DDPG, TD3

# SAC is ACED with the entropy regularizer (the paper's Algorithm 1 covers both): no entry of its own
ALGORITHMS: dict[str, type[Algorithm]] = {cls.name: cls for cls in (ACED, TD3, DDPG)}


def algorithm_class(name: str) -> type[Algorithm]:
    """The algorithm named ``name``."""
    if name not in ALGORITHMS:
        raise SettingsError("unknown algorithm '{got}': choose one of {known}", got=name, known=", ".join(ALGORITHMS))
    return ALGORITHMS[name]


def algorithm_of(config) -> type[Algorithm]:
    """The algorithm a TrainConfig trains: its ``algo`` (SAC is ACED with ``reg="entropy"``)."""
    return algorithm_class(config.algo)


def check_settings(config) -> None:
    """Refuse the settings of a TrainConfig that its algorithm cannot be built from, and a wrong value
    of a setting only other algorithms read (``policy_delay=0`` with ACED: it would change nothing,
    but it is still wrong): a SettingsError with one sentence (``training.config.validate`` passes it
    on as a ConfigError naming the flags)."""
    mine = algorithm_of(config)
    mine.check_settings(config)
    for other in ALGORITHMS.values():
        other.check_values(config)


def make_agent(config, obs_dim: int, act_dim: int, rng: np.random.Generator, dtype=np.float32) -> Algorithm:
    """The algorithm of a TrainConfig for observations of ``obs_dim`` and actions of ``act_dim``
    dimensions, its networks drawn from ``rng``."""
    return algorithm_of(config)(config, obs_dim, act_dim, rng, dtype)


__all__ = [
    "ACED",
    "ALGORITHMS",
    "DDPG",
    "TD3",
    "Agent",
    "Algorithm",
    "SettingsError",
    "algorithm_class",
    "algorithm_of",
    "check_settings",
    "make_agent",
]
