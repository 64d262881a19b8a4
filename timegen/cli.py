"""The ``timegen`` command.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``; :data:`COMMANDS` lists them. Modules are imported only when their
command runs, so ``timegen --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

COMMANDS: dict[str, tuple[str, str]] = {
    "envs": ("timegen.commands.envs", "list every registered timegen/ id"),
    "train": (
        "timegen.commands.train",
        "train a reference plastic agent with evolution strategies",
    ),
    "score": ("timegen.commands.score", "score a submission for generalisation to time"),
    "reproduce": ("timegen.commands.reproduce", "reproduce the paper's experiments"),
    "leaderboard": (
        "timegen.commands.leaderboard",
        "validate submissions and build the leaderboard",
    ),
}
"""Subcommand name -> (module, one-line help)."""


def _available_commands() -> dict[str, tuple[str, str]]:
    """The commands whose module is importable in this installation."""
    return {
        name: entry
        for name, entry in COMMANDS.items()
        if importlib.util.find_spec(entry[0]) is not None
    }


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``timegen`` with every available subcommand."""
    from timegen import __version__

    parser = argparse.ArgumentParser(
        prog="timegen",
        description="Benchmark generalisation to time: train at a horizon, evaluate uncapped.",
    )
    parser.add_argument("--version", action="version", version=f"timegen {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module_name, help_text) in _available_commands().items():
        module = importlib.import_module(module_name)
        command = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``timegen`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
