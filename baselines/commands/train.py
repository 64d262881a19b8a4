"""``timegen train``: train a reference plastic agent with OpenAI-ES at a training horizon.

OpenAI-ES is Salimans et al. 2017, "Evolution Strategies as a Scalable Alternative to
Reinforcement Learning"; the defaults are the recipe that learns the reference agents,
:data:`timegen.baselines.training.RECIPE` (population 64, σ 0.1, lr 0.02, antithetic
sampling, centred ranks, Adam). ``--no-antithetic --shaping none --optimizer sgd`` gives
the paper's plain update. Writes ``run.json``, ``es_state.npz``, ``log.csv``,
``agent_mean.npz`` and ``agent_best.npz`` (checkpoints of the mean θ and of the best
candidate) to ``--out`` (see :mod:`timegen.baselines.run_directory`). Every argument is
checked before any work starts. SNN agents take their front end from ``--encoding``,
``--substeps``, ``--tau-m`` and ``--input-gain`` (:class:`~timegen.baselines.neurons.SNNSettings`;
the defaults are the reference SNN, the front end the SNN screen's gate chose: direct
current, 4 sub-steps, τ_m 2, gain 5/3; ``--encoding rate --tau-m 4 --input-gain 20`` is the
front end before the screen, and such a run keeps the identity it had).
``--rate-scale X`` sets the value of a plasticity rate per unit of θ (default 10⁻³, which
leaves a run's identity as it was; checkpoints record it), and ``--extra-generations G``
trains G generations more once ``--stop-at`` is reached (a fixed budget after H).

The options of the run and of the ES are the fields of
:class:`~timegen.baselines.agent_training.TrainConfig` and
:class:`~timegen.baselines.es.ESHyperParams`
(:func:`~timegen.commands.options.add_dataclass_options`): their names, types, defaults
(``TrainConfig``'s, and for the ES its ``es`` default, ``RECIPE``) and help (the fields'
docstrings) are written only there.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields
from pathlib import Path

from timegen.baselines import agent_training
from timegen.baselines.agent_training import TrainConfig
from timegen.baselines.agents import agent_class
from timegen.baselines.es import ESHyperParams
from timegen.baselines.training import RunDirectoryError
from timegen.commands.options import (
    add_dataclass_options,
    add_executor_options,
    comma_separated,
    dataclass_values,
    executor_problem,
    nonnegative_int,
    positive_float,
    positive_int,
)
from timegen.tasks import get_task

HELP = "train a reference plastic agent with evolution strategies"
"""One line for ``timegen --help``."""

EPILOG = (
    "The ES defaults are the recipe that learns the reference agents on CartPole "
    "(timegen.baselines.training.RECIPE: antithetic sampling, centred ranks, Adam). "
    "--no-antithetic --shaping none --optimizer sgd gives the paper's plain update, whose "
    "step grows with the fitness scale (on CartPole at H=200 it needs --lr 0.001). log.csv "
    "counts per generation the lifetimes that diverged and marks tied generations (every "
    "candidate with the same fitness: ES has no gradient there)."
)

RUN_OPTIONS = ("agent", "topology", "neuron", "hidden", "rate_scale", "env", "horizon",
               "episodes")  # fmt: skip
"""The :class:`~timegen.baselines.agent_training.TrainConfig` fields under "what to train"; its
other fields (``generations``, ``seed``) come under "evolution strategy", before every
``ESHyperParams`` field."""
SNN_OPTIONS = agent_training.SNN_FRONT_END
"""The :class:`~timegen.baselines.agent_training.TrainConfig` fields under "SNN front end"."""
REQUIRED = ("agent", "env", "horizon")
"""Options without a default: what to train, where and at which horizon is always said."""
TYPES = {
    "hidden": comma_separated(positive_int, "positive ints"),
    "horizon": positive_int,
    "episodes": positive_int,
    "generations": nonnegative_int,
    "extra_generations": nonnegative_int,
    "rate_scale": positive_float,
    "seed": nonnegative_int,
    "substeps": positive_int,
    "tau_m": positive_float,
    "input_gain": positive_float,
}
"""Stricter parsers than the fields' types."""
METAVARS = {
    "agent": "KIND",
    "env": "ID",
    "hidden": "N,N",
    "horizon": "H",
    "generations": "G",
    "extra_generations": "G",
    "rate_scale": "X",
    "seed": "S",
    "population": "P",
    "substeps": "N",
    "tau_m": "TAU",
    "input_gain": "G",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``timegen train`` (see the module docstring)."""
    common = {"types": TYPES, "metavars": METAVARS, "required": REQUIRED}
    parser.epilog = EPILOG
    run = parser.add_argument_group("what to train")
    add_dataclass_options(run, TrainConfig, names=RUN_OPTIONS, **common)
    snn = parser.add_argument_group(
        "SNN front end (SNN agents only; defaults: the reference SNN, the screen's choice)"
    )
    add_dataclass_options(snn, TrainConfig, names=SNN_OPTIONS, **common)
    es = parser.add_argument_group("evolution strategy (defaults: the recipe that learns)")
    skip = (*RUN_OPTIONS, *SNN_OPTIONS, "es")
    rest = [f.name for f in fields(TrainConfig) if f.name not in skip]
    add_dataclass_options(es, TrainConfig, names=rest, **common)
    add_dataclass_options(es, ESHyperParams, defaults=TrainConfig.es, **common)  # RECIPE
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
    try:
        agent_class(args.agent)
    except ValueError as error:
        return _error(str(error))
    try:
        get_task(args.env)
    except ValueError as error:
        return _error(str(error))
    if args.population < 2:
        return _error(f"--population must be at least 2, got {args.population}")
    if args.antithetic and args.population % 2:
        return _error(
            f"--population must be even with antithetic sampling (on by default), got "
            f"{args.population}; pass --no-antithetic for an odd population"
        )
    problem = executor_problem(args)
    if problem:
        return _error(problem)
    try:
        config = TrainConfig(
            **dataclass_values(TrainConfig, args),
            es=ESHyperParams(**dataclass_values(ESHyperParams, args)),
        )
        fitness = config.fitness()
        result = agent_training.train_agent(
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
