"""What a training run prints: the settings table first, a progress bar or plain lines while it
trains, and the summary table with the evaluation curve at the end."""

from __future__ import annotations

import time

from .config import TrainConfig, flag_of


class Reporter:
    """A rich progress bar on a terminal; plain periodic lines otherwise (logs, CI, pipes)."""

    def __init__(self, console, total: int, quiet: bool = False, plain_every_s: float = 10.0):
        self.console, self.total, self.quiet = console, total, quiet
        self.live = console.is_terminal and not quiet
        self.plain_every_s = plain_every_s
        self.last_plain = time.perf_counter()
        self.progress = None
        if self.live:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.progress = Progress(
                TextColumn("[bold]{task.completed:>8,}/{task.total:,}"),
                BarColumn(),
                TextColumn("{task.fields[rate]:>6.0f} steps/s"),
                TimeRemainingColumn(),
                TextColumn(
                    "ep {task.fields[ep]}  eval {task.fields[ev]}  alpha {task.fields[alpha]}  F {task.fields[f]}"
                ),
                console=console,
                transient=False,
            )
            self.task = self.progress.add_task("train", total=total, rate=0.0, ep="-", ev="-", alpha="-", f="-")
            self.progress.start()

    def update(self, step: int, rate: float, train_return, eval_return, alpha, reg) -> None:
        if self.quiet:
            return
        fmt = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
        fields = dict(
            rate=rate,
            ep=fmt(train_return, ".1f"),
            ev=fmt(eval_return, ".1f"),
            alpha=fmt(alpha, ".3g"),
            f=fmt(reg, ".3g"),
        )
        if self.live:
            self.progress.update(self.task, completed=step, **fields)
        elif time.perf_counter() - self.last_plain >= self.plain_every_s or step == self.total:
            self.last_plain = time.perf_counter()
            self.console.print(
                f"step {step:>8}/{self.total}  {rate:6.0f} steps/s  episode return {fields['ep']}  "
                f"eval {fields['ev']}  alpha {fields['alpha']}  F {fields['f']}",
                highlight=False,
                soft_wrap=True,
            )

    def evaluation(self, row: dict, best: float) -> None:
        self.line(
            f"eval at step {row['step']}: return {row['eval_return_mean']:.1f} ± "
            f"{row['eval_return_std']:.1f} (best {best:.1f})"
        )

    def line(self, text: str) -> None:
        if not self.quiet:
            (self.progress.console if self.live else self.console).print(text, highlight=False, soft_wrap=True)

    def close(self) -> None:
        if self.live:
            self.progress.stop()

    def __enter__(self) -> Reporter:
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


def settings_table(config: TrainConfig, extra: dict | None = None):
    """Every setting with its value and meaning, then the ``extra`` rows (dims, alpha target, ...)."""
    from rich.table import Table

    from .config import help_of

    table = Table(title="aced train: settings", show_header=True, header_style="bold")
    table.add_column("setting")
    table.add_column("value")
    table.add_column("meaning", style="dim")
    for name, value in config.to_dict().items():
        shown = ",".join(map(str, value)) if isinstance(value, list) else str(value)
        table.add_row(flag_of(name)[2:], shown, help_of(name))
    for name, value in (extra or {}).items():
        table.add_row(name, str(value), "")
    return table


def fmt_target(target: float | None) -> str:
    return "-" if target is None else f"{target:.4g}"


def curve(rows: list[dict]) -> str:
    """The evaluation returns of progress rows as a sparkline with their range."""
    from .plot import sparkline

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
        ("evaluate", f"aced eval {result.run_dir / best}"),
    ):
        table.add_row(name, value)
    return table
