"""Every setting of a training run in one flat frozen dataclass; the defaults are the paper's (docs/reproduction.md).

Each setting is declared once (``agent.settings.setting``: default, help, ``aced train`` flag and the
reader of its text): the run's own and the sizes every algorithm shares in ``RunSettings`` here, each
algorithm's own in its ``Settings`` beside its class in ``agent/``. ``TrainConfig`` gathers them all as
its fields; ``aced train``'s options and a sweep's inline variants are built from its fields.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field

from .. import agent
from ..agent.settings import read_name, read_widths, setting
from ..errors import AcedError


class ConfigError(AcedError, ValueError):
    """Settings that cannot make a run, with one sentence saying why."""


@dataclass(frozen=True)
class RunSettings:
    """The run's own settings and the sizes every algorithm shares (``hidden``, ``lr``, ``gamma``, ``tau``).

    ``env`` and ``algo`` lead TrainConfig's fields, the algorithms' settings follow them, then the rest of these.
    """

    env: str = setting("Hopper-v4", "Gymnasium environment id (module:EnvId for your own registered envs)")
    algo: str = setting(
        "aced",
        "algorithm: aced (ACED; SAC with --reg entropy --policy sg --n 1), td3 or ddpg (Fujimoto et al.'s "
        "TD3 and re-tuned DDPG)",
        read=read_name,
    )
    steps: int = setting(200_000, "total environment steps")
    seed: int = setting(0, "seed of the one random generator the run threads through everything")
    learning_starts: int = setting(10_000, "uniform random actions (and no updates) before this step")
    batch_size: int = setting(256, "minibatch size of each update")
    hidden: tuple[int, ...] = setting(
        (256, 256), "hidden layer widths of the actor and of each critic", read=read_widths
    )
    lr: float = setting(3e-4, "Adam learning rate of the actor, the critics and log alpha")
    buffer_size: int = setting(1_000_000, "replay buffer capacity (transitions)")
    gamma: float = setting(0.99, "discount factor")
    tau: float = setting(0.005, "Polyak averaging rate of the target networks")
    eval_every: int = setting(5_000, "evaluate every this many steps (0: never)")
    eval_episodes: int = setting(10, "episodes per evaluation (deterministic policy)")
    checkpoint_every: int = setting(
        50_000, "also save checkpoint.npz and buffer.npz every this many steps (0: only at evaluations and the end)"
    )
    threads: int = setting(0, "BLAS threads (0: leave the library's default)")
    tensorboard: bool = setting(
        False,
        "also write TensorBoard event files into the run folder's tb/: each evaluation, and the losses, alpha, F, "
        "the action std, the gradient ratios and steps/s every 250 updates (needs tensorboardX: the tensorboard extra)",
    )


LEADING = ("env", "algo")  # the run's settings before the algorithms' ones in TrainConfig


def _gathered_fields() -> list[tuple]:
    """TrainConfig's fields, copied from where each is declared: ``LEADING`` of RunSettings, then every
    algorithm's ``Settings`` in the order of ``agent.ALGORITHMS`` (a setting two algorithms share, as TD3's
    and DDPG's ``exploration_noise``, once), then the rest of RunSettings."""
    run = dataclasses.fields(RunSettings)
    declared = {f.name: f for f in run if f.name in LEADING}
    for algorithm in agent.ALGORITHMS.values():
        for f in dataclasses.fields(algorithm.Settings):
            seen = declared.setdefault(f.name, f)
            if (seen.default, seen.metadata) != (f.default, f.metadata):
                raise TypeError(f"the setting '{f.name}' of --algo {algorithm.name} is declared twice, differently")
    for f in run:
        if f.name in declared and f.name not in LEADING:
            raise TypeError(f"the setting '{f.name}' is declared both by the run and by an algorithm")
        declared.setdefault(f.name, f)
    return [(f.name, f.type, field(default=f.default, metadata=f.metadata)) for f in declared.values()]


class _TrainConfigMethods:
    """What TrainConfig does besides holding its fields."""

    def algorithm_settings(self):
        """The settings of the run's algorithm (an ``ACEDSettings`` for aced, a ``TD3Settings`` for td3, ...)
        from these fields, which ``agent.make_algorithm`` builds it from."""
        return agent.algorithm_of(self).settings_of(self)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def unknown_settings(cls, d: dict) -> list[str]:
        """The keys of a config.json's or a checkpoint's settings that ``from_dict`` cannot read."""
        known = {f.name for f in dataclasses.fields(cls)}
        return sorted(k for k in d if RENAMED.get(k, k) not in known)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """The settings of a config.json or a checkpoint, older ones (``RENAMED``) included, each of its
        default's type (``stored_value``); the keys of other versions are left out."""
        if not isinstance(d, dict):
            raise ConfigError(f"not an object of settings but {json.dumps(d)[:40]}")
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: stored_value(k, v) for k, v in stored_settings(d).items() if k in known})


