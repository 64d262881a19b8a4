"""The ``timegen`` command.

Each subcommand lives in its own module exposing ``HELP`` (one line), ``add_arguments(parser)``
and ``run(args) -> int``. The core's commands are listed in :data:`COMMANDS`; packages add
theirs through the ``timegen.commands`` entry-point group (timegen's reference agents add
``train`` and ``reproduce``), so the core never imports them by name.
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points
from types import ModuleType

from timegen import __version__

PLUGIN_GROUP = "timegen.commands"

COMMANDS: dict[str, str] = {
    "envs": "timegen.commands.envs",
    "score": "timegen.commands.score",
    "leaderboard": "timegen.commands.leaderboard",
    "train-rl": "timegen.commands.train_rl",
}
"""The core's subcommands: name -> module."""

ORDER = ("envs", "train", "train-rl", "score", "evaluate", "reproduce", "leaderboard")
"""The order of ``timegen --help`` (commands not listed follow, by name)."""


def command_modules() -> dict[str, ModuleType]:
    """Every subcommand's module: the core's and the installed plugins', in :data:`ORDER`."""
    modules = {name: importlib.import_module(path) for name, path in COMMANDS.items()}
    for plugin in entry_points(group=PLUGIN_GROUP):
        modules.setdefault(plugin.name, plugin.load())
    rank = {name: i for i, name in enumerate(ORDER)}
    return dict(sorted(modules.items(), key=lambda item: (rank.get(item[0], len(rank)), item[0])))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``timegen`` with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="timegen",
        description="Benchmark generalisation to time: train at a horizon, evaluate uncapped.",
    )
    parser.add_argument("--version", action="version", version=f"timegen {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module in command_modules().items():
        command = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``timegen`` console script."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.command_line = shlex.join(["timegen", *argv])  # what a long run records it ran
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
