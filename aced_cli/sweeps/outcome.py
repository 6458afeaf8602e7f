"""What a sweep comes to: its runs' counts and steps as it goes (``Totals``, which ``status`` shows)
and its result at the end (``SweepResult``, its exit code)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..training.signals import EXIT_CODES
from .plan import RunSpec


@dataclass
class SweepResult:
    specs: list[RunSpec]
    interrupted: int | None = None  # the signal that stopped the sweep

    @property
    def all_finished(self) -> bool:
        return all(s.status in ("skipped", "finished") for s in self.specs)

    @property
    def exit_code(self) -> int:
        if self.interrupted is not None:
            return EXIT_CODES[self.interrupted]
        return 0 if self.all_finished else 1


@dataclass
class Totals:
    done: int = 0
    running: int = 0
    failed: int = 0
    queued: int = 0
    steps_done: int = 0
    steps_total: int = 0
    rate: float = 0.0  # env steps/s of the whole sweep since it (re)started
    eta_s: float | None = None
    rows: list = field(default_factory=list)  # (name, step, total) of each running run
