"""The training loop: env steps, warm-up, updates, evaluation, progress and the run folder."""

from __future__ import annotations

import csv
import json
import math
import re
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import checkpoint
from .agent import Agent
from .buffer import ReplayBuffer
from .config import TrainConfig
from .envs import ActionScaler, make_env, space_signature

PROGRESS_FIELDS = ("step", "time", "eval_return_mean", "eval_return_std", "train_return", "alpha",
                   "regularizer", "q_loss", "actor_loss", "steps_per_s")


class RunError(ValueError):
    """A run that cannot start, with one sentence saying why."""


@dataclass
class TrainResult:
    run_dir: Path
    steps: int
    episodes: int
    best_eval_return: float | None
    last_eval_return: float | None
    elapsed_s: float
    steps_per_s: float
    evaluations: list[dict] = field(default_factory=list)


def default_run_dir(config: TrainConfig) -> Path:
    env = re.sub(r"[^A-Za-z0-9_.-]+", "_", config.env)
    phi = config.phi if config.reg in ("ged", "internal") else "-"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{env}-{config.policy}-{config.reg}-{phi}-s{config.seed}-{stamp}"


def validate(config: TrainConfig) -> None:
    """Refuse settings that cannot make a run, with one sentence each."""
    from . import ged
    from .actors import POLICIES
    from .config import REGULARIZERS

    if config.policy not in POLICIES:
        raise RunError(f"unknown policy '{config.policy}': choose one of {', '.join(POLICIES)}")
    if config.reg not in REGULARIZERS:
        raise RunError(f"unknown regularizer '{config.reg}': choose one of {', '.join(REGULARIZERS)}")
    if config.reg == "entropy" and config.policy != "sg":
        raise RunError("the entropy regularizer (SAC) needs a density: use it with --policy sg")
    if config.reg in ("ged", "internal"):
        try:
            ged.get_phi(config.phi)
        except ValueError as exc:
            raise RunError(str(exc)) from None
    if config.n < 2 and config.reg in ("ged", "internal", "gmd"):
        raise RunError(f"--n must be at least 2 (the regularizer needs a pair of samples per state), got {config.n}")
    if config.n < 1:
        raise RunError(f"--n must be at least 1, got {config.n}")
    if config.alpha != "auto":
        try:
            value = float(config.alpha)
        except ValueError:
            raise RunError(f"--alpha must be 'auto' or a number >= 0, got '{config.alpha}'") from None
        if not (value >= 0 and math.isfinite(value)):
            raise RunError(f"--alpha must be 'auto' or a number >= 0, got {config.alpha}")
    positive = {"steps": config.steps, "batch_size": config.batch_size, "buffer_size": config.buffer_size,
                "eval_episodes": config.eval_episodes}
    for name, value in positive.items():
        if value < 1:
            raise RunError(f"--{name.replace('_', '-')} must be at least 1, got {value}")
    if not config.hidden or any(h < 1 for h in config.hidden):
        raise RunError(f"--hidden must list positive layer widths, got {config.hidden}")
    if config.learning_starts < 0 or config.learning_starts > config.steps:
        raise RunError(f"--learning-starts ({config.learning_starts}) must be between 0 and --steps ({config.steps})")
    if config.eval_every < 0:
        raise RunError(f"--eval-every must be >= 0 (0 turns evaluation off), got {config.eval_every}")
    for name in ("lr", "target_std"):
        if not getattr(config, name) > 0:
            raise RunError(f"--{name.replace('_', '-')} must be > 0, got {getattr(config, name)}")
    if not 0 <= config.gamma < 1:
        raise RunError(f"--gamma must be in [0, 1), got {config.gamma}")
    if not 0 < config.tau <= 1:
        raise RunError(f"--tau must be in (0, 1], got {config.tau}")


# ---------------------------------------------------------------------------
# Evaluation


def evaluate(act, env, scaler: ActionScaler, episodes: int, seed: int | None = None) -> np.ndarray:
    """Returns of ``episodes`` full episodes with ``act(obs) -> action in [-1, 1]``.

    ``seed`` seeds the env's first reset; later resets continue its own RNG.
    """
    returns = np.zeros(episodes)
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed if ep == 0 else None)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(scaler.to_env(act(obs)))
            returns[ep] += float(reward)
            done = terminated or truncated
    return returns


