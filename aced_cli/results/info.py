"""``aced info``: one run at a glance, as (label, text) rows: its settings, curve, best and last evaluation,
wall time, and whether and how it resumes."""

from __future__ import annotations

import shlex
from pathlib import Path

from ..runs.folders import checkpoint_step, read_run
from ..runs.variants import format_value, label
from ..training.config import DEFAULTS, canonical, flag_of
from ..training.display import sparkline
from ..training.folder import describe_machine, resume_command

NOT_SHOWN_AS_CHANGED = ("env", "seed", "steps", "threads")  # shown in rows of their own, or not a setting of the maths


def run_facts(run: Path) -> list[tuple[str, str]]:
    """The rows ``aced info`` prints for the run folder ``run``."""
    r = read_run(run)
    evals = r.evals
    rows = [
        ("variant", label(r.config)),
        ("env, seed", f"{r.config.env}, seed {r.config.seed}"),
        ("steps", f"{r.step:,} of {r.config.steps:,}" + (" (finished)" if r.finished else "")),
    ]
    times = [row["time"] for row in r.rows if row.get("time") is not None]
    if times:
        rows.append(("wall time", f"{times[-1] / 60:.1f} min to step {int(r.rows[-1]['step']):,}"))
    if evals:
        best = max(evals, key=lambda e: e[1])
        rows += [
            ("evaluations", f"{len(evals)}, every {r.config.eval_every:,} steps"),
            ("best eval", f"{best[1]:,.1f} at step {best[0]:,}"),
            ("last eval", f"{evals[-1][1]:,.1f} at step {evals[-1][0]:,}"),
            ("curve", f"{sparkline([e[1] for e in evals])}  ({min(e[1] for e in evals):,.0f} to {best[1]:,.0f})"),
        ]
    else:
        rows.append(("evaluations", "none yet"))
    rows.append(("machine", _machine_text(r.machines)))
    rows.append(("resume", _resume_text(run, r)))
    if (run / "best.npz").is_file():
        rows.append(("evaluate", f"aced eval {shlex.quote(str(run / 'best.npz'))}"))
    defaults = DEFAULTS.to_dict()
    changed = [  # of the settings that change what the run computes (not --phi of a TD3 run)
        f"{flag_of(k)} {format_value(v)}"
        for k, v in canonical(r.config).to_dict().items()
        if k not in NOT_SHOWN_AS_CHANGED and v != defaults[k]
    ]
    rows.append(("settings", " ".join(changed) if changed else "the defaults"))
    return rows


def _machine_text(machines: list[dict]) -> str:
    if not machines:
        return "not recorded (config.json of an earlier version)"
    if len(machines) == 1 and machines[0]["from_step"] == 0:
        return describe_machine(machines[0])
    return "; ".join(f"from step {m['from_step']:,}: {describe_machine(m)}" for m in machines)


def _resume_text(run: Path, r) -> str:
    why = _not_resumable(run)
    if r.finished:
        if why is None:
            return f"finished; to train longer: {resume_command(run)} --steps N"
        if why:
            return f"finished; it cannot train longer: {why}"
        return "finished; no checkpoint.npz and buffer.npz here to train it longer from"
    if why is None:
        return f"yes, from step {r.step:,}: {resume_command(run)}"
    return f"no: {why or 'no checkpoint.npz and buffer.npz saved yet'}"


def _not_resumable(run: Path) -> str | None:
    """Why a resume of ``run`` would be refused: a file that is damaged, or "" where none is saved yet;
    None when its checkpoint and the buffer saved with it read."""
    from ..training.checkpoint import BUFFER, BUFFER_NEXT, CheckpointError, load_npz_meta

    checkpoint = run / "checkpoint.npz"
    step = checkpoint_step(run)
    if step is None:
        return f"{checkpoint} is not a readable checkpoint" if checkpoint.exists() else ""
    # the buffer saved with the checkpoint is buffer.npz, or buffer.next.npz where a save was cut short
    buffers = [run / name for name in (BUFFER_NEXT, BUFFER) if (run / name).exists()]
    for buffer in buffers:
        try:
            if load_npz_meta(buffer, kind="aced-buffer").get("step") == step:
                return None
        except CheckpointError:
            continue
    if not buffers:
        return f"{checkpoint} has no {BUFFER} beside it (the replay buffer saved with it)"
    return f"{buffers[-1]} is not a readable replay buffer of the checkpoint's step {step:,}"
