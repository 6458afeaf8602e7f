"""The folder a run trains into: its default name, its preparation under a lock, config.json,
progress.csv (written here, and read here for a resume and for ``runs`` and ``sweeps``, which
tabulate finished folders and follow running ones) and the memory check before the buffer is made."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import re
import shlex
import time
from pathlib import Path
from typing import NamedTuple

from ..errors import AcedError
from ..files import atomic_write, folder_lock, write_error
from . import runtime
from .config import TrainConfig

# the columns of progress.csv the loop writes whatever the algorithm; the algorithm declares its own
LOOP_COLUMNS = ("step", "time", "eval_return_mean", "eval_return_std", "train_return")


def progress_columns(logged: tuple[str, ...], diagnostics: tuple[str, ...]) -> tuple[str, ...]:
    """progress.csv's header: the loop's columns, the algorithm's ``logged`` ones, the rate, its ``diagnostics``."""
    return (*LOOP_COLUMNS, *logged, "steps_per_s", *diagnostics)


class RunError(AcedError, ValueError):
    """A run that cannot start, with one sentence saying why."""


class RunFolderError(AcedError, ValueError):
    """A folder that is not a readable run, with one sentence saying why."""


def default_run_dir(config: TrainConfig) -> Path:
    from ..agent.regularizers import REGULARIZERS

    env = re.sub(r"[^A-Za-z0-9_.-]+", "_", config.env)
    if config.algo == "aced":  # ACED's settings name its runs; another algorithm's name is enough
        phi = config.phi if REGULARIZERS[config.reg].has_kernel else "-"
        algorithm = f"{config.policy}-{config.reg}-{phi}"
    else:
        algorithm = config.algo
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{env}-{algorithm}-s{config.seed}-{stamp}"


def prepare_run_dir(run_dir: Path, force: bool = False) -> Path:
    """Empty the run folder of an earlier run (refused unless ``force``). Called under
    ``run_folder_lock``, which has already made the folder and written to it."""
    if (run_dir / "config.json").exists() and not force:
        raise RunError(
            f"--out {run_dir} already holds a run; resume it with {resume_command(run_dir)}, "
            "choose another folder, or pass --force to overwrite it"
        )
    for stale in ("checkpoint.npz", "best.npz", "buffer.npz", "progress.csv"):
        (run_dir / stale).unlink(missing_ok=True)
    return run_dir


def run_folder_lock(run_dir: Path):
    """Hold RUN/.lock while a run trains into it: a second ``aced train`` (or a sweep) on the same
    folder is refused instead of interleaving its checkpoints with this one's. A sweep's folder is
    refused first: the sweep's own lock is that folder's .lock, and its runs are the folders below."""
    # sweep.json: what aced sweep writes into its folder (runs/grid.py), and no run does; os.path
    # answers False for a name too long, which the lock then says
    if os.path.isfile(Path(run_dir) / "sweep.json"):
        raise RunError(
            f"{run_dir} is a sweep folder (it holds a sweep.json), not a run folder: train into a folder of "
            "its own (the sweep's runs are the folders below it)"
        )
    return folder_lock(
        run_dir, f"another process is training into {run_dir}; wait for it or stop it", RunError, kind="run folder"
    )


def resume_command(run_dir: Path) -> str:
    """``aced train --resume RUN``, the folder quoted as a shell needs it (a path with spaces)."""
    return f"aced train --resume {shlex.quote(str(run_dir))}"


def resume_hint(run_dir: Path) -> str:
    """What to run once a run stopped short in ``run_dir`` can go on: its resume command, or, before its
    first checkpoint, its command again (with --force, since config.json is there)."""
    if (Path(run_dir) / "checkpoint.npz").exists():
        return f"resume from its last checkpoint with: {resume_command(run_dir)}"
    return "run the same command again with --force (no checkpoint was saved yet)"


@contextlib.contextmanager
def resumable_writes(run_dir: Path, path: Path | None = None):
    """A write of the run folder that the system refuses mid-run ends in its sentence and how to go on;
    ``path`` names the file where the system's error does not (a buffered write's)."""
    try:
        yield
    except OSError as exc:  # a WriteError of atomic_write's, or an unlink's own
        raise write_error(exc.filename or path or run_dir, exc, then=resume_hint(run_dir)) from None


