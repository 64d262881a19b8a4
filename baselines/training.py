"""The ES training loop: ask, evaluate, tell, checkpoint, every generation.

The strategy is OpenAI-ES (Salimans et al. 2017, "Evolution Strategies as a Scalable
Alternative to Reinforcement Learning"; see :mod:`timegen.baselines.es`). A run lives in one
output directory: ``run.json``, ``es_state.npz``, ``log.csv`` and, for agent runs,
``agent_mean.npz`` and ``agent_best.npz`` (see :mod:`timegen.baselines.run_directory`).

Everything a generation needs is derived from the seed and the generation index, and the
state is saved exactly (float64), so a run killed at any moment (even with SIGKILL) and
restarted with ``resume=True`` ends with exactly the numbers of an uninterrupted run. A
generation's files are written while the workers evaluate the next generation (so they are
one generation behind at most; :func:`run_es` returns only when the last state is on disk).
Only the ``seconds`` column and timing fields differ.

What ES cannot see is reported: tied generations are counted on the progress bar and, at
the end of :func:`run_es`, in one warning on the ``timegen.baselines.training`` logger
(printed to stderr when logging is not configured); diverged lifetimes are on the bar too.

A fitness function returns ``(n,)`` fitnesses, or ``(n, 2)``: column 0 the fitness (what ES
maximises), column 1 the number of the candidate's episodes that ended by divergence
(:class:`~timegen.baselines.fitness.AgentFitness` does).

:data:`RECIPE` is the ES recipe that learns the reference agents (population 64, σ 0.1,
lr 0.02, antithetic sampling, centred ranks, Adam): the default of :class:`TrainConfig`
and of ``timegen train``, whose options are :class:`TrainConfig`'s and
:class:`~timegen.baselines.es.ESHyperParams`' fields.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from timegen.baselines.es import ESHyperParams, ESState, EvolvedParams, OpenES
from timegen.baselines.executors import Executor, FitnessFunction, SerialExecutor
from timegen.baselines.run_directory import (
    HISTORY,
    LOG_COLUMNS,
    LOG_FILE,
    RUN_FILE,
    STATE_FILE,
    History,
    OnCheckpoint,
    RunDirectory,
    RunDirectoryError,
    Snapshot,
    check_run_directory,
    load_npz,
    npz_bytes,
)

RECIPE = ESHyperParams(
    population=64, sigma=0.1, lr=0.02, antithetic=True, shaping="centered_rank", optimizer="adam"
)
"""The ES recipe that learns the reference agents on CartPole (Salimans et al.'s options:
mirrored sampling, centred-rank shaping, Adam); the default of :class:`TrainConfig` and of
``timegen train``. :class:`~timegen.baselines.es.ESHyperParams`' own defaults are the paper's
plain update (raw fitness, SGD), whose step grows with the fitness scale."""

log = logging.getLogger(__name__)


def run_identity(
    hyper: ESHyperParams, seed: int, num_params: int, problem: dict[str, Any] | None = None
) -> dict[str, Any]:
    """What defines a run (stored in ``run.json``): strategy, hyper-parameters, seed, problem."""
    identity = {
        "strategy": OpenES.name,
        "hyper": asdict(hyper),
        "seed": int(seed),
        "num_params": int(num_params),
    }
    if problem is not None:
        identity["problem"] = problem
    return identity


@dataclass(frozen=True)
class StopRule:
    """Stop a run once the population's mean fitness has reached ``target`` in each of the
    last ``patience`` generations (e.g. 0.95·H on a lifespan task: the agents reached H).

    The rule reads only the run's history, so a resumed or extended run that already met it
    stops at once, and a run is judged the same however often it was interrupted.
    """

    target: float
    patience: int = 3
    extra: int = 0
    """Generations to run on once the rule is met (a fixed budget after reaching H); a run
    that never meets it still ends at its ``generations``."""

    def __post_init__(self) -> None:
        if not (isinstance(self.patience, int) and self.patience >= 1):
            raise ValueError(f"patience must be an int >= 1, got {self.patience!r}")
        if isinstance(self.extra, bool) or not (isinstance(self.extra, int) and self.extra >= 0):
            raise ValueError(f"extra generations must be an int >= 0, got {self.extra!r}")

    def reached_at(self, means: Sequence[float]) -> int | None:
        """The number of generations after which the rule was first met (None: not yet)."""
        streak = 0
        for generation, mean in enumerate(means, start=1):
            streak = streak + 1 if mean >= self.target else 0
            if streak >= self.patience:
                return generation
        return None

    def finished(self, means: Sequence[float], generations: int) -> bool:
        """Whether a run with these per-generation means is over: ``extra`` generations after
        the rule was met, else after ``generations``."""
        reached = self.reached_at(means)
        return len(means) >= (generations if reached is None else reached + self.extra)


@dataclass
class TrainResult:
    """The outcome of :func:`run_es`."""

    params: EvolvedParams
    """Final mean θ and best candidate."""
    state: ESState
    """Final ES state."""
    history: dict[str, np.ndarray] = field(repr=False)
    """Per-generation float64 arrays of :data:`HISTORY` (``mean, max, min, sigma, seconds,
    diverged, tied``; length = generations)."""
    out: Path | None = None
    """The run directory."""
    reached_at: int | None = None
    """With a :class:`StopRule`: the generations after which it was met (None: never)."""


def split_fitness(values: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """A fitness function's result ``(n,)`` or ``(n, k)`` as (fitness ``(n,)``: column 0,
    diverged episodes per candidate ``(n,)``: column 1, zeros when not reported)."""
    values = np.asarray(values, np.float64)
    if values.shape == (size,):
        return values, np.zeros(size)
    if values.ndim == 2 and values.shape[0] == size and values.shape[1] >= 1:
        diverged = values[:, 1] if values.shape[1] > 1 else np.zeros(size)
        return values[:, 0], diverged
    raise ValueError(f"fitness must be shaped ({size},) or ({size}, 2), got {values.shape}")


def _report_ties(history: History, ceiling: float | None = None) -> None:
    """One warning for the run's tied generations (every candidate with the same fitness),
    leaving out those tied at ``ceiling``, the best fitness possible (all reached H)."""
    tied = np.flatnonzero(np.asarray(history.columns["tied"]) > 0)
    if ceiling is not None:
        tied = tied[np.asarray(history.columns["mean"])[tied] < ceiling]
    if len(tied):
        first = int(tied[0])
        log.warning(
            "%d of %d generations had every candidate score the same fitness (first: "
            "generation %d, fitness %.6g): ES has no gradient there; see the tied column "
            "of log.csv",
            len(tied),
            len(history.columns["tied"]),
            first,
            history.columns["mean"][first],
        )


class _Checkpoints:
    """When a run's snapshots reach its directory: the newest one is held and written while
    the workers evaluate the next generation, at most every ``interval`` seconds, and the
    last one always (:meth:`flush`). Without a directory nothing is held or written."""

    def __init__(self, directory: RunDirectory | None, interval: float):
        self.directory = directory
        self.interval = interval
        self._pending: tuple[Callable[[Snapshot, bool], None], Snapshot] | None = None
        self._last_write = -np.inf

    def hold(
        self, params: EvolvedParams, state: ESState, history: History, derived_only: bool = False
    ) -> None:
        """Hold the run as it is now, to be written next (replacing the snapshot held);
        ``derived_only``: only its derived files (the state on disk is this one already)."""
        if self.directory is not None:
            save = self.directory.save_derived if derived_only else self.directory.save
            self._pending = (save, Snapshot(params, state, history.arrays()))

    def write_if_due(self, last: bool = False) -> None:
        """Write the held snapshot if ``interval`` has passed since the last write (or ``last``)."""
        if self._pending is None:
            return
        if not (last or time.monotonic() >= self._last_write + self.interval):
            return
        self._last_write = time.monotonic()
        save, snapshot = self._pending
        save(snapshot, last)
        self._pending = None

    def flush(self) -> None:
        """Write the held snapshot now, as the run's last."""
        self.write_if_due(last=True)


