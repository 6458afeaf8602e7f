"""The memory a run needs, checked before it starts: a replay buffer, or networks and an update, that would
fill more than half of the available memory are refused in one sentence (``--force`` allows them)."""

from __future__ import annotations

from ..agent.buffer import ReplayBuffer
from .config import ConfigError, TrainConfig
from .folder import RunError


def check_memory(rows: int, obs_dim: int, act_dim: int, force: bool) -> None:
    """Refuse a replay buffer that would fill more than half of the available memory."""
    need = ReplayBuffer.nbytes_for(rows, obs_dim, act_dim)
    available = available_memory()
    if available is not None and need > available / 2 and not force:
        raise RunError(
            f"the replay buffer needs {need / 2**30:.2f} GiB ({rows:,} float32 transitions), more than "
            f"half of the {available / 2**30:.2f} GiB available; lower --buffer-size or pass --force"
        )


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (None where there is no such file)."""
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _mlp_params(sizes) -> int:
    return sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:]))


def update_nbytes(config: TrainConfig, obs_dim: int, act_dim: int) -> int:
    """About how many bytes the networks (with their targets, gradients and Adam moments) and the
    activations of one update take: float32, the actor's and both critics' layers for every row
    the update feeds them, and the regularizer's (N, N, B, n) pairs. An estimate to refuse sizes
    that no memory holds, not a measurement (``tests/test_bad_options.py`` compares the two)."""
    from ..agent import algorithm_class
    from ..agent.deterministic import DeterministicActorCritic

    algorithm = algorithm_class(config.algo)
    if issubclass(algorithm, DeterministicActorCritic):
        return _deterministic_update_nbytes(config, obs_dim, act_dim, algorithm.members)
    m, n, h, b, k = obs_dim, act_dim, config.hidden, config.batch_size, config.n_samples
    out = {"dm": n * config.atoms, "sg": 2 * n, "nf": 2 * n}.get(config.policy, n)
    z = (config.noise_dim or n) if config.policy == "gm" else 0
    actor = _mlp_params((m + z, *h, out)) * (2 if config.policy == "nn" else 1)  # nn: a mean and a sigma
    critics = 2 * _mlp_params((m + n, *h, 1))
    params = 4 * actor + 5 * critics  # weights, gradients, Adam's m and v; the critics' targets too
    # one actor forward at s and s' (one row per sample for nn and gm), the critics at B pairs for
    # their loss and at q_samples actions per state at s (actor step) and at s' (target)
    per_sample = config.policy in ("nn", "gm")
    actor_rows = 2 * b * (k if per_sample else 1)
    actor_width = (m + z + sum(h) + out) * (3 if config.policy == "nn" else 1)  # nn: its noise too
    critic_rows = b * (1 + 2 * config.algorithm_settings().q_samples)
    critic_width = 2 * (m + n + sum(h) + 1)
    # the regularizer's differences, kernel values and derivatives live together
    pairs = 4 * (k * k * b * n + (k * config.joint_samples * b * n if config.joint else 0))
    return 4 * (params + actor_rows * actor_width + critic_rows * critic_width + pairs)


def _deterministic_update_nbytes(config: TrainConfig, obs_dim: int, act_dim: int, members: int) -> int:
    """``update_nbytes`` of TD3 and DDPG: the actor and its target, the K = ``members`` critics and their
    targets, one actor forward at s and at s', the critics at the batch, at s' and (Q_1) at mu(s)."""
    m, n, h, b = obs_dim, act_dim, config.hidden, config.batch_size
    actor, critics = _mlp_params((m, *h, n)), members * _mlp_params((m + n, *h, 1))
    params = 5 * (actor + critics)  # weights, gradients, Adam's m and v, targets
    rows = 2 * b * (m + sum(h) + n) + 3 * b * members * (m + n + sum(h) + 1)
    return 4 * (params + rows)


def check_update_memory(config: TrainConfig, obs_dim: int, act_dim: int, force: bool = False) -> None:
    """Refuse networks and an update that would fill more than half of the available memory
    (as ``check_memory`` refuses such a replay buffer), unless ``force``."""
    need, available = update_nbytes(config, obs_dim, act_dim), available_memory()
    if available is not None and need > available / 2 and not force:
        from ..agent import algorithm_class

        hidden = ",".join(map(str, config.hidden))
        raise ConfigError(
            f"the networks and one update need about {need / 2**30:,.1f} GiB (--batch-size {config.batch_size:,}, "
            + (f"--n {config.n_samples:,}, " if "n_samples" in algorithm_class(config.algo).settings else "")
            + f"--hidden {hidden}), more than half of the {available / 2**30:.1f} GiB "
            "available; lower them or pass --force"
        )
