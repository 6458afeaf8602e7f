"""The ``aced`` command: a thin Typer adapter that builds settings and calls one function per command.

Every error a user can cause ends in one sentence on stderr and exit code 2.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from .config import DEFAULTS, help_of

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="ACED: actor-critic with generalized energy distance (NeurIPS 2020), in pure NumPy.")


class UserError(Exception):
    """Bad input from the user: printed as one sentence, exit code 2."""


def _opt(name: str, **kw):
    return typer.Option(getattr(DEFAULTS, name), help=help_of(name), **kw)


def _on_command_line(ctx, name: str) -> bool:
    source = ctx.get_parameter_source(name)
    return source is not None and source.name == "COMMANDLINE"


def _parse_hidden(text: str) -> tuple[int, ...]:
    try:
        widths = tuple(int(w) for w in text.split(",") if w.strip())
    except ValueError:
        raise UserError(f"--hidden takes comma-separated layer widths such as 256,256, got '{text}'") from None
    if not widths or any(w < 1 for w in widths):
        raise UserError(f"--hidden takes positive layer widths such as 256,256, got '{text}'")
    return widths


@app.command()
def train(
    ctx: typer.Context,
    env: str = _opt("env"),
    policy: str = _opt("policy"),
    reg: str = _opt("reg"),
    phi: str = _opt("phi"),
    n: int = _opt("n"),
    alpha: str = _opt("alpha"),
    target_std: float = _opt("target_std"),
    steps: int = _opt("steps"),
    seed: int = _opt("seed"),
    learning_starts: int = _opt("learning_starts"),
    batch_size: int = _opt("batch_size"),
    hidden: str = typer.Option(",".join(map(str, DEFAULTS.hidden)), help=help_of("hidden")),
    lr: float = _opt("lr"),
    buffer_size: int = _opt("buffer_size"),
    gamma: float = _opt("gamma"),
    tau: float = _opt("tau"),
    eval_every: int = _opt("eval_every"),
    eval_episodes: int = _opt("eval_episodes"),
    checkpoint_every: int = _opt("checkpoint_every"),
    threads: int = _opt("threads"),
    out: Optional[Path] = typer.Option(None, help="run folder (default runs/<env>-<policy>-<reg>-<phi>-s<seed>-<time>)"),
    resume: Optional[Path] = typer.Option(None, help="continue the run in this folder (with --steps: the new total)"),
    force: bool = typer.Option(False, "--force", help="overwrite a run folder that holds a run; allow a replay "
                               "buffer larger than half the free memory"),
    quiet: bool = typer.Option(False, "--quiet", help="print nothing while training"),
):
    """Train ACED on a Gymnasium environment (the paper's settings unless a flag says otherwise)."""
    from .config import TrainConfig
    from .trainer import resume as resume_run
    from .trainer import train as run_training

    if resume is not None:
        allowed = {"resume", "steps", "threads", "quiet"}
        # (compared by name: Typer ships its own copy of Click's ParameterSource)
        given = [name for name in ctx.params if name not in allowed and _on_command_line(ctx, name)]
        if given:
            flags = ", ".join("--" + g.replace("_", "-") for g in given)
            raise UserError(f"--resume continues a run with its own settings; only --steps, --threads and "
                            f"--quiet may go with it, not {flags}")
        resume_run(resume, steps=steps if _on_command_line(ctx, "steps") else None, quiet=quiet, threads=threads or None)
        return
    config = TrainConfig(env=env, policy=policy, reg=reg, phi=phi, n=n, alpha=alpha.strip().lower(),
                         target_std=target_std, steps=steps, seed=seed, learning_starts=learning_starts,
                         batch_size=batch_size, hidden=_parse_hidden(hidden), lr=lr, buffer_size=buffer_size,
                         gamma=gamma, tau=tau, eval_every=eval_every, eval_episodes=eval_episodes,
                         checkpoint_every=checkpoint_every, threads=threads)
    run_training(config, out=out, force=force, quiet=quiet)


@app.command("eval")
def eval_(
    checkpoint: Path = typer.Argument(..., help="a checkpoint.npz or best.npz of a run"),
    episodes: int = typer.Option(10, help="episodes to run"),
    seed: int = typer.Option(0, help="seed of the env resets (and of the policy noise with --stochastic)"),
    stochastic: bool = typer.Option(False, "--stochastic", help="sample actions instead of the deterministic mode"),
    env: Optional[str] = typer.Option(None, help="evaluate on another env id (its spaces must match the checkpoint's)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object instead of a table"),
):
    """Evaluate a saved policy: mean and spread of its episode returns."""
    import numpy as np

    from .checkpoint import load_policy
    from .envs import ActionScaler, make_env, space_signature
    from .trainer import evaluate

    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}")
    policy = load_policy(checkpoint, deterministic=not stochastic, seed=seed)
    env_id = env or policy.env_id
    gym_env = make_env(env_id)
    if space_signature(gym_env) != policy.spaces:
        raise UserError(f"environment '{env_id}' has spaces {space_signature(gym_env)}, "
                        f"but the checkpoint was trained on {policy.spaces}")
    scaler = ActionScaler(gym_env.action_space.low, gym_env.action_space.high)
    # the policy returns env units; evaluate() maps [-1, 1] actions, so hand it normalized ones
    returns = evaluate(lambda o: scaler.from_env(policy(o)), gym_env, scaler, episodes, seed=seed)
    result = {"env": env_id, "episodes": episodes, "mean_return": float(np.mean(returns)),
              "std_return": float(np.std(returns)), "returns": [float(r) for r in returns]}
    if as_json:
        print(json.dumps(result))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"aced eval: {checkpoint}")
    for col in ("env", "episodes", "mode", "mean return", "std", "min", "max"):
        table.add_column(col)
    table.add_row(env_id, str(episodes), "stochastic" if stochastic else "deterministic",
                  f"{result['mean_return']:.1f}", f"{result['std_return']:.1f}",
                  f"{np.min(returns):.1f}", f"{np.max(returns):.1f}")
    Console().print(table)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``aced`` command: user errors become one sentence and exit code 2."""
    from .checkpoint import CheckpointError
    from .envs import EnvError
    from .trainer import RunError, TrainingDiverged, TrainingInterrupted

    try:
        app(args=argv, prog_name="aced", standalone_mode=False)
    except (UserError, RunError, EnvError, CheckpointError) as exc:
        print(f"aced: error: {exc}", file=sys.stderr)
        return 2
    except TrainingInterrupted as exc:
        print(f"aced: {exc}", file=sys.stderr)
        return exc.exit_code
    except TrainingDiverged as exc:
        print(f"aced: error: {exc}", file=sys.stderr)
        return 3
    except typer.Exit as exc:
        return exc.exit_code
    except KeyboardInterrupt:
        print("aced: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # Click's own usage errors
        import click

        if isinstance(exc, click.exceptions.ClickException):
            exc.show()
            return exc.exit_code
        if isinstance(exc, click.exceptions.Abort):
            return 130
        raise
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
