"""``aced sweep``: the grid env x variant x seed, on this machine's cores or on Ray."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UserError


def sweep(
    ctx: typer.Context,
    envs: str = typer.Option("Hopper-v4", help="comma-separated Gymnasium env ids"),
    variants: list[str] = typer.Option(
        ["table3"],
        help="preset or group names, comma-separated (see --list), or "
        "one inline variant NAME='--flag value ...'; repeat the option for several",
    ),
    seeds: str = typer.Option(
        "3", help="a count (3: seeds 0, 1, 2) or a comma list of seeds (0,4,7; one seed alone: 4,)"
    ),
    out: Optional[Path] = typer.Option(
        None, help="sweep folder (default sweeps/<variants>_<envs>); running the same command again resumes it"
    ),
    jobs: int = typer.Option(0, help="runs at once in the local pool (0: the usable cores / --threads)"),
    threads: int = typer.Option(1, help="BLAS threads of each run (and its Ray num_cpus)"),
    ray: Optional[str] = typer.Option(
        None,
        "--ray",
        help="run each run as a Ray task: a cluster ADDRESS, 'auto', "
        "or 'local' (a Ray instance started here for the sweep); needs aced-cli\\[ray]",
    ),
    list_: bool = typer.Option(False, "--list", help="print the variant presets and groups, then exit"),
    dry_run: bool = typer.Option(False, "--dry-run", help="print each run, its state and command, then exit"),
    quiet: bool = typer.Option(False, "--quiet", help="print only the final table"),
):
    """Run the grid env x variant x seed: one run folder each, skipped when finished, resumed when interrupted.

    Any other `aced train` option (--steps 100000, --n 32, ...) applies to every run; with --tensorboard
    each run writes its own event files, so that `tensorboard --logdir OUT` shows them side by side.
    """
    from ..errors import warn
    from ..runs.grid import write_grid
    from ..runs.variants import GROUPS, PRESETS, VariantError, parse_train_flags, parse_variants
    from ..sweeps import sweep as sw
    from ..sweeps.launch import command
    from ..sweeps.plan import inspect, parse_seeds, plan, safe_name
    from ..sweeps.preflight import check_sweep_memory, refuse_inert_settings
    from ..sweeps.status import summary_table
    from ..training.config import cap_threads, usable_cores
    from ..training.display import console as make_console
    from ..training.tensorboard import require as require_tensorboard
    from .common import on_command_line

    console = make_console(highlight=False)
    if list_:
        for v in PRESETS.values():
            console.print(f"{v.name:<15} {v.flags():<34} {v.about}", markup=False, soft_wrap=True)
        for name, members in GROUPS.items():
            console.print(f"{name:<15} group: {', '.join(members)}", markup=False, soft_wrap=True)
        return
    try:
        common = parse_train_flags(list(ctx.args), where="the options for every run")
        chosen = parse_variants(variants)
    except VariantError as exc:
        raise UserError(str(exc)) from None
    if threads < 1:
        raise UserError(f"--threads must be at least 1, got {threads}")
    if ray is not None and not ray.strip():
        raise UserError("--ray is empty: give a cluster ADDRESS, 'auto', or 'local'")
    here = ray is None or ray == "local"  # the runs share this machine's cores and memory
    if here:
        threads = cap_threads(threads)
    if jobs < 0:
        raise UserError(f"--jobs must be at least 1 (0: the usable cores / --threads), got {jobs}")
    if not here and on_command_line(ctx, "jobs"):
        warn(
            f"--jobs changes nothing with --ray {ray}: the cluster runs as many runs at once as its CPUs hold "
            "at --threads each (ignored)"
        )
    if not jobs:
        jobs = max(1, usable_cores() // threads)
    elif here and jobs * threads > usable_cores():
        warn(
            f"--jobs {jobs} x --threads {threads} is more than the {usable_cores()} usable cores: "
            "the runs share them and each goes slower"
        )
    env_ids = [e.strip() for e in envs.split(",") if e.strip()]
    if out is None:
        out = Path("sweeps") / safe_name("+".join(v.split("=")[0] for v in variants) + "_" + "+".join(env_ids))
    specs = plan(out, env_ids, chosen, parse_seeds(seeds), common)
    if any(s.config.tensorboard for s in specs):  # one sentence before any run starts, not one per run
        require_tensorboard()
    refuse_inert_settings(chosen, common)
    if here:
        check_sweep_memory(specs)
    sw.refuse_run_folder(out)  # before a dry run too, which shows what the sweep would run there
    if dry_run:
        for s in specs:
            inspect(s)
            console.print(
                f"{s.name:<45} {s.state:<8} aced {' '.join(command(s, threads)[3:])}", markup=False, soft_wrap=True
            )
        return
    with sw.lock(out):
        write_grid(out, env_ids, chosen, sorted({s.seed for s in specs}), common)
        result = sw.run(specs, jobs=jobs, threads=threads, ray_address=ray, console=console, quiet=quiet)
    console.print(summary_table(result, out))
    for s in result.specs:
        if s.status == "failed":
            console.print(f"failed: {s.name}: {s.message}", markup=False, soft_wrap=True)
    if result.interrupted is not None:
        console.print(f"interrupted: run the same command again to resume the sweep in {out}", markup=False)
    elif not result.all_finished:
        console.print("some runs did not finish: their logs are in " + str(out / "logs"), markup=False)
    raise typer.Exit(result.exit_code)
