"""Resuming a run: the trainer of a run folder restored from its checkpoint and buffer, so that it continues
as the uninterrupted run would (``aced train --resume``)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import warn
from ..files import remove_stale_temps
from . import checkpoint
from .folder import RunError, count_rows, read_progress_strict, replaced_rows, run_folder_lock
from .trainer import Trainer, TrainResult


def restore(
    run_dir: str | Path,
    console,
    steps: int | None = None,
    quiet: bool = False,
    threads: int | None = None,
    tensorboard: bool = False,
) -> Trainer:
    """A trainer restored from ``run_dir/checkpoint.npz`` and its buffer; ``steps`` moves the total.

    The folder, the checkpoint's settings and spaces and the progress rows are checked here; the agent,
    the buffer and the loop (``Trainer.load_state_dict``) each load their own state.

    ``threads`` replaces the BLAS threads recorded in the run's settings (the entry point applies them);
    ``tensorboard`` turns the event files on from here (a run that wrote them goes on writing them).
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunError(f"--resume {run_dir}: no such run folder")
    if not (run_dir / "checkpoint.npz").exists():
        raise RunError(f"--resume {run_dir}: the folder holds no checkpoint.npz to resume from")
    arrays, meta = checkpoint.load_npz(run_dir / "checkpoint.npz")
    state = meta.get("trainer")
    if state is None:
        raise RunError(f"--resume {run_dir}: its checkpoint.npz holds no trainer state")
    damaged = damaged_state(state)
    if damaged:
        raise RunError(f"--resume {run_dir}: the trainer state of its checkpoint.npz is damaged: {damaged}")
    config = checkpoint.checkpoint_config(run_dir / "checkpoint.npz", meta)
    if steps is not None:
        config = replace(config, steps=steps)
    if threads:
        config = replace(config, threads=threads)
    if tensorboard:
        config = replace(config, tensorboard=True)
    if config.steps < state["step"]:
        raise RunError(f"--steps {config.steps} is below the {state['step']} steps the run has already done")
    trainer = Trainer(config, run_dir, console, quiet, force=True)
    if trainer.spaces != meta["spaces"]:
        raise RunError(
            f"--resume {run_dir}: environment '{config.env}' now has spaces {trainer.spaces}, "
            f"the checkpoint has {meta['spaces']}"
        )
    try:
        trainer.algorithm.load_state_dict(arrays)
    except (ValueError, KeyError) as exc:
        raise RunError(f"--resume {run_dir}: its checkpoint.npz does not match its own metadata: {exc}") from None
    try:
        trainer.buffer.load_state_dict(checkpoint.load_buffer(run_dir, state["step"]))
    except (ValueError, KeyError) as exc:
        raise RunError(f"--resume {run_dir}: {exc}") from None
    broken = next((name for name, a in arrays.items() if a.dtype.kind == "f" and not np.isfinite(a).all()), None)
    if broken is not None:  # save never writes one: the file was damaged, and would train on NaN
        raise RunError(f"--resume {run_dir}: checkpoint.npz holds a non-finite value in '{broken}'")
    # the evaluations so far: the checkpoint's, or progress.csv's rows for a checkpoint written before it held them
    evaluations = resumed_evaluations(run_dir, state)
    try:
        trainer.load_state_dict({**state, "evaluations": evaluations})
    except (KeyError, TypeError, ValueError) as exc:  # a random generator's state that NumPy cannot take
        raise RunError(f"--resume {run_dir}: the trainer state of its checkpoint.npz is damaged: {exc}") from None
    remove_stale_temps(run_dir)
    return trainer


# what every checkpoint since the first format holds under "trainer", with the JSON type each value has
TRAINER_STATE = {
    "step": int,
    "episodes": int,
    "in_episode": bool,
    "n_evaluations": int,
    "rng": dict,
    "env_rng": dict,
    "elapsed_s": (int, float),
    "last_train_return": (int, float, type(None)),
    "best_eval": (int, float, type(None)),
    "last_eval": (int, float, type(None)),
}


def damaged_state(state) -> str | None:
    """What is wrong with a checkpoint's trainer state (a key missing, a value of another type), or None."""
    if not isinstance(state, dict):
        return "it is not an object"
    for key, kind in TRAINER_STATE.items():
        if key not in state:
            return f"'{key}' is missing"
        value = state[key]
        counter = kind is int  # a count: a whole number >= 0, and JSON's true is not one
        if not isinstance(value, kind) or (counter and (isinstance(value, bool) or value < 0)):
            return f"'{key}' is {json.dumps(value)[:40]}"
    return None


def resumed_evaluations(run_dir: Path, state: dict) -> list[dict]:
    """The progress rows of a resumed run: those its checkpoint holds (an evaluation logged after
    the checkpoint is done again, and said so), or, for a checkpoint written before it held them,
    progress.csv's first rows, refused rather than dropped where one cannot be read."""
    n = state["n_evaluations"]
    rows = state.get("evaluations")
    path = run_dir / "progress.csv"
    on_file = count_rows(path)
    if rows is None:
        rows = read_progress_strict(path, n)
        if len(rows) < n:
            warn(f"{path} holds {len(rows)} of the {n} evaluations of the checkpoint; the others are lost")
    else:
        replaced = replaced_rows(path, rows)
        if replaced:
            warn(replaced)
    if on_file > n:
        later = on_file - n
        warn(
            f"{path}: {later} row{'s' * (later > 1)} after the checkpoint's step {state['step']:,} "
            f"{'are' if later > 1 else 'is'} dropped; the resumed run evaluates there again"
        )
    return [dict(r) for r in rows]


def resume(
    run_dir: str | Path,
    *,
    steps: int | None = None,
    console=None,
    quiet: bool = False,
    threads: int | None = None,
    tensorboard: bool = False,
    callback=None,
) -> TrainResult:
    """Continue the run in ``run_dir`` from its checkpoint, up to ``steps`` in total.

    As with ``train``, the process settings are the caller's (``resume_threads`` says which
    BLAS threads ``aced train --resume`` applies).
    """
    from rich.console import Console

    if not Path(run_dir).is_dir():
        raise RunError(f"--resume {run_dir}: no such run folder")
    with run_folder_lock(run_dir):
        trainer = restore(
            run_dir, console or Console(), steps=steps, quiet=quiet, threads=threads, tensorboard=tensorboard
        )
        return trainer.run(callback)


def resume_threads(run_dir: str | Path, threads: int | None = None) -> int:
    """The BLAS threads a resumed run records: ``threads`` if given, else those of its checkpoint
    (0, the library's default, where there is none to read: ``resume`` then says why)."""
    if threads:
        return threads
    try:
        meta = checkpoint.load_npz_meta(Path(run_dir) / "checkpoint.npz")
        return int(meta["config"].get("threads") or 0)
    except (checkpoint.CheckpointError, KeyError, TypeError, ValueError, AttributeError):
        return 0
