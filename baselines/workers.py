"""The driver/worker protocol the ES executors share (:mod:`timegen.baselines.executors`).

Every worker builds the fitness function once, when it starts, and runs compiled code on one
thread (a worker is one core). Each generation it then receives a
:class:`~timegen.baselines.es.Population` (θ, σ and integer seeds) and slices ``start:stop``
of candidate indices, regenerates those candidates from the seeds and returns their
fitnesses; no candidate matrix crosses the wire (Salimans et al. 2017's workers also rebuild
the noise from seeds). While the driver updates θ, a worker computes the next generation's
noise ahead (:class:`Candidates`). A candidate's fitness depends only on its parameters and
the generation's evaluation seed, so the result is bit-identical however many workers
compute it.

A fitness function is any picklable callable ``fitness(params (n, M) float64, seed: int) ->
(n,) or (n, k) float64`` with a ``num_params`` attribute (see :mod:`timegen.baselines.fitness`;
``(n, 2)`` is [fitness, episodes that ended by divergence]). Executors return what it returns,
the slices joined along the first axis.

Here: the :class:`Executor` interface, the slicing, the candidates a worker rebuilds, the
worker's loop (:func:`serve`, over a ``multiprocessing`` connection: a pipe for the process
pool, TCP for Ray actors) and the driver's side of it (:class:`Connections`).
"""

from __future__ import annotations

import contextlib
import itertools
import os
import pickle
import socket
from collections.abc import Callable
from dataclasses import replace
from multiprocessing.connection import Connection
from typing import Any, Protocol

import numpy as np

from timegen.baselines.es import Population, noise_table
from timegen.parallel import die_with_parent, single_threaded


class FitnessFunction(Protocol):
    """Fitness of a batch of candidates: ``(n, M)`` float64 parameters and a seed -> ``(n,)``
    fitnesses, or ``(n, k)`` rows (column 0 the fitness; see :func:`evaluate_slice`)."""

    num_params: int

    def __call__(self, params: np.ndarray, seed: int) -> np.ndarray: ...


