"""``aced bandit``: the continuous-armed bandit of the paper's Figure 1, from the command line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from ..errors import UserError


def _bandit_opt(name: str):
    """An option of ``aced bandit`` whose default and help are those of BanditConfig's field ``name``."""
    from ..bandit import config as bandit_config  # the settings alone: the solver and the learner load at run time

    default = bandit_config.default_of(name)
    if name == "alphas":  # one comma list on the command line
        default = bandit_config.format_alphas(default)
    return typer.Option(default, help=bandit_config.help_of(name))


def bandit(
    alpha: str = _bandit_opt("alphas"),
    reward: str = _bandit_opt("reward"),
    phi: str = _bandit_opt("phi"),
    reg: str = _bandit_opt("reg"),
    policy: str = _bandit_opt("policy"),
    steps: int = _bandit_opt("steps"),
    smoothing: float = _bandit_opt("smoothing"),
    seed: int = _bandit_opt("seed"),
    grid: int = _bandit_opt("grid"),
    plot: Optional[Path] = typer.Option(
        None,
        help="also save the panels as a PNG, PDF or SVG (.png when the name has no suffix; "
        "needs matplotlib: pip install 'aced-cli\\[plot]')",
    ),
    as_json: bool = typer.Option(
        False, "--json", help="print JSON (one object, a list for several alphas) instead of plots"
    ),
):
    """The continuous-armed bandit of Figure 1: the exact regularized optimum and a learned policy."""
    from .. import bandit as bd
    from ..files import IMAGE_SUFFIXES, check_output_file
    from ..training.display import console

    if seed < 0:
        raise UserError(f"--seed must be a non-negative integer, got {seed}")
    if plot is not None:
        try:
            import matplotlib  # noqa: F401  (checked before the work; bandit.save_plot uses it)
        except ImportError:
            raise UserError("--plot needs matplotlib: pip install 'aced-cli[plot]'") from None
        plot = check_output_file(plot, "--plot", IMAGE_SUFFIXES, default_suffix=".png")
    try:
        config = bd.BanditConfig(
            reward=reward.strip().lower(),
            phi=phi,
            reg=reg.strip().lower(),
            alphas=bd.parse_alphas(alpha),
            policy=policy.strip().lower(),
            steps=steps,
            smoothing=smoothing,
            grid=grid,
            seed=seed,
        )
    except ValueError as exc:
        raise UserError(str(exc)) from None
    panels = bd.run(config)
    if plot is not None:
        bd.save_plot(panels, config.reward, plot, title=f"{config.reward} reward, {config.reg}, {config.phi}")
    if as_json:
        print(json.dumps(bd.to_json(config, panels)))
        return
    out = console(highlight=False)  # in a pipe as wide as a line needs: no path is cut in two
    bd.print_panels(config, panels, out)
    if plot is not None:
        out.print(f"plot: {plot}", markup=False, soft_wrap=True)
