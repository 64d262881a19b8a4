"""The ES training loop: ask, evaluate, tell, checkpoint, every generation.

The strategy is OpenAI-ES (Salimans et al. 2017, "Evolution Strategies as a Scalable
Alternative to Reinforcement Learning"; see :mod:`timegen.baselines.es`). A run lives in one
output directory:

- ``run.json``: what defines the run (problem, hyper-parameters, seed); written once;
- ``es_state.npz``: the whole ES state and the per-generation history, replaced atomically
  (temporary file, fsync, ``os.replace``) after every generation;
- ``log.csv``: one row per generation: ``generation, mean, max, min, sigma, seconds,
  diverged, tied``: the raw fitness of the generation's candidates (mean, max, min), the σ
  they were sampled with, wall seconds of the generation (ask, evaluate (during which the
  previous generation's files are written) and tell), how many candidate lifetimes ended by
  divergence (the agent's plastic state became non-finite; 0 for a fitness that does not
  report it), and ``tied``: 1 when every candidate scored the same fitness (ES has no
  gradient there), else 0. Rewritten atomically from the state after it;
- ``agent_mean.npz`` and ``agent_best.npz`` (agent runs): the mean θ and the best candidate
  so far, as :func:`timegen.baselines.save_checkpoint` files (load them with
  :func:`timegen.baselines.load_checkpoint`), rewritten atomically after the state, at most
  every 2 seconds (``extras_interval``) and always after the last generation.

``log.csv`` and the agent checkpoints are derived from ``es_state.npz``; resuming rebuilds them.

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
and of ``timegen train``.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from timegen.baselines.agents import AgentSpec
from timegen.baselines.es import ESHyperParams, ESState, EvolvedParams, OpenES
from timegen.baselines.es import from_arrays as es_from_arrays
from timegen.baselines.es import to_arrays as es_to_arrays
from timegen.baselines.executors import Executor, FitnessFunction, SerialExecutor
from timegen.baselines.fitness import AgentFitness
from timegen.baselines.parameters import PARAMETER_MAP

RUN_FILE = "run.json"
STATE_FILE = "es_state.npz"
LOG_FILE = "log.csv"
AGENT_FILES = {"mean": "agent_mean.npz", "best": "agent_best.npz"}
LOG_COLUMNS = ("generation", "mean", "max", "min", "sigma", "seconds", "diverged", "tied")
HISTORY = ("mean", "max", "min", "sigma", "seconds", "diverged", "tied")
"""Per-generation history, stored in ``es_state.npz`` as ``history_<key>`` (float64)."""
_COUNTS = ("diverged", "tied")  # history columns written to log.csv as ints

RECIPE = ESHyperParams(
    population=64, sigma=0.1, lr=0.02, antithetic=True, shaping="centered_rank", optimizer="adam"
)
"""The ES recipe that learns the reference agents on CartPole (Salimans et al.'s options:
mirrored sampling, centred-rank shaping, Adam); the default of :class:`TrainConfig` and of
``timegen train``. :class:`~timegen.baselines.es.ESHyperParams`' own defaults are the paper's
plain update (raw fitness, SGD), whose step grows with the fitness scale."""

log = logging.getLogger(__name__)


class RunDirectoryError(ValueError):
    """The output directory holds a run that this one may not continue or overwrite."""


def atomic_write(path: Path, data: bytes, durable: bool = True) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never a mix.

    A temporary file in the same directory is written, then renamed over ``path``. With
    ``durable`` it is fsynced first, so the new file also survives a crash of the machine
    (a killed process never loses a completed rename either way).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        if durable:
            f.flush()
            os.fsync(f.fileno())
    os.replace(tmp, path)


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """``arrays`` serialised with ``np.savez`` (no pickle)."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file (no pickle)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _canonical(obj: Any) -> Any:
    return json.loads(json.dumps(obj, sort_keys=True))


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


