"""``timegen leaderboard``: validate submissions and build the leaderboard.

- ``timegen leaderboard validate [FILE...] [--root DIR] [--base REV]``: check submission
  files without scoring them (exit 2 when any is invalid); with ``--root``, a name already
  used on that board is an error too; with ``--base`` (a pull request's base commit), so is
  any change to the board's ``results/`` since that revision (only the build writes it,
  :mod:`timegen.leaderboard.pull_request`).
- ``timegen leaderboard build [--root leaderboard]``: score missing or stale entries under
  their task's protocol and write the board (exit 1 when a problem was found; the board is
  still written). An overall bar over the runs (``--no-progress`` hides it) and a line
  before each phase go to stderr; the wall time printed covers the whole build (scoring,
  figures and files).
- ``timegen leaderboard requirements FILE...``: the extra pip requirements of submissions,
  one per line (for CI to install before scoring).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from timegen import leaderboard
from timegen.commands.options import (
    add_executor_options,
    executor_problem,
    exits_on_output_error,
    positive_seconds,
)
from timegen.leaderboard.pull_request import results_changes

HELP = "validate submissions and build the leaderboard"
"""One line for ``timegen --help``."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Subcommands of ``timegen leaderboard``."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    validate = sub.add_parser(
        "validate",
        help="check submission files without scoring them",
        description="Check submission TOML files without scoring them: format, paths, "
        "checkpoints (a reference agent's: their recorded kind, task and horizon), task id; "
        "with --base, refuse any change to the board's results/ since that git revision; "
        "exit 2 when any is invalid.",
    )
    validate.add_argument("files", type=Path, nargs="*", metavar="FILE")
    validate.add_argument(
        "--root",
        type=Path,
        default=None,
        help="a board folder whose other submissions' names must not be reused",
    )
    validate.add_argument(
        "--base",
        metavar="REV",
        default=None,
        help="a git revision (a pull request's base): any change under the board's results/ "
        "since it is refused (the board is --root, default leaderboard)",
    )
    build = sub.add_parser(
        "build",
        help="score missing or stale entries and write the board",
        description="Score every submission in ROOT/submissions whose result is missing or "
        "stale (cached by the SHA-256 of its files, the protocol and timegen's version) and "
        "write ROOT/README.md, index.html, results.csv, results/ and plots/; exit 1 when a "
        "problem was found (the rest of the board is still written, and no result is deleted "
        "that was not replaced).",
    )
    build.add_argument(
        "--root",
        type=Path,
        default=Path("leaderboard"),
        help="the board folder holding submissions/ (default: leaderboard)",
    )
    build.add_argument(
        "--no-figures", action="store_true", help="skip the PNG figures (existing plots are kept)"
    )
    build.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    build.add_argument(
        "--step-timeout",
        type=positive_seconds,
        default=10.0,
        help="seconds a third-party agent may take for one action (default 10)",
    )
    add_executor_options(build, "each submission's checkpoints")
    reqs = sub.add_parser(
        "requirements",
        help="print the extra pip requirements of submissions",
        description="Print the extra pip requirements of submissions, one per line (for CI "
        "to install before scoring).",
    )
    reqs.add_argument("files", type=Path, nargs="+", metavar="FILE")


def _validate(args: argparse.Namespace) -> int:
    if not args.files and args.base is None:
        print("error: give submission FILEs to check, or --base REV", file=sys.stderr)
        return 2
    problems = leaderboard.validate(args.files, root=args.root) if args.files else []
    if args.base is not None:
        problems += results_changes(args.root or Path("leaderboard"), args.base)
    for problem in problems:
        print(problem, file=sys.stderr)
    if problems:
        print(f"{len(problems)} problem(s) in {len(args.files)} file(s)", file=sys.stderr)
        return 2
    if args.files:
        print(f"{len(args.files)} submission(s) valid")
    if args.base is not None:
        print(f"results/ unchanged since {args.base}")
    return 0


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@exits_on_output_error("")
def _build(args: argparse.Namespace) -> int:
    """Build the board (exit 1 with a line naming the path when a file of it cannot be
    written: a read-only folder, a full disk)."""
    start = time.perf_counter()
    if not (args.root / "submissions").is_dir():
        print(f"error: {args.root / 'submissions'} is not a folder", file=sys.stderr)
        return 2
    problem = executor_problem(args)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    report = leaderboard.build(
        args.root,
        figures=not args.no_figures,
        step_timeout=args.step_timeout,
        log=_say,
        progress=not args.no_progress,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
    )
    wall = time.perf_counter() - start
    print(
        f"{len(report.names('scored'))} scored, {len(report.names('cached'))} cached, "
        f"{len(report.names('failed'))} failed; wrote {len(report.written)} files in {args.root} "
        f"(wall time {_duration(wall)})"
    )
    if report.problems:
        print(
            f"\n{len(report.problems)} problem(s); the rest of the board was built:",
            file=sys.stderr,
        )
        for problem in report.problems:
            print(f"  {problem}", file=sys.stderr)
        return 1
    return 0


def _duration(seconds: float) -> str:
    """``12m57s`` or ``8.3s``."""
    minutes, rest = divmod(seconds, 60)
    return f"{int(minutes)}m{rest:02.0f}s" if minutes else f"{rest:.1f}s"


def _requirements(args: argparse.Namespace) -> int:
    for requirement in leaderboard.requirements(args.files):
        print(requirement)
    return 0


def run(args: argparse.Namespace) -> int:
    """Dispatch to the chosen action."""
    actions = {"validate": _validate, "build": _build, "requirements": _requirements}
    return actions[args.action](args)
