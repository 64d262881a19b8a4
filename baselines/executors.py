"""Executors: where the fitness of an ES population is computed.

One interface, three places (the ES is Salimans et al. 2017, "Evolution Strategies as a
Scalable Alternative to Reinforcement Learning", whose workers also rebuild perturbations
from seeds):

- :class:`SerialExecutor`: in this process;
- :class:`ProcessExecutor`: a local pool of worker processes (the default; all cores);
- :class:`RayExecutor`: Ray actors on a local or remote cluster (``pip install "timegen[ray]"``).

Every worker builds the fitness function once, when it starts, and runs compiled code on one
thread (a worker is one core; the serial executor lets numba use every core). Each generation
it then receives a :class:`~timegen.baselines.es.Population` (θ, σ and integer seeds) and a slice
``start:stop`` of candidate indices, regenerates those candidates from the seeds and returns
their fitnesses; no candidate matrix crosses the wire. A candidate's fitness depends only on
its parameters and the generation's evaluation seed, so the result is bit-identical
whichever executor and however many workers compute it.

A fitness function is any picklable callable ``fitness(params (n, M) float64, seed: int) ->
(n,) float64`` with a ``num_params`` attribute (see :mod:`timegen.baselines.fitness`).
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Protocol

import numpy as np

from timegen.baselines.es import Population, noise_table

EXECUTORS: tuple[str, ...] = ("serial", "process", "ray")


class FitnessFunction(Protocol):
    """Fitness of a batch of candidates: ``(n, M)`` float64 parameters and a seed -> ``(n,)``."""

    num_params: int

    def __call__(self, params: np.ndarray, seed: int) -> np.ndarray: ...


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (macOS, Windows)
        return os.cpu_count() or 1


def split(population: Population, chunks: int) -> list[tuple[int, int]]:
    """Contiguous ``(start, stop)`` slices covering the population, mirrored pairs kept whole."""
    unit = 2 if population.antithetic else 1
    units = population.size // unit
    chunks = max(1, min(chunks, units))
    bounds = [unit * (units * c // chunks) for c in range(chunks + 1)]
    return [(a, b) for a, b in itertools.pairwise(bounds) if b > a]


def evaluate_slice(
    fitness: FitnessFunction, population: Population, start: int, stop: int
) -> np.ndarray:
    """Rebuild candidates ``start:stop`` from the seeds; their fitnesses ``(stop - start,)``."""
    values = np.asarray(fitness(population.params(start, stop), population.eval_seed), np.float64)
    if values.shape != (stop - start,):
        raise ValueError(f"fitness returned shape {values.shape}, expected ({stop - start},)")
    return values


Pending = Callable[[], np.ndarray]
"""What :meth:`Executor.submit` returns: call it to wait for the fitnesses ``(N,)``."""


class Executor:
    """Computes the fitness of every candidate of a population, in candidate order."""

    kind = "base"
    workers: int = 1

    def submit(self, population: Population) -> Pending:
        """Start evaluating ``population``; the returned function waits for its fitnesses.

        Between the two the caller may do other work (the trainer writes its checkpoint)
        while the workers compute.
        """
        raise NotImplementedError

    def evaluate(self, population: Population) -> np.ndarray:
        """Fitnesses ``(N,)`` float64 of ``population``."""
        return self.submit(population)()

    def close(self) -> None:
        """Release the workers."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """Evaluates in this process, one slice."""

    kind = "serial"

    def __init__(self, fitness: FitnessFunction, workers: int | None = None):
        self.fitness = fitness
        self.workers = 1

    def submit(self, population: Population) -> Pending:
        return lambda: evaluate_slice(self.fitness, population, 0, population.size)


_WORKER_FITNESS: FitnessFunction | None = None


def _init_worker(fitness: FitnessFunction) -> None:
    """Set up a worker: one core each, so compiled (numba) code runs on one thread."""
    global _WORKER_FITNESS
    _WORKER_FITNESS = fitness
    numba = sys.modules.get("numba")
    if numba is not None:
        numba.set_num_threads(1)
    noise_table()  # built once per process, before the first generation
    warm = getattr(fitness, "warm_up", None)
    if callable(warm):
        warm()


def _worker_evaluate(population: Population, start: int, stop: int) -> np.ndarray:
    assert _WORKER_FITNESS is not None, "worker was not initialised"
    return evaluate_slice(_WORKER_FITNESS, population, start, stop)


def _worker_ready(_: int = 0) -> int:
    return os.getpid()


class ProcessExecutor(Executor):
    """A local pool of ``workers`` processes (default: all cores), started with ``spawn``.

    Each generation is cut into ``workers * chunks_per_worker`` contiguous slices.
    """

    kind = "process"

    def __init__(
        self,
        fitness: FitnessFunction,
        workers: int | None = None,
        chunks_per_worker: int = 1,
        start_method: str = "spawn",
    ):
        self.workers = int(workers or available_cores())
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.chunks = self.workers * int(chunks_per_worker)
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context(start_method),
            initializer=_init_worker,
            initargs=(fitness,),
        )
        # start every worker now (and build its fitness function), not in generation 0
        list(self._pool.map(_worker_ready, range(self.workers)))

    def submit(self, population: Population) -> Pending:
        futures = [
            self._pool.submit(_worker_evaluate, population, a, b)
            for a, b in split(population, self.chunks)
        ]
        return lambda: np.concatenate([f.result() for f in futures])

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class _RayWorker:
    """A Ray actor holding one fitness function."""

    def __init__(self, fitness: FitnessFunction):
        _init_worker(fitness)
        self.fitness = fitness

    def evaluate(self, population: Population, start: int, stop: int) -> np.ndarray:
        return evaluate_slice(self.fitness, population, start, stop)

    def ready(self) -> bool:
        return True


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as error:
        raise ImportError(
            'the Ray executor needs Ray; install it with: pip install "timegen[ray]"'
        ) from error
    return ray


class RayExecutor(Executor):
    """``workers`` Ray actors (default: every CPU of the cluster), one CPU each.

    ``address=None`` starts a local Ray instance (unless Ray is already initialised in this
    process); otherwise it connects to ``address`` (``"auto"``, ``"ray://host:10001"``, ...).
    On a remote cluster, timegen must be installed on every node.
    """

    kind = "ray"

    def __init__(
        self,
        fitness: FitnessFunction,
        workers: int | None = None,
        address: str | None = None,
        chunks_per_worker: int = 1,
    ):
        ray = self._ray = _import_ray()
        self._owns_ray = False
        if not ray.is_initialized():
            if address is None:
                ray.init(num_cpus=workers or available_cores(), include_dashboard=False)
            else:
                ray.init(address=address)
            self._owns_ray = True
        self.workers = int(workers or int(ray.cluster_resources().get("CPU", 1)))
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.chunks = self.workers * int(chunks_per_worker)
        actor = ray.remote(num_cpus=1)(_RayWorker)
        fitness_ref = ray.put(fitness)
        self._actors = [actor.remote(fitness_ref) for _ in range(self.workers)]
        ray.get([a.ready.remote() for a in self._actors])

    def submit(self, population: Population) -> Pending:
        ray = self._ray
        ref = ray.put(population)
        futures = [
            self._actors[c % self.workers].evaluate.remote(ref, a, b)
            for c, (a, b) in enumerate(split(population, self.chunks))
        ]
        return lambda: np.concatenate(ray.get(futures))

    def close(self) -> None:
        for a in self._actors:
            self._ray.kill(a)
        self._actors = []
        if self._owns_ray:
            self._ray.shutdown()
            self._owns_ray = False


_FACTORIES: dict[str, Callable[..., Executor]] = {
    "serial": SerialExecutor,
    "process": ProcessExecutor,
    "ray": RayExecutor,
}


def make_executor(
    kind: str,
    fitness: FitnessFunction,
    workers: int | None = None,
    address: str | None = None,
    **options: Any,
) -> Executor:
    """Build the executor ``kind`` (one of :data:`EXECUTORS`) around ``fitness``."""
    if kind not in _FACTORIES:
        raise ValueError(f"unknown executor {kind!r}; choose from {EXECUTORS}")
    if address is not None and kind != "ray":
        raise ValueError("address is only used by the ray executor")
    if kind == "ray":
        return RayExecutor(fitness, workers=workers, address=address, **options)
    return _FACTORIES[kind](fitness, workers=workers, **options)


__all__ = [
    "EXECUTORS",
    "Executor",
    "FitnessFunction",
    "Pending",
    "ProcessExecutor",
    "RayExecutor",
    "SerialExecutor",
    "available_cores",
    "evaluate_slice",
    "make_executor",
    "split",
]
