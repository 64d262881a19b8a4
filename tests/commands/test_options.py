"""timegen.commands.options: options derived from a config dataclass (names, types, defaults,
help from the field docstrings)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Literal

import pytest

from timegen.cli import main
from timegen.commands.options import (
    add_dataclass_options,
    dataclass_values,
    field_docs,
    help_text,
    positive_int,
    positive_seconds,
)


@dataclass(frozen=True)
class Toy:
    """A config with one field of each kind the helper turns into an option."""

    name: str
    """Name of the toy, e.g. a duck."""
    size: int = 3
    """Size in cm. Read by nobody."""
    ratio: float = 0.5
    """Share r in %."""
    loud: bool = False
    """Whether it squeaks."""
    colour: Literal["red", "blue"] = "red"
    """Its ``colour``, see :class:`~timegen.tasks.Task` and :data:`timegen.tasks.TASKS`."""
    dims: tuple[int, ...] = (1, 2)
    """L2 dimensions."""
    kind: str = field(default="a", metadata={"choices": ("a", "b"), "help": "which kind"})


def _parser(**options) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="toy")
    add_dataclass_options(parser, Toy, **options)
    return parser


def test_field_docs_are_the_strings_under_the_fields():
    docs = field_docs(Toy)
    assert docs["size"] == "Size in cm. Read by nobody."
    assert docs["dims"] == "L2 dimensions."
    assert "kind" not in docs  # no docstring under it


@pytest.mark.parametrize(
    ("doc", "help"),
    [
        ("Size in cm. Read by nobody.", "size in cm"),
        ("Name of the toy, e.g. a duck.", "name of the toy, e.g. a duck"),
        ("Initial noise std σ. α₀ follows.", "initial noise std σ"),
        ("Its ``colour``, see :class:`~timegen.tasks.Task`.", "its colour, see Task"),
        ("A key of :data:`timegen.tasks.TASKS`.", "A key of timegen.tasks.TASKS"),
        ("L2 coefficient λ.", "L2 coefficient λ"),
        ("N, candidates per\n    generation.", "N, candidates per generation"),
        ("ES settings.", "ES settings"),
    ],
)
def test_help_text_is_the_first_sentence_in_argparse_style(doc, help):
    assert help_text(doc) == help


def test_options_parse_into_the_dataclass():
    args = _parser().parse_args(["--name", "x", "--size", "4", "--loud", "--dims", "3,4"])
    assert Toy(**dataclass_values(Toy, args)) == Toy("x", 4, 0.5, True, "red", (3, 4), "a")
    args = _parser().parse_args(["--name", "y", "--colour", "blue", "--kind", "b"])
    assert Toy(**dataclass_values(Toy, args)) == Toy("y", colour="blue", kind="b")


def test_help_shows_each_fields_help_and_default():
    text = " ".join(_parser().format_help().split())
    for shown in (
        "--name NAME name of the toy, e.g. a duck",
        "size in cm (default: 3)",
        "share r in % (default: 0.5)",
        "--loud, --no-loud whether it squeaks (default: False)",
        "{red,blue} its colour, see Task and timegen.tasks.TASKS (default: red)",
        "--dims X,X L2 dimensions (default: 1,2)",
        "--kind {a,b} which kind (default: a)",
    ):
        assert shown in text, shown


def test_defaults_can_come_from_an_instance():
    recipe = Toy("duck", size=9, loud=True)
    args = _parser(defaults=recipe).parse_args([])
    assert Toy(**dataclass_values(Toy, args)) == recipe
    assert "size in cm (default: 9)" in " ".join(_parser(defaults=recipe).format_help().split())


def test_names_required_types_and_metavars_are_chosen_by_the_caller(capsys):
    parser = _parser(
        names=("size", "name"), required=("size",), types={"size": positive_int},
        metavars={"size": "CM"},
    )  # fmt: skip
    assert [a.dest for a in parser._actions[1:]] == ["size", "name"]
    assert "--size CM" in parser.format_help()
    for argv, message in (
        (["--name", "x"], "the following arguments are required: --size"),
        (["--size", "2"], "the following arguments are required: --name"),
        (["--size", "0", "--name", "x"], "--size: must be a positive int, got '0'"),
        (["--size", "1", "--name", "x", "--colour", "red"], "unrecognized arguments"),
    ):
        with pytest.raises(SystemExit):
            parser.parse_args(argv)
        assert message in capsys.readouterr().err


def test_bad_values_are_refused_by_argparse(capsys):
    for argv, message in (
        (["--name", "x", "--colour", "green"], "invalid choice: 'green'"),
        (["--name", "x", "--dims", "3,x"], "--dims: must be ints separated by commas"),
        (["--name", "x", "--kind", "c"], "invalid choice: 'c'"),
    ):
        with pytest.raises(SystemExit):
            _parser().parse_args(argv)
        assert message in capsys.readouterr().err


def test_a_field_type_with_no_command_line_form_is_named():
    @dataclass
    class Odd:
        table: dict = field(default_factory=dict)

    with pytest.raises(TypeError, match="field 'table' of type"):
        add_dataclass_options(argparse.ArgumentParser(), Odd)


@pytest.mark.parametrize("text", ["nan", "inf", "-1", "0", "ten"])
def test_a_step_timeout_must_be_a_finite_positive_number_of_seconds(text):
    """nan switched both the step and lifetime limits off, -1 ended calls at random steps."""
    with pytest.raises(argparse.ArgumentTypeError, match="finite number of seconds > 0"):
        positive_seconds(text)
    assert positive_seconds("2.5") == 2.5


@pytest.mark.parametrize("command", [["score", "x.toml", "--out", "o"], ["leaderboard", "build"]])
def test_score_and_build_refuse_a_step_timeout_of_nan(command, capsys):
    with pytest.raises(SystemExit) as stop:
        main([*command, "--step-timeout", "nan"])
    assert stop.value.code == 2
    assert "--step-timeout: must be a finite number of seconds > 0, got 'nan'" in (
        capsys.readouterr().err
    )
