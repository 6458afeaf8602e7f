"""Every setting of a training run in one frozen dataclass; the defaults are the paper's (docs/reproduction.md).

Each field is the one declaration of its setting (``agent.settings.setting``): default, help, ``aced train``
flag and the reader of its text. ``aced train``'s options and a sweep's inline variants are built from the fields.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass

from ..agent.settings import read_alpha, read_name, read_widths, setting
from ..errors import AcedError


class ConfigError(AcedError, ValueError):
    """Settings that cannot make a run, with one sentence saying why."""


@dataclass(frozen=True)
class TrainConfig:
    env: str = setting("Hopper-v4", "Gymnasium environment id (module:EnvId for your own registered envs)")
    algo: str = setting(
        "aced",
        "algorithm: aced (ACED; SAC with --reg entropy --policy sg --n 1), td3 or ddpg (Fujimoto et al.'s "
        "TD3 and re-tuned DDPG)",
        read=read_name,
    )
    policy: str = setting(
        "dm",
        "policy architecture: dm (Dirac mixture), sg (squashed Gaussian), nf (normalizing flow), "
        "nn (noisy net), gm (generator)",
    )
    reg: str = setting(
        "ged",
        "regularizer: ged, internal (pair term only), gmd (Gini mean difference), entropy (SAC; needs sg or nf), none",
    )
    phi: str = setting("power-0.25", "GED kernel phi: power-K (0<K<1), log, log1p-K, frac-K, exp-K (K>0)")
    joint: bool = setting(
        False,
        "the joint form -d_phi^2 of the regularizer (Table 2, row 1) instead of the "
        "per-dimension one (row 2, the paper's choice)",
    )
    joint_samples: int = setting(16, "with --joint: uniform draws per state of its Monte Carlo uniform term")
    atoms: int = setting(32, "atoms per action dimension of the dm policy")
    noise_dim: int = setting(0, "noise dimension of the gm policy (0: the action dimension)")
    n_samples: int = setting(
        2,
        "actions sampled per state for the regularizer and the Q averages (N >= 2)",
        flag="--n",  # the sample count N of the paper
    )
    n_q: int = setting(
        0,
        "of the N samples, how many the critics score in the actor objective and the target "
        "(0: all N, the paper's choice); fewer is also unbiased and cheaper, the regularizer always uses all N",
    )
    alpha: str = setting(
        "auto", "regularization weight: 'auto' (tuned towards the target) or a number >= 0", read=read_alpha
    )
    target_std: float = setting(0.09, "automatic alpha: target F is that of tanh(std * Z), Z ~ N(0, I)")
    target_of: str = setting(
        "regularizer",
        "automatic alpha holds at the target law's value: the regularizer F (the paper's), or its "
        "pair term alone (spread: how far apart the samples are, wherever they sit)",
        read=read_name,
    )
    init: str = setting(
        "torch",
        "aced: initialisation of the actor and critics: torch (PyTorch's nn.Linear default, uniform in "
        "+-1/sqrt(fan_in)) or fanin (the authors' code: He-uniform weights, gain sqrt(2) before a ReLU)",
        read=read_name,
    )
    bonus: str = setting(
        "plain",
        "aced: what the critics' target adds for s': plain, alpha F(s') (the paper's eq. 8), or centred, "
        "alpha (F(s') - T) with T the automatic alpha's target (about 0 a step once alpha is tuned)",
        read=read_name,
    )
    exploration_noise: float = setting(
        0.1, "td3, ddpg: std of the Gaussian exploration noise on the actions, in units of half the action range"
    )
    target_policy_noise: float = setting(
        0.2, "td3: std of the target policy smoothing noise, in units of half the action range"
    )
    target_noise_clip: float = setting(0.5, "td3: the smoothing noise is clipped to +-this, in the same units")
    policy_delay: int = setting(2, "td3: the actor and the target networks move every this many critic updates")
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

    @property
    def q_samples(self) -> int:
        """How many of the N samples per state the critics score."""
        return self.n_q or self.n_samples

    @property
    def actor_options(self) -> dict:
        """The architecture's own settings, for ``actors.make_actor``."""
        return {"dm": {"atoms": self.atoms}, "gm": {"noise_dim": self.noise_dim}}.get(self.policy, {})

    @property
    def fixed_alpha(self) -> float | None:
        """The fixed alpha, or None when it is tuned automatically."""
        return None if self.alpha == "auto" else float(self.alpha)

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
    from .. import agent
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
    from .. import agent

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
    from .. import agent  # here: aced --help loads no network code

    inert = {}
    for name, owners in other_algorithms_settings(config).items():
        inert[name] = (
            f"{flag_of(name)} is a setting of --algo {' and '.join(owners)}; it means nothing with --algo {config.algo}"
        )
    if config.algo in agent.ALGORITHMS:
        why = agent.ALGORITHMS[config.algo].inert_settings(config)
        inert.update({name: sentence.render(flag_of) for name, sentence in why.items()})
    if config.eval_every == 0:
        inert["eval_episodes"] = "--eval-episodes means nothing with --eval-every 0 (no evaluations)"
    return inert


def canonical(config: TrainConfig) -> TrainConfig:
    """``config`` with every inert setting at its default: two runs that compute the same have the same one."""
    return dataclasses.replace(config, **{name: getattr(DEFAULTS, name) for name in inert_settings(config)})
