"""What a training run prints: the settings table first, a progress bar or plain lines while it
trains, and the summary table with the evaluation curve at the end. ``LiveView``, the bar or
the lines, is also what ``aced sweep`` shows its runs with."""

from __future__ import annotations

import os
import shlex
import time
from collections.abc import Callable

import numpy as np

from .config import TrainConfig, flag_of

PIPE_WIDTH = 1000  # columns of a console that is not a terminal: tables take their own width, no cell is cut


def console(stderr: bool = False, **kwargs):
    """A rich Console for a command's output. Written to a pipe or a file (a log, CI), it is as wide
    as its tables need instead of Rich's 80 columns, which cut cells short ('Pendulu…');
    a terminal keeps its width, and COLUMNS, when set, is obeyed."""
    from rich.console import Console

    out = Console(stderr=stderr, **kwargs)
    if not out.is_terminal and "COLUMNS" not in os.environ:
        out.width = PIPE_WIDTH
    return out


def eta_text(seconds: float | None) -> str:
    """Time left as H:MM:SS ('-' when unknown): the ETA of a run's bar and of a sweep's status line."""
    if seconds is None:
        return "-"
    left = round(seconds)
    return f"{left // 3600}:{left // 60 % 60:02d}:{left % 60:02d}"


class LiveView:
    """What a run's progress bar and a sweep's table of runs share: on a terminal, a rich Live view
    redrawn in place from the first one shown; in a pipe (a log, CI), a plain line at most every
    ``plain_every_s`` seconds; event lines above either; nothing at all when ``quiet``."""

    def __init__(self, console, quiet: bool = False, plain_every_s: float = 10.0):
        self.console, self.quiet, self.plain_every_s = console, quiet, plain_every_s
        self.on_terminal = console.is_terminal and not quiet
        self.progress = None  # the rich Live on a terminal, from the first view drawn
        self.last_plain = time.perf_counter()

    def show(self, line: str, view: Callable[[], object], final: bool = False) -> None:
        """``view()`` on a terminal; in a pipe ``line``, once ``plain_every_s`` has passed or when ``final``."""
        if self.quiet:
            return
        if self.on_terminal:
            self._draw(view())
        elif final or time.perf_counter() - self.last_plain >= self.plain_every_s:
            self.last_plain = time.perf_counter()
            self.line(line)

    def _draw(self, renderable) -> None:
        if self.progress is None:
            from rich.live import Live

            self.progress = Live(renderable, console=self.console, refresh_per_second=4, transient=False)
            self.progress.start()
        else:
            self.progress.update(renderable)

    def line(self, text: str) -> None:
        """One line of text, above the live view on a terminal."""
        if not self.quiet:
            self.console.print(text, highlight=False, markup=False, soft_wrap=True)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


# the short names the bar and the plain lines give an algorithm's shown values; any other prints as named
SHOWN_LABELS = {"regularizer": "F"}  # the paper's F, the regularizer of the policy's objective


