"""How a setting is declared: its default, its one-line help, its ``aced train`` flag and the reader of its text.

Each algorithm here declares its own settings with ``setting`` in a frozen dataclass beside its class
(``aced.ACEDSettings``, ...); ``training/config.py`` declares the run's own the same way and gathers them
all in ``TrainConfig``, whose fields build ``aced train``'s options and read a sweep's inline variants.
``Sentence`` is a sentence naming settings, written once for a library user (their names) and for the
command (their flags). This module imports nothing of the package.
"""

from __future__ import annotations

import string
from dataclasses import field

# ---------------------------------------------------------------------------
# Readers of a setting's command-line text: each returns the value or raises ValueError with what
# follows the flag in the one sentence a user reads ("--steps" + " takes an integer, got 'abc'").


def read_integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"takes an integer, got '{text}'") from None


def read_real(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"takes a number, got '{text}'") from None


def read_text(text: str) -> str:
    return text


def read_name(text: str) -> str:
    """A word from a list (``--target-of Spread`` is ``spread``)."""
    return text.strip().lower()


def read_alpha(text: str) -> str:
    """'auto' or a number, kept as written (lower-cased): a run folder's config.json shows it so."""
    value = read_name(text)
    if value != "auto":
        try:
            float(value)
        except ValueError:
            raise ValueError(f"must be 'auto' or a number >= 0, got '{text}'") from None
    return value


def read_widths(text: str) -> tuple[int, ...]:
    try:
        widths = tuple(int(w) for w in text.split(",") if w.strip())
    except ValueError:
        raise ValueError(f"takes comma-separated layer widths such as 256,256, got '{text}'") from None
    if not widths or any(w < 1 for w in widths):
        raise ValueError(f"takes positive layer widths such as 256,256, got '{text}'")
    return widths


READERS = {int: read_integer, float: read_real, str: read_text}  # by the type of the default; a switch has none


def setting(default, help: str, *, flag: str | None = None, read=None):
    """A setting: its default, its one-line help, its ``aced train`` flag (``--name`` with dashes unless
    given) and the reader of its text (by the default's type unless given; a switch such as --joint takes none)."""
    read = read or READERS.get(type(default))
    return field(default=default, metadata={"help": help, "flag": flag, "read": read})


class Sentence:
    """A sentence that names settings, for a reader of the library and for one of the command alike.

    Its template is ``str.format``'s, whose fields are the settings it names and, given as keywords, the
    values it shows: ``Sentence("{atoms} must be at least 1, got {got}", got=0)``. Its ``str`` names each
    setting by its name ("atoms must be at least 1, got 0"); ``render(name_of)`` otherwise, as
    ``training.config`` names the flags (``render(flag_of)``: "--atoms must be at least 1, got 0"). A
    value a user wrote stays a keyword, never a piece of the template: its braces are then plain text.
    """

    def __init__(self, template: str, **values):
        self.template, self.values = template, values

    @property
    def names(self) -> tuple[str, ...]:
        """The settings the sentence names, in its order: its fields that are not values."""
        fields = (name for _, name, _, _ in string.Formatter().parse(self.template) if name)
        return tuple(dict.fromkeys(name for name in fields if name not in self.values))

    def render(self, name_of=str) -> str:
        """The sentence, each setting it names written as ``name_of(name)`` (the name itself by default)."""
        return self.template.format(**{name: name_of(name) for name in self.names}, **self.values)

    def __str__(self) -> str:
        return self.render()

    def __repr__(self) -> str:
        return f"Sentence({self.render()!r})"