# ---------------------------------------------------------------------------
# Progress on the terminal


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
                TextColumn("[bold]{task.completed:>8,}/{task.total:,}"), BarColumn(),
                TextColumn("{task.fields[rate]:>6.0f} steps/s"), TimeRemainingColumn(),
                TextColumn("ep {task.fields[ep]}  eval {task.fields[ev]}  alpha {task.fields[alpha]}  F {task.fields[f]}"),
                console=console, transient=False)
            self.task = self.progress.add_task("train", total=total, rate=0.0, ep="-", ev="-", alpha="-", f="-")
            self.progress.start()

    def update(self, step: int, rate: float, train_return, eval_return, alpha, reg) -> None:
        if self.quiet:
            return
        fmt = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
        fields = dict(rate=rate, ep=fmt(train_return, ".1f"), ev=fmt(eval_return, ".1f"),
                      alpha=fmt(alpha, ".3g"), f=fmt(reg, ".3g"))
        if self.live:
            self.progress.update(self.task, completed=step, **fields)
        elif time.perf_counter() - self.last_plain >= self.plain_every_s or step == self.total:
            self.last_plain = time.perf_counter()
            self.console.print(f"step {step:>8}/{self.total}  {rate:6.0f} steps/s  episode return {fields['ep']}  "
                               f"eval {fields['ev']}  alpha {fields['alpha']}  F {fields['f']}", highlight=False, soft_wrap=True)

    def line(self, text: str) -> None:
        if not self.quiet:
            (self.progress.console if self.live else self.console).print(text, highlight=False, soft_wrap=True)

    def close(self) -> None:
        if self.live:
            self.progress.stop()


def settings_table(config: TrainConfig, extra: dict | None = None):
    from rich.table import Table

    from .config import help_of

    table = Table(title="aced train: settings", show_header=True, header_style="bold")
    table.add_column("setting")
    table.add_column("value")
    table.add_column("meaning", style="dim")
    for name, value in config.to_dict().items():
        shown = ",".join(map(str, value)) if isinstance(value, list) else str(value)
        table.add_row(name.replace("_", "-"), shown, help_of(name))
    for name, value in (extra or {}).items():
        table.add_row(name, str(value), "")
    return table


# ---------------------------------------------------------------------------
# The run folder


def prepare_run_dir(out: str | Path | None, config: TrainConfig, force: bool = False) -> Path:
    run_dir = Path(out) if out is not None else default_run_dir(config)
    if run_dir.exists() and not run_dir.is_dir():
        raise RunError(f"--out {run_dir} is a file, not a folder")
    if (run_dir / "config.json").exists() and not force:
        raise RunError(f"--out {run_dir} already holds a run; choose another folder or pass --force to overwrite it")
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        probe = run_dir / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise RunError(f"cannot write to the run folder {run_dir}: {exc.strerror or exc}") from None
    return run_dir


# ---------------------------------------------------------------------------
# The loop


