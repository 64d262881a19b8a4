"""Command-line options shared by the commands that run work on an executor.

``timegen train``, ``timegen score`` and ``timegen reproduce`` all choose where their work
runs (this process, a local process pool or Ray) with the same three options, checked the
same way before any work starts.
"""

from __future__ import annotations

import argparse
import importlib.util
from collections.abc import Callable
from typing import Any

from timegen.parallel import EXECUTORS

EXECUTOR_CHOICES = EXECUTORS
"""Where work runs (:data:`timegen.parallel.EXECUTORS`)."""


def _int_at_least(minimum: int, what: str) -> Callable[[str], int]:
    """An argparse type: an int >= ``minimum``, refused as "must be ``what``" otherwise."""

    def parse(text: str) -> int:
        try:
            value: int | None = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    return parse


positive_int = _int_at_least(1, "a positive int")
"""argparse type: an int >= 1."""
nonnegative_int = _int_at_least(0, "an int >= 0")
"""argparse type: an int >= 0."""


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
