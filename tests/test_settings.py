"""Each training setting is declared once, in TrainConfig's fields: ``aced train``'s options and a sweep's
inline variants derive from that declaration and read the same text the same way."""

import dataclasses

import pytest
from typer.main import get_command

from aced_cli.cli import app, main
from aced_cli.runs.variants import GRID_FIELDS, VariantError, as_flags, parse_train_flags
from aced_cli.training.config import (
    DEFAULTS,
    ConfigError,
    TrainConfig,
    flag_of,
    format_value,
    help_of,
    is_switch,
    parse_setting,
)

FIELDS = [f.name for f in dataclasses.fields(TrainConfig)]
TEXTS = [name for name in FIELDS if not is_switch(name)]
OWN_OPTIONS = ["out", "resume", "force", "quiet"]  # aced train's options that are not settings


def command():
    return get_command(app).commands["train"]


def parsed(args: list[str]) -> dict:
    """The values ``aced train`` reads from ``args``, without running it."""
    with command().make_context("train", list(args)) as ctx:
        return dict(ctx.params)


def config_of(params: dict) -> TrainConfig:
    return TrainConfig(**{name: params[name] for name in FIELDS})


def test_every_setting_is_an_option_of_aced_train_with_its_flag_default_and_help():
    options = command().params
    assert [p.name for p in options] == FIELDS + OWN_OPTIONS  # the dataclass's order, then the command's own
    for p in options[: len(FIELDS)]:
        default = getattr(DEFAULTS, p.name)
        assert p.opts == [flag_of(p.name)], p.name
        assert p.help == help_of(p.name), p.name
        assert p.default == (default if is_switch(p.name) else format_value(default)), p.name
    assert flag_of("n_samples") == "--n"  # the paper's N
    assert config_of(parsed([])) == DEFAULTS


@pytest.mark.parametrize("name", TEXTS)
def test_a_default_written_as_text_reads_back_as_the_default(name):
    default = getattr(DEFAULTS, name)
    value = parse_setting(name, format_value(default))
    assert value == default and type(value) is type(default)


@pytest.mark.parametrize("name", [n for n in FIELDS if n not in GRID_FIELDS])
def test_a_default_given_as_flags_reads_back_as_the_default_in_the_cli_and_in_a_variant(name):
    args = as_flags({name: getattr(DEFAULTS, name)})  # a switch left off is no argument at all
    assert config_of(parsed(args)) == DEFAULTS
    assert dataclasses.replace(DEFAULTS, **parse_train_flags(args)) == DEFAULTS


@pytest.mark.parametrize(
    "args",
    [
        ["--n", "32", "--n-q=2", "--hidden", "64, 32", "--phi", "log", "--joint", "--joint-samples", "8"],
        ["--alpha", " AUTO ", "--target-of", "Spread", "--target-std", "0.2", "--lr=1e-3", "--tau", "1e-2"],
        ["--alpha", "0.20", "--reg", "gmd", "--policy", "sg", "--steps", "1_000", "--learning-starts", " 100"],
    ],
)
def test_the_cli_and_an_inline_variant_read_the_same_text_the_same_way(args):
    from_cli = config_of(parsed(args))
    from_variant = dataclasses.replace(DEFAULTS, **parse_train_flags(args))
    assert from_cli == from_variant
    assert {name: getattr(from_cli, name) for name in parse_train_flags(args)} == parse_train_flags(args)
    assert from_cli != DEFAULTS


def test_what_the_readers_make_of_text():
    assert parse_setting("hidden", "64, 32,") == (64, 32)
    assert parse_setting("alpha", " AUTO ") == "auto"
    assert parse_setting("alpha", "0.20") == "0.20"  # as written: config.json shows what was asked
    assert parse_setting("target_of", "Spread ") == "spread"
    assert parse_setting("phi", "log") == "log"
    assert parse_setting("lr", "1e-3") == 1e-3
    assert parse_train_flags("--joint") == {"joint": True}


BAD = {
    int: ("abc", "takes an integer, got 'abc'"),
    float: ("abc", "takes a number, got 'abc'"),
    "hidden": ("64,x", "takes comma-separated layer widths such as 256,256, got '64,x'"),
    "alpha": ("lots", "must be 'auto' or a number >= 0, got 'lots'"),
}
BAD_TEXT = {name: BAD.get(name) or BAD.get(type(getattr(DEFAULTS, name))) for name in TEXTS}
REFUSED = [name for name, bad in BAD_TEXT.items() if bad is not None]


def test_every_number_the_widths_and_alpha_refuse_bad_text():
    numbers = [n for n in TEXTS if isinstance(getattr(DEFAULTS, n), (int, float))]
    assert sorted(REFUSED) == sorted(numbers + ["hidden", "alpha"])
    for name in set(TEXTS) - set(REFUSED):  # the names, checked against their lists by validate
        assert parse_setting(name, "abc") == "abc"


@pytest.mark.parametrize("name", REFUSED)
def test_bad_text_is_one_sentence_naming_the_flag_in_the_cli_and_in_a_variant(name, capsys):
    text, says = BAD_TEXT[name]
    sentence = f"{flag_of(name)} {says}"
    with pytest.raises(ConfigError) as exc:
        parse_setting(name, text)
    assert str(exc.value) == sentence
    assert main(["train", flag_of(name), text]) == 2
    err = capsys.readouterr().err
    assert err == f"aced: error: {sentence} (see aced train --help)\n"
    if name not in GRID_FIELDS:
        with pytest.raises(VariantError) as exc:
            parse_train_flags([flag_of(name), text], where="variant 'x'")
        assert str(exc.value) == sentence


def test_a_switch_takes_no_text():
    with pytest.raises(ConfigError, match="--joint is a switch and takes no value"):
        parse_setting("joint", "true")
    with pytest.raises(VariantError, match="--joint in variant 'x' is a switch and takes no value"):
        parse_train_flags(["--joint=true"], where="variant 'x'")
