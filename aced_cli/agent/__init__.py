"""The agent layer: the algorithms (``base.Algorithm``), their actors, critics, regularizers and replay buffer.

``make_algorithm`` is the one place an algorithm is built from a TrainConfig, ``check_settings`` the one
place its settings are checked. A new algorithm is one class implementing ``base.Algorithm``, with its
settings as a frozen dataclass beside it (its ``Settings``), and one entry in ``ALGORITHMS``. Nothing
here imports the layers above (training, runs, sweeps, results, benchmark, cli): a TrainConfig comes in
as an argument, an object with every algorithm's settings and the sizes they share as attributes.
"""

from __future__ import annotations

import numpy as np

from .aced import ACED, ACEDSettings
from .base import Algorithm, SettingsError
from .deterministic import DDPG, TD3, DeterministicSettings, TD3Settings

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
    mine.check_settings(mine.settings_of(config))
    for other in ALGORITHMS.values():
        other.check_values(other.settings_of(config))


def make_algorithm(config, obs_dim: int, act_dim: int, rng: np.random.Generator, dtype=np.float32) -> Algorithm:
    """The algorithm of a TrainConfig for observations of ``obs_dim`` and actions of ``act_dim``
    dimensions, its networks drawn from ``rng``: its own settings, and the sizes every algorithm shares."""
    cls = algorithm_of(config)
    return cls(
        cls.settings_of(config),
        obs_dim,
        act_dim,
        rng,
        dtype,
        hidden=config.hidden,
        lr=config.lr,
        gamma=config.gamma,
        tau=config.tau,
    )


__all__ = [
    "ACED",
    "ALGORITHMS",
    "DDPG",
    "TD3",
    "ACEDSettings",
    "DeterministicSettings",
    "TD3Settings",
    "Algorithm",
    "SettingsError",
    "algorithm_class",
    "algorithm_of",
    "check_settings",
    "make_algorithm",
]
