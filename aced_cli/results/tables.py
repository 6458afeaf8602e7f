"""``aced report``'s output: the report (``report.build``) as rich tables, markdown, CSV or JSON,
with the notes that say what each figure is."""

from __future__ import annotations

import csv
import io

import numpy as np

from ..training.folder import describe_machine
from .report import (
    METRICS,
    PAPER_BASELINE,
    PAPER_HORIZON,
    PAPER_SOURCE,
    PAPER_TABLE3,
    Report,
    average_over_shared_tasks,
    env_family,
    paper_ratio,
)
from .stats import INTERVAL


def _ms(mean, std) -> str:
    if mean is None:
        return "-"
    return f"{mean:,.0f} ± {std:,.0f}" if std is not None else f"{mean:,.0f}"


def _ratio_text(r) -> str:
    if r is None:
        return "-"
    ratio, lo, hi = r
    return f"{ratio:.0f}% [{lo:.0f}, {hi:.0f}]" if lo is not None else f"{ratio:.0f}%"


def _paper(label_: str, env: str, baseline: str) -> str:
    v = paper_ratio(label_, env, baseline)
    return "-" if v is None else f"{v:.1f}%"


def machines(report: Report) -> list[str]:
    """Every machine the report's runs ran on (as config.json records it), in words, in the order met."""
    seen: dict[str, None] = {}
    for g in report.groups:
        for s in g.scores:
            seen.update(dict.fromkeys(describe_machine(m) for m in s.run.machines))
    return list(seen)


def _hours(g, known: list[str]) -> str:
    """A cell's mean hours, and where the report's runs ran on several machines, the numbers of its own
    ("0.93 [1,2]": the notes list them)."""
    mean = g.stats("hours")[0]
    if mean is None:
        return "-"
    if len(known) < 2:
        return f"{mean:.2f}"
    mine = {known.index(describe_machine(m)) + 1 for s in g.scores for m in s.run.machines}
    return f"{mean:.2f}" + (f" [{','.join(map(str, sorted(mine)))}]" if mine else "")


def _marked(report: Report) -> bool:
    """Whether a cell has a mark: the first table's last column is shown only then (the notes say what each means)."""
    return any(g.marks for g in report.groups)


def group_header(report: Report) -> list[str]:
    return GROUP_HEADER + (["marks"] if _marked(report) else [])


def group_rows(report: Report) -> list[list[str]]:
    rows = []
    known = machines(report)
    marked = _marked(report)
    for g in report.groups:
        seeds = ",".join(map(str, g.seeds))
        reached = min((s.reached for s in g.scores), default=0)
        rows.append(
            [
                g.env,
                g.label,
                f"{len(g.scores)} ({seeds})",
                _ms(*g.stats("best")[:2]),
                _ms(*g.stats("final")[:2]),
                _ms(*g.stats("auc")[:2]),
                f"{reached:,}",
                _hours(g, known),
                *([g.marks] if marked else []),
            ]
        )
    return rows


GROUP_HEADER = ["env", "variant", "seeds", "best", "final", "AUC", "evaluated to", "hours"]


def table3_rows(report: Report) -> list[list[str]]:
    """Variants x envs: our ratio [95% interval] and the paper's; an average column and row."""
    envs = report.envs
    marks = {(g.label, g.env): g.marks for g in report.groups}
    rows = []
    per_env: dict[str, list[tuple[str, float]]] = {e: [] for e in envs}
    for lab in report.labels:
        if lab == report.baseline:
            continue
        cells = [lab]
        for e in envs:
            r = report.ratios.get((lab, e))
            if r is not None:
                per_env[e].append((lab, r[0]))
            # a ratio of cells that are short or unfinished carries their marks
            mark = "".join(sorted(set(marks.get((lab, e), "") + marks.get((report.baseline, e), "")), key="†*∅".index))
            cells.append(f"{_ratio_text(r)}{mark if r is not None else ''} / {_paper(lab, e, report.baseline)}")
        ours, paper, _ = average_over_shared_tasks(report, lab)
        cells.append(("-" if ours is None else f"{ours:.0f}%") + " / " + ("-" if paper is None else f"{paper:.1f}%"))
        rows.append(cells)
    if len(rows) > 1:
        # per env, over the variants both sides have (as the column over the tasks)
        cells = ["average"]
        for e in envs:
            both = [lab for lab, _ in per_env[e] if paper_ratio(lab, e, report.baseline) is not None]
            mine = [r for lab, r in per_env[e] if lab in both] if both else [r for _, r in per_env[e]]
            paper = f"{np.mean([paper_ratio(lab, e, report.baseline) for lab in both]):.1f}%" if both else "-"
            cells.append((f"{np.mean(mine):.0f}%" if mine else "-") + f" / {paper}")
        cells.append("")  # an average over variants and tasks at once would weigh unlike cells alike
        rows.append(cells)
    return rows


