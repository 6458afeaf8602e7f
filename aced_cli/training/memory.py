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
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def update_nbytes(config: TrainConfig, obs_dim: int, act_dim: int) -> int:
    """About how many bytes the networks (with their targets, gradients and Adam moments) and the
    activations of one update take, float32: the estimate of the run's algorithm (``update_nbytes`` of
    its class in ``agent/``), to refuse sizes that no memory holds, not a measurement
    (``tests/test_bad_options.py`` compares the two)."""
    from ..agent import algorithm_of

    return algorithm_of(config).update_nbytes(
        config.algorithm_settings(), obs_dim, act_dim, config.batch_size, config.hidden
    )


def check_update_memory(config: TrainConfig, obs_dim: int, act_dim: int, force: bool = False) -> None:
    """Refuse networks and an update that would fill more than half of the available memory
    (as ``check_memory`` refuses such a replay buffer), unless ``force``."""
    need, available = update_nbytes(config, obs_dim, act_dim), available_memory()
    if available is not None and need > available / 2 and not force:
        from ..agent import algorithm_of

        hidden = ",".join(map(str, config.hidden))
        raise ConfigError(
            f"the networks and one update need about {need / 2**30:,.1f} GiB (--batch-size {config.batch_size:,}, "
            + (f"--n {config.n_samples:,}, " if "n_samples" in algorithm_of(config).settings else "")
            + f"--hidden {hidden}), more than half of the {available / 2**30:.1f} GiB "
            "available; lower them or pass --force"
        )
