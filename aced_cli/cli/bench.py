"""``aced bench``: speed and memory, measured in one sitting."""

from __future__ import annotations

import json

import typer

from ..errors import UserError


def bench(
    ctx: typer.Context,
    env: str = typer.Option("Hopper-v4", help="environment of the training-loop and memory figures"),
    steps: int = typer.Option(2000, help="env steps timed in the training loop, after 2000 warm-up steps"),
    threads: int = typer.Option(0, help="BLAS threads (0: the library's default)"),
    updates: int = typer.Option(20, help="updates timed per variant and round (5 rounds, median)"),
    memory: bool = typer.Option(True, "--memory/--no-memory", help="also measure the peak RSS of a run"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object instead of a table"),
    blas_kernels: bool = typer.Option(
        False,
        "--blas-kernels",
        help="instead: time the default update's matmuls under each of OpenBLAS's x86-64 kernels "
        "(OPENBLAS_CORETYPE), one process each, and say which to use",
    ),
):
    """Measure speed in one sitting: updates/s per variant, training-loop steps/s, the matmul ceiling, memory.

    With numba installed (aced-cli\\[fast]) the fused kernels run, and the default update is
    also timed without them; ACED_NUMBA=0 in the environment times pure NumPy throughout.
    """
    from ..benchmark import bench as benchmark
    from ..errors import warn
    from ..training.config import cap_threads
    from ..training.display import console
    from ..training.video import mujoco_gl_errors
    from .common import on_command_line

    for flag, value, most in (("--steps", steps, benchmark.MAX_STEPS), ("--updates", updates, benchmark.MAX_UPDATES)):
        if not 1 <= value <= most:
            raise UserError(f"{flag} must be from 1 to {most:,} (one sitting of minutes, not hours), got {value:,}")
    threads = cap_threads(threads)
    err = console(stderr=True)
    say = None if as_json else (lambda label: err.print(f"measuring {label} ...", highlight=False))
    if blas_kernels:
        from ..benchmark import blas_kernels as kernel_choice

        given = {"steps": "--steps", "updates": "--updates", "memory": "--memory" if memory else "--no-memory"}
        for name, flag in given.items():
            if on_command_line(ctx, name):
                warn(f"{flag} changes nothing with --blas-kernels, which times the update's matmuls alone (ignored)")
        with mujoco_gl_errors():
            found = kernel_choice.compare(env, threads=threads, progress=say)
        if as_json:
            said = {"advice": kernel_choice.advice(found), "this_cpu": kernel_choice.runs_here(found)}
            print(json.dumps({**found, **said}, indent=2))
        else:
            console().print(kernel_choice.table(found))
            for sentence in (kernel_choice.runs_here(found), kernel_choice.advice(found)):
                console().print(sentence, highlight=False, markup=False)
        return
    with mujoco_gl_errors():
        results = benchmark.run(
            env,
            steps=steps,
            threads=threads,
            updates=updates,
            memory=memory,
            progress=say,
        )
    if as_json:
        print(json.dumps(results, indent=2))
    else:
        console().print(benchmark.table(results))
