"""Named variants of a run (the paper's Table 3 presets, SAC, TD3, DDPG) and ``aced train`` flags as settings,
read by the same ``parse_setting`` as ``aced train`` itself.

A variant is a name and the settings it changes from the defaults. ``aced sweep`` runs
variants; ``aced report`` names the runs it finds by the variant their settings match.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
import shlex
from dataclasses import dataclass

from ..errors import AcedError
from ..training.config import (
    DEFAULTS,
    ConfigError,
    TrainConfig,
    canonical,
    flag_of,
    format_value,
    is_switch,
    parse_setting,
)


@dataclass(frozen=True)
class Variant:
    name: str
    overrides: dict  # TrainConfig field -> value, applied over the defaults
    about: str = ""

    def config(self, **common) -> TrainConfig:
        return dataclasses.replace(DEFAULTS, **{**common, **self.overrides})

    def flags(self) -> str:
        return " ".join(as_flags(self.overrides)) or "(defaults)"


# Table 3 of the paper: policy architecture x phi, all with N = 2 and automatic alpha.
PRESETS = {
    v.name: v
    for v in (
        Variant("dm-power-0.25", {}, "the defaults: Dirac mixture, power-0.25 (Table 3)"),
        Variant("dm-log", {"phi": "log"}, "Dirac mixture, log (Table 3)"),
        Variant("sg-power-0.25", {"policy": "sg"}, "squashed Gaussian, power-0.25 (Table 3)"),
        Variant("sg-log", {"policy": "sg", "phi": "log"}, "squashed Gaussian, log (Table 3)"),
        Variant(
            "sac",
            {"reg": "entropy", "policy": "sg", "n_samples": 1},
            "SAC: entropy, squashed Gaussian, one sample per state",
        ),
        Variant(
            "dm-spread",
            {"target_of": "spread"},
            "the defaults, alpha holding the samples' spread instead of F (not the paper's; docs/reproduction.md)",
        ),
        # the authors' released settings, of https://github.com/MIRALab-USTC/RL-ACED: the init of
        # mbrl/torch_modules/linear.py and utils.py (fanin_init), N = 32 of configs/aceb/aceb.json (sample_number),
        # their SAC of configs/sac.json with the same init
        Variant(
            "dm-fanin",
            {"init": "fanin"},
            "the defaults with the authors' initialisation (He-uniform weights; docs/reproduction.md)",
        ),
        Variant(
            "sac-fanin",
            {"reg": "entropy", "policy": "sg", "n_samples": 1, "init": "fanin"},
            "SAC with the authors' initialisation, as their released SAC",
        ),
        Variant(
            "dm-centred",
            {"bonus": "centred"},
            "the defaults, the critics' bonus alpha (F(s') - T) instead of alpha F(s') (not the paper's)",
        ),
        Variant(
            "authors",
            {"init": "fanin", "n_samples": 32},
            "the authors' released settings: their initialisation, N = 32, the critics scoring all 32",
        ),
        Variant("td3", {"algo": "td3"}, "TD3 (Fujimoto et al., 2018): the paper's Figure 2 baseline"),
        Variant("ddpg", {"algo": "ddpg"}, "DDPG as re-tuned by Fujimoto et al. (2018): Figure 2 baseline"),
        Variant("nf", {"policy": "nf"}, "ACED-NF: normalizing flow, power-0.25 (Table 4)"),
        Variant(
            "sac-nf", {"reg": "entropy", "policy": "nf", "n_samples": 1}, "SAC-NF: entropy, normalizing flow (Table 4)"
        ),
    )
}
GROUPS = {
    "table3": ("dm-log", "sg-log", "dm-power-0.25", "sg-power-0.25", "sac"),
    "figure2": ("dm-power-0.25", "sac", "td3", "ddpg"),
}

# the aced train options the sweep sets itself in every run's command, and what to use instead; the rest
# of a run's settings may be given as train flags
SWEEP_SETS = {
    "env": "use aced sweep --envs",
    "seed": "use aced sweep --seeds",
    "threads": "use aced sweep --threads",
    "out": "use aced sweep --out",
    "resume": "running the same aced sweep again resumes its runs",
    "force": "running the same aced sweep again resumes its runs",
}
GRID_FIELDS = ("env", "seed", "threads")  # the settings among them
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


class VariantError(AcedError, ValueError):
    """Bad variant or train flags, with one sentence saying why."""


def as_flags(settings: dict) -> list[str]:
    """Settings as ``aced train`` arguments: ``{"n_samples": 32, "joint": True}`` -> ``["--n", "32", "--joint"]``."""
    out = []
    for k, v in settings.items():
        flag = flag_of(k)
        if is_switch(k):
            out += [flag] if v else []
        else:
            out += [flag, format_value(v)]
    return out


def parse_train_flags(args: list[str] | str, where: str = "") -> dict:
    """``["--phi", "log", "--n=32"]`` (or one string) as settings ``{"phi": "log", "n_samples": 32}``,
    each value read by ``parse_setting`` as ``aced train`` reads it. A flag given twice is refused rather
    than read as its last value."""
    at = f" in {where}" if where else ""
    if isinstance(args, str):
        try:
            args = shlex.split(args)
        except ValueError as exc:  # shlex: "No closing quotation", "No escaped character"
            why = "a quote is not closed" if "quotation" in str(exc) else "it ends in a backslash that escapes nothing"
            raise VariantError(f"cannot read the flags{at} ({args}): {why}") from None
    names = {flag_of(f.name)[2:]: f.name for f in dataclasses.fields(TrainConfig)}
    known = [flag for flag, name in names.items() if name not in GRID_FIELDS]
    settings, i = {}, 0
    while i < len(args):
        arg = args[i]
        if not arg.startswith("--"):
            raise VariantError(f"expected an aced train option such as --phi{at}, got '{arg}'")
        flag, eq, value = arg[2:].partition("=")
        if flag in SWEEP_SETS:
            raise VariantError(f"--{flag}{at}: the sweep sets it ({SWEEP_SETS[flag]})")
        name = names.get(flag)
        if name is None:
            close = difflib.get_close_matches(flag, known, n=1)
            hint = f" (did you mean --{close[0]}?)" if close else ""
            raise VariantError(f"unknown aced train option --{flag}{at}{hint}")
        if name in settings:
            raise VariantError(f"--{flag}{at} is given twice; give it once")
        if is_switch(name):  # such as --joint
            if eq:
                raise VariantError(f"--{flag}{at} is a switch and takes no value")
            settings[name] = True
            i += 1
            continue
        if not eq:
            if i + 1 >= len(args):
                raise VariantError(f"--{flag}{at} needs a value")
            i += 1
            value = args[i]
        try:
            settings[name] = parse_setting(name, value)
        except ConfigError as exc:
            raise VariantError(str(exc)) from None
        i += 1
    return settings


def parse_variants(texts: list[str]) -> list[Variant]:
    """Variants from ``--variants`` values: comma lists of preset or group names, or one inline
    ``NAME=FLAGS`` each (e.g. ``dm-n32=--n 32 --n-q 2``)."""
    out: dict[str, Variant] = {}

    def add(v: Variant):
        if v.name in out and out[v.name] != v:
            raise VariantError(f"variant '{v.name}' is given twice with different settings")
        out[v.name] = v

    for text in texts:
        name, eq, flags = text.partition("=")
        if eq:
            name = name.strip()
            check_name(name)
            settings = parse_train_flags(flags, where=f"variant '{name}'")
            if name in PRESETS and settings == PRESETS[name].overrides:
                add(PRESETS[name])  # the preset written out, as a sweep's command from before it was one
                continue
            if name in PRESETS or name in GROUPS:
                raise VariantError(f"'{name}' is a preset; give your inline variant another name")
            add(Variant(name, settings, "inline"))
            continue
        for item in (t.strip() for t in text.split(",")):
            if not item:
                continue
            if item in GROUPS or item in PRESETS:
                for member in members(item):
                    add(PRESETS[member])
            else:
                names = list(PRESETS) + list(GROUPS)
                close = difflib.get_close_matches(item, names, n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise VariantError(
                    f"unknown variant '{item}'{hint}; aced sweep --list shows them, "
                    "or write one inline as NAME='--flag value ...'"
                )
    if not out:
        raise VariantError("no variants given")
    return list(out.values())


def check_name(name: str) -> None:
    """Refuse an inline variant's name that cannot name its runs' folder, saying what is wrong with it."""
    if _NAME.match(name):
        return
    if not name:
        raise VariantError("an inline variant needs a name before '=': NAME='--flag value ...'")
    if name in (".", ".."):
        folder = "this folder" if name == "." else "the folder above"
        raise VariantError(
            f"variant name '{name}' names {folder}, not a folder of its own: start it with a letter or a digit"
        )
    bad = next((c for c in name if not re.match(r"[A-Za-z0-9_.+-]", c)), None)
    if bad is not None:
        raise VariantError(
            f"variant name '{name}' holds '{bad}': a name is letters, digits and . _ + - (it names a folder)"
        )
    raise VariantError(f"variant name '{name}' must start with a letter or a digit, not '{name[0]}'")


def members(item: str) -> tuple[str, ...]:
    """The variant names a name stands for: a group's members, or the name itself."""
    return GROUPS.get(item, (item,))


