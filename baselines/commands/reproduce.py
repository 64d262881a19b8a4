"""``timegen reproduce cartpole|ant [--quick | --shipped] [--setup NAME]``: the paper's
experiments end to end; ``timegen reproduce snn-screen [--reduced]``: the pre-registered SNN
front-end screen (:mod:`timegen.baselines.snn_screen`); ``timegen reproduce sensitivity``: the
verdicts' sensitivity table from finished setup runs (:mod:`timegen.baselines.sensitivity`).

Every trained agent is evaluated plastic (its mean θ, the headline), as its frozen twin and
with its best θ, beside the random and constant-action yardsticks
(:mod:`timegen.baselines.reproduce`); ``--shipped`` evaluates the shipped checkpoints
(``<cell>.npz`` and, where shipped, ``<cell>-best.npz``). ``--setup najarro-risi`` trains the
Ant under Najarro & Risi's setup (:mod:`timegen.baselines.najarro_risi`) instead of timegen's;
``timegen reproduce cartpole --setup NAME`` runs one CartPole sensitivity setup
(:data:`timegen.baselines.setups.SETUP_NOTES`) in ``reproduce-cartpole-NAME[-quick]``.

Progress goes to stderr: the cells' bar and a line before each phase that shows none (the
kernels' compilation on a first run, then the tables and figures); stdout has the results
table and the wall time of the whole command.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from timegen.baselines import report, reproduce, setups, shipping, snn_screen
from timegen.baselines.commands import reproduce_sensitivity
from timegen.commands.options import add_executor_options, executor_problem, positive_int

HELP = "reproduce the paper's experiments"
"""One line for ``timegen --help``."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``timegen reproduce``."""
    parser.add_argument("experiment", choices=["cartpole", "ant", "snn-screen", "sensitivity"],
                        help="which experiment")  # fmt: skip
    parser.add_argument(
        "--quick", action="store_true",
        help="a reduced grid that runs end to end in a few minutes on 2 cores",
    )  # fmt: skip
    parser.add_argument(
        "--reduced", action="store_true",
        help="snn-screen only: a reduced grid (2 front ends, tiny budget, small H, low cap) "
        "that runs in seconds, for tests",
    )  # fmt: skip
    parser.add_argument(
        "--ship", nargs="?", const=SHIP_TO, default=None, type=Path, metavar="DIR",
        help="snn-screen only: copy the finished screen's evidence (the snn-static "
        "checkpoints of the front end its gate chose, every H and seed) into DIR "
        "(default: the package's checkpoints folder) and list them in its MANIFEST.json",
    )  # fmt: skip
    parser.add_argument(
        "--shipped", action="store_true",
        help="evaluate the shipped reference checkpoints (no training; CartPole only)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=None,
        help="output folder (default: reproduce-<experiment>[-quick|-shipped|-reduced]; "
        f"snn-screen: {SCREEN_OUT}; sensitivity: ROOT/sensitivity)",
    )  # fmt: skip
    parser.add_argument(
        "--max-lifetime", type=positive_int, default=None, metavar="STEPS",
        help="cap of each uncapped evaluation lifetime (default: the experiment's, "
        "10,000,000 for the full CartPole grid; the frozen twins' never exceeds it)",
    )  # fmt: skip
    parser.add_argument(
        "--setup", choices=["timegen", *sorted({s for _, s, _ in setups.ALL_SETUPS})],
        default="timegen", metavar="NAME",
        help="whose training setup: timegen's (default); najarro-risi (Ant only: "
        "Najarro & Risi's network, random initial weights, ES; far beyond 2 cores); or a "
        "CartPole sensitivity setup on the sensitivity grid (ff paper kinds, H = 400, 800, "
        f"1600, 3 seeds), each in its own folder: {', '.join(setups.SETUP_NOTES)} "
        "(timegen.baselines.setups.SETUP_NOTES says what each changes and why)",
    )  # fmt: skip
    parser.add_argument(
        "--front-end", default=snn_screen.REFERENCE, metavar="NAME",
        help="cartpole/ant: the SNN front end of every SNN cell: 'reference' (default: the "
        f"one the SNN screen's gate chose, {SCREEN_OUT}/gate.json: direct current, 4 "
        "sub-steps, τ_m 2, gain 5/3; SNNSettings' defaults) or a screen front end's name, "
        "e.g. rate-n4-tau4-g20 (the front end before the screen: two input neurons per "
        "component, τ_m 4, gain 20) (timegen.baselines.snn_screen.FRONT_ENDS)",
    )  # fmt: skip
    add_executor_options(parser, "cells")
    reproduce_sensitivity.add_arguments(parser)
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


EXPERIMENT_NAMES = {"cartpole": "CartPole", "ant": "Ant"}
"""How the messages name each experiment that takes a ``--setup``."""
SCREEN_OUT = Path("reproduction/snn-screen")
"""Where the full SNN screen's results go by default (committed with the repository)."""
SHIP_TO = reproduce.shipped_checkpoints()
"""Where ``--ship`` copies the screen's checkpoints by default (the package's own)."""


def _error(message: str) -> int:
    print(f"timegen reproduce: error: {message}", file=sys.stderr)
    return 2