def _generation(
    strategy: OpenES,
    executor: Executor,
    params: EvolvedParams,
    state: ESState,
    history: History,
    checkpoints: _Checkpoints,
) -> tuple[EvolvedParams, ESState]:
    """One generation: ask, evaluate (the previous generation's files are written
    meanwhile), tell; its row is appended to ``history``."""
    start = time.perf_counter()
    population = strategy.ask(params, state)
    pending = executor.submit(population)
    checkpoints.write_if_due()
    fitness, diverged = split_fitness(pending(), population.size)
    params, state = strategy.tell(params, state, population, fitness)
    history.append(fitness, diverged, population.sigma, time.perf_counter() - start)
    return params, state


def _show(bar: tqdm, history: History) -> None:
    """The newest generation on the progress bar: mean and max fitness, diverged, ties."""
    postfix = {
        "mean": f"{history.last('mean'):.4g}",
        "max": f"{history.last('max'):.4g}",
        "diverged": str(int(history.last("diverged"))),
    }
    if history.ties:
        postfix["tied"] = str(history.ties)
    bar.set_postfix(postfix, refresh=False)
    bar.update(1)


def run_es(
    fitness: FitnessFunction,
    hyper: ESHyperParams,
    mean0: np.ndarray | Callable[[], np.ndarray],
    seed: int,
    generations: int,
    out: Path | str | None = None,
    executor: Executor | None = None,
    resume: bool = False,
    run: dict[str, Any] | None = None,
    on_checkpoint: OnCheckpoint | None = None,
    progress: bool = False,
    checkpoint_interval: float = 0.0,
    extras_interval: float = 2.0,
    stop: StopRule | None = None,
) -> TrainResult:
    """Run OpenAI-ES for ``generations`` generations from θ₀ = ``mean0`` (or ``mean0()``).

    With ``out``, the state is checkpointed there after every generation and ``resume``
    continues a run found there; ``run`` describes the run (its identity, stored in
    ``run.json`` and checked on resume; the number of generations is not part of it, so a
    run can be extended). ``on_checkpoint(out, params, state)`` writes extra files derived
    from the state (after the state is on disk), at most every ``extras_interval`` seconds
    and always with the first and the last checkpoint; 0 writes them every generation. With
    ``checkpoint_interval`` > 0, checkpoints are at least that many seconds apart (the last
    generation is always written). ``executor`` defaults to in-process evaluation. With
    ``stop``, the run ends early once the :class:`StopRule` is met (``generations`` is then
    the most it runs unless the rule's ``extra`` generations take it further).
    """
    if isinstance(generations, bool) or not isinstance(generations, int) or generations < 0:
        raise ValueError(f"generations must be an int >= 0, got {generations!r}")
    strategy = OpenES(fitness.num_params, hyper)
    directory = None if out is None else RunDirectory(Path(out), on_checkpoint, extras_interval)
    identity = run_identity(hyper, seed, fitness.num_params, run)
    saved = None if directory is None else directory.open(identity, resume)
    if saved is None:
        params, state = strategy.init(mean0() if callable(mean0) else mean0, seed)
        history = History()
    else:
        params, state, history = saved
    checkpoints = _Checkpoints(directory, checkpoint_interval)
    # a resumed state is on disk already: rebuild only the derived files (the run may have
    # been killed between them)
    checkpoints.hold(params, state, history, derived_only=saved is not None)
    executor = executor or SerialExecutor(fitness)
    total = generations + (stop.extra if stop else 0)  # at most
    start = min(state.generation, total)
    with tqdm(total=total, initial=start, unit="gen", disable=not progress) as bar:
        while not _finished(stop, history, state.generation, generations):
            params, state = _generation(strategy, executor, params, state, history, checkpoints)
            checkpoints.hold(params, state, history)
            _show(bar, history)
        checkpoints.flush()
    _report_ties(history, getattr(fitness, "max_fitness", None))
    return TrainResult(
        params=params,
        state=state,
        history=history.arrays(),
        out=None if directory is None else directory.path,
        reached_at=None if stop is None else stop.reached_at(history.columns["mean"]),
    )


def _finished(stop: StopRule | None, history: History, done: int, generations: int) -> bool:
    """Whether a run that has ``done`` generations is over: ``generations`` run, or what
    ``stop`` says."""
    if stop is None:
        return done >= generations
    return stop.finished(history.columns["mean"], generations)


__all__ = [
    "HISTORY",
    "LOG_COLUMNS",
    "LOG_FILE",
    "RECIPE",
    "RUN_FILE",
    "STATE_FILE",
    "RunDirectoryError",
    "StopRule",
    "TrainResult",
    "check_run_directory",
    "load_npz",
    "npz_bytes",
    "run_es",
    "run_identity",
    "split_fitness",
]