def write_config(run_dir: Path, config: TrainConfig, spaces: dict, facts: dict, from_step: int = 0) -> None:
    """config.json: the settings, the env's spaces, the algorithm's ``facts`` (ACED's: the automatic
    alpha's target, ``alpha_target``), the library versions and the machine (``runtime.machine``),
    which computes the run from ``from_step`` on."""
    data = {
        "config": config.to_dict(),
        "spaces": spaces,
        **facts,
        "versions": runtime.library_versions(),
        "machines": [{"from_step": int(from_step), **runtime.machine()}],
    }
    atomic_write(run_dir / "config.json", json.dumps(data, indent=2))


def update_config(run_dir: Path, config: TrainConfig, spaces: dict, facts: dict, step: int) -> None:
    """On a resume at ``step``, config.json's settings become the resumed run's (``--steps`` moves the
    total, ``--threads``), and a machine other than the last one recorded is added to its
    ``machines`` from ``step`` on; the spaces, the target and the versions it started with stay as
    they were. A config.json that is gone or unreadable is written anew."""
    path = run_dir / "config.json"
    try:
        data = json.loads(path.read_text())
        settings = data["config"]
    except (OSError, ValueError, KeyError, TypeError):
        write_config(run_dir, config, spaces, facts, from_step=step)
        return
    changed = settings != config.to_dict()
    data["config"] = config.to_dict()
    here = runtime.machine()
    # a folder of a version that did not record them (or a damaged record): recorded from here on
    machines = recorded_machines(data)
    last = machines[-1] if machines else {}
    if {k: v for k, v in last.items() if k != "from_step"} != here:
        data["machines"] = [*machines, {"from_step": int(step), **here}]
        changed = True
    if changed:
        atomic_write(path, json.dumps(data, indent=2))


def recorded_machines(data) -> list[dict]:
    """The machines a config.json's run ran on (``update_config``), each with the step it started
    there; none for a folder of a version that did not record them, or a damaged record."""
    machines = data.get("machines") if isinstance(data, dict) else None
    if not isinstance(machines, list):
        return []
    return [m for m in machines if isinstance(m, dict) and isinstance(m.get("from_step"), int)]


def describe_machine(machine: dict) -> str:
    """One machine of ``recorded_machines`` in words: "Intel(R) Xeon(R) Processor, 2 CPUs, OpenBLAS
    0.3.31 (SkylakeX kernels, 1 thread)"."""
    text = f"{machine.get('cpu') or 'an unknown CPU'}, {machine.get('cpus') or '?'} CPUs"
    if machine.get("blas"):
        threads = machine.get("blas_threads")
        how = [f"{machine['blas_kernels']} kernels"] if machine.get("blas_kernels") else []
        how += [f"{threads} thread{'s' if threads != 1 else ''}"] if isinstance(threads, int) else []
        text += f", {machine['blas']}" + (f" ({', '.join(how)})" if how else "")
    return text


# ---------------------------------------------------------------------------
# progress.csv: one row per evaluation, read back by a resume, ``aced report``, ``plot``, ``info`` and ``sweep``

# every row aced train writes has these: a row without them is no evaluation
REQUIRED = ("step", "eval_return_mean")


class Progress(NamedTuple):
    rows: list[dict]  # one per evaluation: step an int, the other cells floats, None where empty or not finite
    skipped: str | None  # the sentence naming the lines left out as unreadable (None when none was)


