"""Does a reference kind learn? The first ES generation whose mean fitness reaches a target.

The learning table of BENCHMARKS.md (``benchmarks/learning_table.py``) and the learning
tests are built on :func:`first_generation`: the trainer's own ES (the default recipe of
:data:`timegen.baselines.training.RECIPE`, ask/tell of
:class:`~timegen.baselines.es.OpenES`, θ₀ from the run's seed as ``timegen train`` draws
it), evaluated in this process, stopped at the first generation whose mean fitness over all
candidates reaches ``target``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from timegen.baselines.agent_training import TrainConfig, initial_mean
from timegen.baselines.es import OpenES
from timegen.baselines.executors import SerialExecutor
from timegen.baselines.training import split_fitness


@dataclass(frozen=True)
class LearningResult:
    """How one training run went, generation by generation, until it reached the target."""

    first: int | None
    """The first generation (0-based, as in ``log.csv``) whose mean fitness >= target."""
    means: tuple[float, ...]
    """Mean fitness of every generation run (the last one is ``first`` when reached)."""
    diverged: int
    """Candidate lifetimes that ended by divergence, over all generations run."""
    seconds: float
    """Wall time of the run."""


def first_generation(config: TrainConfig, target: float) -> LearningResult:
    """Run ``config`` for at most ``config.generations`` until the mean reaches ``target``."""
    fitness = config.fitness()
    strategy = OpenES(fitness.num_params, config.es)
    params, state = strategy.init(initial_mean(fitness, config.seed), config.seed)
    executor = SerialExecutor(fitness)
    start, means, diverged = time.perf_counter(), [], 0
    while state.generation < config.generations:
        population = strategy.ask(params, state)
        values, ended = split_fitness(executor.submit(population)(), population.size)
        means.append(float(np.mean(values)))
        diverged += int(np.sum(ended))
        if means[-1] >= target:
            return LearningResult(state.generation, tuple(means), diverged,
                                  time.perf_counter() - start)  # fmt: skip
        params, state = strategy.tell(params, state, population, values)
    return LearningResult(None, tuple(means), diverged, time.perf_counter() - start)