_METRIC_WORDS = {"final": "last evaluation", "auc": "area under the curve"}


def table3_header(report: Report) -> list[str]:
    """Says where our cells measure what the paper's do not: another metric, another horizon."""
    ours, paper = ("ours", "paper") if report.metric == "best" else (f"ours ({report.metric})", "paper (best)")
    if report.horizon != PAPER_HORIZON:
        paper += f" at {PAPER_HORIZON // 1000}k"
    return ["variant"] + [f"{e}: {ours} / {paper}" for e in report.envs] + [f"average: {ours} / {paper}"]


def notes(report: Report) -> list[str]:
    out = [
        f"best, final, AUC: mean ± std over seeds of the evaluation return; horizon {report.horizon:,} steps; "
        "hours: mean wall time to the last evaluation within it.",
        f"{report.metric}: {METRICS[report.metric]}; the ratio is 100 x the variant's mean over "
        f"{report.baseline}'s mean, [{INTERVAL}] (none below 2 seeds each or where a mean is not positive).",
        f"paper: {PAPER_SOURCE}"
        + ("." if report.baseline == PAPER_BASELINE else f"; no paper figure beside ratios over {report.baseline}."),
    ]
    labels = [lab for lab in report.labels if lab != report.baseline]
    averaged = {lab: average_over_shared_tasks(report, lab)[2] for lab in labels}
    tasks = sorted({env_family(e) for envs in averaged.values() for e in envs})
    if tasks:
        out.append(
            "average: ours over the tasks that both we and the paper have for the variant ("
            + ", ".join(tasks)
            + "), the paper's over the same tasks, not its own average over its six; the average row "
            "likewise over the variants both have."
        )
    foreign = [e for e in report.envs if all(paper_ratio(lab, e) is None for lab in PAPER_TABLE3)]
    if foreign:
        out.append(
            f"{', '.join(foreign)}: not a task of the paper's Table 3, so no paper figure"
            + (" and not in the averages." if tasks else ".")
        )
    differ = []
    if report.metric != "best":
        differ.append(f"of the best return, ours of the {_METRIC_WORDS[report.metric]}")
    if report.horizon != PAPER_HORIZON:
        differ.append(f"at {PAPER_HORIZON:,} steps, ours at {report.horizon:,}")
    if differ and report.baseline == PAPER_BASELINE:
        out.append(f"the paper's ratios are {'; '.join(differ)}: a yardstick, not the same measurement.")
    if report.shared:
        from ..runs.variants import format_value
        from ..training.config import flag_of

        out.append(
            "every run: "
            + ", ".join(f"{flag_of(k)} {format_value(v)}" for k, v in report.shared.items())
            + " (not the defaults)."
        )
    marks = "".join(g.marks for g in report.groups)
    if "†" in marks:
        out.append("† a run of this cell was evaluated for fewer steps than the horizon: its figures stop there.")
    if "*" in marks:
        out.append("* a run of this cell is unfinished (still running, or stopped: aced sweep resumes it).")
    if "∅" in marks:
        out.append("∅ a run of this cell has no evaluation yet (counted in seeds, not in the figures).")
    if report.metric == "best":
        out += untrained_best_note(report)
    out += machine_notes(report)
    if report.groups and not any(g.label == report.baseline for g in report.groups):
        out.append(f"no '{report.baseline}' runs found: no ratios (--baseline names another variant).")
    return out


def untrained_best_note(report: Report) -> list[str]:
    """The runs whose best evaluation is the untrained policy's (before any update): their best says
    what the initial policy earns, not what the run learned."""
    early = [(g, s) for g in report.groups for s in g.scores if s.best_untrained]
    if not early:
        return []
    runs = ", ".join(
        f"{g.env} {g.label} seed {s.run.config.seed} (step {s.best_step:,}, before its first update at "
        f"{s.run.config.learning_starts + 1:,})"
        for g, s in early
    )
    return [
        f"best before any update: {runs}. That best is the untrained policy's evaluation during the random "
        "warm-up: the run learned nothing that did better within the horizon."
    ]


def machine_notes(report: Report) -> list[str]:
    """What machines the hours are of: one, or the numbered list the hours cells refer to; and how many
    runs do not say (made by a version that did not record it)."""
    known = machines(report)
    runs = [s.run for g in report.groups for s in g.scores]
    silent = sum(not r.machines for r in runs)
    unsaid = (
        f"; {silent} of the {len(runs)} runs do not record their machine (made by an earlier version)"
        if silent and known
        else ""
    )
    if len(known) == 1:
        return [f"hours: on {known[0]}{unsaid}."]
    if known:
        listed = "; ".join(f"[{i}] {text}" for i, text in enumerate(known, 1))
        return [f"hours: from {len(known)} machines, numbered beside each cell's hours: {listed}{unsaid}."]
    return []