def read_progress(path: Path, *, strict: bool = False, limit: int | None = None) -> Progress:
    """The rows of a progress.csv (its first ``limit`` only, when given); none when there is no file yet.

    A row that cannot be read (a write a crash cut, a damaged byte) is left out and named in
    ``skipped``; ``strict`` refuses it instead, with RunFolderError naming its line. RunFolderError
    too when the file itself cannot be read (a folder, no header). Both read every cell the same
    way: what a resume writes back from these rows is the bytes it read (``write_progress``).
    """
    if path.is_dir():
        raise RunFolderError(f"{path} is a folder, not a file")
    try:
        lines, torn = _lines(path.read_bytes())
    except FileNotFoundError:
        return Progress([], None)
    except OSError as exc:
        raise RunFolderError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not lines:
        return Progress([], None)
    try:
        header = next(csv.reader([lines[0].decode("utf-8-sig").rstrip("\r")]))
    except (UnicodeDecodeError, csv.Error):
        raise RunFolderError(f"{path}, line 1: the header is not UTF-8 text with comma-separated names") from None
    twice = sorted({c for c in header if header.count(c) > 1})
    if len(lines) == 1 and torn and ("step" not in header or twice):
        return Progress([], f"{path}: its header is cut (a write that did not finish); no rows to read")
    if "step" not in header:
        raise RunFolderError(f"{path}, line 1: not the header of a progress.csv (it names no 'step' column)")
    if twice:
        raise RunFolderError(f"{path}, line 1: the header names the column '{_shown(twice[0])}' twice")
    rows, skipped = [], {}
    for number, raw in enumerate(lines[1:], start=2):
        if limit is not None and len(rows) == limit:
            break
        if not raw.strip():
            continue  # a blank line is no row (as csv.DictReader reads it)
        try:
            rows.append(_row(header, raw))
        except UnicodeDecodeError:
            skipped[number] = "not UTF-8 text"
        except (ValueError, csv.Error) as exc:
            cut = ", cut by a write that did not finish" if torn and number == len(lines) else ""
            skipped[number] = f"{exc}{cut}"
        if strict and skipped:
            raise RunFolderError(f"{path} line {number} cannot be read ({skipped[number]})")
    return Progress(rows, _skipped_sentence(path, skipped) if skipped else None)


def read_progress_strict(path: Path, n: int) -> list[dict]:
    """The first ``n`` rows of progress.csv, for a resume from a checkpoint that does not hold them;
    RunError naming the line where one cannot be read (resuming would drop it)."""
    try:
        return read_progress(path, strict=True, limit=n).rows
    except RunFolderError as exc:
        raise RunError(
            f"{exc}; a resume would drop it and the rows after it: repair it, or move the file away to resume "
            "without the rows"
        ) from None


def count_rows(path: Path) -> int:
    """The lines of progress.csv after its header, readable or not (0 where there is none): the rows a
    resume drops when its checkpoint knows fewer."""
    try:
        lines, _ = _lines(Path(path).read_bytes())
    except OSError:
        return 0
    return max(0, sum(1 for line in lines if line.strip()) - 1)


def replaced_rows(path: Path, rows: list[dict]) -> str | None:
    """The sentence naming the lines of progress.csv that do not hold the checkpoint's ``rows`` (a damaged
    or cut file), which the resume writes back from them; None where the file holds them all."""
    if not rows:
        return None
    try:
        lines, _ = _lines(path.read_bytes())
    except FileNotFoundError:
        lines = []
    except OSError:  # a folder, or no permission: writing the file anew says so
        return None
    try:
        header = next(csv.reader([lines[0].decode("utf-8-sig").rstrip("\r")])) if lines else []
    except (UnicodeDecodeError, csv.Error):
        header = []
    replaced = [1] if lines and "step" not in header else []
    numbered = [(number, raw) for number, raw in enumerate(lines[1:], start=2) if raw.strip()][: len(rows)]
    for (number, raw), row in zip(numbered, rows):
        if not (header and _holds(header, raw, row)):
            replaced.append(number)
    lacked = len(rows) - len(numbered)
    back = f"the resume writes the checkpoint's {len(rows)} evaluations back"
    if not lines:
        return f"{path} is missing; {back}"
    what = []
    if replaced:
        one = len(replaced) == 1
        what.append(
            f"line{'' if one else 's'} {_line_numbers(replaced)} did not hold the evaluation{'' if one else 's'} "
            f"checkpoint.npz has for {'it' if one else 'them'}"
        )
    if lacked:
        what.append(f"{lacked} evaluation{'s' * (lacked > 1)} {'were' if lacked > 1 else 'was'} missing")
    return f"{path}: {' and '.join(what)} (a damaged or cut file); {back}" if what else None


def _holds(header: list[str], raw: bytes, row: dict) -> bool:
    """Whether a line of progress.csv reads as ``row`` (an empty cell as None, a number as written)."""
    try:
        read = _row(header, raw)
    except (ValueError, csv.Error):
        return False
    return {k: v for k, v in read.items() if v is not None} == {k: v for k, v in row.items() if v is not None}


