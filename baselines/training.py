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

from timegen.baselines.agents import AgentSpec
from timegen.baselines.checkpoint import save_checkpoint
from timegen.baselines.es import ESHyperParams, ESState, EvolvedParams, OpenES
from timegen.baselines.executors import Executor, FitnessFunction, SerialExecutor, make_executor
from timegen.baselines.fitness import AgentFitness
from timegen.baselines.networks import TOPOLOGIES
from timegen.baselines.neurons import NEURONS
from timegen.baselines.parameters import PARAMETER_MAP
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
from timegen.files import atomic_path

AGENT_FILES = {"mean": "agent_mean.npz", "best": "agent_best.npz"}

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

    def __post_init__(self) -> None:
        if not (isinstance(self.patience, int) and self.patience >= 1):
            raise ValueError(f"patience must be an int >= 1, got {self.patience!r}")

    def reached_at(self, means: Sequence[float]) -> int | None:
        """The number of generations after which the rule was first met (None: not yet)."""
        streak = 0
        for generation, mean in enumerate(means, start=1):
            streak = streak + 1 if mean >= self.target else 0
            if streak >= self.patience:
                return generation
        return None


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
    the most it runs).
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
    start = min(state.generation, generations)
    with tqdm(total=generations, initial=start, unit="gen", disable=not progress) as bar:
        while state.generation < generations and not _met(stop, history):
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


def _met(stop: StopRule | None, history: History) -> bool:
    return stop is not None and stop.reached_at(history.columns["mean"]) is not None


_INIT_STREAM = 2


def initial_mean(fitness: AgentFitness, seed: int) -> np.ndarray:
    """θ₀ of a run with ``seed``: the agent's initial individual from the run's own stream."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_INIT_STREAM,)))
    return fitness.init_params(rng)


@dataclass(frozen=True)
class TrainConfig:
    """One agent training run; the ES defaults to :data:`RECIPE`.

    ``timegen train``'s options are these fields and ``es``'s: each field's docstring (its
    first sentence) is the option's help.
    """

    agent: str
    """Agent kind, a key of :data:`timegen.baselines.AGENTS`, e.g. ann-abcd or snn-stdp."""
    env: str = "timegen/CartPole-v1"
    """The ``timegen/`` id to train on (``timegen envs`` lists them)."""
    horizon: int = 200
    """Training horizon H: every lifetime is truncated at step H."""
    topology: str = field(default="ff", metadata={"choices": TOPOLOGIES})
    """Feedforward (``ff``) or recurrent (``rnn``) network."""
    neuron: str = field(default="lif", metadata={"choices": NEURONS})
    """Spiking neuron of SNN agents (ignored for ANNs)."""
    hidden: tuple[int, ...] = (32, 32)
    """Hidden layer sizes."""
    generations: int = 100
    """Number of ES generations in total. Not part of the run's identity: a run can be
    extended."""
    seed: int = 0
    """Integer seed of the run. θ₀, all the ES noise and every episode derive from it."""
    episodes: int = 1
    """Episodes per candidate; its fitness is their mean."""
    stop_at: float = 0.0
    """Stop early once the population's mean fitness reaches this fraction of the best
    possible (H, on a lifespan task) in ``patience`` consecutive generations; 0 never stops
    early. Like ``generations``, not part of the run's identity."""
    patience: int = 3
    """Consecutive generations at ``stop_at`` that end the run."""
    es: ESHyperParams = RECIPE
    """The ES hyper-parameters (population, σ, α, sampling, shaping, optimizer, decays)."""

    def fitness(self) -> AgentFitness:
        """The fitness function of this run (agent on env at horizon H)."""
        return AgentFitness(
            kind=self.agent,
            env_id=self.env,
            horizon=self.horizon,
            topology=self.topology,
            neuron=self.neuron,
            episodes=self.episodes,
            agent_options={"hidden": tuple(self.hidden)},
        )

    def stop_rule(self, fitness: AgentFitness) -> StopRule | None:
        """The :class:`StopRule` of ``stop_at`` and ``patience`` (None when ``stop_at`` is 0);
        an error on a task without a best possible fitness (reward tasks)."""
        if not self.stop_at:
            return None
        if not 0 < self.stop_at <= 1:
            raise ValueError(f"stop_at must be in (0, 1], got {self.stop_at!r}")
        if fitness.max_fitness is None:
            raise ValueError(
                f"stop_at needs a task with a best possible fitness; {self.env} is a reward "
                "task (train it for a fixed number of generations)"
            )
        return StopRule(self.stop_at * fitness.max_fitness, self.patience)

    def problem(self, fitness: AgentFitness) -> dict[str, Any]:
        """What the run optimises (part of its identity in ``run.json``)."""
        spec = fitness.agent.spec
        return {
            "agent": spec.to_dict(),
            "parameter_map": PARAMETER_MAP,
            "env": self.env,
            "horizon": self.horizon,
            "episodes": self.episodes,
            "fitness": fitness.task.kind
            if fitness.task.kind == "lifespan"
            else f"sum of info[{fitness.task.fitness_key!r}]",
        }