def variant_names(text: str) -> list[str]:
    """The variant names of a comma-separated list of names and groups (``figure2,nf``), each once, in order."""
    names: list[str] = []
    for item in (t.strip() for t in text.split(",")):
        names += [name for name in (members(item) if item else ()) if name not in names]
    if not names:
        raise VariantError(f"--variants '{text}' names no variant")
    return names


def of_variants(grouped: dict, names: list[str]) -> tuple[dict, list[str]]:
    """The groups {(env, label): runs} of the variants ``names`` (a label ``td3 learning-starts=25000``
    is a td3 too), in the order of ``names``, and the names that have none."""

    def named(label_: str, name: str) -> bool:
        return label_ == name or label_.startswith(name + " ")

    kept: dict = {}
    for n in names:
        kept.update({key: runs for key, runs in grouped.items() if named(key[1], n) and key not in kept})
    missing = [n for n in names if not any(named(key[1], n) for key in grouped)]
    return kept, missing


def label(config: TrainConfig, known: list[Variant] | None = None, ignore: tuple = ()) -> str:
    """The name of the variant whose settings ``config`` has (``known``, then the presets), else
    how it departs from the nearest preset. Settings in ``ignore`` are left out of the match, and
    so are those that change nothing for the run (``config.canonical``: ``--atoms`` of an sg run)."""
    from .folders import algorithmic_settings

    def settings(c):
        return {k: v for k, v in algorithmic_settings(canonical(c)).items() if k not in ignore}

    mine = settings(config)
    for v in list(known or []) + list(PRESETS.values()):
        if settings(v.config()) == mine:
            return v.name
    best, diff = None, None
    for v in PRESETS.values():
        ref = settings(v.config())
        d = {k: val for k, val in mine.items() if ref[k] != val}
        if diff is None or len(d) < len(diff):
            best, diff = v, d
    return best.name + " " + " ".join(f"{flag_of(k)[2:]}={format_value(v)}" for k, v in diff.items())