def train(config: TrainConfig | None = None, *, out: str | Path | None = None, force: bool = False,
          console=None, quiet: bool = False, **overrides) -> TrainResult:
    """Train ACED (or SAC with ``reg="entropy", policy="sg"``) and write a run folder.

    ``config`` defaults to the paper's settings; keyword ``overrides`` replace fields,
    e.g. ``train(env="Pendulum-v1", steps=12_000, learning_starts=1_000)``.
    """
    from rich.console import Console

    config = replace(config or TrainConfig(), **overrides)
    validate(config)
    console = console or Console()
    if config.threads:
        from .threads import set_blas_threads

        set_blas_threads(config.threads)

    rng = np.random.default_rng(config.seed)
    env, eval_env = make_env(config.env), (make_env(config.env) if config.eval_every else None)
    spaces = space_signature(env)
    obs_dim, act_dim = spaces["obs_dim"], spaces["act_dim"]
    scaler = ActionScaler(env.action_space.low, env.action_space.high)
    run_dir = prepare_run_dir(out, config, force)

    agent = Agent(config, obs_dim, act_dim, rng)
    capacity = min(config.buffer_size, config.steps)  # a run never holds more than its steps
    buffer = ReplayBuffer(capacity, obs_dim, act_dim)

    extra = {"obs/act dims": f"{obs_dim}/{act_dim}", "alpha target": _fmt_target(agent.target),
             "run folder": str(run_dir)}
    if not quiet:
        console.print(settings_table(config, extra))
    (run_dir / "config.json").write_text(json.dumps(
        {"config": config.to_dict(), "spaces": spaces, "alpha_target": agent.target,
         "versions": checkpoint.library_versions()}, indent=2))
    progress_file = open(run_dir / "progress.csv", "w", newline="")
    progress_csv = csv.DictWriter(progress_file, fieldnames=PROGRESS_FIELDS)
    progress_csv.writeheader()

    def save(name: str, step: int, **extra_meta) -> None:
        meta = checkpoint.checkpoint_meta(config, spaces, step, episodes=episodes, **extra_meta)
        checkpoint.save_npz(run_dir / name, agent.state_dict(), meta)

    reporter = Reporter(console, config.steps, quiet)
    obs, _ = env.reset(seed=int(rng.integers(2**31)))
    eval_seed = int(rng.integers(2**31))
    episodes, ep_return, last_train_return = 0, 0.0, None
    metrics: dict[str, float] = {}
    best_eval, last_eval, evaluations = None, None, []
    t_start = time.perf_counter()
    try:
        for step in range(1, config.steps + 1):
            # act: uniform random in [-1, 1]^n during the warm-up, then the stochastic policy
            if step <= config.learning_starts:
                action = rng.uniform(-1.0, 1.0, act_dim)
            else:
                action = agent.act(obs, rng)
            next_obs, reward, terminated, truncated, _ = env.step(scaler.to_env(action))
            # next_obs is the true last observation even at truncation: the bootstrap target uses it
            buffer.add(obs, action, reward, next_obs, terminated)
            ep_return += float(reward)
            obs = next_obs
            if terminated or truncated:
                episodes += 1
                last_train_return, ep_return = ep_return, 0.0
                obs, _ = env.reset()

            if step > config.learning_starts:
                metrics = agent.update(buffer.sample(config.batch_size, rng), rng)

            elapsed = time.perf_counter() - t_start
            if config.eval_every and step % config.eval_every == 0:
                returns = evaluate(lambda o: agent.act(o, deterministic=True), eval_env, scaler,
                                   config.eval_episodes, seed=eval_seed if not evaluations else None)
                last_eval = float(returns.mean())
                row = {"step": step, "time": round(elapsed, 2), "eval_return_mean": last_eval,
                       "eval_return_std": float(returns.std()), "train_return": last_train_return,
                       "alpha": agent.alpha, "regularizer": metrics.get("regularizer"),
                       "q_loss": metrics.get("q_loss"), "actor_loss": metrics.get("actor_loss"),
                       "steps_per_s": round(step / elapsed, 1)}
                evaluations.append(row)
                progress_csv.writerow(row)
                progress_file.flush()
                if best_eval is None or last_eval > best_eval:
                    best_eval = last_eval
                    save("best.npz", step, eval_return_mean=last_eval)
                save("checkpoint.npz", step)
                reporter.line(f"eval at step {step}: return {last_eval:.1f} ± {returns.std():.1f} "
                              f"(best {best_eval:.1f})")
            if step % 100 == 0 or step == config.steps:
                reporter.update(step, step / elapsed, last_train_return, last_eval,
                                agent.alpha if metrics else None, metrics.get("regularizer"))
    finally:
        reporter.close()
        progress_file.close()
    save("checkpoint.npz", config.steps)
    elapsed = time.perf_counter() - t_start
    result = TrainResult(run_dir, config.steps, episodes, best_eval, last_eval, elapsed,
                         config.steps / elapsed, evaluations)
    if not quiet:
        console.print(summary_table(result))
    return result


def _fmt_target(target: float | None) -> str:
    return "-" if target is None else f"{target:.4g}"


def summary_table(result: TrainResult):
    from rich.table import Table

    table = Table(title="aced train: done", show_header=False)
    fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    for name, value in (("steps", f"{result.steps:,}"), ("episodes", str(result.episodes)),
                        ("best eval return", fmt(result.best_eval_return)),
                        ("last eval return", fmt(result.last_eval_return)),
                        ("time", f"{result.elapsed_s:.0f} s"), ("steps/s", f"{result.steps_per_s:.0f}"),
                        ("run folder", str(result.run_dir)),
                        ("evaluate", f"aced eval {result.run_dir / 'best.npz'}")):
        table.add_row(name, value)
    return table


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use the aced command: aced train --help")
