"""The training loop: env steps, warm-up, updates, evaluation, progress and the run folder."""

from __future__ import annotations

import csv
import json
import math
import re
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import checkpoint, kernels
from .agent import Agent
from .buffer import ReplayBuffer
from .config import TrainConfig, validate
from .envs import ActionScaler, make_env, space_signature
from .runtime import flush_denormals, keep_freed_memory, set_blas_threads

PROGRESS_FIELDS = ("step", "time", "eval_return_mean", "eval_return_std", "train_return", "alpha",
                   "regularizer", "q_loss", "actor_loss", "steps_per_s", "action_grad_ratio",
                   "param_grad_ratio")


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
    learning_steps_per_s: float | None = None  # the rate after the warm-up, updates included
    agent: Agent | None = field(default=None, repr=False)  # the trained agent, to keep using from Python
    buffer: ReplayBuffer | None = field(default=None, repr=False)


def default_run_dir(config: TrainConfig) -> Path:
    env = re.sub(r"[^A-Za-z0-9_.-]+", "_", config.env)
    phi = config.phi if config.reg in ("ged", "internal") else "-"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{env}-{config.policy}-{config.reg}-{phi}-s{config.seed}-{stamp}"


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


def prepare_run_dir(run_dir: Path, force: bool = False) -> Path:
    """Empty the run folder of an earlier run (refused unless ``force``). Called under
    ``run_folder_lock``, which has already made the folder and written to it."""
    if (run_dir / "config.json").exists() and not force:
        raise RunError(f"--out {run_dir} already holds a run; resume it with --resume {run_dir}, "
                       "choose another folder, or pass --force to overwrite it")
    for stale in ("checkpoint.npz", "best.npz", "buffer.npz", "progress.csv"):
        (run_dir / stale).unlink(missing_ok=True)
    return run_dir


def run_folder_lock(run_dir: Path):
    """Hold RUN/.lock while a run trains into it: a second ``aced train`` (or a sweep) on the same
    folder is refused instead of interleaving its checkpoints with this one's."""
    from .runs import folder_lock

    return folder_lock(run_dir, f"another process is training into {run_dir}; wait for it or stop it", RunError,
                       kind="run folder")


def check_memory(rows: int, obs_dim: int, act_dim: int, force: bool) -> None:
    """Refuse a replay buffer that would fill more than half of the available memory."""
    need = ReplayBuffer.nbytes_for(rows, obs_dim, act_dim)
    available = available_memory()
    if available is not None and need > available / 2 and not force:
        raise RunError(f"the replay buffer needs {need / 2**30:.2f} GiB ({rows:,} float32 transitions), more than "
                       f"half of the {available / 2**30:.2f} GiB available; lower --buffer-size or pass --force")


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (None where there is no such file)."""
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


class TrainingInterrupted(Exception):
    """SIGINT or SIGTERM: the run saved itself; ``exit_code`` is 130 or 143."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(message)
        self.exit_code = exit_code


class TrainingDiverged(Exception):
    """A non-finite loss, parameter or action; the last good checkpoint is kept."""


def _finite_or_name(agent: Agent) -> str | None:
    """The name of the first parameter array holding a non-finite value, or None."""
    for name, arr in agent.parameters().items():  # live arrays: no copy just to look
        if not np.all(np.isfinite(arr)):
            return name
    return None


class _Signals:
    """SIGINT/SIGTERM set a flag that the loop checks once a step (the step in flight completes)."""

    def __init__(self):
        self.received: int | None = None
        self.previous = {}

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        self.received = signum

    def __exit__(self, *exc):
        import signal

        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False


# ---------------------------------------------------------------------------
# The loop


