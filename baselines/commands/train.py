"""``timegen train``: train a reference plastic agent with OpenAI-ES at a training horizon.

OpenAI-ES is Salimans et al. 2017, "Evolution Strategies as a Scalable Alternative to
Reinforcement Learning"; the defaults are the recipe that learns the reference agents,
:data:`timegen.baselines.training.RECIPE` (population 64, σ 0.1, lr 0.02, antithetic
sampling, centred ranks, Adam). ``--no-antithetic --shaping none --optimizer sgd`` gives
the paper's plain update. Writes ``run.json``, ``es_state.npz``, ``log.csv``,
``agent_mean.npz`` and ``agent_best.npz`` (checkpoints of the mean θ and of the best
candidate) to ``--out`` (see :mod:`timegen.baselines.training`). Every argument is checked
before any work starts.

The defaults are read from ``RECIPE`` and :class:`~timegen.baselines.training.TrainConfig`
(not repeated here): an ES option left out stays None and is filled in :func:`run`, and
``--help`` looks them up when it is printed (building the parser imports no baselines, so
``timegen --help`` stays fast).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from timegen.commands.options import (
    add_executor_options,
    executor_problem,
    nonnegative_int,
    positive_int,
)

_FROM_CONFIG = ("generations", "seed")
"""Options whose defaults are :class:`~timegen.baselines.training.TrainConfig`'s; the other
ES options default to :data:`~timegen.baselines.training.RECIPE`'s fields."""

HELP = "train a reference plastic agent with evolution strategies"
"""One line for ``timegen --help``."""


def _defaults() -> dict[str, Any]:
    """The defaults of the ES options (imports the baselines)."""
    from timegen.baselines.training import RECIPE, TrainConfig

    recipe = {f.name: getattr(RECIPE, f.name) for f in fields(RECIPE)}
    config = {f.name: f.default for f in fields(TrainConfig) if f.name in _FROM_CONFIG}
    return {**recipe, **config}


def _help_shows_defaults(parser: argparse.ArgumentParser, actions: list[argparse.Action]) -> None:
    """Have ``parser``'s help show the real defaults of ``actions`` (looked up when printed)."""
    format_help = parser.format_help

    def with_defaults() -> str:
        defaults = _defaults()
        for action in actions:
            action.default = defaults[action.dest]
        return format_help()

    parser.format_help = with_defaults  # type: ignore[method-assign]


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
        "The ES defaults are the recipe that learns the reference agents on CartPole "
        "(timegen.baselines.training.RECIPE: antithetic sampling, centred ranks, Adam). "
        "--no-antithetic --shaping none --optimizer sgd gives the paper's plain update, whose "
        "step grows with the fitness scale (on CartPole at H=200 it needs --lr 0.001). log.csv "
        "counts per generation the lifetimes that diverged and marks tied generations (every "
        "candidate with the same fitness: ES has no gradient there)."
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
    es = parser.add_argument_group("evolution strategy (defaults: the recipe that learns)")
    actions = [
        es.add_argument(
            "--population",
            type=int,
            metavar="P",
            help="candidates per generation, >= 2, even with antithetic sampling "
            "(default: %(default)s)",
        ),
        es.add_argument(
            "--generations",
            type=nonnegative_int,
            metavar="G",
            help="generations in total (default: %(default)s)",
        ),
        es.add_argument(
            "--seed",
            type=nonnegative_int,
            metavar="S",
            help="integer seed of the run (default: %(default)s)",
        ),
        es.add_argument(
            "--sigma", type=float, help="initial perturbation std σ (default: %(default)s)"
        ),
        es.add_argument("--lr", type=float, help="initial learning rate α (default: %(default)s)"),
        es.add_argument(
            "--antithetic",
            action=argparse.BooleanOptionalAction,
            help="mirrored sampling, even P (default: %(default)s)",
        ),
        es.add_argument(
            "--shaping",
            choices=("none", "centered_rank"),
            help="fitness shaping; none is the raw fitness (default: %(default)s)",
        ),
        es.add_argument(
            "--optimizer",
            choices=("sgd", "adam"),
            help="update rule; sgd is the paper's (default: %(default)s)",
        ),
        es.add_argument("--weight-decay", type=float, help="L2 coefficient (default: %(default)s)"),
        es.add_argument(
            "--lr-decay", type=float, help="α decay per generation (default: %(default)s)"
        ),
        es.add_argument("--lr-min", type=float, help="α floor (default: %(default)s)"),
        es.add_argument(
            "--sigma-decay", type=float, help="σ decay per generation (default: %(default)s)"
        ),
        es.add_argument("--sigma-min", type=float, help="σ floor (default: %(default)s)"),
    ]
    _help_shows_defaults(parser, actions)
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
    if args.population is not None and args.population < 2:
        return _error(f"--population must be at least 2, got {args.population}")
    problem = executor_problem(args)
    if problem:
        return _error(problem)

    from timegen.baselines.training import RECIPE, RunDirectoryError, TrainConfig, train_agent

    given = {f.name: getattr(args, f.name) for f in fields(RECIPE) if f.name in args}
    given = {name: value for name, value in given.items() if value is not None}
    population = given.get("population", RECIPE.population)
    if given.get("antithetic", RECIPE.antithetic) and population % 2:
        return _error(
            f"--population must be even with antithetic sampling (the default), got "
            f"{population}; pass --no-antithetic for an odd population"
        )
    run_options = {k: getattr(args, k) for k in _FROM_CONFIG if getattr(args, k) is not None}
    try:
        hyper = replace(RECIPE, **given)
        config = TrainConfig(
            agent=args.agent,
            env=args.env,
            horizon=args.horizon,
            topology=args.topology,
            neuron=args.neuron,
            hidden=tuple(args.hidden),
            episodes=args.episodes,
            es=hyper,
            **run_options,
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
