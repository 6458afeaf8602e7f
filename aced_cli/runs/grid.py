"""A sweep folder's ``sweep.json``: the grid it ran (envs, seeds, the settings common to every run)
and the variants by name, merged over every sweep into that folder, so that ``aced report`` and
``aced plot`` name runs as their sweep named them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ..errors import AcedError, warn
from ..files import atomic_write
from ..training.config import DEFAULTS, RENAMED
from ..training.folder import RunFolderError
from .folders import checked_setting
from .variants import Variant


# declared here, beside write_grid that raises it; the sweep (sweeps/) raises it too, from above
class SweepError(AcedError, ValueError):
    """A sweep that cannot start, with one sentence saying why."""


def write_grid(out: Path, envs, variants: list[Variant], seeds, common: dict) -> None:
    """Record the grid in OUT/sweep.json (variants merged with those of earlier sweeps into OUT)."""
    path = out / "sweep.json"
    known = {}
    if path.exists():
        try:
            known = json.loads(path.read_text(encoding="utf-8")).get("variants", {})
            if not isinstance(known, dict):
                raise TypeError("its variants are not an object")
        except (OSError, ValueError, AttributeError, TypeError) as exc:  # ValueError: bad JSON or not UTF-8
            # it records the variants of earlier sweeps into OUT: never overwrite it unread
            raise SweepError(f"{path} cannot be read ({exc}); repair it or move it away") from None
    for v in variants:
        mine = {k: (list(x) if isinstance(x, tuple) else x) for k, x in v.overrides.items()}
        if v.name in known and known[v.name] != mine:
            raise SweepError(
                f"{out} already has a variant '{v.name}' with other settings ({known[v.name]}); "
                "give yours another name or sweep into another --out"
            )
        known[v.name] = mine
    out.mkdir(parents=True, exist_ok=True)
    grid = {
        "envs": list(envs),
        "seeds": list(seeds),
        "variants": known,
        "common": {k: (list(x) if isinstance(x, tuple) else x) for k, x in common.items()},
    }
    atomic_write(path, json.dumps(grid, indent=2))  # a refused write is one sentence naming the file


def known_variants(out: Path) -> list[Variant]:
    """The variants recorded in a sweep folder's sweep.json ([] without one, or, with a warning,
    without a readable one: the runs are then named by their settings)."""
    path = Path(out) / "sweep.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return [
            Variant(name, {RENAMED.get(k, k): tuple(x) if isinstance(x, list) else x for k, x in o.items()})
            for name, o in data.get("variants", {}).items()
        ]
    except FileNotFoundError:
        return []
    except (OSError, ValueError, AttributeError, TypeError) as exc:  # ValueError: bad JSON or not UTF-8
        reason = "not UTF-8 text" if isinstance(exc, UnicodeDecodeError) else str(exc).splitlines()[0][:80]
        warn(f"{path} cannot be read ({reason}); runs are named by their settings")
        return []


def known_variants_near(paths) -> list[Variant]:
    """The variants of every sweep.json in or above ``paths``, so that runs are named as their sweep
    named them. A variant whose settings no run can have, or a sweep.json that cannot be read, names
    nothing, with a warning: the runs are then named by their settings."""
    found = []
    for d in map(Path, paths):
        files = set(d.rglob("sweep.json")) | {p / "sweep.json" for p in [d, *d.parents]}
        for f in sorted(files):
            if f.is_file():
                found += known_variants(f.parent)
    known = {f.name for f in dataclasses.fields(DEFAULTS)}
    usable = []
    for v in found:
        try:
            if not isinstance(v.overrides, dict):
                raise RunFolderError(f"sweep.json variant '{v.name}': its settings are not an object")
            unknown = sorted(set(v.overrides) - known)
            if unknown:
                raise RunFolderError(f"sweep.json variant '{v.name}': no setting is named '{unknown[0]}'")
            for name, value in v.overrides.items():
                checked_setting(name, value, f"sweep.json variant '{v.name}'")
        except RunFolderError as exc:
            warn(f"{exc}; runs are named without this variant")
            continue
        usable.append(v)
    return usable