TrainConfig = dataclasses.make_dataclass(
    "TrainConfig", _gathered_fields(), bases=(_TrainConfigMethods,), frozen=True, namespace={"__module__": __name__}
)
TrainConfig.__doc__ = """Every setting of a training run, flat: one field each, in the order of ``aced train --help``.

``dataclasses.make_dataclass`` copies the fields from where each is declared (``_gathered_fields``): ``env``
and ``algo`` of ``RunSettings``; ACED's (``policy`` ... ``bonus``) of ``agent.aced.ACEDSettings``; TD3's and
DDPG's (``exploration_noise`` ... ``policy_delay``) of ``agent.deterministic.TD3Settings``; then the rest of
``RunSettings`` (``steps`` ... ``tensorboard``). ``algorithm_settings()`` is the settings object of the run's
algorithm; a sweep's variant is a ``dataclasses.replace`` of one, config.json its ``to_dict``.
"""


RENAMED = {"n": "n_samples"}  # old name -> new, for run folders and checkpoints written before
# settings added after runs were made, with the value those runs had: a config.json or checkpoint without
# the key reads as what it ran, whatever the default becomes
BEFORE_IT_EXISTED = {"init": "torch", "bonus": "plain", "tensorboard": False}


def stored_settings(d: dict) -> dict:
    """The settings of a config.json or a checkpoint under today's names (``RENAMED``), with the value of
    ``BEFORE_IT_EXISTED`` for a setting it predates; keys of other versions are kept for the caller to judge."""
    d = {RENAMED.get(k, k): v for k, v in d.items()}
    return {**BEFORE_IT_EXISTED, **d}


_KINDS = {
    bool: "true or false",
    int: "a whole number",
    float: "a number",
    str: "a string",
    tuple: "a list of whole numbers",
}


def stored_value(name: str, value):
    """A setting read from JSON (a config.json, a checkpoint, a sweep.json) as the type its default has
    (a whole number for a float setting, a list of widths as a tuple); ConfigError naming it if not."""
    want = type(getattr(DEFAULTS, name))
    whole = isinstance(value, int) and not isinstance(value, bool)
    if want is tuple:
        ok = isinstance(value, (list, tuple)) and all(isinstance(h, int) and not isinstance(h, bool) for h in value)
        value = tuple(value) if ok else value
    elif want is float:
        ok = (whole or isinstance(value, float)) and math.isfinite(value)
        value = float(value) if ok else value
    elif want is int:
        ok = whole
    elif want is str:
        ok = isinstance(value, str) and value.isprintable()
    else:
        ok = isinstance(value, want)
    if not ok:
        shown = json.dumps(value)
        shown = shown if len(shown) <= 40 else shown[:37] + "..."
        raise ConfigError(f'the setting "{name}" is {shown}, not {_KINDS[want]}')
    return value


_FIELDS = {f.name: f for f in dataclasses.fields(TrainConfig)}


def flag_of(name: str) -> str:
    """The ``aced train`` flag of a setting: ``n_samples`` -> ``--n``, ``target_std`` -> ``--target-std``."""
    flag = _FIELDS[name].metadata["flag"] if name in _FIELDS else None
    return flag or "--" + name.replace("_", "-")


def help_of(name: str) -> str:
    """The one-line description of a setting."""
    return _FIELDS[name].metadata["help"]


def is_switch(name: str) -> bool:
    """Whether a setting is a switch such as ``--joint``: given or not, it takes no text."""
    return _FIELDS[name].metadata["read"] is None


def parse_setting(name: str, text: str):
    """A setting's value from its command-line text, the one reader of ``aced train``'s options and of a
    sweep's inline variants; bad text is a ConfigError of one sentence naming the flag."""
    read = _FIELDS[name].metadata["read"]
    if read is None:
        raise ConfigError(f"{flag_of(name)} is a switch and takes no value")
    try:
        return read(text)
    except ValueError as exc:
        raise ConfigError(f"{flag_of(name)} {exc}") from None


def format_value(value) -> str:
    """A setting's value as the text ``parse_setting`` reads back: ``(256, 256)`` -> ``256,256``."""
    return ",".join(map(str, value)) if isinstance(value, (tuple, list)) else str(value)


DEFAULTS = TrainConfig()


