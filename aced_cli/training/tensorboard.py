"""TensorBoard event files of a run (``--tensorboard``): RUN/tb/, one file per session of the run.

The names are those users of Stable-Baselines3 and CleanRL look for: ``eval/return_mean`` and
``eval/return_std`` at each evaluation, ``rollout/episode_return`` at the end of each training
episode, and every ``EVERY`` steps the last update's metrics as ``train/<progress.csv column>``
(``train/q_loss``, ``train/alpha``, ``train/regularizer`` for F, ``train/action_std``, the gradient
ratios) with ``time/steps_per_s``.

The writer is tensorboardX's synchronous ``EventsWriter`` (no thread, no queue): ``flush`` before each
checkpoint puts every event up to the checkpoint's step on disk before the checkpoint commits. A
session starts at its checkpoint's step, so it first drops, from the files of the sessions before it,
every event past that step (logged after the checkpoint by a session that crashed or was killed):
each step is then written once, for any reader of the files, not only hidden from TensorBoard's own
as tensorboardX's ``purge_step`` would. A write the system refuses (a full disk) ends the session in one
sentence naming the event file and how to go on, as a refused progress.csv row does.
"""

from __future__ import annotations

import contextlib
import struct
import time
from pathlib import Path

from ..errors import AcedError
from ..files import atomic_write
from .folder import resumable_writes

EVERY = 250  # steps between two writes of the training metrics (after the warm-up, one update a step)
FOLDER = "tb"
INSTALL = "pip install 'aced-cli[tensorboard]'"


class TensorBoardError(AcedError, ValueError):
    """--tensorboard without its extra installed."""


def require() -> None:
    """Refuse --tensorboard without tensorboardX, in one sentence saying how to install it."""
    try:
        import tensorboardX  # noqa: F401
    except ImportError:
        raise TensorBoardError(f"--tensorboard needs tensorboardX, which is not installed: {INSTALL}") from None


def event_files(run_dir: Path) -> list[Path]:
    """The event files of a run folder, oldest session first (their names start with its time)."""
    folder = Path(run_dir) / FOLDER
    return sorted(p for p in folder.glob("*tfevents*") if p.is_file()) if folder.is_dir() else []


def clear(run_dir: Path) -> None:
    """Remove the event files of an earlier run from a run folder that a new run starts in (``--force``)."""
    for path in event_files(run_dir):
        path.unlink()


class Board:
    """The event file of one session, from ``start_step`` on (0 for a new run)."""

    def __init__(self, run_dir: Path, start_step: int):
        require()
        from tensorboardX.event_file_writer import EventsWriter
        from tensorboardX.proto.event_pb2 import Event
        from tensorboardX.proto.summary_pb2 import Summary

        self._event, self._summary = Event, Summary
        self.run_dir = Path(run_dir)
        folder = self.run_dir / FOLDER
        self.path = folder  # the file's own name once it is made
        with self._refused():
            folder.mkdir(exist_ok=True)
        for path in event_files(run_dir):
            keep_through(path, start_step)
        # the file name holds the session's start time and host (tensorboardX's); the start step, after
        # them, keeps two sessions of the same second apart and in order
        with self._refused():
            self._writer = EventsWriter(str(folder / "events"), f".from{start_step:010d}")
        self.path = Path(getattr(self._writer, "_file_name", folder))  # tensorboardX's name for it

    def train(self, step: int, metrics: dict, steps_per_s: float) -> None:
        values = {f"train/{name}": v for name, v in metrics.items() if v is not None}
        self._write(step, {**values, "time/steps_per_s": steps_per_s})

    def evaluation(self, row: dict) -> None:
        values = {"eval/return_mean": row["eval_return_mean"], "eval/return_std": row["eval_return_std"]}
        self._write(row["step"], values)

    def episode(self, step: int, episode_return: float) -> None:
        self._write(step, {"rollout/episode_return": episode_return})

    def _write(self, step: int, values: dict) -> None:
        """One event holding the step's scalars (a Summary holds any number of them)."""
        summary = self._summary(value=[self._summary.Value(tag=t, simple_value=float(v)) for t, v in values.items()])
        with self._refused():
            self._writer.write_event(self._event(wall_time=time.time(), step=int(step), summary=summary))

    def flush(self) -> None:
        """Every event so far on disk (tensorboardX's flush syncs the file)."""
        with self._refused():
            self._writer.flush()

    def close(self) -> None:
        with self._refused():
            self._writer.close()

    def __enter__(self) -> Board:
        return self

    def __exit__(self, kind, *exc) -> bool:
        """Closed however the session ends; where it ends in an error, that error is the one said."""
        if kind is None:
            self.close()
        else:
            with contextlib.suppress(OSError):
                self.close()
        return False

    def _refused(self):
        """A write the system refuses as one sentence: the event file, the system's words, what to do.
        What reached the file past the last checkpoint (a cut record too) the resume drops."""
        return resumable_writes(self.run_dir, self.path)


# ---------------------------------------------------------------------------
# An event file is TFRecord: per record, its length (uint64), the length's masked CRC-32C (uint32),
# the bytes of one Event and their masked CRC-32C (https://www.tensorflow.org/tutorials/load_data/tfrecord)


def read_records(path: Path) -> tuple[list[bytes], bool]:
    """The records of an event file, and whether it ends in a damaged or cut record (dropped)."""
    from tensorboardX.record_writer import masked_crc32c

    data = path.read_bytes()
    records, at = [], 0
    while at < len(data):
        head = data[at : at + 12]
        if len(head) < 12 or struct.unpack("<I", head[8:])[0] != masked_crc32c(head[:8]):
            return records, True
        (length,) = struct.unpack("<Q", head[:8])
        body, crc = data[at + 12 : at + 12 + length], data[at + 12 + length : at + 16 + length]
        if len(body) < length or len(crc) < 4 or struct.unpack("<I", crc)[0] != masked_crc32c(body):
            return records, True
        records.append(body)
        at += 16 + length
    return records, False


def _record(body: bytes) -> bytes:
    from tensorboardX.record_writer import masked_crc32c

    head = struct.pack("<Q", len(body))
    return head + struct.pack("<I", masked_crc32c(head)) + body + struct.pack("<I", masked_crc32c(body))


def keep_through(path: Path, step: int) -> None:
    """Rewrite the event file ``path`` without its events past ``step`` (and a cut last record), atomically;
    remove it where no scalar is left."""
    from tensorboardX.proto.event_pb2 import Event

    records, cut = read_records(path)
    events = [Event.FromString(r) for r in records]
    kept = [r for r, e in zip(records, events) if e.step <= step]
    if not cut and len(kept) == len(records):
        return
    if not any(e.HasField("summary") for e, r in zip(events, records) if e.step <= step):
        path.unlink()
        return
    atomic_write(path, b"".join(map(_record, kept)))