# ---------------------------------------------------------------------------
# Across tasks: rliable's aggregate (``aggregate.aggregate``)


def _estimate(e) -> str:
    return "-" if e is None else f"{e.value:.2f} [{e.lo:.2f}, {e.hi:.2f}]"


def aggregate_header(agg) -> list[str]:
    return ["variant", "runs x tasks", "IQM", "median", "mean", "optimality gap", f"P(variant > {agg.scores.baseline})"]


def aggregate_rows(agg) -> list[list[str]]:
    rows = []
    for lab, est in agg.estimates.items():
        runs, tasks = agg.scores.matrices[lab].shape
        cells = [_estimate(est[name]) for name in ("iqm", "median", "mean", "optimality_gap")]
        rows.append([lab, f"{runs} x {tasks}", *cells, _estimate(agg.improvement.get(lab))])
    return rows


def aggregate_notes(agg) -> list[str]:
    sc, base = agg.scores, agg.scores.baseline
    runs = ", ".join(f"{lab} {m.shape[0]}" for lab, m in sc.matrices.items())
    out = [
        f"normalised score: each run's {sc.metric} (as above, within {sc.horizon:,} steps) over {base}'s mean "
        f"{sc.metric} on the same task, so 1 is {base}'s mean; a variant's mean score on a task is "
        "its ratio in Table 3 / 100, and the mean here the average of those ratios over these tasks / 100.",
        f"tasks: {', '.join(sc.tasks)}; runs per task: {runs}.",
        "IQM: the mean of the middle 50% of all the runs' scores, over the tasks at once; median and mean: of "
        f"the tasks' mean scores; optimality gap: 1 - the mean of min(score, 1), how far the runs fall short of "
        f"{base}'s mean (0: none does); P(variant > {base}): the chance that a run of the variant scores above "
        f"a run of {base} on the same task (Mann-Whitney U / (n m)), averaged over the tasks (0.5: neither ahead).",
        f"computed by rliable {agg.version} (Agarwal et al., NeurIPS 2021, https://arxiv.org/abs/2108.13264): "
        f"[95% stratified bootstrap percentile interval, the runs resampled within each task, {agg.reps:,} "
        "resamples, NumPy's global generator seeded 0].",
    ]
    if sc.left_out:
        out.append("not in the aggregate: " + "; ".join(sc.left_out) + ".")
    return out


def aggregate_json(agg) -> dict:
    sc = agg.scores
    return {
        "metric": sc.metric,
        "baseline": sc.baseline,
        "horizon": sc.horizon,
        "normalised_by": f"{sc.baseline}'s mean {sc.metric} on each task",
        "tasks": sc.tasks,
        "interval": f"95% stratified bootstrap percentile interval (rliable {agg.version}), runs resampled "
        "within each task",
        "reps": agg.reps,
        "variants": {
            lab: {
                **{name: vars(e) for name, e in est.items()},
                "probability_of_improvement": vars(agg.improvement[lab]) if lab in agg.improvement else None,
                "runs_per_task": int(sc.matrices[lab].shape[0]),
                # per task, each run's seed and normalised score, in the order rliable got them
                "scores": {
                    env: [
                        {"seed": seed, "score": float(sc.matrices[lab][i, j])}
                        for i, seed in enumerate(sc.seeds[lab][env])
                    ]
                    for j, env in enumerate(sc.tasks)
                },
            }
            for lab, est in agg.estimates.items()
        },
        "left_out": sc.left_out,
        "notes": aggregate_notes(agg),
    }


def markdown(report: Report, agg=None) -> str:
    def table(header, rows):
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)

    parts = [table(group_header(report), group_rows(report))]
    rows = table3_rows(report)
    if rows:
        parts.append(table(table3_header(report), rows))
    parts.append("\n".join(f"- {n}" for n in notes(report)))
    if agg is not None:
        parts.append(table(aggregate_header(agg), aggregate_rows(agg)))
        parts.append("\n".join(f"- {n}" for n in aggregate_notes(agg)))
    return "\n\n".join(parts) + "\n"


