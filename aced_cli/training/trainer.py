"""The training loop of one run (paper Algorithm 1, lines 3-13): collect, update, evaluate, save.

The algorithm is behind ``agent.base.Algorithm``: the loop asks it for actions and updates and
logs the columns it declares. The run folder (config.json, progress.csv, the lock) is ``folder``'s,
what a run prints is ``display``'s, a resume is ``resume``'s.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import fast
from ..agent import make_algorithm
from ..agent.base import Algorithm
from ..agent.buffer import ReplayBuffer
from ..files import sync_folder
from . import checkpoint, tensorboard
from .clock import Clock
from .config import TrainConfig, validate
from .display import Reporter, fmt_target, settings_table, summary_table
from .divergence import TrainingDiverged, check_action, check_metrics, check_parameters
from .envs import (
    ActionScaler,
    EnvFailure,
    env_rng_state,
    make_env,
    reset_env,
    set_env_rng_state,
    space_signature,
    step_env,
)
from .evaluation import evaluate
from .folder import (
    ProgressLog,
    RunError,
    default_run_dir,
    prepare_run_dir,
    progress_columns,
    resumable_writes,
    resume_command,
    run_folder_lock,
    update_config,
    write_config,
)
from .memory import check_memory
from .runtime import flush_denormals
from .signals import Signals, TrainingInterrupted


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
    algorithm: Algorithm | None = field(default=None, repr=False)  # the trained algorithm, to keep using from Python
    buffer: ReplayBuffer | None = field(default=None, repr=False)


# ---------------------------------------------------------------------------
# The loop


class Trainer:
    """One run: the envs, the agent, the buffer, the Generator, the counters, the run folder.

    Everything that decides what happens next is in three states: the agent's, the buffer's and
    the loop's own (``state_dict``). ``save`` writes them and ``resume.restore`` loads them back,
    so a resumed run continues as the uninterrupted one would.
    An episode is reset lazily at the start of the step after it ended: a checkpoint
    taken on an episode boundary then holds the env's RNG before that reset. A checkpoint
    taken mid-episode cannot hold the simulator's state: the resumed run starts a fresh
    episode (the interrupted one's transitions stay in the buffer, its return is not counted).
    """

    def __init__(
        self, config: TrainConfig, run_dir: Path, console, quiet: bool = False, force: bool = False, keep: bool = True
    ):
        """``keep=False`` for a run folder that the caller deletes after (``aced bench``'s): a run stopped
        short by a signal or its env is not saved, and its error names no resume command."""
        validate(config)
        if config.tensorboard:  # before the envs and the run folder: one sentence saying how to install it
            tensorboard.require()
        self.config, self.run_dir, self.console, self.quiet = config, Path(run_dir), console, quiet
        self.keep = keep
        self.env = make_env(config.env)
        self.eval_env = make_env(config.env) if config.eval_every else None
        self.spaces = space_signature(self.env)
        obs_dim, act_dim = self.spaces["obs_dim"], self.spaces["act_dim"]
        self.scaler = ActionScaler(self.env.action_space.low, self.env.action_space.high)
        # np.zeros is lazily backed by the OS: only the rows a run fills take memory
        check_memory(min(config.buffer_size, config.steps), obs_dim, act_dim, force)
        self.rng = np.random.default_rng(config.seed)
        self.algorithm = make_algorithm(config, obs_dim, act_dim, self.rng)
        try:
            self.buffer = ReplayBuffer(config.buffer_size, obs_dim, act_dim)
        except MemoryError:
            raise RunError(
                f"cannot allocate a replay buffer of {config.buffer_size:,} transitions; lower --buffer-size"
            ) from None
        self.step = 0
        self.episodes = 0
        self.obs = None  # None: the next step starts an episode with env.reset()
        self.ep_return = 0.0
        self.last_train_return = None
        self.best_eval = self.last_eval = None
        self.evaluations: list[dict] = []
        self.metrics: dict[str, float] = {}  # the last value of each metric the updates returned
        self.elapsed_before = 0.0  # seconds spent in earlier sessions of a resumed run
        self.clock: Clock | None = None  # this session's, from the start of run()
        self.saved_step = None  # the step of the last checkpoint.npz written
        self.resumed_mid_episode = False  # set by load_state_dict: the episode in flight was lost
        self.board: tensorboard.Board | None = None  # this session's event file, with --tensorboard
        # the first reset of each env is seeded from the run's Generator; later ones continue the env's own RNG
        reset_env(config.env, self.env, seed=int(self.rng.integers(2**31)))
        if self.eval_env is not None:
            reset_env(config.env, self.eval_env, seed=int(self.rng.integers(2**31)))

    def run(self, callback=None) -> TrainResult:
        """Train up to ``config.steps``; ``callback(row)`` after each evaluation, returning False, stops there."""
        cfg = self.config
        resumed = self.step > 0
        if not self.quiet:
            self.console.print(settings_table(cfg, self._run_facts(resumed)))
        if resumed:
            # --steps may move the total
            update_config(self.run_dir, cfg, self.spaces, self.algorithm.facts(), self.step)
        else:
            self.write_config()
            tensorboard.clear(self.run_dir)  # an earlier run's event files, in a folder it overwrites
        self.clock = Clock(self.step)
        # progress.csv: the header and the rows the checkpoint knows of (on a resume, an eval logged
        # after the checkpoint is dropped: the resumed run does it again)
        with (
            ProgressLog(self.run_dir / "progress.csv", self.evaluations, self._columns()) as progress,
            Reporter(self.console, cfg.steps, self.quiet, start=self.step) as reporter,
            self._naming_the_last_good_checkpoint(),
            Signals() as signals,
            flush_denormals(),  # it decides the numbers, not only the speed: the loop always runs with it
            self._tensorboard(),
            self._saving_on_env_failure(),  # inside the event file's context: the save flushes it
        ):
            while self.step < cfg.steps:
                self.step += 1
                self._collect()
                # the event file's training metrics: this step's update, with its diagnostics
                logged, metrics = self.board is not None and self.step % tensorboard.EVERY == 0, None
                if self.step > cfg.learning_starts:
                    self.clock.start_learning(self.step)
                    metrics = self._update(logged)
                rate = self.clock.steps_per_s(self.step)
                if metrics is not None:
                    self.board.train(self.step, metrics, rate)
                if self._evaluation_due():
                    row = self._evaluate(rate)
                    progress.write(row)
                    if self.board is not None:
                        self.board.evaluation(row)
                    reporter.evaluation(row, self.best_eval)
                    if callback is not None and callback(row) is False:
                        reporter.line(f"stopped by the callback at step {self.step}")
                        break
                    self.save()
                elif cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0:
                    self.save()
                self._report(reporter, rate)
                if signals.received is not None:
                    self._stop_on_signal(signals)
        learning_steps_per_s = self.clock.learning_steps_per_s(self.step)
        self.save()
        result = self._result(learning_steps_per_s)
        if not self.quiet:
            self.console.print(summary_table(result))
        return result

    # -- one step -------------------------------------------------------------

    def _collect(self) -> None:
        """One env step into the buffer, starting an episode where the last one ended; a step the env
        fails is not done (the run saves the one before)."""
        env_id = self.config.env
        try:
            if self.obs is None:
                self.obs, _ = reset_env(env_id, self.env)
                self.ep_return = 0.0
            # act: uniform random in [-1, 1]^n during the warm-up, then the stochastic policy
            if self.step <= self.config.learning_starts:
                action = self.rng.uniform(-1.0, 1.0, self.spaces["act_dim"])
            else:
                action = self.algorithm.act(self.obs, self.rng)
                check_action(action, self.step)
            next_obs, reward, terminated, truncated, _ = step_env(env_id, self.env, self.scaler.to_env(action))
        except EnvFailure as exc:
            self.step -= 1
            raise EnvFailure(f"{exc} (at step {self.step + 1:,})", exc.details) from None
        # next_obs is the true last observation even at a truncation: the target bootstraps from it
        self.buffer.add(self.obs, action, reward, next_obs, terminated)
        self.ep_return += float(reward)
        self.obs = next_obs
        if terminated or truncated:
            self.episodes += 1
            self.last_train_return = self.ep_return
            self.obs = None
            if self.board is not None:
                self.board.episode(self.step, self.ep_return)

    def _update(self, logged: bool = False) -> dict | None:
        """One update on a minibatch; the diagnostics only where a progress row (or, ``logged``, the event
        file) will record them. Returns, where ``logged``, the metrics the event file records.

        An update may return some metrics only (TD3's actor loss comes with its delayed actor steps):
        each keeps its last value, which the checkpoint saves, so a resumed run logs what the
        uninterrupted one would. The diagnostics asked for the event file alone stay out of those
        values (they draw nothing from the run's Generator): the run and its checkpoint are the same
        with and without --tensorboard."""
        evaluating = self._evaluation_due()
        batch = self.buffer.sample(self.config.batch_size, self.rng)
        metrics = self.algorithm.update(batch, self.rng, diagnostics=evaluating or logged)
        extra = {} if evaluating else {k: metrics.pop(k) for k in self.algorithm.diagnostics if k in metrics}
        check_metrics(metrics, self.step)
        self.metrics = {**self.metrics, **metrics}
        if not logged:
            return None
        # alpha: the one the next update uses
        shown = {**self.metrics, **self.algorithm.progress(self.metrics), **extra}
        return {k: v for k, v in shown.items() if v is None or math.isfinite(v)}

    def _columns(self) -> tuple[str, ...]:
        return progress_columns(self.algorithm.logged, self.algorithm.diagnostics)

    def _evaluation_due(self) -> bool:
        return bool(self.config.eval_every) and self.step % self.config.eval_every == 0

    def _evaluate(self, rate: float) -> dict:
        """Evaluate the deterministic policy; its progress row (best.npz saved on a new best)."""
        try:
            returns = evaluate(
                lambda o: self.algorithm.act(o, deterministic=True),
                self.eval_env,
                self.scaler,
                self.config.eval_episodes,
                env_id=self.config.env,
            )
        except EnvFailure as exc:  # the step is done: the run saves it, without this evaluation
            raise EnvFailure(f"{exc} (in the evaluation at step {self.step:,})", exc.details) from None
        self.last_eval = float(returns.mean())
        row = {  # the columns of ``_columns``: progress.csv orders them
            "step": self.step,
            "time": round(self.elapsed_before + self._session_elapsed(), 2),
            "eval_return_mean": self.last_eval,
            "eval_return_std": float(returns.std()),
            "train_return": self.last_train_return,
            "steps_per_s": round(rate, 1),
            **self.algorithm.progress(self.metrics),
        }
        self.evaluations.append(row)
        if self.best_eval is None or self.last_eval > self.best_eval:
            self.best_eval = self.last_eval
            self.save_best()
        return row

    def _report(self, reporter: Reporter, rate: float) -> None:
        """The progress bar (or a plain line) every 100 steps and at the last."""
        if self.step % 100 == 0 or self.step == self.config.steps:
            logged = self.algorithm.progress(self.metrics)
            shown = {name: logged[name] for name in self.algorithm.shown}
            reporter.update(self.step, rate, self.last_train_return, self.last_eval, shown, self.clock.learning)

    def _stop_on_signal(self, signals: Signals) -> None:
        """Save, then stop with how to resume and the signal's exit code."""
        if not self.keep:
            raise TrainingInterrupted(f"{signals.name} at step {self.step}", signals.exit_code)
        self.save()
        raise TrainingInterrupted(
            f"{signals.name} at step {self.step}: saved {self.run_dir / 'checkpoint.npz'}; resume with: "
            f"{resume_command(self.run_dir)}",
            signals.exit_code,
        )

    @contextlib.contextmanager
    def _saving_on_env_failure(self):
        """An env that fails mid-run: save what the run has done, then stop with how to resume (as a signal
        does, with the env's error and exit code 2)."""
        try:
            yield
        except EnvFailure as exc:
            if not self.keep:
                raise
            if self.step == 0:  # nothing to save: config.json alone, which only --force overwrites
                raise EnvFailure(
                    f"{exc}; no step was done, so nothing was saved: run the same command again with --force",
                    exc.details,
                ) from None
            self.save()
            raise EnvFailure(
                f"{exc}; saved step {self.step:,} to {self.run_dir / 'checkpoint.npz'}; resume with: "
                f"{resume_command(self.run_dir)}",
                exc.details,
            ) from None

    @contextlib.contextmanager
    def _tensorboard(self):
        """This session's event file, from its first step on, closed however the session ends."""
        if not self.config.tensorboard:
            yield
            return
        self.board = tensorboard.Board(self.run_dir, self.step)
        try:
            with self.board:
                yield
        finally:
            self.board = None

    @contextlib.contextmanager
    def _naming_the_last_good_checkpoint(self):
        """A divergence ends its message with the checkpoint kept (``save`` never writes a broken one)."""
        try:
            yield
        except TrainingDiverged as exc:
            last = self.run_dir / "checkpoint.npz"
            kept = f"; the last good checkpoint is {last}" if last.exists() else "; no checkpoint had been saved yet"
            raise TrainingDiverged(f"{exc}{kept}") from None

    # -- the start and the end of a session -----------------------------------

    def _run_facts(self, resumed: bool) -> dict:
        """The rows the settings table shows after the settings."""
        facts = {
            "obs/act dims": f"{self.spaces['obs_dim']}/{self.spaces['act_dim']}",
            **{name.replace("_", " "): fmt_target(value) for name, value in self.algorithm.facts().items()},
            "kernels": fast.backend(),
            "run folder": str(self.run_dir),
        }
        if resumed:
            facts["resumed at step"] = f"{self.step:,}" + (
                " (mid-episode: a fresh episode starts)" if self.resumed_mid_episode else ""
            )
        return facts

    def _session_elapsed(self) -> float:
        return self.clock.elapsed() if self.clock is not None else 0.0

    def _result(self, learning_steps_per_s: float | None) -> TrainResult:
        return TrainResult(
            self.run_dir,
            self.step,
            self.episodes,
            self.best_eval,
            self.last_eval,
            self.elapsed_before + self.clock.elapsed(),
            self.clock.steps_per_s(self.step),
            self.evaluations,
            learning_steps_per_s,
            self.algorithm,
            self.buffer,
        )

    # -- checkpoints ----------------------------------------------------------

    def write_config(self) -> None:
        write_config(self.run_dir, self.config, self.spaces, self.algorithm.facts())

    def state_dict(self) -> dict:
        """The loop's own state, as plain JSON values (copies): what the agent and the buffer do not hold.

        Its counters (``step``, ``episodes``, ``in_episode``), the last training return, the best and
        the last evaluation, the evaluations so far (progress.csv's rows) and their number, the last
        value of each metric, the states of the run's Generator and of the two envs' RNGs, and the
        seconds spent so far (``elapsed_s``). It round-trips: ``load_state_dict(state_dict())`` gives a
        trainer that continues as this one would, but for an episode in flight (see ``load_state_dict``).
        """
        return {
            "step": self.step,
            "episodes": self.episodes,
            "in_episode": self.obs is not None,
            "last_train_return": self.last_train_return,
            "best_eval": self.best_eval,
            "last_eval": self.last_eval,
            "n_evaluations": len(self.evaluations),
            "evaluations": [dict(row) for row in self.evaluations],  # a resume rewrites progress.csv from these
            "metrics": dict(self.metrics),
            "rng": self.rng.bit_generator.state,
            "env_rng": env_rng_state(self.env),
            "eval_env_rng": env_rng_state(self.eval_env) if self.eval_env is not None else None,
            "elapsed_s": self.elapsed_before + self._session_elapsed(),
        }

    def load_state_dict(self, state: dict) -> None:
        """Take the loop's state back from a ``state_dict``, into a trainer of the same config.

        The agent's and the buffer's states are loaded by their own ``load_state_dict``. A state taken
        mid-episode does not hold the simulator's state: the next step starts a fresh episode
        (``resumed_mid_episode`` says so). A state without ``metrics`` (a checkpoint from before they
        were saved) loads with none; ``n_evaluations`` is not read (a resume reads it, to rewrite
        progress.csv from the checkpoint's ``evaluations``).
        """
        self.step, self.episodes = state["step"], state["episodes"]
        self.last_train_return, self.best_eval = state["last_train_return"], state["best_eval"]
        self.last_eval, self.elapsed_before = state["last_eval"], state["elapsed_s"]
        self.rng.bit_generator.state = state["rng"]
        set_env_rng_state(self.env, state["env_rng"])
        if self.eval_env is not None and state.get("eval_env_rng") is not None:
            set_env_rng_state(self.eval_env, state["eval_env_rng"])
        self.evaluations = [dict(row) for row in state["evaluations"]]
        self.metrics = dict(state.get("metrics") or {})
        self.obs, self.ep_return = None, 0.0
        self.resumed_mid_episode = bool(state["in_episode"])

    def _meta(self, **extra) -> dict:
        """The checkpoint's metadata: the loop's state under "trainer", with where and when it was written."""
        state = {**self.state_dict(), "run_dir": str(self.run_dir), "saved_at": time.strftime("%Y-%m-%dT%H:%M:%S")}
        return checkpoint.checkpoint_meta(self.config, self.spaces, self.step, trainer=state, **extra)

    def save(self) -> None:
        """The buffer, then checkpoint.npz (the commit point); once per step at most.

        Each file is written atomically, and the pair is too: the new buffer goes to
        buffer.next.npz, the checkpoint commits, and only then does the buffer take the name
        buffer.npz. Killed at any instant, the folder holds a checkpoint and a buffer of the
        same step (``checkpoint.load_buffer`` picks it), so the run resumes. A write the system refuses
        (a full disk) leaves the last pair as it was and says how to resume from it.
        """
        if self.saved_step == self.step:  # e.g. the final save right after an evaluation's
            return
        check_parameters(self.algorithm, self.step)  # never overwrite a good checkpoint with a broken one
        if self.board is not None:  # the events to this step on disk before the checkpoint commits
            self.board.flush()
        with resumable_writes(self.run_dir):
            try:
                checkpoint.save_npz(
                    self.run_dir / checkpoint.BUFFER_NEXT,
                    self.buffer.state_dict(),
                    {"format": "aced-buffer", "format_version": checkpoint.FORMAT_VERSION, "step": self.step},
                )
                checkpoint.save_npz(self.run_dir / "checkpoint.npz", self.algorithm.state_dict(), self._meta())
            except OSError:
                (self.run_dir / checkpoint.BUFFER_NEXT).unlink(missing_ok=True)  # not committed: its space back
                raise
        os.replace(self.run_dir / checkpoint.BUFFER_NEXT, self.run_dir / checkpoint.BUFFER)
        sync_folder(self.run_dir)
        self.saved_step = self.step

    def save_best(self) -> None:
        with resumable_writes(self.run_dir):
            checkpoint.save_npz(
                self.run_dir / "best.npz", self.algorithm.state_dict(), self._meta(eval_return_mean=self.best_eval)
            )


# ---------------------------------------------------------------------------
# From Python


def train(
    config: TrainConfig | None = None,
    *,
    out: str | Path | None = None,
    force: bool = False,
    console=None,
    quiet: bool = False,
    callback=None,
    **overrides,
) -> TrainResult:
    """Train ACED (or SAC with ``reg="entropy", policy="sg"``, TD3 with ``algo="td3"``, DDPG with
    ``algo="ddpg"``) and write a run folder.

    ``config`` defaults to the paper's settings; keyword ``overrides`` replace fields,
    e.g. ``train(env="Pendulum-v1", steps=12_000, learning_starts=1_000)``.
    ``callback(row)`` is called after every evaluation with its progress.csv row;
    returning False stops the run there (as SB3's StopTrainingOnRewardThreshold does).

    The loop computes with subnormal floats flushed to zero, as ``aced train`` does, so the
    same seed gives the same run from Python and from the command. The process-wide speed
    settings of the command (BLAS threads, the allocator) are the caller's: ``threads`` is only
    recorded; ``with aced_cli.training.runtime.process_settings(threads): train(...)`` applies them.
    """
    from rich.console import Console

    config = replace(config or TrainConfig(), **overrides)
    run_dir = Path(out) if out is not None else default_run_dir(config)
    # the trainer checks the settings and makes the envs before the run folder is touched
    trainer = Trainer(config, run_dir, console or Console(), quiet, force)
    with run_folder_lock(run_dir):
        prepare_run_dir(run_dir, force)
        return trainer.run(callback)