class Trainer:
    """One run: the envs, the agent, the buffer, the Generator, the counters, the run folder.

    Everything that decides what happens next is saved by ``save`` and restored by
    ``Trainer.resume``, so a resumed run continues as the uninterrupted one would.
    An episode is reset lazily at the start of the step after it ended: a checkpoint
    taken on an episode boundary then holds the env's RNG before that reset. A checkpoint
    taken mid-episode cannot hold the simulator's state: the resumed run starts a fresh
    episode (the interrupted one's transitions stay in the buffer, its return is not counted).
    """

    def __init__(self, config: TrainConfig, run_dir: Path, console, quiet: bool = False, force: bool = False):
        validate(config)
        self.config, self.run_dir, self.console, self.quiet = config, Path(run_dir), console, quiet
        if config.threads:
            set_blas_threads(config.threads)
        keep_freed_memory()  # reuse the update's freed arrays instead of page-faulting them in again
        self.env = make_env(config.env)
        self.eval_env = make_env(config.env) if config.eval_every else None
        self.spaces = space_signature(self.env)
        obs_dim, act_dim = self.spaces["obs_dim"], self.spaces["act_dim"]
        self.scaler = ActionScaler(self.env.action_space.low, self.env.action_space.high)
        # np.zeros is lazily backed by the OS: only the rows a run fills take memory
        check_memory(min(config.buffer_size, config.steps), obs_dim, act_dim, force)
        self.rng = np.random.default_rng(config.seed)
        self.agent = Agent(config, obs_dim, act_dim, self.rng)
        try:
            self.buffer = ReplayBuffer(config.buffer_size, obs_dim, act_dim)
        except MemoryError:
            raise RunError(f"cannot allocate a replay buffer of {config.buffer_size:,} transitions; "
                           "lower --buffer-size") from None
        self.step = 0
        self.episodes = 0
        self.obs = None  # None: the next step starts an episode with env.reset()
        self.ep_return = 0.0
        self.last_train_return = None
        self.best_eval = self.last_eval = None
        self.evaluations: list[dict] = []
        self.metrics: dict[str, float] = {}
        self.elapsed_before = 0.0  # seconds spent in earlier sessions of a resumed run
        self.saved_step = None  # the step of the last checkpoint.npz written
        self.resumed_mid_episode = False  # set by resume(): the episode in flight was lost
        # the first reset of each env is seeded from the run's Generator; later ones continue the env's own RNG
        self.env.reset(seed=int(self.rng.integers(2**31)))
        if self.eval_env is not None:
            self.eval_env.reset(seed=int(self.rng.integers(2**31)))

    # -- the run folder -------------------------------------------------------

    def write_config(self) -> None:
        (self.run_dir / "config.json").write_text(json.dumps(
            {"config": self.config.to_dict(), "spaces": self.spaces, "alpha_target": self.agent.target,
             "versions": checkpoint.library_versions()}, indent=2))

    def _meta(self, **extra) -> dict:
        state = {"step": self.step, "episodes": self.episodes, "in_episode": self.obs is not None,
                 "last_train_return": self.last_train_return, "best_eval": self.best_eval,
                 "last_eval": self.last_eval, "n_evaluations": len(self.evaluations),
                 "rng": self.rng.bit_generator.state, "env_rng": _env_rng_state(self.env),
                 "eval_env_rng": _env_rng_state(self.eval_env) if self.eval_env is not None else None,
                 "elapsed_s": self.elapsed_before + self._session_elapsed(), "run_dir": str(self.run_dir),
                 "saved_at": time.strftime("%Y-%m-%dT%H:%M:%S")}
        return checkpoint.checkpoint_meta(self.config, self.spaces, self.step, trainer=state, **extra)

    def save(self) -> None:
        """buffer.npz then checkpoint.npz (the commit point); once per step at most."""
        if self.saved_step == self.step:  # e.g. the final save right after an evaluation's
            return
        bad = _finite_or_name(self.agent)
        if bad is not None:  # never overwrite a good checkpoint with a broken one
            raise TrainingDiverged(f"training diverged by step {self.step}: '{bad}' holds a non-finite value")
        checkpoint.save_npz(self.run_dir / "buffer.npz", self.buffer.state_dict(),
                            {"format": "aced-buffer", "format_version": checkpoint.FORMAT_VERSION, "step": self.step})
        checkpoint.save_npz(self.run_dir / "checkpoint.npz", self.agent.state_dict(), self._meta())
        self.saved_step = self.step

    def save_best(self) -> None:
        checkpoint.save_npz(self.run_dir / "best.npz", self.agent.state_dict(),
                            self._meta(eval_return_mean=self.best_eval))

    @classmethod
    def resume(cls, run_dir: str | Path, console, steps: int | None = None, quiet: bool = False,
               threads: int | None = None) -> "Trainer":
        """A trainer restored from ``run_dir/checkpoint.npz`` and ``buffer.npz``; ``steps`` moves the total."""
        from dataclasses import replace as dc_replace

        run_dir = Path(run_dir)
        if not run_dir.is_dir():
            raise RunError(f"--resume {run_dir}: no such run folder")
        if not (run_dir / "checkpoint.npz").exists():
            raise RunError(f"--resume {run_dir}: the folder holds no checkpoint.npz to resume from")
        arrays, meta = checkpoint.load_npz(run_dir / "checkpoint.npz")
        state = meta.get("trainer")
        if state is None:
            raise RunError(f"--resume {run_dir}: its checkpoint.npz holds no trainer state")
        config = TrainConfig.from_dict(meta["config"])
        if steps is not None:
            config = dc_replace(config, steps=steps)
        if threads:
            config = dc_replace(config, threads=threads)
        if config.steps < state["step"]:
            raise RunError(f"--steps {config.steps} is below the {state['step']} steps the run has already done")
        trainer = cls(config, run_dir, console, quiet, force=True)
        if trainer.spaces != meta["spaces"]:
            raise RunError(f"--resume {run_dir}: environment '{config.env}' now has spaces {trainer.spaces}, "
                           f"the checkpoint has {meta['spaces']}")
        try:
            trainer.agent.load_state_dict(arrays)
            buf_arrays, buf_meta = checkpoint.load_npz(run_dir / "buffer.npz", kind="aced-buffer")
            if buf_meta["step"] != state["step"]:
                raise ValueError(f"buffer.npz is from step {buf_meta['step']}, checkpoint.npz from step {state['step']}")
            trainer.buffer.load_state_dict(buf_arrays)
        except (ValueError, KeyError) as exc:
            raise RunError(f"--resume {run_dir}: {exc}") from None
        trainer.step, trainer.episodes = state["step"], state["episodes"]
        trainer.last_train_return, trainer.best_eval = state["last_train_return"], state["best_eval"]
        trainer.last_eval, trainer.elapsed_before = state["last_eval"], state["elapsed_s"]
        trainer.rng.bit_generator.state = state["rng"]
        _set_env_rng_state(trainer.env, state["env_rng"])
        if trainer.eval_env is not None and state.get("eval_env_rng") is not None:
            _set_env_rng_state(trainer.eval_env, state["eval_env_rng"])
        trainer.evaluations = _read_progress(run_dir / "progress.csv")[: state["n_evaluations"]]
        trainer.resumed_mid_episode = bool(state["in_episode"])
        return trainer

    # -- the loop -------------------------------------------------------------

    def _session_elapsed(self) -> float:
        return time.perf_counter() - self.t_start if hasattr(self, "t_start") else 0.0

    def run(self, callback=None) -> TrainResult:
        cfg, agent, env = self.config, self.agent, self.env
        resumed = self.step > 0
        if not self.quiet:
            extra = {"obs/act dims": f"{self.spaces['obs_dim']}/{self.spaces['act_dim']}",
                     "alpha target": _fmt_target(agent.target), "kernels": kernels.backend(),
                     "run folder": str(self.run_dir)}
            if resumed:
                extra["resumed at step"] = f"{self.step:,}" + (" (mid-episode: a fresh episode starts)"
                                                              if self.resumed_mid_episode else "")
            self.console.print(settings_table(cfg, extra))
        if not resumed:
            self.write_config()
        # the header and the rows the checkpoint knows of (on a resume, an eval logged after the
        # checkpoint is dropped: the resumed run does it again)
        _write_progress(self.run_dir / "progress.csv", self.evaluations)
        progress_file = open(self.run_dir / "progress.csv", "a", newline="")
        progress_csv = csv.DictWriter(progress_file, fieldnames=PROGRESS_FIELDS)
        reporter = Reporter(self.console, cfg.steps, self.quiet)
        t_learning = learning_start_step = None
        self.t_start = time.perf_counter()
        start_step = self.step
        stop_reason = None
        try:
            # flush_denormals: without it, subnormal Adam moments slow the loop by a sixth after ~1k updates
            with _Signals() as signals, flush_denormals():
                while self.step < cfg.steps:
                    self.step += 1
                    step = self.step
                    if self.obs is None:
                        self.obs, _ = env.reset()
                        self.ep_return = 0.0
                    # act: uniform random in [-1, 1]^n during the warm-up, then the stochastic policy
                    if step <= cfg.learning_starts:
                        action = self.rng.uniform(-1.0, 1.0, self.spaces["act_dim"])
                    else:
                        action = agent.act(self.obs, self.rng)
                        if not np.all(np.isfinite(action)):
                            raise TrainingDiverged(f"training diverged at step {step}: the policy's action is not finite")
                    next_obs, reward, terminated, truncated, _ = env.step(self.scaler.to_env(action))
                    # next_obs is the true last observation even at a truncation: the target bootstraps from it
                    self.buffer.add(self.obs, action, reward, next_obs, terminated)
                    self.ep_return += float(reward)
                    self.obs = next_obs
                    if terminated or truncated:
                        self.episodes += 1
                        self.last_train_return = self.ep_return
                        self.obs = None

                    if step == cfg.learning_starts + 1 or (step == start_step + 1 and step > cfg.learning_starts):
                        t_learning, learning_start_step = time.perf_counter(), step - 1
                    if step > cfg.learning_starts:
                        # the diagnostics only where a progress row will record them
                        at_eval = bool(cfg.eval_every) and step % cfg.eval_every == 0
                        self.metrics = agent.update(self.buffer.sample(cfg.batch_size, self.rng), self.rng,
                                                    diagnostics=at_eval)
                        for name in ("q_loss", "actor_loss", "alpha"):
                            if not math.isfinite(self.metrics[name]):
                                raise TrainingDiverged(f"training diverged at step {step}: "
                                                       f"the {name.replace('_', ' ')} is {self.metrics[name]}")

                    rate = (step - start_step) / max(self._session_elapsed(), 1e-9)
                    if cfg.eval_every and step % cfg.eval_every == 0:
                        row = self._evaluate(rate)
                        progress_csv.writerow(row)
                        progress_file.flush()
                        reporter.line(f"eval at step {step}: return {row['eval_return_mean']:.1f} ± "
                                      f"{row['eval_return_std']:.1f} (best {self.best_eval:.1f})")
                        if callback is not None and callback(row) is False:
                            reporter.line(f"stopped by the callback at step {step}")
                            stop_reason = "callback"
                            break
                        self.save()
                    elif cfg.checkpoint_every and step % cfg.checkpoint_every == 0:
                        self.save()
                    if step % 100 == 0 or step == cfg.steps:
                        reporter.update(step, rate, self.last_train_return, self.last_eval,
                                        agent.alpha if self.metrics else None, self.metrics.get("regularizer"))
                    if signals.received is not None:
                        import signal

                        self.save()
                        name = "SIGINT" if signals.received == signal.SIGINT else "SIGTERM"
                        code = 130 if signals.received == signal.SIGINT else 143
                        raise TrainingInterrupted(
                            f"{name} at step {step}: saved {self.run_dir / 'checkpoint.npz'}; resume with: "
                            f"aced train --resume {self.run_dir}", code)
        except TrainingDiverged as exc:
            last = self.run_dir / "checkpoint.npz"
            kept = f"; the last good checkpoint is {last}" if last.exists() else "; no checkpoint had been saved yet"
            raise TrainingDiverged(f"{exc}{kept}") from None
        finally:
            reporter.close()
            progress_file.close()
        learning_rate = None
        if t_learning is not None:
            learning_rate = (self.step - learning_start_step) / max(time.perf_counter() - t_learning, 1e-9)
        self.save()
        elapsed = self._session_elapsed()
        result = TrainResult(self.run_dir, self.step, self.episodes, self.best_eval, self.last_eval,
                             self.elapsed_before + elapsed, (self.step - start_step) / max(elapsed, 1e-9),
                             self.evaluations, learning_rate, agent, self.buffer)
        if not self.quiet:
            self.console.print(summary_table(result))
        return result

    def _evaluate(self, rate: float) -> dict:
        returns = evaluate(lambda o: self.agent.act(o, deterministic=True), self.eval_env, self.scaler,
                           self.config.eval_episodes)
        self.last_eval = float(returns.mean())
        m = self.metrics
        row = {"step": self.step, "time": round(self.elapsed_before + self._session_elapsed(), 2),
               "eval_return_mean": self.last_eval, "eval_return_std": float(returns.std()),
               "train_return": self.last_train_return, "alpha": self.agent.alpha if m else None,
               "regularizer": m.get("regularizer"), "q_loss": m.get("q_loss"), "actor_loss": m.get("actor_loss"),
               "steps_per_s": round(rate, 1), "action_grad_ratio": m.get("action_grad_ratio"),
               "param_grad_ratio": m.get("param_grad_ratio")}
        self.evaluations.append(row)
        if self.best_eval is None or self.last_eval > self.best_eval:
            self.best_eval = self.last_eval
            self.save_best()
        return row