def _number(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


class Reporter(LiveView):
    """A run's progress: a rich bar on a terminal; plain lines every ``plain_every_s`` otherwise (logs,
    CI, pipes), in the format ``aced sweep`` reads a run's step from (``step N/M ...``).

    The steps/s and the ETA are those of learning, counted from the first report made while learning
    (after the first update of the session): the random warm-up runs an order of
    magnitude faster than the updates, so a rate that mixes both is wrong by hours. During the
    warm-up the ETA says so instead. The bar appears at the step of its first report (or at
    ``start``), so a resumed run never shows step 0.
    """

    def __init__(self, console, total: int, quiet: bool = False, plain_every_s: float = 10.0, start: int | None = None):
        super().__init__(console, quiet, plain_every_s)
        self.total = total
        self.learning_from: tuple[float, int] | None = None  # (time, step) of the first report while learning
        if self.on_terminal and start is not None:
            self._draw(self._bar(start, "-", "-", "-", "-", ""))

    def learning_rate(self, step: int) -> float | None:
        """Steps/s since the first report while learning (None before two such reports)."""
        if self.learning_from is None or step <= self.learning_from[1]:
            return None
        t0, step0 = self.learning_from
        return (step - step0) / max(time.perf_counter() - t0, 1e-9)

    def eta(self, step: int) -> str:
        """The time left at the learning rate, as H:MM:SS; 'warm-up' before the first update."""
        if step >= self.total:
            return eta_text(0)
        if self.learning_from is None:
            return "warm-up"
        rate = self.learning_rate(step)
        return eta_text((self.total - step) / rate) if rate else "-"

    def update(
        self,
        step: int,
        rate: float,
        train_return: float | None,
        eval_return: float | None,
        shown: dict,
        learning: bool,
    ) -> None:
        """``rate`` is the session's steps/s, shown until learning has a rate of its own; ``shown`` the
        algorithm's values by name ({"alpha": ..., "regularizer": ...}; TD3 has none), None before its
        first update; ``learning``: the session has made an update."""
        if self.quiet:
            return
        if self.learning_from is None and learning:
            self.learning_from = (time.perf_counter(), step)
        learning_rate = self.learning_rate(step)
        speed = f"{learning_rate if learning_rate is not None else rate:>6.0f}"
        eta, ep, ev = self.eta(step), _number(train_return, ".1f"), _number(eval_return, ".1f")
        values = "".join(f"  {SHOWN_LABELS.get(name, name)} {_number(v, '.3g')}" for name, v in shown.items())
        self.show(
            f"step {step:>8}/{self.total}  {speed} steps/s  ETA {eta}  episode return {ep}  eval {ev}{values}",
            lambda: self._bar(step, speed, eta, ep, ev, values),
            final=step == self.total,
        )

    def _bar(self, step: int, speed: str, eta: str, ep: str, ev: str, values: str):
        from rich.progress_bar import ProgressBar
        from rich.table import Table
        from rich.text import Text

        bar = Table.grid(padding=(0, 1))
        bar.add_row(
            Text(f"{step:>8,}/{self.total:,}", style="bold"),
            ProgressBar(total=self.total, completed=step, width=40),
            Text(f"{speed} steps/s"),
            Text(f"ETA {eta}"),
            Text(f"ep {ep}  eval {ev}{values}"),
        )
        return bar

    def evaluation(self, row: dict, best: float) -> None:
        self.line(
            f"eval at step {row['step']}: return {row['eval_return_mean']:.1f} ± "
            f"{row['eval_return_std']:.1f} (best {best:.1f})"
        )


def settings_table(config: TrainConfig, extra: dict | None = None):
    """Every setting of its algorithm with its value and meaning (not those only other algorithms read:
    ACED's ``--phi`` in a TD3 run), then the ``extra`` rows (dims, alpha target, ...)."""
    from rich.table import Table

    from .config import help_of, other_algorithms_settings

    foreign = other_algorithms_settings(config)

    table = Table(title="aced train: settings", show_header=True, header_style="bold")
    table.add_column("setting")
    table.add_column("value")
    table.add_column("meaning", style="dim")
    for name, value in config.to_dict().items():
        if name in foreign:
            continue
        shown = ",".join(map(str, value)) if isinstance(value, list) else str(value)
        table.add_row(flag_of(name)[2:], shown, help_of(name))
    for name, value in (extra or {}).items():
        table.add_row(name, str(value), "")
    return table


def fmt_target(target: float | None) -> str:
    return "-" if target is None else f"{target:.4g}"


def scaled(v, lo: float, hi: float):
    """(v - lo) / (hi - lo) in [0, 1] (0 where hi == lo), computed in halves: no overflow near the float maximum."""
    span = hi / 2 - lo / 2
    return np.zeros_like(v, dtype=float) if span == 0 else np.clip((v / 2 - lo / 2) / span, 0.0, 1.0)


def sparkline(values, width: int = 40) -> str:
    """A one-line curve of ``values`` (the evaluation returns of a run): ▁▂▃▄▅▆▇█."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return ""
    if v.size > width:  # the last value of each of ``width`` equal chunks
        v = v[np.linspace(0, v.size - 1, width).round().astype(int)]
    bars = "▁▂▃▄▅▆▇█"
    idx = (scaled(v, v.min(), v.max()) * (len(bars) - 1)).round().astype(int)
    return "".join(bars[i] for i in idx)


def curve(rows: list[dict]) -> str:
    """The evaluation returns of progress rows as a sparkline with their range."""
    values = [float(r["eval_return_mean"]) for r in rows if r.get("eval_return_mean") not in (None, "")]
    return f"{sparkline(values)}  ({min(values):.0f} to {max(values):.0f})" if values else "-"


def summary_table(result):
    """The end of a run (a ``trainer.TrainResult``): counts, returns, curve, time and what to do next."""
    from rich.table import Table

    table = Table(title="aced train: done", show_header=False)
    best = "best.npz" if result.best_eval_return is not None else "checkpoint.npz"
    fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    for name, value in (
        ("steps", f"{result.steps:,}"),
        ("episodes", str(result.episodes)),
        ("best eval return", fmt(result.best_eval_return)),
        ("last eval return", fmt(result.last_eval_return)),
        ("eval curve", curve(result.evaluations)),
        ("time", f"{result.elapsed_s:.0f} s"),
        ("steps/s", f"{result.steps_per_s:.0f}"),
        ("run folder", str(result.run_dir)),
        ("evaluate", f"aced eval {shlex.quote(str(result.run_dir / best))}"),
    ):
        table.add_row(name, value)
    return table