def split(population: Population, chunks: int) -> list[tuple[int, int]]:
    """Contiguous ``(start, stop)`` slices covering the population, mirrored pairs kept whole."""
    unit = 2 if population.antithetic else 1
    units = population.size // unit
    chunks = max(1, min(chunks, units))
    bounds = [unit * (units * c // chunks) for c in range(chunks + 1)]
    return [(a, b) for a, b in itertools.pairwise(bounds) if b > a]


class Candidates:
    """A worker's candidates, rebuilt from the seeds into buffers kept from one generation to
    the next, with the next generation's noise computed ahead.

    - Buffers: a fresh multi-megabyte array costs a page fault per 4 KiB page, about 1 ms per
      generation for 64 ``ann-abcd`` candidates on this project's 2-core VM.
    - Ahead: the noise ``v_i = s_i σ ε_{k(i)}`` does not depend on θ. After replying, while
      the driver updates θ, a worker computes that of generation ``g + 1`` (σ guessed
      unchanged); when θ arrives only ``θ + v_i`` remains. A wrong guess (σ decayed, another
      generation) is detected by the key and the noise is recomputed: same numbers.
    """

    def __init__(self) -> None:
        self._buffers: dict[tuple[object, int, int], np.ndarray] = {}
        self._ahead: dict[tuple[object, ...], np.ndarray] = {}

    def _buffer(self, use: object, rows: int, cols: int) -> np.ndarray:
        key = (use, rows, cols)
        if key not in self._buffers:
            self._buffers[key] = np.empty((rows, cols))
        return self._buffers[key]

    @staticmethod
    def _key(population: Population, start: int, stop: int) -> tuple[object, ...]:
        p = population
        return (p.seed, p.generation, p.sigma, p.size, p.antithetic, p.num_params, start, stop)

    def params(self, population: Population, start: int, stop: int) -> np.ndarray:
        """Candidates ``start:stop`` (valid until the next call)."""
        ahead = self._ahead.pop(self._key(population, start, stop), None)
        out = self._buffer("params", stop - start, population.num_params)
        return population.params(start, stop, out=out, noise=ahead)

    def compute_ahead(self, population: Population, slices: list[tuple[int, int]]) -> None:
        """Compute the noise of the generation after ``population`` for ``slices``."""
        upcoming = replace(population, generation=population.generation + 1)
        self._ahead.clear()
        for n, (a, b) in enumerate(slices):
            out = self._buffer(("ahead", n), b - a, population.num_params)
            self._ahead[self._key(upcoming, a, b)] = upcoming.noise(a, b, out=out)


def evaluate_slice(
    fitness: FitnessFunction,
    population: Population,
    start: int,
    stop: int,
    candidates: Candidates | None = None,
) -> np.ndarray:
    """Rebuild candidates ``start:stop`` from the seeds (through ``candidates`` when given);
    their fitnesses ``(stop - start,)``, or ``(stop - start, k)`` rows when the fitness
    function returns more than the fitness (e.g. the count of diverged episodes)."""
    if candidates is None:
        params = population.params(start, stop)
    else:
        params = candidates.params(population, start, stop)
    values = np.asarray(fitness(params, population.eval_seed), np.float64)
    n = stop - start
    if values.ndim not in (1, 2) or values.shape[0] != n or values.shape[1:] == (0,):
        raise ValueError(f"fitness returned shape {values.shape}, expected ({n},) or ({n}, k)")
    return values


Pending = Callable[[], np.ndarray]
"""What :meth:`Executor.submit` returns: call it to wait for the fitnesses ``(N,)`` (or
``(N, k)``, as the fitness function returns them)."""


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
        """Fitnesses ``(N,)`` (or ``(N, k)``) float64 of ``population``."""
        return self.submit(population)()

    def close(self) -> None:
        """Release the workers."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def init_worker(fitness: FitnessFunction) -> None:
    """Set up a worker: one core each, so compiled (numba) code runs on one thread."""
    single_threaded()
    noise_table()  # built once per process, before the first generation
    warm = getattr(fitness, "warm_up", None)
    if callable(warm):
        warm()


def worker_loop(conn: Connection, fitness: FitnessFunction) -> None:
    """A process worker: evaluate the slices it is sent until told to stop (or orphaned)."""
    die_with_parent()
    try:
        init_worker(fitness)
        conn.send(("ok", os.getpid()))
    except BaseException as error:  # reported to the driver
        conn.send(("error", _picklable(error)))
        return
    serve(conn, fitness)


def serve(conn: Connection, fitness: FitnessFunction) -> None:
    """Answer ``(population, slices)`` messages on ``conn`` with ``("ok", [fitnesses per
    slice])`` or ``("error", exception)`` until ``None`` arrives or the driver is gone.

    Between a reply and the next message the worker computes the next generation's
    noise (:class:`Candidates`), unless that message is already waiting. Compiled
    code runs on one thread here (numba's setting is per thread, and a Ray actor serves from
    a thread of its own)."""
    single_threaded()
    candidates = Candidates()
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # the driver is gone
            return
        if message is None:
            return
        population, slices = message
        try:
            values = [evaluate_slice(fitness, population, a, b, candidates) for a, b in slices]
            reply: tuple[str, Any] = ("ok", values)
        except BaseException as error:  # reported to the driver
            reply = ("error", _picklable(error))
        try:
            conn.send(reply)
            waiting = conn.poll(0)
        except (EOFError, OSError):  # the driver is gone
            return
        if reply[0] == "ok" and not waiting:
            candidates.compute_ahead(population, slices)


def _picklable(error: BaseException) -> BaseException:
    try:
        pickle.dumps(error)
        return error
    except Exception:  # an exception that does not pickle travels as its text
        return RuntimeError(f"{type(error).__name__}: {error}")


def no_delay(conn: Connection) -> Connection:
    """Turn off Nagle's algorithm on a TCP connection: ``multiprocessing.connection`` sends a
    large message's length and body in two writes, and Nagle plus the peer's delayed ACK then
    hold the body back by tens of milliseconds."""
    with socket.fromfd(conn.fileno(), socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return conn


class Connections:
    """The driver's side of :func:`serve`: one connection per worker, generations dealt over
    them, every reply read before an error is raised (no stale reply is left behind)."""

    workers: int
    chunks: int
    _conns: list[Connection]

    def _died(self, k: int) -> RuntimeError:
        return RuntimeError(f"worker {k} died")

    def _reply(self, k: int) -> tuple[str, Any]:
        try:
            return self._conns[k].recv()
        except (EOFError, OSError):
            return "error", self._died(k)

    def _receive(self, k: int) -> Any:
        """Worker ``k``'s reply; raises its error, or reports a dead worker."""
        status, value = self._reply(k)
        if status == "error":
            raise value
        return value

    def _submit(self, population: Population) -> Pending:
        slices = split(population, self.chunks)
        dealt = [slices[k :: self.workers] for k in range(self.workers)]
        for conn, mine in zip(self._conns, dealt, strict=True):
            if mine:
                conn.send((population, mine))

        def wait() -> np.ndarray:
            replies = [self._reply(k) if mine else ("ok", []) for k, mine in enumerate(dealt)]
            for status, value in replies:
                if status == "error":
                    raise value
            parts: dict[int, np.ndarray] = {}
            for mine, (_, values) in zip(dealt, replies, strict=True):
                parts.update((a, v) for (a, _), v in zip(mine, values, strict=True))
            return np.concatenate([parts[a] for a, _ in slices])

        return wait

    def _hang_up(self) -> None:
        """Tell every worker to stop (:func:`serve` returns) and close the connections."""
        for conn in self._conns:
            with contextlib.suppress(OSError):
                conn.send(None)
            conn.close()
        self._conns = []


__all__ = [
    "Candidates",
    "Connections",
    "Executor",
    "FitnessFunction",
    "Pending",
    "evaluate_slice",
    "init_worker",
    "no_delay",
    "serve",
    "split",
    "worker_loop",
]
