"""Tests of gym_cnc.cli: the parser every command builds from its options dataclass."""

from __future__ import annotations

import dataclasses
import importlib
from typing import Literal

import pytest

from gym_cnc import cli


@dataclasses.dataclass
class Options:
    """Options of a made-up command."""

    name: str = "a"
    """a name"""
    count: int = 3
    """how many"""
    scale: float | None = None
    """a scale; none by default"""
    fast: bool = False
    """go fast"""
    names: tuple[str, ...] = ()
    """some names"""
    sizes: tuple[int, ...] = (1, 2)
    """some sizes"""
    mode: Literal["x", "y"] = "x"
    """a mode"""
    path: str | None = dataclasses.field(
        default=None, metadata={"cli": {"metavar": "FILE", "flag": "--out"}}
    )
    """where to write"""
    doc: str | None = "notes.md"
    """a file to update, or none"""
    grid: tuple[Literal["p", "q"], ...] = ("p",)
    """a grid of modes"""
    switches: tuple[bool, ...] = (True, False)
    """a grid of switches"""

    def __post_init__(self) -> None:
        if self.count < 0:
            raise ValueError(f"count must be >= 0, got {self.count}")


def _parse(*argv: str) -> Options:
    return cli.parse(Options, list(argv), prog="made-up")


def test_defaults_come_from_the_dataclass() -> None:
    assert _parse() == Options()


def test_every_field_type_converts() -> None:
    got = _parse(
        "--name", "b", "--count", "7", "--scale", "0.5", "--fast", "--names", "p,q", "r",
        "--sizes", "4", "5", "6", "--mode", "y", "--out", "f.txt",
    )  # fmt: skip
    assert got == Options("b", 7, 0.5, True, ("p", "q", "r"), (4, 5, 6), "y", "f.txt")
    assert _parse("--fast", "--no-fast").fast is False
    assert _parse("--no-doc").doc is None and _parse("--doc", "x.md").doc == "x.md"
    assert _parse("--grid", "q", "p").grid == ("q", "p")
    assert _parse("--switches", "off").switches == (False,)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--count", "x"], "invalid int value"),
        (["--mode", "z"], "invalid choice"),
        (["--count", "-1"], "count must be >= 0, got -1"),  # the dataclass's own validation
        (["--path", "f"], "unrecognized arguments"),  # renamed to --out
        (["--grid", "r"], "invalid choice"),
        (["--switches", "yes"], "expected on or off, got 'yes'"),
        (["--no-path"], "unrecognized arguments"),  # its default is None already
    ],
)
def test_a_bad_value_is_a_usage_error_naming_it(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _parse(*argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_help_shows_each_docstring_and_the_default(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        _parse("--help")
    text = " ".join(capsys.readouterr().out.split())
    assert "Options of a made-up command." not in text  # description: the module's docstring
    assert "the parser every command builds" in text
    assert "how many (default: 3)" in text
    assert "some sizes (default: 1 2)" in text
    assert "a grid of switches (default: on off)" in text
    assert "a scale; none by default" in text and "(default: None)" not in text
    assert "--out FILE" in text


def test_an_option_without_a_default_or_a_form_is_refused() -> None:
    @dataclasses.dataclass
    class NoDefault:
        x: int

    @dataclasses.dataclass
    class NoForm:
        x: dict[str, int] = dataclasses.field(default_factory=dict)

    with pytest.raises(TypeError, match="'x' of NoDefault has no default"):
        cli.build_parser(NoDefault, prog="p")
    with pytest.raises(TypeError, match="'x': no command-line form"):
        cli.build_parser(NoForm, prog="p")
    with pytest.raises(TypeError, match="must be a dataclass"):
        cli.build_parser(dict, prog="p")


# Every command that builds its parser with gym_cnc.cli: (module, options class).
COMMANDS = [
    ("baselines.compare", "Args"),
    ("baselines.evaluate", "Args"),
    ("baselines.rl.training", "Args"),
    ("baselines.rl.sweep", "Args"),
    ("baselines.rl.zoo", "Args"),
    ("baselines.rl.curves", "Args"),
    ("baselines.rl.devcheck", "Args"),
    ("baselines.cognitive.tune", "Args"),
    ("baselines.cognitive.train_identifier", "Args"),
    ("gym_cnc.demo", "Args"),
    ("benchmarks.bench_controller", "Options"),
    ("benchmarks.bench_train", "Args"),
    ("benchmarks.bench_env", "Options"),
    ("baselines.mpc.tune", "Args"),
    ("baselines.mpc.dominance", "Args"),
]


@pytest.mark.parametrize(("module", "name"), COMMANDS)
def test_every_option_of_every_command_has_help(module: str, name: str) -> None:
    options = getattr(importlib.import_module(module), name)
    docs = cli.field_docs(options)
    missing = [f.name for f in dataclasses.fields(options) if not docs.get(f.name)]
    assert missing == []
    cli.build_parser(options, prog=module)  # every field has a command-line form