def check_run_directory(out: Path, run: dict[str, Any], resume: bool) -> bool:
    """Check that ``out`` may hold the run described by ``run``; True if there is state to resume.

    A directory without ``run.json`` starts a new run. One holding the same run continues
    it with ``resume`` and is refused without; one holding a different run is always refused.
    """
    run_file = Path(out) / RUN_FILE
    if not run_file.exists():
        return False
    try:
        stored = json.loads(run_file.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise RunDirectoryError(f"{out} holds an unreadable {RUN_FILE}: {error}") from None
    wanted = _canonical(run)
    if stored != wanted:
        diffs = _differences(stored, wanted)
        raise RunDirectoryError(
            f"{out} holds a different run ({'; '.join(diffs[:5])}); "
            "choose another output directory (--out)"
        )
    if not resume:
        done = ""
        state_file = Path(out) / STATE_FILE
        if state_file.exists():
            done = f" ({int(load_npz(state_file)['generation'])} generations done)"
        raise RunDirectoryError(
            f"{out} already holds this run{done}; pass --resume to continue it, "
            "or choose another output directory (--out)"
        )
    return (Path(out) / STATE_FILE).exists()


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for key in sorted(set(a) | set(b)):
            name = f"{prefix}{key}"
            if key not in a or key not in b:
                out.append(f"{name} only in {'the stored run' if key in a else 'this run'}")
            else:
                out.extend(_differences(a[key], b[key], f"{name}."))
        return out
    return [] if a == b else [f"{prefix.rstrip('.')}: stored {a!r}, now {b!r}"]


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


def _log_csv(history: dict[str, np.ndarray], start: int = 0, header: bool = True) -> bytes:
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    if header:
        writer.writerow(LOG_COLUMNS)
    for g in range(start, len(history["mean"])):
        writer.writerow(
            [
                g,
                *(repr(float(history[k][g])) for k in ("mean", "max", "min", "sigma")),
                f"{history['seconds'][g]:.6f}",
                *(int(history[k][g]) for k in _COUNTS),
            ]
        )
    return text.getvalue().encode()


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


def _report_ties(history: dict[str, list[float]], ceiling: float | None = None) -> None:
    """One warning for the run's tied generations (every candidate with the same fitness),
    leaving out those tied at ``ceiling``, the best fitness possible (all reached H)."""
    tied = np.flatnonzero(np.asarray(history["tied"]) > 0)
    if ceiling is not None:
        tied = tied[np.asarray(history["mean"])[tied] < ceiling]
    if len(tied):
        first = int(tied[0])
        log.warning(
            "%d of %d generations had every candidate score the same fitness (first: "
            "generation %d, fitness %.6g): ES has no gradient there; see the tied column "
            "of log.csv",
            len(tied),
            len(history["tied"]),
            first,
            history["mean"][first],
        )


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
    on_checkpoint: Callable[[Path, EvolvedParams, ESState], None] | None = None,
    progress: bool = False,
    checkpoint_interval: float = 0.0,
    extras_interval: float = 2.0,
) -> TrainResult:
    """Run OpenAI-ES for ``generations`` generations from θ₀ = ``mean0`` (or ``mean0()``).

    With ``out``, the state is checkpointed there after every generation and ``resume``
    continues a run found there; ``run`` describes the run (its identity, stored in
    ``run.json`` and checked on resume; the number of generations is not part of it, so a
    run can be extended). ``on_checkpoint(out, params, state)`` writes extra files derived
    from the state (after the state is on disk), at most every ``extras_interval`` seconds
    and always with the first and the last checkpoint; 0 writes them every generation. With
    ``checkpoint_interval`` > 0, checkpoints are at least that many seconds apart (the last
    generation is always written). ``executor`` defaults to in-process evaluation.
    """
    if isinstance(generations, bool) or not isinstance(generations, int) or generations < 0:
        raise ValueError(f"generations must be an int >= 0, got {generations!r}")
    strategy = OpenES(fitness.num_params, hyper)
    identity = run_identity(hyper, seed, fitness.num_params, run)
    out_path = Path(out) if out is not None else None
    found = False
    if out_path is not None:
        found = check_run_directory(out_path, identity, resume)
        out_path.mkdir(parents=True, exist_ok=True)
        if not (out_path / RUN_FILE).exists():
            atomic_write(
                out_path / RUN_FILE, json.dumps(identity, indent=2, sort_keys=True).encode()
            )

    history: dict[str, list[float]] = {k: [] for k in HISTORY}
    if found:
        assert out_path is not None
        arrays = load_npz(out_path / STATE_FILE)
        params, state = es_from_arrays(arrays)
        lacking = [f"history_{k}" for k in HISTORY if f"history_{k}" not in arrays]
        if lacking:
            raise RunDirectoryError(
                f"{out_path / STATE_FILE} was written by an older timegen (it lacks "
                f"{', '.join(lacking)}) and cannot be resumed exactly; start the run again "
                "in another output directory (--out)"
            )
        for k in HISTORY:
            history[k] = [float(x) for x in arrays[f"history_{k}"]]
    else:
        params, state = strategy.init(mean0() if callable(mean0) else mean0, seed)

    rows_on_disk = [-1]  # log.csv rows written so far (-1: rewrite the file from the state)
    last_extras = [-np.inf]  # when the on_checkpoint files were last written

    def save_derived(
        params: EvolvedParams, state: ESState, hist: dict[str, np.ndarray], last: bool
    ) -> None:
        """The files rebuilt from the state: log.csv and the ``on_checkpoint`` files."""
        assert out_path is not None
        n = len(hist["mean"])
        if rows_on_disk[0] < 0:
            atomic_write(out_path / LOG_FILE, _log_csv(hist), durable=False)
        elif n > rows_on_disk[0]:
            with open(out_path / LOG_FILE, "ab") as f:  # append; a torn row is rebuilt on resume
                f.write(_log_csv(hist, start=rows_on_disk[0], header=False))
        rows_on_disk[0] = n
        now = time.monotonic()
        if on_checkpoint is not None and (last or now >= last_extras[0] + extras_interval):
            last_extras[0] = now
            on_checkpoint(out_path, params, state)

    def save(
        params: EvolvedParams, state: ESState, hist: dict[str, np.ndarray], last: bool
    ) -> None:
        assert out_path is not None
        arrays = es_to_arrays(params, state)
        arrays.update({f"history_{k}": v for k, v in hist.items()})
        atomic_write(out_path / STATE_FILE, npz_bytes(arrays))
        save_derived(params, state, hist, last)

    def snapshot() -> tuple[EvolvedParams, ESState, dict[str, np.ndarray]]:
        return params, state, {k: np.asarray(v, np.float64) for k, v in history.items()}

    executor = executor or SerialExecutor(fitness)
    # the snapshot to write next, and how: written while the workers evaluate the next
    # generation (when resuming, first rebuild the derived files in case the run was killed
    # between them)
    unsaved = (save_derived if found else save, snapshot()) if out_path is not None else None
    last_write = -np.inf

    def write(pending: tuple[Callable[..., None], tuple[Any, ...]] | None, last: bool) -> bool:
        """Write ``pending`` if due (always when ``last``); whether it was written."""
        nonlocal last_write
        if pending is None or not (last or time.monotonic() >= last_write + checkpoint_interval):
            return False
        last_write = time.monotonic()
        save_fn, args = pending
        save_fn(*args, last=last)
        return True

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=generations, initial=min(state.generation, generations), unit="gen")
    try:
        while state.generation < generations:
            start = time.perf_counter()
            population = strategy.ask(params, state)
            pending_values = executor.submit(population)
            if write(unsaved, last=False):
                unsaved = None
            values, diverged = split_fitness(pending_values(), population.size)
            params, state = strategy.tell(params, state, population, values)
            seconds = time.perf_counter() - start
            for key, value in (
                ("mean", values.mean()),
                ("max", values.max()),
                ("min", values.min()),
                ("sigma", population.sigma),
                ("seconds", seconds),
                ("diverged", diverged.sum()),
                ("tied", values.max() == values.min()),
            ):
                history[key].append(float(value))
            if out_path is not None:
                unsaved = (save, snapshot())
            if bar is not None:
                postfix = {"mean": f"{values.mean():.4g}", "max": f"{values.max():.4g}"}
                postfix["diverged"] = str(int(history["diverged"][-1]))
                ties = int(sum(history["tied"]))
                if ties:
                    postfix["tied"] = str(ties)
                bar.set_postfix(postfix, refresh=False)
                bar.update(1)
        write(unsaved, last=True)
    finally:
        if bar is not None:
            bar.close()
    _report_ties(history, getattr(fitness, "max_fitness", None))
    return TrainResult(
        params=params,
        state=state,
        history={k: np.asarray(v, np.float64) for k, v in history.items()},
        out=out_path,
    )


