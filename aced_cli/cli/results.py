"""``aced report``, ``aced plot``, ``aced info`` and ``aced collect``: reading run folders into the paper's
Table 3, learning curves, one run at a glance, and the small files of finished runs into a results tree."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from ..errors import UserError
from ..results.aggregate import REPS


def report(
    ctx: typer.Context,
    dirs: list[Path] = typer.Argument(..., help="run folders, sweep folders, or folders holding them"),
    horizon: int = typer.Option(200_000, help="count evaluations up to this step (the paper: 200k)"),
    metric: str = typer.Option("best", help="metric of the ratio: best (the paper's), final or auc"),
    baseline: str = typer.Option("sac", help="variant the ratios divide by"),
    markdown: bool = typer.Option(False, "--markdown", help="print Markdown tables"),
    as_csv: bool = typer.Option(False, "--csv", help="print one CSV row per env and variant"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object (cells, ratios and every run)"),
    runs: bool = typer.Option(False, "--runs", help="also list every run"),
    variants: Optional[str] = typer.Option(
        None, help="only these variants (and the baseline): comma-separated names or groups (figure2, table3)"
    ),
    envs: Optional[str] = typer.Option(None, help="only these envs: comma-separated Gymnasium env ids"),
    aggregate: bool = typer.Option(
        False,
        "--aggregate",
        help="also the scores normalised per task by the baseline's mean, and rliable's IQM, median, mean, "
        "optimality gap and probability of improvement over the baseline with 95% bootstrap intervals "
        "(needs aced-cli\\[stats])",
    ),
    reps: int = typer.Option(REPS, help="with --aggregate: bootstrap resamples of rliable's intervals"),
):
    """The paper's Table 3 from run folders: per env and variant, mean ± std over seeds, ratios to SAC."""
    import numpy as np

    from ..results import aggregate as ag
    from ..results import report as rp
    from ..results import tables
    from ..runs.folders import find_runs
    from ..runs.grid import known_variants_near
    from ..training.display import console as make_console
    from .common import on_command_line

    if sum((markdown, as_csv, as_json)) > 1:
        raise UserError("choose one of --markdown, --csv and --json")
    if aggregate and as_csv:
        raise UserError("--csv is one row per env and variant; --aggregate goes with the table, --markdown or --json")
    if not aggregate and on_command_line(ctx, "reps"):
        raise UserError("--reps goes with --aggregate (the resamples of rliable's intervals)")
    if reps < 1:
        raise UserError(f"--reps must be at least 1, got {reps}")
    if aggregate:  # before any work: one sentence saying how to install it
        ag.require("--aggregate")
    if horizon < 1:
        raise UserError(f"--horizon must be at least 1, got {horizon}")
    if metric not in rp.METRICS:
        raise UserError(f"unknown --metric '{metric}': choose one of {', '.join(rp.METRICS)}")
    found = find_runs(dirs)
    if not found:
        raise UserError(f"no run folders (with a config.json) in {', '.join(map(str, dirs))}")
    if envs is not None:  # --envs '' names no env: refused, not read as every env
        found = select_envs(found, envs, dirs)
    present: set = set()  # the variants the runs hold, before --variants keeps some

    def select(grouped):
        present.update(label for _, label in grouped)
        return grouped if variants is None else select_variants(grouped, variants, dirs)

    with np.errstate(all="ignore"):  # returns beyond float range give inf or nan figures, not numpy's warnings
        result = rp.build(
            found, horizon=horizon, metric=metric, baseline=baseline, known=known_variants_near(dirs), select=select
        )
        across = ag.aggregate(result, reps=reps) if aggregate else None  # which refuses a baseline with no runs
        if on_command_line(ctx, "baseline") and baseline not in present:  # named as --variants names: one rule
            _say_what_is_missing([baseline], [baseline], False, present, dirs)
        if as_json:
            print(json.dumps(tables.to_json(result, across), indent=2))
        elif as_csv:
            sys.stdout.write(tables.to_csv(result))
        elif markdown:
            sys.stdout.write(tables.markdown(result, across))
        else:
            tables.print_rich(result, make_console(), show_runs=runs, agg=across)


