"""Checkpoints: one .npz of plain arrays plus one JSON metadata string. Never a pickle.

Writes are atomic (``files.atomic_write``: a temp file in the same folder, then ``os.replace``),
so a crash never leaves a broken checkpoint. Loading uses ``numpy.load(allow_pickle=False)``
and refuses anything that is not exactly what this module wrote.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from ..errors import AcedError
from ..files import atomic_write
from . import runtime

FORMAT = "aced-checkpoint"
FORMAT_VERSION = 1
META_KEY = "__meta__"


class CheckpointError(AcedError, ValueError):
    """A checkpoint that cannot be used, with one sentence saying why."""


def save_npz(path: str | Path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write ``arrays`` and ``meta`` (JSON) to ``path`` atomically."""
    path = Path(path)
    for name, arr in arrays.items():
        if np.asarray(arr).dtype == object:
            raise TypeError(f"refusing to save object array '{name}' (checkpoints hold plain arrays only)")
    payload = dict(arrays)
    payload[META_KEY] = np.array(json.dumps(meta))
    return atomic_write(path, lambda f: np.savez(f, **payload))


def load_npz(path: str | Path, kind: str = FORMAT) -> tuple[dict[str, np.ndarray], dict]:
    """Arrays and metadata of a file written by ``save_npz``; CheckpointError otherwise."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"no such file: {path}")
    if path.is_dir():
        raise CheckpointError(f"{path} is a folder, not a checkpoint file")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(
            f"{path} is not a readable .npz checkpoint (not a zip archive: another format, or truncated)"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except ValueError as exc:
        if "Object arrays" in str(exc) or "pickled" in str(exc):
            raise CheckpointError(f"{path} holds an object array (pickled data); refusing to load it") from None
        raise CheckpointError(f"{path} is not a readable .npz checkpoint ({exc})") from None
    except (OSError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise CheckpointError(
            f"{path} is not a readable .npz checkpoint (truncated or another format: {exc})"
        ) from None
    if META_KEY not in arrays:
        raise CheckpointError(f"{path} is an .npz file but not an aced checkpoint (no metadata)")
    try:
        meta = json.loads(str(arrays.pop(META_KEY)))
    except json.JSONDecodeError:
        raise CheckpointError(f"{path} has unreadable metadata") from None
    if not isinstance(meta, dict) or meta.get("format") != kind:
        raise CheckpointError(f"{path} is not an {kind} file")
    if meta.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has format version {meta.get('format_version')}; this aced reads version {FORMAT_VERSION}"
        )
    return arrays, meta


def load_npz_meta(path: str | Path, kind: str = FORMAT) -> dict:
    """The metadata of a file written by ``save_npz``, without reading its arrays."""
    path = Path(path)
    if not path.is_file() or not zipfile.is_zipfile(path):
        raise CheckpointError(f"{path} is not a readable .npz checkpoint")
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data[META_KEY]))
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise CheckpointError(f"{path} has no readable metadata ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != kind:
        raise CheckpointError(f"{path} is not an {kind} file")
    return meta


# ---------------------------------------------------------------------------
# Checkpoints of a training run, and the policy in them


def checkpoint_meta(config, spaces: dict, step: int, **extra) -> dict:
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "config": config.to_dict(),
        "spaces": spaces,
        "step": int(step),
        "versions": runtime.library_versions(),
        **extra,
    }


# the replay buffer saved with checkpoint.npz; the next one is written beside it before the checkpoint commits
BUFFER, BUFFER_NEXT = "buffer.npz", "buffer.next.npz"


def load_buffer(run_dir: Path, step: int) -> dict:
    """The arrays of the buffer saved with the checkpoint of ``step``: buffer.npz, or buffer.next.npz
    when the save that committed the checkpoint was stopped before renaming it."""
    found = []
    for name in (BUFFER_NEXT, BUFFER):
        try:
            arrays, meta = load_npz(run_dir / name, kind="aced-buffer")
        except CheckpointError:
            continue
        if meta.get("step") == step:
            if name == BUFFER_NEXT:  # finish that save's rename
                os.replace(run_dir / BUFFER_NEXT, run_dir / BUFFER)
            return arrays
        found.append(f"{name} is from step {meta.get('step')}")
    if not found:
        raise ValueError(f"it holds no readable {BUFFER} (the replay buffer saved with the checkpoint)")
    raise ValueError(f"{' and '.join(found)}, checkpoint.npz from step {step}")


def checkpoint_config(path: str | Path, meta: dict):
    """The TrainConfig of a checkpoint's metadata, each setting checked for its type and its range as the
    command line's are; CheckpointError naming the file otherwise."""
    from .config import ConfigError, TrainConfig, validate

    settings = meta.get("config")
    unknown = TrainConfig.unknown_settings(settings) if isinstance(settings, dict) else []
    if unknown:
        raise CheckpointError(
            f"{path} has settings this version of aced does not know ({', '.join(unknown)}); "
            "it was written by a newer aced-cli"
        )
    try:
        config = TrainConfig.from_dict(settings)
    except ConfigError as exc:
        raise CheckpointError(f"{path} has unreadable settings: {exc}") from None
    try:
        validate(config)
    except ConfigError as exc:
        raise CheckpointError(f"{path} holds a run this version of aced cannot build: {exc}") from None
    return config


