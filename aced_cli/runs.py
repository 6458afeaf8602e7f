"""Reading run folders (what ``aced train --out`` writes) without loading any network.

A run folder holds ``config.json`` (the settings), ``progress.csv`` (one row per
evaluation) and, once saved, ``checkpoint.npz`` whose metadata says how far the run got.
``aced sweep`` uses this to skip, resume or start a run; ``aced report`` to tabulate them.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .config import TrainConfig

# settings that do not change what a run learns: runs that differ only in these are seeds of one variant
NOT_ALGORITHMIC = ("env", "seed", "steps", "threads", "checkpoint_every")


class RunFolderError(ValueError):
    """A folder that is not a readable run, with one sentence saying why."""


@dataclass
class Run:
    path: Path
    config: TrainConfig
    step: int  # environment steps done (the checkpoint's, else the last progress row's)
    rows: list[dict] = field(default_factory=list)  # progress.csv, numbers as floats (None where empty)

    @property
    def finished(self) -> bool:
        return self.step >= self.config.steps

    @property
    def evals(self) -> list[tuple[int, float]]:
        """(step, mean evaluation return) of every evaluation, in step order."""
        return [(int(r["step"]), r["eval_return_mean"]) for r in self.rows if r.get("eval_return_mean") is not None]


def algorithmic_settings(config: TrainConfig) -> dict:
    """The settings that define a variant: everything but the env, seed, length and threads."""
    return {k: v for k, v in config.to_dict().items() if k not in NOT_ALGORITHMIC}


def _number(text):
    if text is None or text == "":
        return None
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def read_progress(path: Path) -> list[dict]:
    """The rows of a progress.csv with numbers as floats; [] when there is none yet."""
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)]


def checkpoint_step(path: Path) -> int | None:
    """The step recorded in a run's checkpoint.npz, or None without a readable one."""
    from .checkpoint import CheckpointError, load_npz_meta

    try:
        return int(load_npz_meta(path / "checkpoint.npz")["step"])
    except (CheckpointError, KeyError, TypeError, ValueError):
        return None


def read_config(path: Path) -> TrainConfig:
    """The settings of the run in ``path`` (its config.json)."""
    try:
        data = json.loads((path / "config.json").read_text())
        return TrainConfig.from_dict(data["config"])
    except FileNotFoundError:
        raise RunFolderError(f"{path} holds no config.json (not a run folder)") from None
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise RunFolderError(f"{path}/config.json is unreadable: {exc}") from None


def read_run(path: str | Path) -> Run:
    path = Path(path)
    config = read_config(path)
    rows = read_progress(path / "progress.csv")
    step = checkpoint_step(path)
    if step is None:
        step = int(rows[-1]["step"]) if rows and rows[-1].get("step") is not None else 0
    return Run(path, config, step, rows)


def find_runs(paths: list[str | Path]) -> list[Run]:
    """Every run folder at or below ``paths`` (a config.json marks one), sorted by path."""
    found: dict[Path, None] = {}
    for p in map(Path, paths):
        if not p.exists():
            raise RunFolderError(f"{p}: no such folder")
        if (p / "config.json").is_file():
            found[p] = None
        for cfg in sorted(p.rglob("config.json")):
            found[cfg.parent] = None
    return [read_run(p) for p in sorted(found)]


@contextlib.contextmanager
def folder_lock(folder: str | Path, busy: str, error=RunFolderError, kind: str = "folder"):
    """Hold an exclusive lock on FOLDER/.lock for the with-block; ``error(busy)`` if another process
    holds it. The OS releases it when the holder ends, however it ends (a crash, kill -9)."""
    import fcntl

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise error(f"the {kind} {folder} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        f = open(folder / ".lock", "a")
    except OSError as exc:
        raise error(f"cannot write to the {kind} {folder}: {exc.strerror or exc}") from None
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise error(busy) from None
        yield