def plot(
    ctx: typer.Context,
    dirs: list[Path] = typer.Argument(..., help="run folders, sweep folders, or folders holding them"),
    out: Optional[Path] = typer.Option(
        None,
        help="write a .png, .pdf or .svg (.png when the name has no suffix; needs matplotlib); "
        "without it, plot in the terminal",
    ),
    metric: str = typer.Option(
        "eval",
        help="eval (evaluation return), train (training episode return), "
        "alpha, regularizer, grad-ratio, param-grad-ratio or action-std",
    ),
    x: str = typer.Option("steps", "--x", help="x axis: steps (environment steps) or time (wall time)"),
    ci: bool = typer.Option(False, "--ci", help="band: 95% t interval of the mean instead of the std over seeds"),
    title: str = typer.Option("", help="title of the figure"),
    variants: Optional[str] = typer.Option(
        None, help="only these variants: comma-separated names or groups (figure2: ACED, SAC, TD3, DDPG)"
    ),
    envs: Optional[str] = typer.Option(
        None, help="only these envs (one panel each): comma-separated Gymnasium env ids"
    ),
    profile: bool = typer.Option(
        False,
        "--profile",
        help="instead: rliable's performance profiles of the best returns normalised per task by the baseline's "
        "mean, into --out (needs aced-cli\\[stats,plot])",
    ),
    baseline: str = typer.Option("sac", help="with --profile: the variant whose mean best normalises each task"),
    horizon: int = typer.Option(200_000, help="with --profile: the best return within this step (the paper: 200k)"),
    reps: int = typer.Option(REPS, help="with --profile: bootstrap resamples of the bands"),
):
    """Learning curves: one panel per env, the mean over seeds of each variant with a band."""
    from rich.console import Console

    from ..errors import warn
    from ..files import IMAGE_SUFFIXES, check_output_file
    from ..results import plot as pl
    from ..results.report import group_runs
    from ..runs.folders import find_runs
    from ..runs.grid import known_variants_near
    from .common import on_command_line

    curve_options = [f"--{n}" for n in ("metric", "x", "ci") if on_command_line(ctx, n)]
    if profile and curve_options:
        raise UserError(f"--profile draws the runs' normalised best returns; {', '.join(curve_options)} is for curves")
    profile_options = [f"--{n}" for n in ("baseline", "horizon", "reps") if on_command_line(ctx, n)]
    if not profile and profile_options:
        raise UserError(f"{', '.join(profile_options)} goes with --profile")
    if profile:
        return _profile(dirs, out, title, variants, envs, baseline, horizon, reps)
    if metric not in pl.METRICS:
        raise UserError(f"unknown --metric '{metric}': choose one of {', '.join(pl.METRICS)}")
    if x not in pl.XAXES:
        raise UserError(f"unknown --x '{x}': choose steps or time")
    if out is not None:  # before any work: a folder, a type matplotlib does not write, a place it cannot write
        out = check_output_file(out, "--out", IMAGE_SUFFIXES, default_suffix=".png")
    found = find_runs(dirs)
    if not found:
        raise UserError(f"no run folders (with a config.json) in {', '.join(map(str, dirs))}")
    if envs is not None:  # --envs '' names no env: refused, not read as every env
        found = select_envs(found, envs, dirs)
    grouped, _ = group_runs(found, known_variants_near(dirs))
    # the legend and the colours in the order of --variants (figure2: ACED, SAC, TD3, DDPG), else by name
    if variants is not None:  # --variants '' names no variant: refused, not read as every variant
        grouped = select_variants(grouped, variants, dirs)
    else:
        grouped = dict(sorted(grouped.items(), key=lambda item: item[0][1]))
    band = "ci" if ci else "std"
    # runs whose algorithm never logs the metric (TD3 has no alpha) have no curve of it, ever: say so, not "yet"
    logs, column = pl.logged_by(metric), pl.METRICS[metric][0]
    algos = {r.config.algo for runs in grouped.values() for r in runs}
    never = sorted(algos - set(logs))
    if never:
        why = (
            f"--metric {metric}: {' and '.join(never)} runs never log '{column}' "
            f"(only --algo {' and '.join(logs)} runs do)"
        )
        if algos.isdisjoint(logs):
            raise UserError(why)
        warn(f"{why}; their curves are not drawn")
    drawn = pl.curves(grouped, metric, x, band)
    if not drawn:
        runs = [r for group in grouped.values() for r in group if r.rows]
        if runs and not any(column in row for r in runs for row in r.rows):  # the column is not in the files
            raise UserError(
                f"no run has a '{column}' column in its progress.csv: these runs were made by a version "
                "that did not log it"
            )
        raise UserError(f"no run has a '{column}' value in its progress.csv yet")
    if out is not None:
        try:
            pl.save_png(drawn, out, metric, x, band, title)
        except ImportError:
            for panel in pl.text_panels(drawn, metric=metric, x=x):
                Console().print(panel)
            raise UserError("--out needs matplotlib: pip install 'aced-cli[plot]' (the curves are above)") from None
        panels, curves = len({c.env for c in drawn}), len(drawn)
        print(f"plot: {out} ({panels} panel{'s' * (panels != 1)}, {curves} curve{'s' * (curves != 1)})")
        return
    for panel in pl.text_panels(drawn, metric=metric, x=x):
        Console().print(panel)