def check_threads(threads: int) -> None:
    """Refuse a negative BLAS thread count (0 leaves the library's default)."""
    if threads < 0:
        raise ConfigError(f"--threads must be >= 0 (0: the library's default), got {threads}")


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask, which a container or taskset narrows)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def cap_threads(threads: int) -> int:
    """``threads``, or the usable cores with a warning where it asks for more: BLAS threads beyond the
    cores only wait on each other (and OpenBLAS hangs on a count in the thousands)."""
    from ..errors import warn

    check_threads(threads)
    cores = usable_cores()
    if threads > cores:
        warn(f"--threads {threads} is more than the {cores} usable cores of this machine; using {cores}")
        return cores
    return threads


def validate(config: TrainConfig) -> None:
    """Refuse settings that cannot make a run, with one sentence each."""
    from ..agent.base import MAX_COUNT

    try:  # the algorithms' own settings, checked in agent/ and named here by their flags
        agent.check_settings(config)
    except agent.SettingsError as exc:
        raise ConfigError(exc.render(flag_of)) from None
    if config.seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer, got {config.seed}")
    positive = {
        "steps": config.steps,
        "batch_size": config.batch_size,
        "buffer_size": config.buffer_size,
        "eval_episodes": config.eval_episodes,
    }
    for name, value in positive.items():
        if value < 1:
            raise ConfigError(f"{flag_of(name)} must be at least 1, got {value}")
    if config.steps > MAX_COUNT:
        raise ConfigError(
            f"--steps must be at most {MAX_COUNT:,} (a run's update counters are 64-bit integers), got {config.steps:,}"
        )
    if not config.hidden or any(h < 1 for h in config.hidden):
        raise ConfigError(f"--hidden must list positive layer widths, got {config.hidden}")
    if config.learning_starts < 0 or config.learning_starts > config.steps:
        raise ConfigError(
            f"--learning-starts ({config.learning_starts}) must be between 0 and --steps ({config.steps})"
        )
    if config.eval_every < 0:
        raise ConfigError(f"--eval-every must be >= 0 (0 turns evaluation off), got {config.eval_every}")
    if not 0 < config.lr < math.inf:
        raise ConfigError(f"--lr must be a finite number > 0, got {config.lr}")
    if not 0 <= config.gamma < 1:
        raise ConfigError(f"--gamma must be in [0, 1), got {config.gamma}")
    if not 0 < config.tau <= 1:
        raise ConfigError(f"--tau must be in (0, 1], got {config.tau}")
    if config.checkpoint_every < 0:
        raise ConfigError(
            f"--checkpoint-every must be >= 0 (0: only at evaluations and the end), got {config.checkpoint_every}"
        )
    check_threads(config.threads)


# ---------------------------------------------------------------------------
# Settings that change nothing a run computes


def other_algorithms_settings(config: TrainConfig) -> dict[str, list[str]]:
    """The settings that only other algorithms than ``config.algo`` read (``--phi`` for TD3), each
    with the names of those that read it; none for an unknown algorithm."""
    mine = agent.ALGORITHMS.get(config.algo)
    if mine is None:
        return {}
    out: dict[str, list[str]] = {}
    for other in agent.ALGORITHMS.values():
        for name in other.settings:
            if name not in mine.settings:
                out.setdefault(name, []).append(other.name)
    return out


def inert_settings(config: TrainConfig) -> dict[str, str]:
    """The settings that change nothing this run computes, each with a sentence saying why
    (``--atoms`` of a policy other than dm, ``--phi`` of a regularizer without a kernel, ...).

    ``aced train`` warns of one given on its command line (a sweep gives every setting to every run),
    ``aced sweep`` refuses one that a variant sets; reports read them as their defaults (``canonical``),
    so that they never split a variant.
    """
    inert = {}
    for name, owners in other_algorithms_settings(config).items():
        inert[name] = (
            f"{flag_of(name)} is a setting of --algo {' and '.join(owners)}; it means nothing with --algo {config.algo}"
        )
    if config.algo in agent.ALGORITHMS:
        why = agent.ALGORITHMS[config.algo].inert_settings(config.algorithm_settings())
        inert.update({name: sentence.render(flag_of) for name, sentence in why.items()})
    if config.eval_every == 0:
        inert["eval_episodes"] = "--eval-episodes means nothing with --eval-every 0 (no evaluations)"
    return inert


def canonical(config: TrainConfig) -> TrainConfig:
    """``config`` with every inert setting at its default: two runs that compute the same have the same one."""
    return dataclasses.replace(config, **{name: getattr(DEFAULTS, name) for name in inert_settings(config)})
