"""The ``envs`` command: every registered id, what it needs and whether that is installed."""

from __future__ import annotations

import argparse
import importlib.util
import sys
import textwrap

import gymnasium as gym

from timegen.tasks import TASKS, Task

HELP = "list every registered timegen/ id, what it needs and whether that is installed"
"""One line for ``timegen --help``."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--check``: also make and step every installed id."""
    parser.add_argument(
        "--check", action="store_true",
        help="make and step every installed id; exit 1 if one fails, or if an id that needs "
        "no extra is not installed (what CI runs after a plain 'pip install -e .')",
    )  # fmt: skip


def missing_modules(task: Task) -> list[str]:
    """The modules ``task`` needs that this installation cannot import."""
    return [name for name in task.requires if importlib.util.find_spec(name) is None]


def needs(task: Task) -> str:
    """What ``task`` needs beyond the core: its install extra, else its modules, else ``-``."""
    if task.extra:
        return f"timegen[{task.extra}]"
    return ", ".join(task.requires) or "-"


def format_table() -> str:
    """One row per id (kind, vector env, needs, installed), its summary and protocol
    horizons indented below, and how to install what is missing; under 100 columns."""
    header = ("id", "kind", "vector", "needs", "installed")
    rows = [
        (
            task.id,
            task.kind,
            "yes" if task.vector_entry_point else "-",
            needs(task),
            "no" if missing_modules(task) else "yes",
        )
        for task in TASKS.values()
    ]
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]

    def line(cells: tuple[str, ...]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()

    lines = [line(header), line(tuple("-" * w for w in widths))]
    for task, row in zip(TASKS.values(), rows, strict=True):
        horizons = ", ".join(map(str, task.horizons))
        about = f"{task.summary}; scored at H = {horizons}"
        lines += [line(row), *textwrap.wrap(about, 99, initial_indent="    ",
                                            subsequent_indent="    ")]  # fmt: skip
    extras = sorted({task.extra or "" for task in TASKS.values() if missing_modules(task)})
    for extra in extras:
        target = f'"timegen[{extra}]"' if extra else "timegen"
        lines.append(f"\nids marked 'no' need: pip install {target}")
    return "\n".join(lines)


def check_task(task: Task, steps: int = 5) -> str | None:
    """Make ``task`` at a small horizon, reset it and take ``steps`` random actions; why that
    failed (None if it worked)."""
    try:
        env = gym.make(task.id, horizon=steps)
        try:
            env.reset(seed=0)
            env.action_space.seed(0)
            for _ in range(steps):
                env.step(env.action_space.sample())
        finally:
            env.close()
    except Exception as exc:  # reported per id, the check goes on
        return f"{type(exc).__name__}: {exc}"
    return None


def check_all() -> list[str]:
    """Problems of this installation: an id without an extra that cannot be imported, or an
    installed id that fails to make or step."""
    problems = []
    for task in TASKS.values():
        missing = missing_modules(task)
        if missing:
            if not task.extra:
                problems.append(f"{task.id}: not installed (missing {', '.join(missing)})")
            continue
        failure = check_task(task)
        if failure is not None:
            problems.append(f"{task.id}: {failure}")
    return problems


def run(args: argparse.Namespace) -> int:
    """Print the table (and with ``--check``, the result of making and stepping each id)."""
    print(format_table())
    if not args.check:
        return 0
    problems = check_all()
    checked = sum(not missing_modules(t) for t in TASKS.values())
    for problem in problems:
        print(f"FAILED {problem}", file=sys.stderr)
    print(f"\nchecked {checked} installed ids: {len(problems)} problem(s)")
    return 1 if problems else 0