def _say(line: str) -> None:
    """A phase line, on stderr with the progress bar."""
    print(line, file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    """Run the experiment and print its results table."""
    start = time.perf_counter()
    problem = executor_problem(args)
    if problem:
        return _error(problem)
    if args.ship is not None and args.experiment != "snn-screen":
        return _error("--ship copies the finished SNN screen's checkpoints; run 'timegen "
                      "reproduce snn-screen --ship' (a CartPole or Ant run is shipped by "
                      "timegen.baselines.shipping.ship)")  # fmt: skip
    if args.experiment == "snn-screen":
        return run_screen(args)
    if args.experiment == "sensitivity":
        return reproduce_sensitivity.run(args)
    if args.reduced:
        return _error("--reduced is snn-screen's reduced grid; use --quick for a reduced "
                      f"{args.experiment} grid")  # fmt: skip
    if args.shipped and args.experiment != "cartpole":
        return _error(
            f"--shipped evaluates the shipped CartPole checkpoints only; no {args.experiment} "
            f"checkpoints are shipped. Train and evaluate them with 'timegen reproduce "
            f"{args.experiment}', or run 'timegen reproduce cartpole --shipped'"
        )
    setup = getattr(args, "setup", "timegen")
    if setup != "timegen" and (args.experiment, setup, args.quick) not in setups.ALL_SETUPS:
        other = min(e for e, s, _ in setups.ALL_SETUPS if s == setup)
        return _error(f"--setup {setup} applies to the {EXPERIMENT_NAMES[other]} only; run "
                      f"'timegen reproduce {other} --setup {setup}'")  # fmt: skip
    if setup != "timegen" and args.shipped:
        return _error(f"--setup {setup} trains its agents; drop --shipped")
    if args.shipped and args.quick:
        return _error("--shipped takes no --quick (it trains nothing); drop one of the two")
    if args.shipped:
        experiment = reproduce.CARTPOLE_SHIPPED
    elif setup != "timegen":
        experiment = setups.ALL_SETUPS[(args.experiment, setup, args.quick)]
    else:
        experiment = reproduce.EXPERIMENTS[(args.experiment, args.quick)]
    if args.max_lifetime is not None:
        experiment = replace(experiment, max_lifetime=args.max_lifetime)
    front_end, problem = _front_end(args)
    if problem:
        return _error(problem)
    experiment = replace(experiment, front_end=front_end)
    suffix = "-shipped" if args.shipped else "-quick" if args.quick else ""
    named = "" if setup == "timegen" else f"-{setup}"
    named += f"-{front_end.name}" if front_end else ""
    out = args.out or Path(f"reproduce-{args.experiment}{named}{suffix}")
    try:
        reproduce.check_same_experiment(experiment, out)
    except ValueError as exc:
        return _error(str(exc))
    outcome = reproduce.run_experiment(
        experiment,
        out,
        args.executor,
        args.workers,
        args.address,
        progress=not args.no_progress,
        say=_say,
        start=start,
        command=args.command_line,
    )
    print(report.format_report(outcome))
    print(f"results in {out}/: lifetimes.csv (plastic mean θ and yardsticks), "
          "lifetimes_frozen.csv, lifetimes_best.csv, plasticity.csv, best.csv, "
          "results_by_horizon.csv, verdicts.md, report.json, figures")  # fmt: skip
    return 0


def _front_end(args: argparse.Namespace) -> tuple[snn_screen.FrontEnd | None, str]:
    """``--front-end``'s front end (None: the reference, ``SNNSettings``' defaults) and an
    error message (empty: none)."""
    if args.front_end == snn_screen.REFERENCE:
        return None, ""
    if args.shipped:
        return None, "--shipped evaluates the shipped checkpoints as trained; drop --front-end"
    try:
        return snn_screen.front_end_named(args.front_end), ""
    except ValueError as exc:
        return None, f"--front-end {args.front_end}: {exc}"


def run_screen(args: argparse.Namespace) -> int:
    """``timegen reproduce snn-screen``: run (or continue) the screen, print the gate."""
    for flag, given in (("--quick", args.quick), ("--shipped", args.shipped),
                        ("--max-lifetime", args.max_lifetime is not None),
                        ("--setup", getattr(args, "setup", "timegen") != "timegen"),
                        ("--front-end", args.front_end != snn_screen.REFERENCE)):  # fmt: skip
        if given:
            return _error(f"snn-screen takes no {flag} (its design is fixed in "
                          "timegen.baselines.snn_screen); --reduced runs its reduced "
                          "grid")  # fmt: skip
    out = args.out or (Path("reproduce-snn-screen-reduced") if args.reduced else SCREEN_OUT)
    if args.ship is not None:
        try:
            written = shipping.ship_screen(out, args.ship, args.command_line)
        except (FileNotFoundError, ValueError) as exc:
            return _error(str(exc))
        print(f"shipped {len(written)} checkpoints of the screen's chosen front end into "
              f"{args.ship}/ ({', '.join(p.name for p in written)}); MANIFEST.json lists "
              "each with the lifespans 'timegen evaluate' reproduces")  # fmt: skip
        return 0

    def progress(record: dict) -> None:
        if not args.no_progress:
            _say(f"{record['cell']}: lifespans {record['lifespans']}")

    _say(f"SNN front-end screen in {out}/ (finished cells are skipped)...")
    result = snn_screen.run_screen(out, args.reduced, args.executor, args.workers,
                                   args.address, progress)  # fmt: skip
    verdict = result["gate"]
    word = "passed" if verdict["passed"] else "failed"
    print(f"budget {result['budget']}; gate {word}: best front end {verdict['front_end']}, "
          f"median lifespan {verdict['statistic']:g} (cap {verdict['cap']:,}). "
          f"Tables: {out}/table.md, {out}/table.csv, {out}/budget.md")  # fmt: skip
    return 0