def _profile(
    dirs, out, title: str, variants: str | None, envs: str | None, baseline: str, horizon: int, reps: int
) -> None:
    """``aced plot --profile``: the report's normalised scores (``aggregate.normalised``), drawn by rliable."""
    import numpy as np

    from ..files import IMAGE_SUFFIXES, check_output_file
    from ..results import aggregate as ag
    from ..results import plot as pl
    from ..results import report as rp
    from ..runs.folders import find_runs
    from ..runs.grid import known_variants_near

    if out is None:
        raise UserError("--profile draws a figure: give --out FILE.png")
    if horizon < 1:
        raise UserError(f"--horizon must be at least 1, got {horizon}")
    if reps < 1:
        raise UserError(f"--reps must be at least 1, got {reps}")
    out = check_output_file(out, "--out", IMAGE_SUFFIXES, default_suffix=".png")
    ag.require("--profile")
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UserError("--profile needs matplotlib: pip install 'aced-cli[plot]'") from None
    found = find_runs(dirs)
    if not found:
        raise UserError(f"no run folders (with a config.json) in {', '.join(map(str, dirs))}")
    if envs is not None:  # --envs '' names no env: refused, not read as every env
        found = select_envs(found, envs, dirs)
    named: list[str] = []  # the legend in the order of --variants, the baseline last where it is not named

    def select(grouped):
        kept = select_variants(grouped, variants, dirs)
        named.extend(dict.fromkeys(label for _, label in kept))
        return kept

    with np.errstate(all="ignore"):
        result = rp.build(
            found,
            horizon,
            "best",
            baseline,
            known=known_variants_near(dirs),
            select=None if variants is None else select,
        )
        scores = ag.normalised(result)
    order = list(dict.fromkeys([*named, *result.labels])) if named else result.labels
    scores.matrices = {lab: scores.matrices[lab] for lab in order}
    top = max(1.5, max(float(m.max()) for m in scores.matrices.values()) * 1.05)
    taus = np.linspace(0.0, top, 201)
    curves, bands = ag.profiles(scores, taus, reps=reps)
    pl.save_profile_png(scores, taus, curves, bands, out, title)
    n, k = len(scores.matrices), len(scores.tasks)
    print(f"plot: {out} (performance profiles of {n} variant{'s' * (n != 1)} over {k} task{'s' * (k != 1)})")
    for sentence in scores.left_out:
        print(f"not drawn: {sentence}")