_INIT_STREAM = 2


def initial_mean(fitness: AgentFitness, seed: int) -> np.ndarray:
    """θ₀ of a run with ``seed``: the agent's initial individual from the run's own stream."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_INIT_STREAM,)))
    return fitness.init_params(rng)


@dataclass(frozen=True)
class TrainConfig:
    """One agent training run (what ``timegen train`` takes); the ES defaults to :data:`RECIPE`."""

    agent: str
    """Agent kind, a key of :data:`timegen.baselines.AGENTS`."""
    env: str = "timegen/CartPole-v1"
    """A registered ``timegen/`` id."""
    horizon: int = 200
    """Training horizon H (lifetimes are truncated at step H)."""
    topology: str = "ff"
    """``ff`` or ``rnn``."""
    neuron: str = "lif"
    """``lif`` or ``if`` (SNN agents; ignored for ANNs)."""
    hidden: tuple[int, ...] = (32, 32)
    """Hidden layer sizes."""
    generations: int = 100
    """Generations to run (not part of the run's identity: a run can be extended)."""
    seed: int = 0
    """Integer seed: θ₀, every perturbation and every episode derive from it."""
    episodes: int = 1
    """Episodes per candidate (fitness = their mean)."""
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
    from timegen.baselines.checkpoint import save_checkpoint

    best = params.best_fitness if np.isfinite(params.best_fitness) else None
    for which, values in (("mean", params.mean), ("best", params.best)):
        path = Path(out) / AGENT_FILES[which]
        tmp = path.with_name(f".{path.name}.tmp")
        info = {"es_generation": state.generation, "es_params": which, "best_fitness": best}
        save_checkpoint(tmp, spec, values, env_id, horizon, extra={**(extra or {}), **info})
        os.replace(tmp, path)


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
    from timegen.baselines.executors import make_executor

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
    "TrainConfig",
    "TrainResult",
    "atomic_write",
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
