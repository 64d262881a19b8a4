"""``timegen reproduce cartpole|ant [--quick]``: the paper's experiments end to end."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from timegen.commands.options import add_executor_options, executor_problem, positive_int

HELP = "reproduce the paper's experiments"
"""One line for ``timegen --help``."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``timegen reproduce``."""
    parser.add_argument("experiment", choices=["cartpole", "ant"], help="which experiment")
    parser.add_argument(
        "--quick", action="store_true",
        help="a reduced grid that runs end to end in a few minutes on 2 cores",
    )  # fmt: skip
    parser.add_argument(
        "--shipped", action="store_true",
        help="evaluate the shipped reference checkpoints (no training; CartPole only)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=None,
        help="output folder (default: reproduce-<experiment>[-quick])",
    )  # fmt: skip
    parser.add_argument(
        "--max-lifetime", type=positive_int, default=None, metavar="STEPS",
        help="cap of each uncapped evaluation lifetime (default: the experiment's, "
        "10,000,000 for the full CartPole grid)",
    )  # fmt: skip
    add_executor_options(parser, "cells")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    """Run the experiment and print its results table."""
    from timegen.baselines.reproduce import (
        CARTPOLE_SHIPPED,
        EXPERIMENTS,
        format_report,
        run_experiment,
    )

    problem = executor_problem(args)
    if problem:
        print(f"timegen reproduce: error: {problem}", file=sys.stderr)
        return 2
    if args.shipped:
        if args.experiment != "cartpole":
            print("timegen reproduce: error: --shipped evaluates the shipped CartPole checkpoints "
                  f"only (no {args.experiment} checkpoints are evaluated this way); run "
                  "'timegen reproduce cartpole --shipped'", file=sys.stderr)  # fmt: skip
            return 2
        if args.quick:
            print("timegen reproduce: error: --shipped takes no --quick (it trains nothing; "
                  "drop one of the two)", file=sys.stderr)  # fmt: skip
            return 2
        experiment = CARTPOLE_SHIPPED
    else:
        experiment = EXPERIMENTS[(args.experiment, args.quick)]
    if args.max_lifetime is not None:
        experiment = replace(experiment, max_lifetime=args.max_lifetime)
    suffix = "-shipped" if args.shipped else "-quick" if args.quick else ""
    out = args.out or Path(f"reproduce-{args.experiment}{suffix}")
    report = run_experiment(
        experiment, out, args.executor, args.workers, args.address, not args.no_progress
    )
    print(format_report(report))
    print(f"results in {out}/: lifetimes.csv, results_by_horizon.csv, report.json, figures")
    return 0