def load_algorithm_checkpoint(path: str | Path, weights_only: bool = False):
    """(agent, meta) rebuilt from a checkpoint, every array's shape and dtype checked against its config."""
    import numpy as np

    from ..agent import make_algorithm

    arrays, meta = load_npz(path)
    config = checkpoint_config(path, meta)
    try:
        spaces = meta["spaces"]
        agent = make_algorithm(config, spaces["obs_dim"], spaces["act_dim"], np.random.default_rng(0))
        agent.load_state_dict(arrays, weights_only=weights_only)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path} does not match its own metadata: {exc}") from None
    # training never saves a non-finite value (divergence.check_parameters): such a file was damaged
    for name, arr in arrays.items():
        if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
            raise CheckpointError(f"{path} holds a non-finite value (NaN or infinity) in '{name}'; refusing to load it")
    return agent, meta


class Policy:
    """A trained actor as a callable: observation(s) -> action(s) in the env's units.

    One observation (m,) gives one action (n,); a batch (B, m) gives (B, n).
    Deterministic by default (the actor's mode); ``deterministic=False`` samples,
    with its own Generator seeded by ``seed``.
    """

    def __init__(self, actor, params, spaces: dict, meta: dict, deterministic: bool = True, seed: int = 0):
        import numpy as np

        from .envs import ActionScaler

        self.actor, self.params, self.spaces, self.meta = actor, params, spaces, meta
        self.scaler = ActionScaler(spaces["act_low"], spaces["act_high"])
        self.deterministic = deterministic
        self.rng = np.random.default_rng(seed)

    @property
    def env_id(self) -> str:
        return self.meta["config"]["env"]

    def normalized(self, obs):
        """The actions in [-1, 1] (the agent's units), one (n,) or a batch (B, n)."""
        import numpy as np

        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.spaces["obs_dim"]:
            raise ValueError(
                f"this policy takes observations of shape ({self.spaces['obs_dim']},) "
                f"or (B, {self.spaces['obs_dim']}), got {obs.shape}"
            )
        return self.actor.act(self.params, obs, self.rng, self.deterministic)

    def __call__(self, obs):
        return self.scaler.to_env(self.normalized(obs))


def load_policy(path: str | Path, deterministic: bool = True, seed: int = 0) -> Policy:
    """The policy of a checkpoint (``checkpoint.npz`` or ``best.npz`` of a run)."""
    agent, meta = load_algorithm_checkpoint(path, weights_only=True)
    return Policy(agent.actor, agent.actor_params, meta["spaces"], meta, deterministic, seed)