def to_csv(report: Report) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(
        [
            "env",
            "variant",
            "seeds",
            "n",
            "best_mean",
            "best_std",
            "final_mean",
            "final_std",
            "auc_mean",
            "auc_std",
            "evaluated_to",
            "hours_mean",
            "marks",
            f"ratio_{report.metric}_pct",
            "ratio_lo",
            "ratio_hi",
            "paper_ratio_pct",
            "machines",
        ]
    )
    num = lambda v: "" if v is None else f"{v:.6g}"  # noqa: E731
    for g in report.groups:
        r = report.ratios.get((g.label, g.env), (None, None, None))
        paper = paper_ratio(g.label, g.env, report.baseline)
        w.writerow(
            [
                g.env,
                g.label,
                " ".join(map(str, g.seeds)),
                len(g.scores),
                *[num(x) for m in ("best", "final", "auc") for x in g.stats(m)[:2]],
                min((s.reached for s in g.scores), default=0),
                num(g.stats("hours")[0]),
                g.marks,
                *map(num, r),
                num(paper),
                "; ".join(dict.fromkeys(describe_machine(m) for s in g.scores for m in s.run.machines)),
            ]
        )
    return buf.getvalue()


def to_json(report: Report, agg=None) -> dict:
    def stats(g, m):
        mean, std, n = g.stats(m)
        return {"mean": mean, "std": std, "n": n}

    return {
        "horizon": report.horizon,
        "metric": report.metric,
        "metric_means": METRICS[report.metric],
        "baseline": report.baseline,
        "ratio_interval": INTERVAL,
        "paper_source": PAPER_SOURCE,
        "paper_horizon": PAPER_HORIZON,
        "groups": [
            {
                "env": g.env,
                "variant": g.label,
                "seeds": g.seeds,
                "marks": g.marks,
                **{m: stats(g, m) for m in METRICS},
                "hours": stats(g, "hours"),
                "ratio": dict(zip(("pct", "lo", "hi"), report.ratios[(g.label, g.env)]))
                if (g.label, g.env) in report.ratios
                else None,
                "paper_ratio_pct": paper_ratio(g.label, g.env, report.baseline),
            }
            for g in report.groups
        ],
        "averages": {
            lab: dict(zip(("pct", "paper_pct", "envs"), average_over_shared_tasks(report, lab)))
            for lab in report.labels
            if lab != report.baseline
        },
        "runs": [
            {
                "path": str(s.run.path),
                "env": g.env,
                "variant": g.label,
                "seed": s.run.config.seed,
                "steps": s.run.step,
                "total_steps": s.run.config.steps,
                "finished": s.run.finished,
                "evaluated_to": s.reached,
                "best": s.best,
                "best_step": s.best_step,
                "final": s.final,
                "auc": s.auc,
                "hours": s.hours,
                "machines": s.run.machines,
            }
            for g in report.groups
            for s in g.scores
        ],
        **({"aggregate": aggregate_json(agg)} if agg is not None else {}),
    }


def print_rich(report: Report, console, show_runs: bool = False, agg=None) -> None:
    from rich.table import Table

    t = Table(title=f"aced report: {len(report.groups)} cells, horizon {report.horizon:,} steps", header_style="bold")
    for col in group_header(report):
        t.add_column(col, justify="right" if col in ("best", "final", "AUC", "evaluated to", "hours") else "left")
    for row in group_rows(report):
        t.add_row(*row)
    console.print(t)
    rows = table3_rows(report)
    if rows:
        t3 = Table(
            title=f"Table 3: each variant / {report.baseline}, {report.metric} ({METRICS[report.metric]})",
            header_style="bold",
        )
        for col in table3_header(report):
            t3.add_column(col)
        for row in rows:
            t3.add_row(*row)
        console.print(t3)
    if show_runs:
        tr = Table(title="runs", header_style="bold")
        for col in ("run", "seed", "steps", "best", "final", "AUC"):
            tr.add_column(col)
        f = lambda v: "-" if v is None else f"{v:,.0f}"  # noqa: E731
        for g in report.groups:
            for s in g.scores:
                tr.add_row(
                    str(s.run.path),
                    str(s.run.config.seed),
                    f"{s.run.step:,}/{s.run.config.steps:,}",
                    f(s.best),
                    f(s.final),
                    f(s.auc),
                )
        console.print(tr)
    for n in notes(report):
        console.print(n, highlight=False, markup=False)
    if agg is not None:
        ta = Table(
            title=f"Across tasks: rliable's aggregate of the scores normalised by {agg.scores.baseline}'s mean "
            f"{agg.scores.metric}",
            header_style="bold",
        )
        for col in aggregate_header(agg):
            ta.add_column(col, justify="left" if col == "variant" else "right")
        for row in aggregate_rows(agg):
            ta.add_row(*row)
        console.print(ta)
        for n in aggregate_notes(agg):
            console.print(n, highlight=False, markup=False)