def _env_rng_state(env) -> dict:
    return env.unwrapped.np_random.bit_generator.state


def _set_env_rng_state(env, state: dict) -> None:
    env.unwrapped.np_random.bit_generator.state = state


def _read_progress(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _write_progress(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=PROGRESS_FIELDS)
        writer.writeheader()
        writer.writerows(rows)


def train(config: TrainConfig | None = None, *, out: str | Path | None = None, force: bool = False,
          console=None, quiet: bool = False, callback=None, **overrides) -> TrainResult:
    """Train ACED (or SAC with ``reg="entropy", policy="sg"``) and write a run folder.

    ``config`` defaults to the paper's settings; keyword ``overrides`` replace fields,
    e.g. ``train(env="Pendulum-v1", steps=12_000, learning_starts=1_000)``.
    ``callback(row)`` is called after every evaluation with its progress.csv row;
    returning False stops the run there (as SB3's StopTrainingOnRewardThreshold does).
    """
    from rich.console import Console

    config = replace(config or TrainConfig(), **overrides)
    run_dir = Path(out) if out is not None else default_run_dir(config)
    # the trainer checks the settings and makes the envs before the run folder is touched
    trainer = Trainer(config, run_dir, console or Console(), quiet, force)
    with run_folder_lock(run_dir):
        prepare_run_dir(run_dir, force)
        return trainer.run(callback)


def resume(run_dir: str | Path, *, steps: int | None = None, console=None, quiet: bool = False,
           threads: int | None = None, callback=None) -> TrainResult:
    """Continue the run in ``run_dir`` from its checkpoint, up to ``steps`` in total."""
    from rich.console import Console

    if not Path(run_dir).is_dir():
        raise RunError(f"--resume {run_dir}: no such run folder")
    with run_folder_lock(run_dir):
        trainer = Trainer.resume(run_dir, console or Console(), steps=steps, quiet=quiet, threads=threads)
        return trainer.run(callback)


def _fmt_target(target: float | None) -> str:
    return "-" if target is None else f"{target:.4g}"


def _curve(rows: list[dict]) -> str:
    from .plot import sparkline

    values = [float(r["eval_return_mean"]) for r in rows if r.get("eval_return_mean") not in (None, "")]
    return f"{sparkline(values)}  ({min(values):.0f} to {max(values):.0f})" if values else "-"


def summary_table(result: TrainResult):
    from rich.table import Table

    table = Table(title="aced train: done", show_header=False)
    best = "best.npz" if result.best_eval_return is not None else "checkpoint.npz"
    fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    for name, value in (("steps", f"{result.steps:,}"), ("episodes", str(result.episodes)),
                        ("best eval return", fmt(result.best_eval_return)),
                        ("last eval return", fmt(result.last_eval_return)),
                        ("eval curve", _curve(result.evaluations)),
                        ("time", f"{result.elapsed_s:.0f} s"), ("steps/s", f"{result.steps_per_s:.0f}"),
                        ("run folder", str(result.run_dir)),
                        ("evaluate", f"aced eval {result.run_dir / best}")):
        table.add_row(name, value)
    return table

