"""``timegen evaluate CHECKPOINT``: one reference checkpoint, uncapped, for a few lifetimes.

For the researcher who just trained something: it reads the checkpoint (its kind, the id it
was trained on and its training horizon H, :func:`timegen.baselines.checkpoint.load_checkpoint`),
evaluates it with the horizon removed (:func:`timegen.evaluate.evaluate`, as scoring does)
and prints each lifetime with why it ended (the table's ``end``: e.g. ``pole_angle`` or
``cart_position`` on CartPole), how many ended each way, and the task's headline (the same
numbers ``timegen score`` computes, :func:`timegen.summary.summarize`; no CI, since a CI's
unit is the trained agent and this is one): for lifespan tasks the indefinite fraction and
the Kaplan–Meier median of L/H, for reward tasks the retention at 10·H (a perturbation-suite
``--env`` gives the suite's headline). The defaults are the task's protocol (episodes,
``max_lifetime``, seeds), so the lifetimes are those a submission of this checkpoint would
be scored on. ``--frozen`` evaluates the checkpoint's *frozen twin* instead: the same θ
with every plasticity rate set to 0 (:meth:`timegen.baselines.agents.PlasticAgent.frozen`),
named e.g. ``ann-oja-ff (frozen)``, on the same seeds, so the two runs show what plasticity
does. Nothing is written.

A policy exported to ONNX (``timegen evaluate policy.onnx --env ID --horizon H``, with
``--state IN=OUT`` per recurrent state tensor) runs the same way, through onnxruntime in an
isolated agent process as scoring runs it (:mod:`timegen.onnx_policy`); an ONNX file
records neither its task nor its horizon, so both are required.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pandas as pd

from timegen import ends
from timegen.agents import AgentLoadError, load_agent
from timegen.baselines.checkpoint import Checkpoint, CheckpointError, load_checkpoint
from timegen.commands.options import nonnegative_int, positive_int
from timegen.evaluate import AgentError, evaluate
from timegen.isolation import AgentCrashed, AgentProcess
from timegen.protocol import TaskProtocol
from timegen.tasks import Task, get_task

HELP = "evaluate one trained checkpoint uncapped and print its lifetimes and headline"
"""One line for ``timegen --help``."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``timegen evaluate``."""
    parser.add_argument(
        "checkpoint", type=Path,
        help="a reference agent's .npz (from timegen train), or a policy exported to .onnx",
    )  # fmt: skip
    parser.add_argument(
        "--horizon", type=positive_int, default=None, metavar="H",
        help="an ONNX policy's training horizon (required for .onnx; an .npz records its own)",
    )  # fmt: skip
    parser.add_argument(
        "--state", action="append", default=[], metavar="IN=OUT",
        help="a recurrent ONNX policy's state input and the output of its next value "
        "(repeat per state tensor); zeroed at each lifetime",
    )  # fmt: skip
    parser.add_argument(
        "--episodes", type=positive_int, default=None, metavar="N",
        help="uncapped lifetimes to run (default: the task protocol's, 5 for CartPole)",
    )  # fmt: skip
    parser.add_argument(
        "--max-lifetime", type=positive_int, default=None, metavar="STEPS",
        help="cap of each lifetime; one that reaches it is censored (default: the task "
        "protocol's, 1,000,000 for CartPole)",
    )  # fmt: skip
    parser.add_argument(
        "--env", default=None, metavar="ID",
        help="the id to evaluate on (default: the one the checkpoint was trained on; a "
        "perturbation-suite id of that task works too)",
    )  # fmt: skip
    parser.add_argument(
        "--seed", type=nonnegative_int, default=None, metavar="S",
        help="environment seed of episode 0, episode e uses S + e (default: the protocol's, "
        "1,000,000)",
    )  # fmt: skip
    parser.add_argument(
        "--frozen", action="store_true",
        help="evaluate the frozen twin: the same parameters with every plasticity rate set "
        "to 0 (the control for what plasticity does)",
    )  # fmt: skip


def _fail(message: str) -> int:
    print(f"timegen evaluate: error: {message}", file=sys.stderr)
    return 2


def _task_for(checkpoint: Checkpoint, env: str | None) -> Task:
    """The task to evaluate on; ValueError when the checkpoint was not trained for it."""
    task = get_task(env or checkpoint.env_id)
    if task.trained_on != checkpoint.env_id:
        raise ValueError(
            f"{checkpoint.path} was trained on {checkpoint.env_id}, but agents for {task.id} "
            f"are trained on {task.trained_on}; give --env {checkpoint.env_id} or one of its "
            "perturbation-suite ids"
        )
    return task


