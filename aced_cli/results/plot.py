"""``aced plot``: learning curves of runs, one panel per env, one line per variant.

Runs of the same env and variant (seeds) become a mean line with a band: the std over
seeds, or a 95% Student-t interval of the mean (``ci``), as in the paper's Figure 2. Each
run is interpolated onto the group's grid within its own range, so runs of other lengths
or evaluation intervals still average where they overlap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..runs.folders import Run
from ..training.display import scaled
from .stats import t_quantile

# metric -> (progress.csv column, axis label)
METRICS = {
    "eval": ("eval_return_mean", "evaluation return"),
    "train": ("train_return", "training episode return"),
    "alpha": ("alpha", "alpha"),
    "regularizer": ("regularizer", "regularizer F (SAC: entropy)"),
    "grad-ratio": ("action_grad_ratio", "median |alpha dF/da| / |dQ/da|"),
    "param-grad-ratio": ("param_grad_ratio", "|regularizer part| / |critic part| of the actor's gradient"),
    "action-std": ("action_std", "median std of the policy's actions per state and dimension"),
}
XAXES = {"steps": ("step", "environment steps"), "time": ("time", "wall time (h)")}


@dataclass
class Curve:
    env: str
    label: str
    x: np.ndarray
    mean: np.ndarray
    lo: np.ndarray  # the band: mean - std or the interval's bounds
    hi: np.ndarray
    seeds: np.ndarray  # how many runs cover each x


def _series(run: Run, column: str, xcol: str) -> tuple[np.ndarray, np.ndarray]:
    pts = [(r[xcol], r[column]) for r in run.rows if r.get(xcol) is not None and r.get(column) is not None]
    if not pts:
        return np.empty(0), np.empty(0)
    x, y = np.array(pts, dtype=float).T
    if xcol == "time":
        x = x / 3600.0
    return x, y


def curve(
    env: str,
    name: str,
    runs: list[Run],
    metric: str = "eval",
    x: str = "steps",
    band: str = "std",
    points: int = 200,
) -> Curve | None:
    """The mean over ``runs`` of one metric and its band, on a grid of their x values: mean ± the std
    over seeds, or (``ci``) the 95% Student-t interval of the mean, t(n - 1) std / sqrt(n) over the
    n seeds at each x (a bootstrap of 3 seeds covers the mean far less than 95% of the time:
    docs/reproduction.md, "How wide the intervals are"). Values beyond float range become gaps."""
    if band not in ("std", "ci"):
        raise ValueError(f"unknown band '{band}': std or ci")
    column, xcol = METRICS[metric][0], XAXES[x][0]
    series = [s for s in (_series(r, column, xcol) for r in runs) if s[0].size]
    if not series:
        return None
    if x == "steps":  # the evaluation steps themselves (every run evaluates at multiples of its interval)
        grid = np.unique(np.concatenate([sx for sx, _ in series]))
    else:
        grid = np.linspace(min(sx.min() for sx, _ in series), max(sx.max() for sx, _ in series), points)
    values = np.full((len(series), grid.size), np.nan)
    mean, std = np.full(grid.size, np.nan), np.zeros(grid.size)
    with np.errstate(all="ignore"):  # a sum beyond float range is a gap, not a warning
        for i, (sx, sy) in enumerate(series):
            inside = (grid >= sx.min()) & (grid <= sx.max())
            values[i, inside] = np.interp(grid[inside], sx, sy)
        count = np.sum(~np.isnan(values), axis=0)
        for j in np.flatnonzero(count):  # (a time grid may have x's that no run covers)
            v = values[~np.isnan(values[:, j]), j]
            mean[j], std[j] = v.mean(), (v.std(ddof=1) if v.size > 1 else 0.0)
        if band == "ci":
            t = {n: t_quantile(0.975, n - 1) for n in set(count.tolist()) if n > 1}
            half = np.array([t.get(n, 0.0) for n in count]) * std / np.sqrt(np.maximum(count, 1))
        else:
            half = std
        lo, hi = mean - half, mean + half
    for a in (mean, lo, hi):
        a[~np.isfinite(a)] = np.nan
    return Curve(env, name, grid, mean, lo, hi, count)


def logged_by(metric: str) -> list[str]:
    """The algorithms whose progress.csv has a column for ``metric`` (every one logs the returns; TD3 no alpha)."""
    from ..agent import ALGORITHMS
    from ..training.folder import progress_columns

    column = METRICS[metric][0]
    return [name for name, a in ALGORITHMS.items() if column in progress_columns(a.logged, a.diagnostics)]


def curves(grouped: dict, metric: str = "eval", x: str = "steps", band: str = "std") -> list[Curve]:
    out = [curve(env, name, runs, metric, x, band) for (env, name), runs in grouped.items()]
    return [c for c in out if c is not None]


def save_png(
    found: list[Curve], path, metric: str = "eval", x: str = "steps", band: str = "std", title: str = ""
) -> None:
    """One matplotlib panel per env: each variant's mean line and its band, the variants in the
    order of ``found``, each in one colour across the panels."""
    try:
        from matplotlib.figure import Figure  # the OO API: no pyplot, no backend state
    except ImportError:
        raise ImportError("PNG plots need matplotlib: pip install 'aced-cli[plot]'") from None
    envs = sorted({c.env for c in found})
    labels = list(dict.fromkeys(c.label for c in found))
    colors = {name: f"C{i % 10}" for i, name in enumerate(labels)}
    ncol = min(3, len(envs))
    nrow = -(-len(envs) // ncol)
    fig = Figure(figsize=(4.6 * ncol, 3.6 * nrow), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    from matplotlib.ticker import EngFormatter

    band_text = "mean ± std over seeds" if band == "std" else "mean, 95% t interval"
    for ax, env in zip(axes, envs):
        for c in (c for c in found if c.env == env):
            n = int(c.seeds.max())
            ax.plot(c.x, c.mean, color=colors[c.label], lw=1.5, label=f"{c.label} ({n} seed{'s' * (n > 1)})")
            ax.fill_between(c.x, c.lo, c.hi, color=colors[c.label], alpha=0.2, lw=0)
        ax.set(title=env, xlabel=XAXES[x][1], ylabel=METRICS[metric][1])
        if x == "steps":
            ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 200k, not 200000
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best", title=band_text, title_fontsize=8)
    for ax in axes[len(envs) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


def save_profile_png(scores, taus: np.ndarray, curves: dict, bands: dict, path, title: str = "") -> None:
    """rliable's performance profiles (its ``plot_performance_profiles`` on our axes): per variant, the
    fraction of all its runs, over the tasks, whose normalised score is above each tau, with the 95%
    stratified bootstrap band; the dotted line at 1 is the baseline's mean."""
    from matplotlib.figure import Figure
    from rliable import plot_utils

    fig = Figure(figsize=(7.0, 4.4), layout="constrained")
    ax = fig.subplots()
    colors = {name: f"C{i % 10}" for i, name in enumerate(curves)}
    plot_utils.plot_performance_profiles(
        curves,
        taus,
        performance_profile_cis=bands,
        colors=colors,
        ax=ax,
        xlabel=f"normalised {scores.metric} return τ (1 = {scores.baseline}'s mean on the task)",
        ylabel="fraction of runs with score > τ",
        labelsize="medium",
        ticklabelsize="medium",
    )
    ax.axvline(1.0, color="0.5", ls=":", lw=1)
    handles, names = ax.get_legend_handles_labels()
    runs = {name: scores.matrices[name].shape[0] for name in curves}
    ax.legend(handles, [f"{name} ({runs[name]} runs a task)" for name in names], fontsize=8, title="95% bootstrap band")
    tasks = ", ".join(scores.tasks)
    ax.set_title(title or f"performance profiles over {len(scores.tasks)} tasks\n{tasks}", fontsize=9)
    fig.savefig(path, dpi=100)


