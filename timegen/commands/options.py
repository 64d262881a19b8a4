"""Command-line options shared by the commands that run work on an executor.

``timegen train``, ``timegen score`` and ``timegen reproduce`` all choose where their work
runs (this process, a local process pool or Ray) with the same three options, checked the
same way before any work starts.
"""

from __future__ import annotations

import argparse
import importlib.util
from typing import Any

EXECUTOR_CHOICES = ("serial", "process", "ray")


def positive_int(text: str) -> int:
    """argparse type: an int >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive int, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive int, got {text!r}")
    return value


def add_executor_options(parser: Any, work: str) -> None:
    """``--executor``, ``--workers`` and ``--address`` on ``parser`` (a parser or a group);
    ``work`` names what runs there, for the help text."""
    parser.add_argument(
        "--executor",
        choices=EXECUTOR_CHOICES,
        default="process",
        help=f"where {work} run (default: process, a local pool on all cores)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        metavar="N",
        help="worker processes / Ray actors (default: all cores / the cluster's CPUs)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster address, with --executor ray (default: start a local Ray instance)",
    )


def executor_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the executor options, or None (no work is started here)."""
    if args.address is not None and args.executor != "ray":
        return "--address needs --executor ray"
    if args.executor == "ray" and importlib.util.find_spec("ray") is None:
        return '--executor ray needs Ray: pip install "timegen[ray]"'
    return None
