"""``timegen score SUBMISSION.toml --out DIR``: score one submission under the protocol.

An overall bar on stderr counts the lifetimes scored and the steps they lived
(``--no-progress`` hides it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from timegen.commands.options import (
    add_executor_options,
    executor_problem,
    exits_on_output_error,
    positive_seconds,
)

HELP = "score a submission for generalisation to time"
"""One line for ``timegen --help``."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``timegen score``."""
    parser.add_argument("submission", type=Path, help="the submission's TOML file")
    parser.add_argument("--out", type=Path, required=True, help="folder for the results")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--step-timeout", type=positive_seconds, default=10.0,
        help="seconds a third-party agent may take for one action (default 10)",
    )  # fmt: skip
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--progress", action="store_true", help=argparse.SUPPRESS)  # the default
    add_executor_options(
        parser, "the checkpoints' evaluations",
        auto="the fastest for the submission (a pool for reference agents; for isolated agents "
        "serial, or threads of this process on more than 2 cores when they stream actions)",
    )  # fmt: skip


def _fmt(value: Any, spec: str = ",.1f") -> str:
    """A summary value: ``-`` when undefined (None), ``∞`` when infinite (``"inf"``)."""
    if value is None:
        return "-"
    if isinstance(value, str) and value in ("inf", "-inf"):
        return "∞" if value == "inf" else "-∞"
    return format(value, spec)


def format_summary(summary: dict[str, Any]) -> str:
    """A short text table of a summary (what ``timegen score`` prints)."""
    from timegen.summary import ci_note  # deferred: scipy, so `timegen --help` stays fast

    lines = [
        f"{summary.get('submission', '?')} on {summary['env_id']} "
        f"(protocol {summary['protocol']}, {summary['lifetimes']} lifetimes)"
    ]
    if summary["kind"] == "lifespan":
        lines.append(f"{'H':>6} {'n':>4} {'mean lifespan':>14} {'KM median L/H':>14} "
                     f"{'indefinite':>10}")  # fmt: skip
        for row in summary.get("by_horizon", []):
            lines.append(
                f"{row['horizon']:>6} {row['n']:>4} {_fmt(row['mean_lifespan']):>14} "
                f"{_fmt(row['km_median_lifespan_ratio'], '.2f'):>14} "
                f"{_fmt(row['indefinite_fraction'], '.0%'):>10}"
            )
        fit = summary.get("horizon_regression") or {}
        if fit.get("A") is not None:
            ci = (
                f"A 95% CI [{_fmt(fit['A_low'], '.2f')}, {_fmt(fit['A_high'], '.2f')}]"
                if fit.get("A_low") is not None
                else "no CI for A: a horizon with one trained agent"
            )
            lines.append(
                f"horizon regression: mean lifespan = {fit['A']:.2f}·H + {fit['B']:.1f} "
                f"({ci}, R² {_fmt(fit['r2'], '.3f')})"
            )
    else:
        lines.append(f"{'H':>6} {'n':>4} {'rate in H':>10} {'ret. 2H':>8} {'ret. 5H':>8} "
                     f"{'ret. 10H':>8} {'collapse':>9}")  # fmt: skip
        for row in summary.get("by_horizon", []):
            lines.append(
                f"{row['horizon']:>6} {row['n']:>4} {_fmt(row['reward_rate_within_h'], '.3f'):>10}"
                f" {_fmt(row['retention_2'], '.2f'):>8} {_fmt(row['retention_5'], '.2f'):>8}"
                f" {_fmt(row['retention_10'], '.2f'):>8} {_fmt(row['collapse_time'], ',.0f'):>9}"
            )
    for name, est in summary.get("headline", {}).items():
        lines.append(
            f"headline {name}: {_fmt(est['value'], '.3f')} "
            f"[{_fmt(est['low'], '.3f')}, {_fmt(est['high'], '.3f')}]"
        )
    note = ci_note(summary)
    return "\n".join([*lines, note] if note else lines)


@exits_on_output_error("timegen score: ")
def run(args: argparse.Namespace) -> int:
    """Validate, score, write the results, print the table (exit 1 with a line naming the
    path when an output file cannot be written: a read-only folder, a full disk)."""
    from timegen import scoring  # deferred: scipy, matplotlib; fast --help
    from timegen import submission as files  # deferred with it

    problem = executor_problem(args)
    if problem:
        print(f"timegen score: error: {problem}", file=sys.stderr)
        return 2
    try:
        submission = files.load_submission(args.submission)
    except files.SubmissionError as exc:
        print(exc, file=sys.stderr)
        return 2
    result = scoring.score_submission(
        submission,
        progress=not args.no_progress,
        step_timeout=args.step_timeout,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        out=args.out,
    )
    if result.reused:
        print(f"resumed: {result.reused} of {result.runs} runs read from "
              f"{args.out / scoring.RUNS_FOLDER}/ (scored before)")  # fmt: skip
    written = scoring.write_results(result, args.out, figures=not args.no_figures)
    print(format_summary(result.summary))
    logs = sorted(p for p in (args.out / scoring.LOGS_FOLDER).glob("*.log") if p.stat().st_size)
    if logs:
        folder = args.out / scoring.LOGS_FOLDER
        print(f"the agent printed output: kept in {folder}/ ({len(logs)} files)")
    print("wrote " + ", ".join(str(p) for p in written))
    if result.error:
        for error in result.summary.get("errors") or [result.error]:
            print(f"error: {error}", file=sys.stderr)
        print(f"the {len(result.table)} lifetimes measured were kept", file=sys.stderr)
        return 1
    return 0
