"""Atomic file writes: a run folder's files are either their old bytes or their new ones, never half.

The new bytes go to a temp file in the same folder, reach the disk (``fsync``), and then take
the file's name with ``os.replace``, which POSIX makes atomic; the folder is synced after, so
the new name survives a power cut too. A process killed mid-write leaves a ``.NAME.tmp-PID``
beside the old file, which ``remove_stale_temps`` clears. A write the system refuses (a full disk,
a read-only folder, a name too long) is a ``WriteError``: one sentence naming the file and what to do,
the old file left as it was and no temp file behind.

Files a command writes besides a run folder (a video, a plot) are checked before any work starts
(``check_output_file``): a run of episodes or a sweep of runs is not lost to a file name it
cannot write at the end. A folder one process writes into at a time (a run's, a sweep's) is held
with ``folder_lock``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

from .errors import AcedError


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None] | bytes | str) -> Path:
    """Replace ``path`` by what ``write(f)`` writes to a binary file (or by the given bytes or text);
    WriteError if the system refuses, with the old file as it was."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            if callable(write):
                write(f)
            else:
                f.write(write.encode() if isinstance(write, str) else write)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise write_error(path, exc) from None
    finally:
        with contextlib.suppress(OSError):  # gone once replaced; a name too long was never made
            tmp.unlink(missing_ok=True)
    sync_folder(path.parent)
    return path


class WriteError(AcedError, OSError):
    """A file the system would not let us write, with one sentence naming it and what to do; an
    OSError too, with the system's errno and strerror, for callers that catch those."""

    def __str__(self) -> str:  # the sentence, not OSError's "[Errno N] ...: 'file'"
        return self.args[0]


# what to do about each refusal; the system's own words (strerror) say what it was
_REMEDIES = {
    errno.ENOSPC: "free some space on its disk",
    errno.EDQUOT: "free some space within your disk quota",
    errno.EFBIG: "raise the limit on file sizes (ulimit -f) or free some space",
    errno.EACCES: "make {folder} writable",
    errno.EPERM: "make {folder} writable (lsattr -d shows whether it is immutable)",
    errno.EROFS: "remount {folder} read-write or use a folder on another disk",
    errno.ENAMETOOLONG: "choose a shorter name",
    errno.EISDIR: "a folder has its name: move the folder away",
    errno.ENOTDIR: "a part of its path is a file, not a folder: choose another path",
    errno.ENOENT: "make its folder first",
}


def write_error(path: str | Path, exc: OSError, then: str = "run the command again", what: str | None = None):
    """``exc``, raised writing ``path``, as a WriteError: "cannot write PATH: <the system's words>;
    <what to do>, then <then>" (``what`` names the thing written, when not ``path`` itself)."""
    error = WriteError(f"cannot write {what or path}: {exc.strerror or exc}; {_remedy(Path(path), exc)}, then {then}")
    error.errno, error.strerror, error.filename = exc.errno, exc.strerror, str(path)
    return error


def _remedy(path: Path, exc: OSError) -> str:
    # the folder the write needed: a file's, or the first that exists of a folder being made
    folder = next((p for p in (path, *path.parents) if os.path.isdir(p)), path.parent)
    return _REMEDIES.get(exc.errno, "check the disk and the permissions of {folder}").format(folder=folder)


def sync_folder(folder: Path) -> None:
    """fsync a folder, so that a rename in it is on disk (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def remove_stale_temps(folder: str | Path) -> list[Path]:
    """Delete the temp files that killed writers left in ``folder``; the paths removed."""
    removed = []
    for p in Path(folder).glob(".*.tmp-*"):
        pid = p.name.rpartition("-")[2]
        if pid.isdigit() and int(pid) != os.getpid() and p.is_file():
            try:
                p.unlink(missing_ok=True)
            except OSError:  # a read-only folder: the write that needs it to be writable says so
                continue
            removed.append(p)
    return removed


# the formats matplotlib writes without another package
IMAGE_SUFFIXES = (".png", ".pdf", ".svg")


class OutputError(AcedError, ValueError):
    """An output file that cannot be written, with one sentence saying why."""


def check_output_file(path: Path, flag: str, suffixes: tuple[str, ...], default_suffix: str | None = None) -> Path:
    """The file ``path`` will be written as (with ``default_suffix`` when it has none), refused if it
    is a folder, has another type than ``suffixes``, or its folder is missing or not writable."""
    path = Path(path)
    kinds = ", ".join(suffixes[:-1]) + " or " + suffixes[-1] if len(suffixes) > 1 else suffixes[0]
    try:
        path.exists()  # a name the file system refuses (too long) is refused here, not after the work
    except OSError as exc:
        raise OutputError(f"{flag} {path}: {exc.strerror or exc}; {_remedy(path, exc)}") from None
    if path.is_dir():
        raise OutputError(f"{flag} {path} is a folder: give a file name in it, such as {path / ('out' + suffixes[0])}")
    if not path.suffix and default_suffix:
        path = path.with_name(path.name + default_suffix)
    if path.suffix.lower() not in suffixes:
        raise OutputError(f"{flag} {path}: give a {kinds} file")
    folder = path.parent
    if not folder.is_dir():
        raise OutputError(f"{flag} {path}: the folder '{folder}' does not exist")
    # write for real: permissions, a read-only mount and a full disk all show up here
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".aced-write-check-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"{flag} {path}: cannot write in the folder '{folder}' ({exc.strerror or exc})") from None
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"{flag} {path}: the file exists and cannot be overwritten")
    return path


@contextlib.contextmanager
def folder_lock(folder: str | Path, busy: str, error: type[AcedError], kind: str = "folder"):
    """Hold an exclusive lock on FOLDER/.lock for the with-block; ``error(busy)`` if another process
    holds it, WriteError if the folder cannot be made or written. The OS releases the lock when the
    holder ends, however it ends (a crash, kill -9)."""
    import fcntl

    folder = Path(folder)
    try:
        if folder.exists() and not folder.is_dir():
            raise error(f"the {kind} {folder} is a file, not a folder")
        folder.mkdir(parents=True, exist_ok=True)
        f = open(folder / ".lock", "a")
    except OSError as exc:
        raise write_error(folder, exc, what=f"to the {kind} {folder}") from None
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise error(busy) from None
        yield
