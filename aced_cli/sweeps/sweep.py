"""``aced sweep``: the grid env x variant x seed, one ordinary run folder per run.

Layout: ``OUT/<env>/<variant>/s<seed>/`` (what ``aced train --out`` writes), a log per run in
``OUT/logs/`` and the grid in ``OUT/sweep.json``. Each run is an ``aced train`` process, so a
run that crashes takes nothing else with it. Running the same command again skips finished
runs, resumes interrupted ones from their checkpoint and starts the rest.

This module runs the plan: ``plan`` lists the runs and what their folders hold, ``launch`` starts
one, ``backends`` run them (a local pool or Ray), ``status`` shows how far they are (``outcome``: the
counts it shows, and the result) and ``runs.grid`` records the grid in sweep.json.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..files import folder_lock, write_error
from ..runs.grid import SweepError
from ..training.signals import EXIT_CODES, Signals
from .backends import LocalBackend, RayBackend
from .launch import command, current_step
from .outcome import SweepResult, Totals
from .plan import RunSpec, inspect
from .status import SweepDisplay


def run(
    specs: list[RunSpec],
    *,
    jobs: int,
    threads: int,
    ray_address: str | None = None,
    console=None,
    quiet: bool = False,
    poll_s: float = 1.0,
) -> SweepResult:
    """Run every spec that is not done yet; a failed run is reported and the others go on."""
    from rich.console import Console

    console = console or Console()
    for s in specs:
        inspect(s)
        if s.state == "done":
            s.status, s.message = "skipped", s.message or f"already finished ({s.start_step:,} steps)"
        elif s.state in ("conflict", "blocked"):
            s.status = "failed"
    todo = [s for s in specs if s.status == "queued"]
    for s in todo:  # a log name the file system refuses (a variant's name too long) fails here, not in a run
        try:
            s.log.parent.mkdir(parents=True, exist_ok=True)
            s.log.open("a").close()
        except OSError as exc:
            raise write_error(s.log, exc) from None
    backend = RayBackend(ray_address, jobs, threads) if ray_address else LocalBackend(jobs)  # may refuse
    display = SweepDisplay(console, quiet)
    resumed = sum(s.state == "partial" for s in todo)
    display.line(
        f"aced sweep: {len(specs)} runs, {len(specs) - len(todo)} done or blocked, "
        f"{resumed} to resume, {len(todo) - resumed} to start; "
        + (f"Ray at {ray_address}" if ray_address else f"{jobs} local job{'s' * (jobs != 1)}")
        + f" x {threads} thread{'s' * (threads != 1)}"
    )
    for s in specs:  # a finished or blocked run's files are never touched: say which and why
        if s.status == "skipped":
            display.line(f"skip     {s.name}: {s.message}")
        elif s.state in ("conflict", "blocked"):
            display.line(f"failed   {s.name}: {s.message}")
    result = SweepResult(specs)
    history: list = []
    totals(specs, history)  # the steps done before this sweep started
    # a signal stops the sweep between polls: every running run gets it and saves (launch.execute)
    with Signals() as signals:
        try:
            for s in todo:
                backend.submit(s, command(s, threads))
            while backend.pending():
                ended = backend.poll(timeout=poll_s)
                for s in backend.started() + [s for s, _, _ in ended if s.started is None]:
                    if s.started is None:
                        s.status, s.started = "running", time.time()
                        display.line(
                            f"{'resume' if s.state == 'partial' else 'start'}    {s.name}"
                            + (f" at step {s.start_step:,}" if s.state == "partial" else "")
                        )
                for s, code, message in ended:
                    _finish(s, code, message, display, stopped=signals.received is not None)
                if signals.received is not None and not backend.stopping:
                    display.line("stopping: every running run saves its checkpoint; run the same command to resume")
                    backend.stop()
                display.update(totals(specs, history))
        finally:
            display.close()
            backend.close()
    if signals.received is not None:
        result.interrupted = signals.received
        for s in specs:
            if s.status == "queued":
                s.status, s.message = "interrupted", "not started"
    return result


def _finish(s: RunSpec, code: int, message: str, display: SweepDisplay, stopped: bool) -> None:
    s.ended = time.time()
    if code == 0:
        s.status, s.message = "finished", ""
        display.line(f"finished {s.name}")
    elif code in EXIT_CODES.values() or (stopped and code < 0):
        s.status, s.message = "interrupted", message
        display.line(f"stopped  {s.name}: {message}")
    else:
        s.status, s.message = "failed", message or f"exit code {code}"
        display.line(f"failed   {s.name} (exit {code}): {s.message}; log: {s.log}")


RATE_WINDOW_S = 600.0  # the steps/s and ETA of the last ten minutes: a run's fast random warm-up fades out


def totals(specs: list[RunSpec], history: list) -> Totals:
    """The sweep's counts and steps; ``history`` holds (time, steps done) of earlier calls, for the rate."""
    t = Totals()
    for s in specs:
        step = s.config.steps if s.status in ("skipped", "finished") else current_step(s)
        t.steps_done += step
        t.steps_total += s.config.steps
        if s.status in ("skipped", "finished"):
            t.done += 1
        elif s.status == "running":
            t.running += 1
            t.rows.append((s.name, step, s.config.steps))
        elif s.status in ("failed", "interrupted"):
            t.failed += 1
            t.steps_total -= s.config.steps - step
        else:
            t.queued += 1
    now = time.monotonic()
    history.append((now, t.steps_done))
    while len(history) > 2 and now - history[1][0] > RATE_WINDOW_S:
        history.pop(0)
    elapsed, gained = now - history[0][0], t.steps_done - history[0][1]
    if elapsed > 0 and gained > 0:
        t.rate = gained / elapsed
        t.eta_s = (t.steps_total - t.steps_done) / t.rate
    return t


def refuse_run_folder(out: Path) -> None:
    """A run folder is no sweep's --out: its runs would sit inside another run."""
    if os.path.isfile(out / "config.json"):  # what marks a run folder (runs.folders.find_runs); a sweep's has none
        raise SweepError(
            f"--out {out} is a run folder (it holds the config.json of aced train), not a sweep folder: "
            "give the sweep a folder of its own"
        )


def lock(out: Path):
    """Hold OUT/.lock for the sweep's lifetime, so that two sweeps never run into one folder (and never
    into a run folder)."""
    refuse_run_folder(out)
    return folder_lock(
        out, f"another aced sweep is running into {out}; wait for it or stop it", SweepError, kind="sweep folder"
    )
