"""What ``aced sweep`` shows: a line per event (a run started, finished, failed), the sweep's counts,
steps/s and ETA (live over a bar per running run on a terminal, a status line every minute in a
pipe), and the summary table at the end."""

from __future__ import annotations

from pathlib import Path

from ..training.display import LiveView, eta_text
from ..training.folder import RunFolderError, read_progress
from .launch import current_step
from .outcome import SweepResult, Totals


def status_line(t: Totals) -> str:
    return (
        f"runs: {t.done} done, {t.running} running, {t.failed} failed, {t.queued} queued  |  "
        f"{t.steps_done:,}/{t.steps_total:,} steps  {t.rate:.0f} steps/s  ETA {eta_text(t.eta_s)}"
    )


class SweepDisplay(LiveView):
    """The sweep's events as lines; its status live on a terminal, else a status line every ``every_s``."""

    def __init__(self, console, quiet: bool = False, every_s: float = 60.0):
        super().__init__(console, quiet, plain_every_s=every_s)

    def update(self, t: Totals) -> None:
        self.show(status_line(t), lambda: _live_table(t))


def _live_table(t: Totals):
    from rich.console import Group
    from rich.progress_bar import ProgressBar
    from rich.table import Table
    from rich.text import Text

    table = Table(show_header=True, header_style="bold", box=None)
    for col in ("running", "step", ""):
        table.add_column(col)
    for name, step, total in t.rows:
        table.add_row(name, f"{step:,}/{total:,}", ProgressBar(total=total, completed=step, width=30))
    return Group(Text(status_line(t)), table)


def summary_table(result: SweepResult, out: Path):
    from rich.table import Table

    table = Table(title=f"aced sweep: {out}", header_style="bold")
    for col in ("run", "status", "steps", "best eval", "time"):
        table.add_column(col, no_wrap=col == "run")
    for s in result.specs:
        try:
            rows = read_progress(s.path / "progress.csv").rows
        except RunFolderError:
            rows = []
        evals = [r["eval_return_mean"] for r in rows if r.get("eval_return_mean") is not None]
        best = f"{max(evals):,.1f}" if evals else "-"
        took = f"{(s.ended - s.started) / 60:.1f} min" if s.started and s.ended else "-"
        table.add_row(s.name, s.status, f"{current_step(s):,}/{s.config.steps:,}", best, took)
    return table
