"""The checks of a sweep before any of its runs starts: settings that change nothing, and runs too large
for this machine. A sweep of hours should fail in its first second, not in its tenth run."""

from __future__ import annotations

from ..errors import UserError, warn
from ..training.config import flag_of, inert_settings
from ..training.envs import env_spaces
from ..training.memory import check_memory, check_update_memory
from ..training.video import mujoco_gl_errors


def refuse_inert_settings(chosen, common: dict) -> None:
    """A setting that changes nothing is refused in an inline variant's own flags, and in the options
    for every run when it changes nothing for any of them (``--atoms`` with only sg variants); one
    that changes nothing for some of them gets a warning naming those."""
    inert = {v.name: inert_settings(v.config(**common)) for v in chosen}
    for v in chosen:
        own = [name for name in v.overrides if name in inert[v.name]]
        if own:
            raise UserError(f"variant '{v.name}': {inert[v.name][own[0]]}")
    for name in common:
        idle = [v.name for v in chosen if name in inert[v.name]]
        if len(idle) == len(chosen):
            raise UserError(f"{inert[idle[0]][name]} (in every variant of this sweep)")
        if idle:
            warn(f"{flag_of(name)} changes nothing in the runs of {', '.join(idle)} ({inert[idle[0]][name]})")


def check_sweep_memory(specs) -> None:
    """Refuse, before any run starts, a run whose buffer or update would fill more than half the memory:
    each run is an ``aced train --force`` (the force is for its folder), which would not check it."""
    with mujoco_gl_errors():
        spaces = {env: env_spaces(env) for env in {s.config.env for s in specs}}
    for s in specs:
        obs_dim, act_dim = spaces[s.config.env]["obs_dim"], spaces[s.config.env]["act_dim"]
        check_update_memory(s.config, obs_dim, act_dim)
        check_memory(min(s.config.buffer_size, s.config.steps), obs_dim, act_dim, force=False)
