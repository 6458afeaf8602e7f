"""The runs of a sweep, planned before any starts: the grid env x variant x seed, each run's folder
``OUT/<env>/<variant>/s<seed>/`` and settings, and what its folder already holds (``inspect``):
nothing, a run to resume, a finished run, or one the sweep must leave alone."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..runs.folders import algorithmic_settings, checkpoint_step, read_config
from ..runs.grid import SweepError
from ..runs.variants import Variant, format_value
from ..training.config import TrainConfig, flag_of
from ..training.folder import RunFolderError, read_progress


def safe_name(env_id: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", env_id)


@dataclass
class RunSpec:
    env: str
    variant: str
    seed: int
    config: TrainConfig
    path: Path
    # filled in as the sweep goes
    state: str = "new"  # new | partial | done | conflict (another run) | blocked (rows but no checkpoint)
    start_step: int = 0
    status: str = "queued"  # queued | skipped | running | finished | failed | interrupted
    message: str = ""
    started: float | None = None
    ended: float | None = None

    @property
    def name(self) -> str:
        return f"{self.env}/{self.variant}/s{self.seed}"

    @property
    def log(self) -> Path:
        return self.path.parents[2] / "logs" / f"{safe_name(self.env)}__{self.variant}__s{self.seed}.log"


MAX_SEEDS = 1000  # per sweep: the paper reports 5 seeds, and a larger count is a typo more likely than a plan


def parse_seeds(text: str) -> list[int]:
    """``3`` is seeds 0, 1, 2; ``0,4,7`` is those seeds; ``4,`` is seed 4 alone."""
    try:
        items = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise SweepError(f"--seeds takes a count (3: seeds 0, 1, 2) or a comma list (0,4,7), got '{text}'") from None
    if not items:
        raise SweepError("--seeds is empty")
    if "," not in text:
        if not 1 <= items[0] <= MAX_SEEDS:
            raise SweepError(f"--seeds {items[0]}: a count must be from 1 to {MAX_SEEDS:,}")
        return list(range(items[0]))
    if any(s < 0 for s in items) or len(set(items)) != len(items):
        raise SweepError(f"--seeds {text}: seeds must be distinct integers >= 0")
    if len(items) > MAX_SEEDS:
        raise SweepError(f"--seeds lists {len(items):,} seeds; a sweep takes at most {MAX_SEEDS:,}")
    return items


def plan(out: Path, envs: list[str], variants: list[Variant], seeds: list[int], common: dict) -> list[RunSpec]:
    """Every run of the grid with its settings, checked before anything starts."""
    from ..training.config import ConfigError, validate

    if not envs:
        raise SweepError("--envs is empty")
    folders: dict[str, str] = {}
    for env in envs:  # one folder per env: an env given twice would train each of its runs twice
        folder = safe_name(env)
        if folder in folders:
            first = folders[folder]
            which = f"{env} twice" if first == env else f"{first} and {env}, whose runs would share the folder {folder}"
            raise SweepError(f"--envs lists {which}; give each env once")
        folders[folder] = env
    specs = []
    for v in variants:
        clash = {k: (common[k], val) for k, val in v.overrides.items() if k in common and common[k] != val}
        if clash:
            k, (given, own) = next(iter(clash.items()))
            raise SweepError(
                f"{flag_of(k)} {format_value(given)} contradicts variant '{v.name}' "
                f"(which sets {format_value(own)}); write the variant inline instead"
            )
    # seed-major: a sweep stopped early holds every env and variant for its first seeds
    for seed in seeds:
        for env in envs:
            for v in variants:
                config = v.config(**common, env=env, seed=seed)
                try:
                    validate(config)
                except ConfigError as exc:
                    raise SweepError(f"variant '{v.name}': {exc}") from None
                specs.append(RunSpec(env, v.name, seed, config, out / safe_name(env) / v.name / f"s{seed}"))
    return specs


def inspect(spec: RunSpec) -> None:
    """Set ``spec.state``: new (nothing to keep), partial (resume it), done, conflict (another run) or blocked."""
    if not (spec.path / "config.json").exists():
        spec.state = "new"
        return
    try:
        theirs = read_config(spec.path)
    except RunFolderError as exc:
        spec.state, spec.message = "conflict", str(exc)
        return
    mine, other = algorithmic_settings(spec.config), algorithmic_settings(theirs)
    if (theirs.env, theirs.seed) != (spec.config.env, spec.config.seed) or mine != other:
        diff = [f"{k}={format_value(other[k])}" for k in mine if other.get(k) != mine[k]]
        spec.state = "conflict"
        spec.message = (
            f"{spec.path} holds a run with other settings ({', '.join(diff) or 'env or seed'}); "
            "move it away or sweep into another --out"
        )
        return
    step = checkpoint_step(spec.path)
    if step is None:
        _inspect_without_checkpoint(spec)
    elif step >= spec.config.steps:
        spec.state, spec.start_step = "done", step
    else:
        spec.state, spec.start_step = "partial", step


def _inspect_without_checkpoint(spec: RunSpec) -> None:
    """A run folder with no checkpoint: new if it has no evaluations to keep (it stopped before its
    first save); done if it holds every evaluation (committed results keep only config.json and
    progress.csv); else blocked, since starting it over would delete its rows."""
    try:
        rows, skipped = read_progress(spec.path / "progress.csv")
    except RunFolderError as exc:
        spec.state, spec.message = "blocked", f"{exc}; the sweep leaves {spec.path} as it is"
        return
    steps = [r["step"] for r in rows]
    if not steps and skipped:  # rows it cannot read are still rows: starting over would delete them
        spec.state, spec.message = "blocked", f"{skipped}; the sweep leaves {spec.path} as it is"
        return
    if not steps:
        spec.state = "new"
        return
    last, every = max(steps), spec.config.eval_every
    last_due = spec.config.steps - spec.config.steps % every if every else spec.config.steps
    if last >= last_due:
        spec.state, spec.start_step = "done", max(last, spec.config.steps)
        spec.message = f"already finished (its evaluations to step {last:,}; no checkpoint)"
        return
    spec.state, spec.start_step = "blocked", last
    spec.message = (
        f"{spec.path} holds evaluations to step {last:,} but no checkpoint.npz to resume from; "
        "the sweep leaves it as it is: move it away to start the run over"
    )