def save_agent_checkpoints(
    out: Path,
    spec: AgentSpec,
    params: EvolvedParams,
    state: ESState,
    env_id: str,
    horizon: int,
    extra: dict[str, Any] | None = None,
) -> None:
    """Write ``agent_mean.npz`` (θ) and ``agent_best.npz`` (best candidate) to ``out``.

    Both are :func:`timegen.baselines.save_checkpoint` files, each replaced atomically; their
    ``extra`` holds the ES generation, which parameters they are and the best fitness.
    """
    best = params.best_fitness if np.isfinite(params.best_fitness) else None
    for which, values in (("mean", params.mean), ("best", params.best)):
        info = {"es_generation": state.generation, "es_params": which, "best_fitness": best}
        with atomic_path(Path(out) / AGENT_FILES[which]) as tmp:
            save_checkpoint(tmp, spec, values, env_id, horizon, extra={**(extra or {}), **info})


def train_agent(
    config: TrainConfig,
    out: Path | str,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    progress: bool = False,
    fitness: AgentFitness | None = None,
    checkpoint_interval: float = 0.0,
) -> TrainResult:
    """Train ``config.agent`` on ``config.env`` at horizon H; files in ``out`` (see module doc)."""
    fitness = fitness or config.fitness()
    hyper = config.es
    problem = config.problem(fitness)
    out = Path(out)
    identity = run_identity(hyper, config.seed, fitness.num_params, problem)
    check_run_directory(out, identity, resume)  # before any worker starts

    def init() -> np.ndarray:
        return initial_mean(fitness, config.seed)

    spec = fitness.agent.spec
    extra = {"es_seed": config.seed, "es_population": config.es.population}

    def on_checkpoint(path: Path, params: EvolvedParams, state: ESState) -> None:
        save_agent_checkpoints(path, spec, params, state, config.env, config.horizon, extra)

    with make_executor(executor, fitness, workers=workers, address=address) as ex:
        return run_es(
            fitness,
            hyper,
            init,
            config.seed,
            config.generations,
            out=out,
            executor=ex,
            resume=resume,
            run=problem,
            on_checkpoint=on_checkpoint,
            progress=progress,
            checkpoint_interval=checkpoint_interval,
            stop=config.stop_rule(fitness),
        )


__all__ = [
    "AGENT_FILES",
    "HISTORY",
    "LOG_COLUMNS",
    "LOG_FILE",
    "RECIPE",
    "RUN_FILE",
    "STATE_FILE",
    "RunDirectoryError",
    "StopRule",
    "TrainConfig",
    "TrainResult",
    "check_run_directory",
    "initial_mean",
    "load_npz",
    "npz_bytes",
    "run_es",
    "run_identity",
    "save_agent_checkpoints",
    "split_fitness",
    "train_agent",
]
