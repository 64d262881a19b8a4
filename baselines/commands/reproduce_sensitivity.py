"""``timegen reproduce sensitivity [--runs ROOT] [--run SETUP=DIR ...] [--out DIR]``: the
sensitivity table of the verdicts (:mod:`timegen.baselines.sensitivity`), claim × setup.

Reads finished run folders (``ROOT/cartpole-SETUP/`` for each setup of
:data:`~timegen.baselines.sensitivity.SETUPS`, or the folders ``--run`` names), trains and
evaluates nothing; writes ``sensitivity.md`` and ``sensitivity.csv`` into ``--out``
(default ``ROOT/sensitivity``) and prints one line per claim.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from timegen.baselines import sensitivity, sensitivity_report, snn_screen
from timegen.files import OutputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options only ``timegen reproduce sensitivity`` reads."""
    parser.add_argument(
        "--runs", type=Path, default=sensitivity.DEFAULT_ROOT, metavar="ROOT",
        help=f"sensitivity only: where the setups' run folders are, "
        f"ROOT/{sensitivity.FOLDER_PREFIX}SETUP (default {sensitivity.DEFAULT_ROOT}; the "
        "tables go to ROOT/sensitivity unless --out says otherwise)",
    )  # fmt: skip
    parser.add_argument(
        "--run", action="append", default=[], metavar="SETUP=DIR",
        help="sensitivity only: read setup SETUP from folder DIR (or DIR alone, named "
        f"{sensitivity.FOLDER_PREFIX}SETUP); repeatable; a setup outside the grid is added",
    )  # fmt: skip


def _error(message: str) -> int:
    print(f"timegen reproduce: error: {message}", file=sys.stderr)
    return 2


FOREIGN = ("--quick", "--shipped", "--reduced", "--max-lifetime", "--setup", "--front-end")
"""``timegen reproduce`` options that train or evaluate, which the table does not."""


def foreign_flag(args: argparse.Namespace) -> str:
    """The first option of :data:`FOREIGN` given (empty: none)."""
    given = (args.quick, args.shipped, args.reduced, args.max_lifetime is not None,
             getattr(args, "setup", "timegen") != "timegen",
             getattr(args, "front_end", snn_screen.REFERENCE) != snn_screen.REFERENCE)  # fmt: skip
    return next((flag for flag, on in zip(FOREIGN, given, strict=True) if on), "")


def run(args: argparse.Namespace) -> int:
    """Read the run folders, write the tables, print the headlines."""
    flag = foreign_flag(args)
    if flag:
        return _error(f"sensitivity takes no {flag}: it reads finished runs (made by "
                      "'timegen reproduce cartpole --setup NAME') and trains nothing")  # fmt: skip
    try:
        explicit = dict(sensitivity.parse_run(text) for text in args.run)
        runs = sensitivity.find_runs(args.runs, explicit)
        out = args.out or args.runs / "sensitivity"
        table, setups = sensitivity_report.write_outputs(runs, out)
    except (ValueError, OutputError) as exc:
        return _error(str(exc))
    for line in sensitivity_report.summary_lines(table, setups):
        print(line)
    print(f"tables in {out}/: sensitivity.md, sensitivity.csv")
    return 0
