"""aced: ACED, the actor-critic with generalized energy distance (NeurIPS 2020), in pure NumPy.

The paper: https://proceedings.neurips.cc/paper/2020/hash/9cafd121ba982e6de30ffdf5ada9ce2e-Abstract.html
The authors' code: https://github.com/MIRALab-USTC/RL-ACED

import aced_cli
result = aced_cli.train(env="Pendulum-v1", steps=12_000, learning_starts=1_000)
policy = aced_cli.load_policy(result.run_dir / "best.npz")
action = policy(obs)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

__version__ = "0.1.0"

from .training import runtime as _runtime  # noqa: E402  (light: no NumPy)

if TYPE_CHECKING:  # the annotations of the public functions, not imported at run time
    from pathlib import Path

    from .training.checkpoint import Policy
    from .training.config import TrainConfig
    from .training.trainer import TrainResult

# before anything loads NumPy: an OPENBLAS_CORETYPE this CPU cannot run would stop the process with SIGILL
# at the first matrix product (runtime.py says which and why)
_runtime.leave_out_unrunnable_kernels()

from . import fast as _fast  # noqa: E402

# nn.py and ged.py are plain NumPy. With numba installed (aced-cli[fast]) and ACED_NUMBA not 0,
# their few hot primitives run as compiled loops with the same results bit for bit: this is the
# one place that swaps them in (fast.py says which and how).
_fast.install()


# The public functions below have the signatures of their implementations (tests/test_public_api.py checks
# that they stay equal), so that help() shows their parameters; each imports its implementation only
# when called, since the training modules load Gymnasium and Rich, which ``import aced_cli`` does not need.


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
    """Train ACED (or SAC, TD3 or DDPG) from Python and write a run folder, as ``aced train`` does.

    Parameters:
        config: a ``TrainConfig`` (``aced_cli.training.config``); None gives the paper's settings.
        out: the run folder; None makes one under ./runs named by the env, the algorithm, the seed
            and the time.
        force: overwrite a run folder that already holds a run (otherwise that is refused).
        console: the Rich console the run prints to (None: a new one on stdout).
        quiet: print nothing to the console (no settings table, progress or summary).
        callback: ``callback(row)`` after every evaluation, with its progress.csv row as a dict;
            returning False stops the run there.
        **overrides: fields of ``TrainConfig`` to replace, e.g. ``env="Pendulum-v1"``,
            ``steps=12_000``, ``learning_starts=1_000``, ``algo="td3"``; SAC is ``reg="entropy",
            policy="sg", n_samples=1``.

    Returns a ``TrainResult`` (``aced_cli.training.trainer``): ``run_dir``, ``steps``, ``episodes``,
    ``best_eval_return``, ``last_eval_return``, ``elapsed_s``, ``steps_per_s``,
    ``learning_steps_per_s``, ``evaluations`` (the progress rows) and the trained ``algorithm`` and
    ``buffer``. The process-wide settings of ``aced train`` (BLAS threads, the allocator) stay the
    caller's: ``with aced_cli.training.runtime.process_settings(threads): train(...)`` applies them.
    See ``aced_cli.training.trainer.train``, the implementation.
    """
    from .training.trainer import train as _train

    return _train(config, out=out, force=force, console=console, quiet=quiet, callback=callback, **overrides)


def resume(
    run_dir: str | Path,
    *,
    steps: int | None = None,
    console=None,
    quiet: bool = False,
    threads: int | None = None,
    tensorboard: bool = False,
    callback=None,
) -> TrainResult:
    """Continue a run from its checkpoint, as ``aced train --resume`` does; the same seed gives the
    same numbers as the run that was not interrupted.

    Parameters:
        run_dir: the run folder (it holds checkpoint.npz and buffer.npz).
        steps: the new total of env steps (None: the run's own ``steps``).
        console: the Rich console the run prints to (None: a new one on stdout).
        quiet: print nothing to the console (no settings table, progress or summary).
        threads: the BLAS threads to record in the run's settings (None: those it recorded); as
            with ``train``, applying them is the caller's.
        tensorboard: write TensorBoard event files from here on (a run that wrote them goes on).
        callback: as in ``train``, after every evaluation; returning False stops the run.

    Returns the ``TrainResult`` of the whole run, as ``train``'s. See
    ``aced_cli.training.resume.resume``, the implementation.
    """
    from .training.resume import resume as _resume

    return _resume(
        run_dir, steps=steps, console=console, quiet=quiet, threads=threads, tensorboard=tensorboard, callback=callback
    )


def load_policy(path: str | Path, deterministic: bool = True, seed: int = 0) -> Policy:
    """The trained policy of a checkpoint, as a callable observation -> action.

    Parameters:
        path: a run's ``best.npz`` (the best evaluation's weights) or ``checkpoint.npz``.
        deterministic: act with the policy's deterministic action (its mode); False samples.
        seed: the seed of the policy's own Generator, for ``deterministic=False``.

    Returns a ``Policy`` (``aced_cli.training.checkpoint``): ``policy(obs)`` maps one observation
    (m,) to one action (n,), or a batch (B, m) to (B, n), in the env's units. See
    ``aced_cli.training.checkpoint.load_policy``, the implementation.
    """
    from .training.checkpoint import load_policy as _load_policy

    return _load_policy(path, deterministic=deterministic, seed=seed)


__all__ = ["train", "resume", "load_policy", "__version__"]
