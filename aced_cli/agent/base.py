"""What the training loop knows of an algorithm: the one interface every algorithm of ``agent/`` implements.

The loop (``training/trainer.py``) builds an algorithm with ``agent.make_algorithm``, asks it for
actions, feeds it minibatches, logs the columns it declares, saves what ``state_dict`` gives, and
knows nothing else of its inside: a new algorithm is one new class here, registered in
``agent/__init__.py``.
"""

from __future__ import annotations

import dataclasses
import functools
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from .. import nn
from ..errors import AcedError
from .buffer import Batch
from .settings import Sentence

# the most steps a run takes and updates it counts: its counters (Adam's t, TD3's updates) are int64
MAX_COUNT = 2**63 - 1


class SettingsError(AcedError, ValueError):
    """Settings an algorithm cannot be built from, with one sentence saying why: a ``settings.Sentence``,
    ``SettingsError("{atoms} must be at least 1, got {got}", got=0)``. Its ``str`` names the settings as
    the library does ("atoms must be at least 1, got 0"); ``training.config.validate`` passes it on as a
    ConfigError naming their flags (``render(flag_of)``: "--atoms must be at least 1, got 0")."""

    def __init__(self, template: str, **values):
        self.sentence = Sentence(template, **values)
        super().__init__(str(self.sentence))

    def render(self, name_of=str) -> str:
        """The sentence, each setting it names written as ``name_of(name)``."""
        return self.sentence.render(name_of)

    def __reduce__(self):  # a copy or a pickle is built from the template, as this one was
        return functools.partial(type(self), self.sentence.template, **self.sentence.values), ()


@dataclasses.dataclass(frozen=True)
class NoSettings:
    """The settings of an algorithm that has none of its own."""