def select_variants(grouped: dict, text: str, dirs: list[Path]) -> dict:
    """The groups of the variants ``text`` names; a name with no runs is a warning, none at all one sentence."""
    from ..runs.variants import of_variants, variant_names

    names = variant_names(text)
    kept, missing = of_variants(grouped, names)
    _say_what_is_missing(names, missing, bool(kept), {label for _, label in grouped}, dirs)
    return kept


def select_envs(found: list, text: str, dirs: list[Path]) -> list:
    """The runs of the envs ``text`` names; an env with no runs is a warning, none at all one sentence."""
    names = list(dict.fromkeys(e.strip() for e in text.split(",") if e.strip()))
    if not names:
        raise UserError(f"--envs '{text}' names no env")
    kept = [r for r in found if r.config.env in names]
    missing = [e for e in names if not any(r.config.env == e for r in kept)]
    _say_what_is_missing(names, missing, bool(kept), {r.config.env for r in found}, dirs)
    return kept


def _say_what_is_missing(names: list[str], missing: list[str], any_kept: bool, present: set, dirs: list[Path]):
    """--variants and --envs alike: nothing kept is one sentence naming what is there; some names missing, a warning."""
    from ..errors import warn

    where = ", ".join(map(str, dirs))
    if not any_kept:
        raise UserError(f"no runs of {', '.join(names)} in {where} (they hold {', '.join(sorted(present))})")
    if missing:
        warn(f"no runs of {', '.join(missing)} in {where}")


def info(run: Path = typer.Argument(..., help="a run folder")):
    """A run at a glance: its settings, its evaluation curve, best and last evaluation, time, resumable or not."""
    from rich.table import Table

    from ..results.info import run_facts
    from ..training.display import console as make_console

    table = Table(title=f"aced info: {run}", show_header=False)
    table.add_column(style="bold")
    table.add_column()
    for name, text in run_facts(run):
        table.add_row(name, text)
    make_console(highlight=False).print(table)


def collect(
    sweep: Path = typer.Argument(..., help="a sweep folder, or any folder of run folders"),
    into: Path = typer.Argument(..., help="the results tree to copy into (e.g. results/table3)"),
    dry_run: bool = typer.Option(False, "--dry-run", help="say what would be copied; copy nothing"),
):
    """Copy config.json and progress.csv of each finished run into a results tree, at the same path.

    What aced report and aced plot read, without checkpoints and buffers; a finished run there is never overwritten,
    unless the sweep's run is that run resumed to more steps.
    """
    from ..results.collect import collect as collect_runs
    from ..runs.folders import find_runs

    if into.exists() and not into.is_dir():
        raise UserError(f"{into} is a file, not a folder to copy runs into")
    if sweep.is_dir() and into.resolve().is_relative_to(sweep.resolve()):
        raise UserError(f"{into} is inside {sweep}: copy the runs to a folder outside it")
    if not find_runs([sweep]):
        raise UserError(f"no run folders (with a config.json) in {sweep}")
    done = collect_runs(sweep, into, dry_run=dry_run)
    verb = "would copy" if dry_run else "copied"
    for rel in done.copied:
        print(f"{verb} {rel} -> {into / rel}")
    for rel in done.replaced:
        print(f"{verb} {rel} -> {into / rel} (over an unfinished copy)")
    for rel, was, now in done.extended:
        print(f"{verb} {rel} -> {into / rel} (the same run, extended from {was:,} to {now:,} steps)")
    counts = [
        f"{len(done.copied) + len(done.replaced) + len(done.extended)} {'to copy' if dry_run else 'copied'}",
        f"{len(done.present)} already there",
    ]
    if done.kept:
        counts.append(f"{len(done.kept)} left as they were (see the warnings)")
    if done.unfinished:
        shown = ", ".join(f"{r.path} at {r.step:,} of {r.config.steps:,}" for r in done.unfinished[:3])
        more = f" and {len(done.unfinished) - 3} more" if len(done.unfinished) > 3 else ""
        counts.append(f"{len(done.unfinished)} not finished, not copied ({shown}{more})")
    print(f"aced collect: {'; '.join(counts)}")
