"""One run of a sweep as its own ``aced train`` process, so that a run that crashes takes nothing
else with it: its command line, the child process (which dies with the sweep), and what its log
says (its last error, how far it got)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

from ..files import write_error
from ..runs.variants import as_flags
from ..training.folder import RunFolderError, read_progress
from .plan import RunSpec


def command(spec: RunSpec, threads: int, python: str | None = None) -> list[str]:
    """The ``aced train`` command line of a run: resume what was saved, else start it."""
    base = [python or sys.executable, "-m", "aced_cli", "train"]
    if spec.state == "partial":
        resume = ["--resume", str(spec.path), "--steps", str(spec.config.steps), "--threads", str(threads)]
        # a sweep with --tensorboard turns the event files on in the runs it resumes too
        return base + resume + (["--tensorboard"] if spec.config.tensorboard else [])
    args = as_flags({k: v for k, v in spec.config.to_dict().items() if k != "threads"})
    # --force: a folder whose run stopped before its first checkpoint is started over
    return base + args + ["--threads", str(threads), "--out", str(spec.path), "--force"]


def _libc_prctl():
    try:
        import ctypes

        return ctypes.CDLL(None).prctl  # looked up here: the child of a fork must not load libraries
    except (OSError, AttributeError):
        return None


_PRCTL = _libc_prctl() if sys.platform.startswith("linux") else None
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # pragma: no cover  (runs in the child, between fork and exec)
    """The run gets SIGTERM (it saves and exits) if the process that started it dies."""
    _PRCTL(_PR_SET_PDEATHSIG, int(signal.SIGTERM))


def execute(cmd: list[str], log: str, stop: threading.Event | None = None) -> tuple[int, str]:
    """Run one ``aced train`` with its output in ``log``; (exit code, its last error line).

    When ``stop`` is set (or on KeyboardInterrupt) the run gets SIGINT: it saves and exits. A log that
    cannot be written fails the run, with the sentence saying why.
    """
    try:
        Path(log).parent.mkdir(parents=True, exist_ok=True)
        with open(log, "a") as f:
            f.write(f"$ {' '.join(cmd)}\n")
    except OSError as exc:  # a disk full or a folder made read-only mid-sweep: this run fails, the others go on
        return 1, str(write_error(log, exc, then="run the sweep again"))
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with open(log, "a") as f:
        proc = subprocess.Popen(
            cmd,
            stdout=f,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            preexec_fn=_die_with_parent if _PRCTL is not None else None,
            start_new_session=True,
        )  # Ctrl-C reaches it through the sweep, once
        sent = False
        while True:
            try:
                code = proc.wait(timeout=0.5)
                break
            except subprocess.TimeoutExpired:
                if stop is not None and stop.is_set() and not sent:
                    proc.send_signal(signal.SIGINT)
                    sent = True
            except KeyboardInterrupt:  # Ray's cancel of this task
                if not sent:
                    proc.send_signal(signal.SIGINT)
                    sent = True
    return code, last_error(log)


def last_error(log: str | Path) -> str:
    """The line of a run's log that says what went wrong: its last "aced: ..." sentence (an error of the
    user's env has the env's traceback below it), else its last Python error, else its last line."""
    try:
        lines = [ln.strip() for ln in Path(log).read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    said = [ln for ln in lines if ln.startswith("aced:") and not ln.startswith("aced: warning:")]
    raised = [ln for ln in lines if re.match(r"^[A-Za-z_.]+(Error|Exception|Interrupt)\b", ln)]
    return (said or raised or lines or [""])[-1]


# the plain progress lines of ``aced train`` in a log (training.display.Reporter): "step 1200/200000 ..."
_STEP_LINE = re.compile(r"^step\s+(\d+)/(\d+)")


def current_step(spec: RunSpec) -> int:
    """How far a run is: the latest of its log's progress lines and its progress.csv rows."""
    step = spec.start_step
    try:
        rows = read_progress(spec.path / "progress.csv").rows
    except RunFolderError:  # the folder's own message is the run's: the display goes on without it
        rows = []
    if rows:
        step = max(step, rows[-1]["step"])
    try:
        with open(spec.log, "rb") as f:
            f.seek(max(0, f.seek(0, 2) - 4096))
            tail = f.read().decode(errors="replace").splitlines()
        for ln in reversed(tail):
            m = _STEP_LINE.match(ln)
            if m:
                step = max(step, int(m.group(1)))
                break
    except OSError:
        pass
    return min(step, spec.config.steps)