class Algorithm(ABC):
    """An off-policy actor-critic: its networks, their optimizers, and one update from a minibatch.

    Built as ``cls(settings, obs_dim, act_dim, rng, dtype, hidden=..., lr=..., gamma=..., tau=...)``:
    its own settings (a ``Settings``), then the sizes every algorithm shares (``agent.make_algorithm``
    builds one from a TrainConfig so). ``actor`` and ``actor_params`` are the policy
    (``agent/actors.py``), which a checkpoint's ``load_policy`` takes out on its own.
    """

    name: ClassVar[str]  # its key in ``agent.ALGORITHMS`` (``--algo``)
    # the frozen dataclass of the settings only this algorithm reads (``phi`` is ACED's), each declared
    # with ``settings.setting``; ``training.config.TrainConfig`` takes its fields as its own
    Settings: ClassVar[type] = NoSettings
    # the names of its fields, derived from ``Settings`` (``__init_subclass__``): the settings of the
    # other algorithms mean nothing for this one (``training.config.inert_settings``)
    settings: ClassVar[tuple[str, ...]] = ()
    # the progress.csv columns this algorithm fills at every evaluation, in order (``progress``)
    logged: ClassVar[tuple[str, ...]] = ()
    # the columns filled only where the loop asks an update for its diagnostics
    diagnostics: ClassVar[tuple[str, ...]] = ()
    # of ``logged``, the ones the progress bar shows beside the returns
    shown: ClassVar[tuple[str, ...]] = ()

    actor: object
    actor_params: dict[str, np.ndarray]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.settings = tuple(f.name for f in dataclasses.fields(cls.Settings))

    @classmethod
    def settings_of(cls, config):
        """Its ``Settings`` read from a config holding every algorithm's (a TrainConfig, or any object
        with those attributes): ``agent.make_algorithm`` splits a TrainConfig so."""
        return cls.Settings(**{name: getattr(config, name) for name in cls.settings})

    @classmethod
    @abstractmethod
    def check_values(cls, settings) -> None:
        """Refuse a value of one of its own settings that is wrong whatever the others say (an
        unknown policy, a negative noise): a SettingsError, one sentence each. It is asked of every
        algorithm, since a wrong value is refused even where it would change nothing."""

    @classmethod
    def check_settings(cls, settings) -> None:
        """Refuse its own settings that it cannot be built from: their values, then the combinations
        that cannot work together; a SettingsError, one sentence each."""
        cls.check_values(settings)

    @classmethod
    def inert_settings(cls, settings) -> dict[str, Sentence]:
        """Of its own settings, those that change nothing for these (``atoms`` of ACED with an sg
        policy), each with the sentence that says why (a ``Sentence``, which ``training.config``
        renders with the flags); none by default."""
        return {}

    @classmethod
    @abstractmethod
    def update_nbytes(cls, settings, obs_dim: int, act_dim: int, batch_size: int, hidden: tuple[int, ...]) -> int:
        """About how many bytes its networks (with their targets, gradients and Adam moments) and the
        activations of one update take, float32: an estimate to refuse sizes that no memory holds, not a
        measurement (``training.memory.check_update_memory``; ``tests/test_bad_options.py`` compares the two)."""

    @abstractmethod
    def update(self, batch: Batch, rng: np.random.Generator, diagnostics: bool = False) -> dict[str, float]:
        """One update from a minibatch; its metrics (with ``diagnostics``, also those of ``diagnostics``).

        The loop's divergence guard stops the run at the first metric that is not finite.
        """

    def act(self, obs: np.ndarray, rng: np.random.Generator | None = None, deterministic: bool = False) -> np.ndarray:
        """Actions in [-1, 1] for observations (B, m) (or one (m,)): the actor's, with its exploration
        (a sample of the policy; TD3's Gaussian noise) unless deterministic."""
        return self.actor.act(self.actor_params, obs, rng, deterministic)

    def progress(self, metrics: dict[str, float]) -> dict[str, float | None]:
        """The ``logged`` and ``diagnostics`` columns of a progress row, from the last update's metrics
        (empty before the first update: every column is then None)."""
        return {name: metrics.get(name) for name in (*self.logged, *self.diagnostics)}

    def facts(self) -> dict[str, float | None]:
        """Values derived from the settings that a run records in its config.json and prints with them."""
        return {}

    # -- state as plain arrays: built from the three groups an algorithm declares ---------

    @abstractmethod
    def networks(self) -> dict[str, dict[str, np.ndarray]]:
        """Every live parameter dict under its checkpoint prefix, the policy's (``"actor"``) first."""

    @abstractmethod
    def optimizers(self) -> dict[str, nn.Adam]:
        """Every optimizer under its checkpoint prefix."""

    def scalars(self) -> dict[str, np.ndarray]:
        """Live learned arrays saved under their own name (ACED's ``log_alpha``); none by default."""
        return {}

    def parameters(self) -> dict[str, np.ndarray]:
        """The live parameter arrays (policy, critics, targets, ...) under flat names."""
        out = {}
        for prefix, params in self.networks().items():
            out.update(nn.flatten(prefix, params))
        out.update(self.scalars())
        return out

    def state_dict(self) -> dict[str, np.ndarray]:
        """A snapshot (copies) of every array, optimizer states included, under flat names."""
        out = {k: v.copy() for k, v in self.parameters().items()}
        for name, opt in self.optimizers().items():
            out.update(nn.flatten(name, opt.state_dict()))
        return out

    def load_state_dict(self, state: dict[str, np.ndarray], weights_only: bool = False) -> None:
        """Copy a ``state_dict`` in (only the policy with ``weights_only``); every name, shape and dtype
        is checked before anything is overwritten (a cast would train on other numbers without a word)."""
        networks = self.networks()
        if weights_only:
            networks = {"actor": networks["actor"]}
        loaded = {prefix: nn.unflatten(prefix, state) for prefix in networks}
        for prefix, params in networks.items():
            check_like(prefix, params, loaded[prefix])
        if not weights_only:
            for name, arr in self.scalars().items():
                check_array(name, state.get(name), arr)
            opt_states = {name: nn.unflatten(name, state) for name in self.optimizers()}
            for name, opt in self.optimizers().items():
                check_like(f"{name}/m", opt.m, nn.unflatten("m", opt_states[name]))
                check_like(f"{name}/v", opt.v, nn.unflatten("v", opt_states[name]))
                check_array(f"{name}/t", opt_states[name].get("t"), opt.state_dict()["t"])
        for prefix, params in networks.items():
            for k, arr in loaded[prefix].items():
                params[k][...] = arr
        if not weights_only:
            for name, arr in self.scalars().items():
                arr[...] = state[name]
            for name, opt in self.optimizers().items():
                opt.load_state_dict(opt_states[name])


def mlp_params(sizes) -> int:
    """The weights and biases of an MLP of layer ``sizes``, for ``update_nbytes``."""
    return sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:]))


def check_like(prefix: str, params: dict, loaded: dict) -> None:
    """Refuse ``loaded`` unless it holds the arrays of ``params``, by name, shape and dtype."""
    if loaded.keys() != params.keys():
        raise ValueError(f"'{prefix}' holds arrays {sorted(loaded)}, expected {sorted(params)}")
    for k, arr in loaded.items():
        check_array(f"{prefix}/{k}", arr, params[k])


def check_array(name: str, arr: np.ndarray | None, like: np.ndarray) -> None:
    """Refuse ``arr`` (None: not in the file) unless it has the shape and dtype of ``like``."""
    if arr is None:
        raise ValueError(f"'{name}' is missing")
    if arr.shape != like.shape:
        raise ValueError(f"'{name}' has shape {arr.shape}, expected {like.shape}")
    if arr.dtype != like.dtype:
        raise ValueError(f"'{name}' holds {arr.dtype} values, expected {like.dtype}")
