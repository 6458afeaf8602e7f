"""Reading run folders (what ``aced train --out`` writes) without loading any network.

A run folder holds ``config.json`` (the settings), ``progress.csv`` (one row per
evaluation, read by ``training.folder.read_progress``, as a resume reads it) and, once saved,
``checkpoint.npz`` whose metadata says how far the run got. ``aced sweep`` uses this to skip,
resume or start a run; ``aced report`` to tabulate them.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from ..training.config import ConfigError, TrainConfig, canonical, stored_value, validate
from ..training.folder import RunFolderError, read_progress, recorded_machines

# settings that do not change what a run learns: runs that differ only in these are seeds of one variant
NOT_ALGORITHMIC = ("env", "seed", "steps", "threads", "checkpoint_every", "tensorboard")


@dataclass
class Run:
    path: Path
    config: TrainConfig
    step: int  # environment steps done (the checkpoint's, else the last progress row's)
    rows: list[dict] = field(default_factory=list)  # progress.csv (``read_progress``: None where empty)
    machines: list[dict] = field(default_factory=list)  # config.json's: where it ran, from which step on

    @property
    def finished(self) -> bool:
        return self.step >= self.config.steps

    @property
    def evals(self) -> list[tuple[int, float]]:
        """(step, mean evaluation return) of every evaluation, in step order."""
        return [(int(r["step"]), r["eval_return_mean"]) for r in self.rows if r.get("eval_return_mean") is not None]


def algorithmic_settings(config: TrainConfig) -> dict:
    """The settings that define a variant: everything but the env, seed, length and threads."""
    # a setting that changes nothing for this run (--atoms of an sg policy) reads as its default
    return {k: v for k, v in canonical(config).to_dict().items() if k not in NOT_ALGORITHMIC}


def checkpoint_step(path: Path) -> int | None:
    """The step recorded in a run's checkpoint.npz, or None without a readable one."""
    from ..training.checkpoint import load_npz_meta

    try:
        step = load_npz_meta(path / "checkpoint.npz")["step"]
    except Exception:  # any damage (a folder, a cut zip, odd metadata): the run is read from progress.csv
        return None
    return step if isinstance(step, int) and not isinstance(step, bool) and step >= 0 else None


def checked_setting(name: str, value, where) -> object:
    """A setting read from JSON (a config.json, a sweep.json), of the type its default has
    (``config.stored_value``): RunFolderError naming it and ``where`` it was if not."""
    try:
        return stored_value(name, value)
    except ConfigError as exc:
        raise RunFolderError(f"{where}: {exc}") from None


def read_config(path: Path) -> TrainConfig:
    """The settings of the run in ``path`` (its config.json), checked as a new run's are."""
    return settings_of(path, config_json(path))


def config_json(path: Path):
    """The JSON of the config.json in the run folder ``path``, RunFolderError in one sentence if unreadable."""
    file = path / "config.json"
    if not path.is_dir():
        raise RunFolderError(f"{path} is a file, not a run folder" if path.exists() else f"{path}: no such folder")
    if file.is_dir():
        raise RunFolderError(f"{file} is a folder, not a file")
    try:
        data = json.loads(file.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise RunFolderError(f"{path} holds no config.json (not a run folder)") from None
    except OSError as exc:
        raise RunFolderError(f"cannot read {file}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise RunFolderError(f"{file} is not UTF-8 text (byte {exc.object[exc.start]:#04x} at {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise RunFolderError(f"{file} is not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    except (ValueError, RecursionError) as exc:
        raise RunFolderError(f"{file} is not readable JSON ({str(exc)[:80]})") from None
    return data


def settings_of(path: Path, data) -> TrainConfig:
    """The settings in ``data``, the JSON of ``path``'s config.json, checked as a new run's are."""
    file = path / "config.json"
    settings = data.get("config") if isinstance(data, dict) else None
    if not isinstance(settings, dict):
        what = "" if isinstance(data, dict) else " at its top level"
        raise RunFolderError(f'{file} has no "config" object of settings{what}')
    try:
        config = TrainConfig.from_dict(settings)  # settings of another version are left out
    except ConfigError as exc:
        raise RunFolderError(f"{file}: {exc}") from None
    try:
        # its length and threads are how a run was made (NOT_ALGORITHMIC), not what it is: a run shorter
        # than its warm-up (a test's) is still read, and its threads are not for this machine to judge
        if config.steps < 1:
            raise ConfigError(f"--steps must be at least 1, got {config.steps}")
        if config.threads < 0:
            raise ConfigError(f"--threads must be >= 0, got {config.threads}")
        validate(dataclasses.replace(config, steps=max(config.steps, config.learning_starts), threads=0))
    except ConfigError as exc:
        raise RunFolderError(f"{file} holds settings no run can have: {exc}") from None
    return config


def read_run(path: str | Path) -> Run:
    """The run in ``path``; a warning (``errors.warn``) says which progress.csv rows were skipped."""
    from ..errors import warn

    path = Path(path)
    data = config_json(path)
    config = settings_of(path, data)
    rows, skipped = read_progress(path / "progress.csv")
    if skipped:
        warn(skipped)
    step = checkpoint_step(path)
    if step is None:
        step = int(rows[-1]["step"]) if rows else 0
    return Run(path, config, step, rows, recorded_machines(data))


def find_runs(paths: list[str | Path]) -> list[Run]:
    """Every run folder at or below ``paths`` (a config.json marks one), sorted by path. A folder
    reached through two of the paths is read once, with a warning naming both."""
    from ..errors import warn

    found: dict[Path, Path] = {}  # the folder resolved -> as first found
    under: dict[Path, Path] = {}  # the folder resolved -> the path it was first found under
    overlaps: dict[tuple[Path, Path], list[Path]] = {}
    for p in map(Path, paths):
        if not p.exists():
            raise RunFolderError(f"{p}: no such folder")
        if not p.is_dir():
            raise RunFolderError(f"{p} is a file, not a folder (give the run folder or a folder of runs)")
        for cfg in sorted({p / "config.json", *p.rglob("config.json")}):
            if not cfg.exists():
                continue
            key = cfg.parent.resolve()
            if key not in found:
                found[key], under[key] = cfg.parent, p
            else:
                overlaps.setdefault((under[key], p), []).append(found[key])
    for (first, again), folders in overlaps.items():
        if first.resolve() == again.resolve():
            warn(f"{again} is given twice: its runs are read once")
            continue
        runs = f"the run folder {folders[0]} is" if len(folders) == 1 else f"{len(folders)} run folders are"
        warn(f"{runs} in both {first} and {again}: read once")
    return [read_run(p) for p in sorted(found.values())]