def _protocol(task: Task, horizon: int, args: argparse.Namespace) -> TaskProtocol:
    """The task's protocol at one horizon, with the options' episodes, cap and seed."""
    return replace(
        task.protocol,
        horizons=(horizon,),
        episodes=args.episodes or task.episodes,
        max_lifetime=args.max_lifetime or task.max_lifetime,
        seed=task.protocol.seed if args.seed is None else args.seed,
    )


def _state_pairs(pairs: list[str]) -> dict[str, str]:
    """``--state IN=OUT`` options as ``{IN: OUT}``; ValueError for a malformed one."""
    state = {}
    for pair in pairs:
        name, sep, out = pair.partition("=")
        if not (sep and name and out):
            raise ValueError(f"--state {pair!r}: give the state input and its output, IN=OUT")
        state[name] = out
    return state


def run_onnx(args: argparse.Namespace) -> int:
    """``timegen evaluate policy.onnx --env ID --horizon H``: the ONNX policy, isolated."""
    from timegen.onnx_policy import onnx_agent  # deferred: onnxruntime's session, .onnx only

    if args.env is None or args.horizon is None:
        return _fail(f"{args.checkpoint}: an ONNX file records neither its task nor its "
                     "training horizon; give --env ID and --horizon H")  # fmt: skip
    if args.frozen:
        return _fail("--frozen is for a reference agent's checkpoint; an ONNX policy has no "
                     "plasticity timegen could switch off")  # fmt: skip
    if not args.checkpoint.is_file():
        return _fail(f"{args.checkpoint}: file not found")
    try:
        task, state = get_task(args.env), _state_pairs(args.state)
    except ValueError as exc:
        return _fail(str(exc))
    start = time.perf_counter()
    protocol = _protocol(task, args.horizon, args)
    name = args.checkpoint.stem
    with AgentProcess() as process:
        try:
            agent = onnx_agent(process, args.checkpoint.resolve(), task.trained_on,
                               args.horizon, state, name=name)  # fmt: skip
        except AgentCrashed as exc:
            return _fail(str(exc).splitlines()[0])
        print(f"{args.checkpoint}: ONNX policy at H = {args.horizon}; {protocol.episodes} "
              f"lifetimes on {task.id} (seeds {protocol.seed}.."
              f"{protocol.seed + protocol.episodes - 1}), each capped at "
              f"{protocol.max_lifetime:,} steps ...", flush=True)  # fmt: skip
        try:
            table = evaluate(agent, task.id, args.horizon, protocol.episodes, protocol.seed,
                             protocol.max_lifetime, name=name)  # fmt: skip
        except AgentError as exc:
            table = exc.table
    print(format_report(table, task, protocol))
    print(f"wall time {time.perf_counter() - start:.1f} s")
    return 1 if table["error"].fillna("").astype(bool).any() else 0


def run(args: argparse.Namespace) -> int:
    """Load, evaluate, print; exit 2 for a file or option that cannot be used."""
    if args.checkpoint.suffix == ".onnx":
        return run_onnx(args)
    if args.horizon is not None or args.state:
        return _fail("--horizon and --state are for an ONNX policy; a checkpoint records its "
                     "training horizon")  # fmt: skip
    start = time.perf_counter()
    try:
        checkpoint = load_checkpoint(args.checkpoint)
        task = _task_for(checkpoint, args.env)
    except (CheckpointError, ValueError) as exc:
        return _fail(str(exc))
    horizon = checkpoint.horizon
    if horizon is None:
        return _fail(f"{args.checkpoint}: records no training horizon, so L/H is undefined "
                     "(checkpoints written by timegen train record it)")  # fmt: skip
    protocol = _protocol(task, horizon, args)
    kind = checkpoint.spec.kind
    try:
        agent = load_agent(kind, args.checkpoint, task.trained_on, horizon, frozen=args.frozen)
    except AgentLoadError as exc:
        return _fail(str(exc))
    name = agent_name(checkpoint, args.frozen)
    last = protocol.seed + protocol.episodes - 1
    print(f"{args.checkpoint}: {name} trained on {checkpoint.env_id} at H = {horizon}"
          f"{_frozen_note(checkpoint) if args.frozen else ''}; {protocol.episodes} lifetimes "
          f"on {task.id} (seeds {protocol.seed}..{last}), each capped at "
          f"{protocol.max_lifetime:,} steps ...", flush=True)  # fmt: skip
    table = evaluate(agent, task.id, horizon, protocol.episodes, protocol.seed,
                     protocol.max_lifetime, name=name)  # fmt: skip
    print(format_report(table, task, protocol))
    print(f"wall time {time.perf_counter() - start:.1f} s")
    return 1 if table["error"].fillna("").astype(bool).any() else 0