MARKERS = "●■▲◆✚✖★◇"
STYLES = ("red", "blue", "green", "magenta", "cyan", "yellow", "bright_red", "bright_blue")


def text_panels(found: list[Curve], width: int = 64, height: int = 14, metric: str = "eval", x: str = "steps"):
    """The same panels for a terminal: rich Text, one marker and colour per variant, the band dotted."""
    from rich.text import Text

    labels = list(dict.fromkeys(c.label for c in found))
    style = {name: (MARKERS[i % len(MARKERS)], STYLES[i % len(STYLES)]) for i, name in enumerate(labels)}
    out = []
    for env in sorted({c.env for c in found}):
        mine = [c for c in found if c.env == env]
        ys = np.concatenate([np.r_[c.lo, c.hi] for c in mine])
        ys = ys[np.isfinite(ys)]
        lo, hi = (ys.min(), ys.max()) if ys.size else (0.0, 1.0)
        x0 = min(c.x.min() for c in mine)
        x1 = max(c.x.max() for c in mine)
        grid = [[(" ", None)] * width for _ in range(height)]

        def row(v, lo=lo, hi=hi):
            # in halves, so that hi - lo of values near the float maximum cannot overflow
            return height - 1 - int(round(scaled(v, lo, hi) * (height - 1)))

        for c in mine:
            marker, colour = style[c.label]
            cols = np.linspace(x0, x1, width)
            inside = (cols >= c.x.min()) & (cols <= c.x.max())
            for j in np.flatnonzero(inside):
                m, b0, b1 = (np.interp(cols[j], c.x, v) for v in (c.mean, c.lo, c.hi))
                if not np.isfinite([m, b0, b1]).all():
                    continue  # a gap in the curve
                for r in range(row(b1), row(b0) + 1):
                    if grid[r][j][0] == " ":
                        grid[r][j] = ("·", colour)
                grid[row(m)][j] = (marker, colour)
        text = Text(f"{env}: {METRICS[metric][1]} against {XAXES[x][1]}\n", style="bold")
        for r, line in enumerate(grid):
            tick = f"{hi:>9.4g} " if r == 0 else (f"{lo:>9.4g} " if r == height - 1 else " " * 10)
            text.append(tick + "│")
            for ch, colour in line:
                text.append(ch, style=colour)
            text.append("\n")
        x_fmt = (lambda v: f"{v:,.0f}") if x == "steps" else (lambda v: f"{v:.2f} h")  # noqa: E731
        left, right = x_fmt(x0), x_fmt(x1)
        text.append(" " * 10 + "└" + "─" * width + "\n")
        text.append(" " * 11 + left + " " * max(1, width - len(left) - len(right)) + right + "\n")
        for c in mine:
            marker, colour = style[c.label]
            text.append(f"           {marker} ", style=colour)
            n = int(c.seeds.max())
            text.append(f"{c.label} ({n} seed{'s' * (n > 1)})\n")
        out.append(text)
    return out
