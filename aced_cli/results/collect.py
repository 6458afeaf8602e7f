"""``aced collect``: the small files of a sweep's finished runs, copied into a results tree to commit.

A sweep folder holds each run's ``config.json`` and ``progress.csv`` beside checkpoints and a
replay buffer of hundreds of megabytes. A results tree (this repository's ``results/``) keeps only
the two small files, at the same relative path (``<env>/<variant>/s<seed>``), which is all that
``aced report`` and ``aced plot`` read. ``collect`` copies them over for every finished run:

- a run not yet finished stays where it is (it is counted, not copied);
- a run already there with the same two files is left alone;
- an unfinished or unreadable copy there (one copied by hand while the run still ran) is replaced;
- a finished run there that the sweep's run extends (resumed with a larger ``--steps``: the same
  settings, and the copy's evaluations are the first of the sweep's) is replaced by the longer run;
- any other finished run there whose files differ is never overwritten: a warning names both folders;
- a destination that holds the source is refused: the copies would be found beside the runs again.

The same command sets up a new sweep folder from a results tree: ``aced collect results/table3
SWEEP`` copies the finished runs in, and ``aced sweep --out SWEEP`` then counts them as finished and
runs the rest.

Each file is written atomically (``files.atomic_write``), config.json last (it makes the folder a
run), so a collect stopped midway, or refused a write by the system, leaves every file whole and the
same command finishes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import AcedError, warn
from ..files import atomic_write, write_error
from ..runs.folders import Run, algorithmic_settings, find_runs, read_run

SMALL_FILES = ("progress.csv", "config.json")  # in the order they are written: config.json makes a run


class CollectError(AcedError, ValueError):
    """A collect that cannot start, with one sentence saying why."""


@dataclass
class Collected:
    copied: list[Path]  # the runs' relative paths, copied (or, with dry_run, to be copied)
    replaced: list[Path]  # copied over an unfinished or unreadable copy
    present: list[Path]  # already there, the same files
    extended: list[tuple[Path, int, int]]  # copied over the same run's shorter copy: (path, its steps, the sweep's)
    kept: list[Path]  # a finished run there differs: left as it was
    unfinished: list[Run]  # in the sweep, not finished: not copied


def relative(run: Run, source: Path) -> Path:
    """Where a run sits under the sweep folder ``source`` (its own name when ``source`` is the run)."""
    if run.path == source:
        return Path(source.resolve().name)
    return run.path.relative_to(source)  # find_runs names each folder by the path it was found under


def collect(source: str | Path, into: str | Path, dry_run: bool = False) -> Collected:
    """Copy config.json and progress.csv of every finished run under ``source`` to the same relative
    path under ``into`` (see the module's docstring for what is copied, left or kept)."""
    source, into = Path(source), Path(into)
    if source.resolve().is_relative_to(into.resolve()):
        raise CollectError(
            f"{into} holds {source}: the copies would sit beside the runs, and aced report would read each "
            "twice; copy them to a folder outside it"
        )
    done = Collected([], [], [], [], [], [])
    for run in find_runs([source]):
        if not run.finished:
            done.unfinished.append(run)
            continue
        rel = relative(run, source)
        there = into / rel
        if all((there / name).is_file() for name in SMALL_FILES):
            if all((there / name).read_bytes() == (run.path / name).read_bytes() for name in SMALL_FILES):
                done.present.append(rel)
                continue
            copy = _read(there)
            if copy is None or not copy.finished:
                done.replaced.append(rel)
            elif _extends(run, copy):
                done.extended.append((rel, copy.config.steps, run.config.steps))
            else:
                warn(
                    f"{there} holds another finished run than {run.path} (their config.json or progress.csv "
                    "differ): left as it is"
                )
                done.kept.append(rel)
                continue
        elif there.exists() and not there.is_dir():
            warn(f"{there} is a file, not a folder: {run.path} is not copied there")
            done.kept.append(rel)
            continue
        elif folder := next((there / name for name in SMALL_FILES if (there / name).is_dir()), None):
            warn(f"{folder} is a folder, not a file: {run.path} is not copied there")
            done.kept.append(rel)
            continue
        else:
            done.copied.append(rel)
        if not dry_run:
            try:
                there.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise write_error(there, exc) from None
            for name in SMALL_FILES:
                atomic_write(there / name, (run.path / name).read_bytes())
    return done


def _read(folder: Path) -> Run | None:
    """The copy in ``folder``, or None where it is unreadable (it is replaced)."""
    try:
        return read_run(folder)
    except Exception:  # any damage to a copy of two small files: the finished run in the sweep replaces it
        return None


def _extends(run: Run, copy: Run) -> bool:
    """Whether ``run`` is the run copied in ``copy`` resumed to more steps: the same env, seed and
    algorithmic settings, more steps, the copy's machines its first ones, and the copy's progress.csv
    the first rows of its own, byte for byte."""
    return (
        (run.config.env, run.config.seed) == (copy.config.env, copy.config.seed)
        and algorithmic_settings(run.config) == algorithmic_settings(copy.config)
        and run.config.steps > copy.config.steps
        and run.machines[: len(copy.machines)] == copy.machines
        and (run.path / "progress.csv").read_bytes().startswith((copy.path / "progress.csv").read_bytes())
    )
