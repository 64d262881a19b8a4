"""``timegen train``: train a reference plastic agent with OpenAI-ES at a training horizon.

OpenAI-ES is Salimans et al. 2017, "Evolution Strategies as a Scalable Alternative to
Reinforcement Learning"; the defaults are the paper's plain update (raw fitness, SGD), the
options switch on Salimans et al.'s antithetic sampling, centred ranks, Adam and decays.
Writes ``run.json``, ``es_state.npz``, ``log.csv``, ``agent_mean.npz`` and ``agent_best.npz``
(checkpoints of the mean θ and of the best candidate) to ``--out`` (see
:mod:`timegen.baselines.training`). Every argument is checked before any work starts.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields
from pathlib import Path

from timegen.commands.options import (
    add_executor_options,
    executor_problem,
    nonnegative_int,
    positive_int,
)

_DEFAULTS = {"population": 64, "generations": 100, "seed": 0, "sigma": 0.1, "lr": 0.01}


def _hidden(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(x) for x in text.split(","))
    except ValueError:
        sizes = ()
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"must be positive ints separated by commas: {text!r}")
    return sizes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``timegen train``."""
    parser.epilog = (
        "The ES defaults are the paper's plain update (raw fitness, SGD), whose step grows "
        "with the fitness scale: on CartPole at H=200 it needs --lr 0.001. The recipe of the "
        "learning test (ann-abcd and snn-stdp reach H=200): --antithetic --shaping "
        "centered_rank --optimizer adam --sigma 0.1 --lr 0.02 --population 64."
    )
    run = parser.add_argument_group("what to train")
    run.add_argument(
        "--agent",
        required=True,
        metavar="KIND",
        help="agent kind, e.g. ann-abcd, snn-stdp (see timegen.baselines.AGENTS)",
    )
    run.add_argument(
        "--topology",
        choices=("ff", "rnn"),
        default="ff",
        help="feedforward or recurrent (default: ff)",
    )
    run.add_argument(
        "--neuron",
        choices=("lif", "if"),
        default="lif",
        help="spiking neuron of SNN agents (default: lif; ignored for ANNs)",
    )
    run.add_argument(
        "--hidden",
        type=_hidden,
        default=(32, 32),
        metavar="N,N",
        help="hidden layer sizes (default: 32,32)",
    )
    run.add_argument("--env", required=True, metavar="ID", help="a timegen/ id (timegen envs)")
    run.add_argument(
        "--horizon",
        required=True,
        type=positive_int,
        metavar="H",
        help="training horizon: every lifetime is truncated at step H",
    )
    run.add_argument(
        "--episodes",
        type=positive_int,
        default=1,
        help="episodes per candidate; fitness is their mean (default: 1)",
    )
    es = parser.add_argument_group("evolution strategy (defaults: the paper's update)")
    es.add_argument(
        "--population",
        type=int,
        default=_DEFAULTS["population"],
        metavar="P",
        help="candidates per generation, >= 2 (default: 64)",
    )
    es.add_argument(
        "--generations",
        type=nonnegative_int,
        default=_DEFAULTS["generations"],
        metavar="G",
        help="generations in total (default: 100)",
    )
    es.add_argument(
        "--seed",
        type=nonnegative_int,
        default=_DEFAULTS["seed"],
        metavar="S",
        help="integer seed of the run (default: 0)",
    )
    es.add_argument(
        "--sigma",
        type=float,
        default=_DEFAULTS["sigma"],
        help="initial perturbation std σ (default: 0.1)",
    )
    es.add_argument(
        "--lr", type=float, default=_DEFAULTS["lr"], help="initial learning rate α (default: 0.01)"
    )
    es.add_argument("--antithetic", action="store_true", help="mirrored sampling (even P)")
    es.add_argument(
        "--shaping",
        choices=("none", "centered_rank"),
        default="none",
        help="fitness shaping (default: none, the raw fitness)",
    )
    es.add_argument(
        "--optimizer",
        choices=("sgd", "adam"),
        default="sgd",
        help="update rule (default: sgd, the paper's)",
    )
    es.add_argument("--weight-decay", type=float, default=0.0, help="L2 coefficient (default 0)")
    es.add_argument("--lr-decay", type=float, default=1.0, help="α decay per generation")
    es.add_argument("--lr-min", type=float, default=0.0, help="α floor")
    es.add_argument("--sigma-decay", type=float, default=1.0, help="σ decay per generation")
    es.add_argument("--sigma-min", type=float, default=0.0, help="σ floor")
    where = parser.add_argument_group("where")
    where.add_argument(
        "--out",
        required=True,
        type=Path,
        metavar="DIR",
        help="run directory (ES state, log.csv, agent_mean.npz, agent_best.npz)",
    )
    where.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out (exactly as if never interrupted)",
    )
    add_executor_options(where, "fitness evaluations")
    where.add_argument("--checkpoint-interval", type=float, default=0.0, metavar="SECONDS",
                       help="least time between checkpoints (default 0: every generation; "
                       "the last one is always written)")  # fmt: skip
    where.add_argument("--no-progress", action="store_true", help="no progress bar")


def _error(message: str) -> int:
    print(f"timegen train: error: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    """Check every argument, then train; 0 on success, 2 on bad input."""
    from timegen.baselines import AGENTS
    from timegen.envs import get_task

    if args.agent not in AGENTS:
        return _error(f"unknown agent kind {args.agent!r}; choose from {', '.join(AGENTS)}")
    try:
        get_task(args.env)
    except ValueError as error:
        return _error(str(error))
    if args.population < 2:
        return _error(f"--population must be at least 2, got {args.population}")
    problem = executor_problem(args)
    if problem:
        return _error(problem)

    from timegen.baselines.es import ESHyperParams
    from timegen.baselines.training import RunDirectoryError, TrainConfig, train_agent

    try:
        hyper = ESHyperParams(
            **{f.name: getattr(args, f.name) for f in fields(ESHyperParams) if f.name in args}
        )
        config = TrainConfig(
            agent=args.agent,
            env=args.env,
            horizon=args.horizon,
            topology=args.topology,
            neuron=args.neuron,
            hidden=tuple(args.hidden),
            generations=args.generations,
            seed=args.seed,
            episodes=args.episodes,
            es=hyper,
        )
        fitness = config.fitness()
        result = train_agent(
            config,
            args.out,
            executor=args.executor,
            workers=args.workers,
            address=args.address,
            resume=args.resume,
            progress=not args.no_progress,
            fitness=fitness,
            checkpoint_interval=args.checkpoint_interval,
        )
    except (RunDirectoryError, ValueError) as error:
        return _error(str(error))
    history = result.history
    last = (
        f"last generation: mean {history['mean'][-1]:.4g}, max {history['max'][-1]:.4g}; "
        if len(history["mean"])
        else ""
    )
    print(
        f"{config.agent} on {config.env} at H={config.horizon}: {result.state.generation} "
        f"generations; {last}best {result.params.best_fitness:.4g}. Wrote {args.out}/"
    )
    return 0