def _lines(data: bytes) -> tuple[list[bytes], bool]:
    """The lines of a progress.csv, and whether its last one is torn."""
    # aced train ends every row with a line ending: a last line without one is a write that a crash
    # cut. It is skipped where that shows (fields missing, a cell that is no number); one cut only in
    # the digits of its last cell cannot be told from a whole row, and is read
    lines = data.split(b"\n")
    cut = lines.pop()
    if cut.strip():
        lines.append(cut)
    return lines, bool(cut.strip())


def _row(header: list[str], raw: bytes) -> dict:
    """One line as a row; ValueError (UnicodeDecodeError, csv.Error) saying why it is not one."""
    cells = next(csv.reader([raw.decode("utf-8").rstrip("\r")]))
    if len(cells) != len(header):
        raise ValueError(f"{len(cells)} fields where the header has {len(header)}")
    return {c: _cell(c, v) for c, v in zip(header, cells)}


def _cell(column: str, text: str) -> int | float | None:
    """A progress.csv cell: the step an int, another number a float, None where empty or not finite;
    ValueError saying why it is none of these."""
    text = text.strip()
    if text == "":
        if column in REQUIRED:
            raise ValueError(f"no {column}")
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{_shown(column)} '{_shown(text)}' is not a number") from None
    if not math.isfinite(value):
        if column in REQUIRED:
            raise ValueError(f"{column} is {_shown(text)}")
        return None
    if column == "step":
        if not (value >= 0 and value.is_integer()):
            raise ValueError(f"step {_shown(text)} is not a whole number of steps")
        return int(value)
    return value


def _shown(text: str) -> str:
    """Damaged text as it can be quoted in a one-line message: short, control characters as '?'."""
    text = "".join(c if c.isprintable() else "?" for c in text)
    return text if len(text) <= 24 else text[:21] + "..."


def _skipped_sentence(path: Path, skipped: dict[int, str]) -> str:
    first = list(skipped.items())[:3]
    reasons = "; ".join(f"line {n}: {why}" for n, why in first)
    more = f"; and {len(skipped) - len(first)} more" if len(skipped) > len(first) else ""
    rows = f"{len(skipped)} row{'s' * (len(skipped) > 1)}"
    return f"{path}: skipped {rows} it cannot read, lines {_line_numbers(list(skipped))} ({reasons}{more})"


def _line_numbers(numbers: list[int]) -> str:
    """[3, 4, 5, 9] -> '3-5, 9'."""
    spans: list[list[int]] = []
    for n in numbers:
        if spans and n == spans[-1][1] + 1:
            spans[-1][1] = n
        else:
            spans.append([n, n])
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in spans)


def write_progress(path: Path, rows: list[dict], columns: tuple[str, ...]) -> None:
    """progress.csv as the header and ``rows``, written atomically (the old file stays whole until then)."""
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write(path, text.getvalue())


class ProgressLog:
    """progress.csv open for appending, starting from the header and ``rows``; each row is written whole.

    Rows are only ever appended after that atomic start, so a crash can at worst cut the last row,
    which the readers skip with a word (and a resume rewrites from the checkpoint's own rows). A row
    the system refuses (a full disk) is taken back: the file keeps its whole rows.
    """

    def __init__(self, path: Path, rows: list[dict], columns: tuple[str, ...]):
        write_progress(path, rows, columns)
        self.path = path
        try:
            self.file = open(path, "ab", buffering=0)  # unbuffered: a row is on file, or not at all
        except OSError as exc:
            raise write_error(path, exc) from None
        self.size = self.file.seek(0, os.SEEK_END)
        self.text = io.StringIO(newline="")
        self.writer = csv.DictWriter(self.text, fieldnames=columns)

    def write(self, row: dict) -> None:
        self.text.seek(0)
        self.text.truncate()
        self.writer.writerow(row)
        data = self.text.getvalue().encode()
        try:
            written = 0
            while written < len(data):  # a short write (the disk filling) writes the rest or raises
                written += self.file.write(data[written:])
        except OSError as exc:
            with contextlib.suppress(OSError):
                self.file.truncate(self.size)  # the part of the row that reached the file
            raise write_error(self.path, exc, then=resume_hint(self.path.parent)) from None
        self.size += len(data)

    def __enter__(self) -> ProgressLog:
        return self

    def __exit__(self, *exc) -> bool:
        self.file.close()
        return False
