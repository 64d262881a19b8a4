"""The ``envs`` command: a table of every registered id."""

from __future__ import annotations

import argparse

from timegen.horizon import DEFAULT_MAX_LIFETIME
from timegen.tasks import TASKS

HELP = "list every registered timegen/ id"
"""One line for ``timegen --help``."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options: the table lists every id."""


def format_table() -> str:
    """The registry as an aligned text table."""
    header = ("id", "kind", "default horizon", "max_lifetime", "vector", "needs", "summary")
    rows = [
        (
            task.id,
            task.kind,
            str(task.default_horizon),
            f"{DEFAULT_MAX_LIFETIME:,}",
            "yes" if task.vector_entry_point else "no",
            f"timegen[{task.extra}]" if task.extra else "-",
            task.summary,
        )
        for task in TASKS.values()
    ]
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True))
        for row in (header, tuple("-" * w for w in widths), *rows)
    ]
    return "\n".join(line.rstrip() for line in lines)


def run(args: argparse.Namespace) -> int:
    """Print the table."""
    print(format_table())
    return 0