def agent_name(checkpoint: Checkpoint, frozen: bool = False) -> str:
    """The agent's name in the output: ``<kind>-<topology>``, with `` (frozen)`` for the
    frozen twin (e.g. ``ann-oja-ff (frozen)``)."""
    name = f"{checkpoint.spec.kind}-{checkpoint.spec.topology}"
    return f"{name} (frozen)" if frozen else name


def _frozen_note(checkpoint: Checkpoint) -> str:
    """What ``--frozen`` changed: how many of θ's entries are rates, now 0."""
    mask = checkpoint.make_agent().rate_mask
    if not mask.any():
        return f", frozen twin ({checkpoint.spec.kind} is static: no rates, the same agent)"
    rates = f"{int(mask.sum()):,} plasticity rates of {mask.size:,} parameters"
    return f", frozen twin: its {rates} set to 0"


def _fmt(value: Any, spec: str) -> str:
    """A number as ``spec``; ``-`` when undefined (None, NaN), ``∞`` when infinite."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if value in ("inf", math.inf):
        return "∞"
    if value in ("-inf", -math.inf):
        return "-∞"
    return format(value, spec)


def _ended(row: dict[str, Any]) -> str:
    """Why the lifetime of ``row`` ended: its ``end`` (:mod:`timegen.ends`), with what that
    means for the lifespan (censored), the step of a divergence or the error."""
    end = row["end"] or ends.UNKNOWN_LABEL
    if end == ends.ERROR:
        return f"error: {row['error']}"
    if end == ends.DIVERGED:
        return f"diverged at step {row['diverged_at']:,}"
    return f"{end} (censored)" if row["censored"] else end


def _counted(counts: dict[str, int]) -> str:
    """``summary["ends"]`` as one line: ``ends: pole_angle 2, max_lifetime 1``."""
    return "ends: " + ", ".join(f"{end} {n}" for end, n in counts.items())


def _columns(task: Task, table: pd.DataFrame) -> list[tuple[str, list[str]]]:
    """The per-lifetime columns after the lifespan: what the task's headline is made of."""
    from timegen import metrics  # deferred with scoring: scipy, so `timegen --help` stays fast

    records = table.to_dict("records")
    if task.kind == "lifespan":
        columns = [("L/H", [f"{v:.2f}" for v in metrics.lifespan_ratio(table)])]
        if task.is_suite:
            post = metrics.post_perturbation_ratio(table)
            columns.append(("(L−T)/H", [f"{v:.2f}" for v in post]))
        return columns
    columns = [
        ("return", [f"{r['total_return']:.1f}" for r in records]),
        ("retention_10", [_fmt(metrics.retention(r, 10), ".3f") for r in records]),
    ]
    if task.is_suite:
        columns.append(("recovery", [_fmt(metrics.recovery(r), ".3f") for r in records]))
    return columns


def format_report(table: pd.DataFrame, task: Task, protocol: TaskProtocol) -> str:
    """The lifetimes of ``table`` (one checkpoint's), one line each with why it ended (its
    ``end``), how many ended each way, and the task's headline (with 95% CIs only when
    ``table`` holds two or more trained agents, with a line that says so)."""
    from timegen import metrics  # deferred with scoring: scipy, so `timegen --help` stays fast
    from timegen.summary import ci_note, summarize  # deferred with metrics

    records = table.fillna({"error": "", "end": ""}).to_dict("records")
    columns = _columns(task, table)
    widths = [max(len(name), 8) for name, _ in columns]
    header = " ".join(f"{name:>{w}}" for (name, _), w in zip(columns, widths, strict=True))
    lines = [f"{'episode':>7} {'seed':>9} {'lifespan':>10} {header}  end"]
    for i, row in enumerate(records):
        values = " ".join(f"{c[i]:>{w}}" for (_, c), w in zip(columns, widths, strict=True))
        lines.append(f"{row['episode']:>7} {row['seed']:>9} {row['lifespan']:>10,} {values}  "
                     f"{_ended(row)}")  # fmt: skip
    summary = summarize(table, task.id, protocol)
    lines.append(_counted(summary["ends"]))
    for name, estimate in summary["headline"].items():
        ci = (
            f" [{_fmt(estimate['low'], '.3f')}, {_fmt(estimate['high'], '.3f')}] (95% CI)"
            if summary["n_agents"] > 1
            else ""
        )
        lines.append(f"{metrics.LABELS.get(name, name)}: {_fmt(estimate['value'], '.3f')}{ci}")
    lines.append(ci_note(summary))
    if task.kind == "reward" and not any(math.isfinite(metrics.retention(r, 10)) for r in records):
        lines.append("(retention at 10·H needs lifetimes of 10·H steps or more and reward "
                     "within H; raise --max-lifetime)")  # fmt: skip
    return "\n".join(lines)
