"""Executors: where the fitness of an ES population is computed.

One interface, three places (the ES is Salimans et al. 2017, "Evolution Strategies as a
Scalable Alternative to Reinforcement Learning", whose workers also rebuild the noise from
seeds):

- :class:`SerialExecutor`: in this process;
- :class:`ProcessExecutor`: a local pool of worker processes (the default; all cores);
- :class:`RayExecutor`: Ray actors on a local or remote cluster (``pip install "timegen[ray]"``).

Every worker builds the fitness function once, when it starts, and runs compiled code on one
thread (a worker is one core; the serial executor lets numba use every core). Each generation
it then receives a :class:`~timegen.baselines.es.Population` (θ, σ and integer seeds) and a slice
``start:stop`` of candidate indices, regenerates those candidates from the seeds and returns
their fitnesses; no candidate matrix crosses the wire. While the driver updates θ, a worker
computes the next generation's noise ahead (:class:`Candidates`). A candidate's
fitness depends only on its parameters and the generation's evaluation seed, so the result
is bit-identical whichever executor and however many workers compute it.

A fitness function is any picklable callable ``fitness(params (n, M) float64, seed: int) ->
(n,) or (n, k) float64`` with a ``num_params`` attribute (see :mod:`timegen.baselines.fitness`;
``(n, 2)`` is [fitness, episodes that ended by divergence]). Executors return what it returns,
the slices joined along the first axis.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import pickle
import socket
import threading
from collections.abc import Callable
from dataclasses import replace
from multiprocessing.connection import Client, Connection, Listener
from typing import Any, Protocol

import numpy as np

from timegen.baselines.es import Population, noise_table
from timegen.parallel import (
    EXECUTORS,
    available_cores,
    die_with_parent,
    import_ray,
    single_threaded,
)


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


class SerialExecutor(Executor):
    """Evaluates in this process, one slice."""

    kind = "serial"

    def __init__(self, fitness: FitnessFunction, workers: int | None = None):
        self.fitness = fitness
        self.workers = 1

    def submit(self, population: Population) -> Pending:
        return lambda: evaluate_slice(self.fitness, population, 0, population.size)


def _init_worker(fitness: FitnessFunction) -> None:
    """Set up a worker: one core each, so compiled (numba) code runs on one thread."""
    single_threaded()
    noise_table()  # built once per process, before the first generation
    warm = getattr(fitness, "warm_up", None)
    if callable(warm):
        warm()


def _worker_loop(conn: Connection, fitness: FitnessFunction) -> None:
    """A process worker: evaluate the slices it is sent until told to stop (or orphaned)."""
    die_with_parent()
    try:
        _init_worker(fitness)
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


def _no_delay(conn: Connection) -> Connection:
    """Turn off Nagle's algorithm on a TCP connection: ``multiprocessing.connection`` sends a
    large message's length and body in two writes, and Nagle plus the peer's delayed ACK then
    hold the body back by tens of milliseconds."""
    with socket.fromfd(conn.fileno(), socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return conn


class _Connections:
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


class ProcessExecutor(_Connections, Executor):
    """A local pool of ``workers`` processes (default: all cores), started with ``spawn``.

    Each generation is cut into ``workers * chunks_per_worker`` contiguous slices, dealt to
    the workers in turn. The driver talks to each worker over its own pipe and sends the
    work in :meth:`submit` itself. (``concurrent.futures.ProcessPoolExecutor`` hands work to
    helper threads that must first win the GIL from the driver, which is busy writing the
    previous generation's checkpoint at that moment; with it, generations took 10-15 %
    longer on 2 cores.) A worker that raises reports its error to the driver, which raises
    it; a worker that dies is reported with its exit code; workers exit when the driver
    closes the executor or goes away.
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
        context = multiprocessing.get_context(start_method)
        self._conns: list[Connection] = []
        self._procs: list[Any] = []
        try:
            for _ in range(self.workers):
                parent, child = context.Pipe()
                proc = context.Process(target=_worker_loop, args=(child, fitness), daemon=True)
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
            for k in range(self.workers):  # every worker has built its fitness function
                self._receive(k)
        except BaseException:
            self.close()
            raise

    def _died(self, k: int) -> RuntimeError:
        proc = self._procs[k]
        proc.join(timeout=5)  # its pipe closes a moment before the process is reaped
        return RuntimeError(f"process worker {k} died (exit code {proc.exitcode})")

    def submit(self, population: Population) -> Pending:
        return self._submit(population)

    def close(self) -> None:
        self._hang_up()
        for proc in self._procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join()
        self._procs = []


class _RayWorker:
    """A Ray actor holding one fitness function."""

    def __init__(self, fitness: FitnessFunction):
        _init_worker(fitness)
        self.fitness = fitness
        self.candidates = Candidates()

    def evaluate(self, population: Population, start: int, stop: int) -> np.ndarray:
        return evaluate_slice(self.fitness, population, start, stop, self.candidates)

    def ready(self) -> bool:
        return True

    def listen(self, authkey: bytes) -> tuple[str, int]:
        """Serve :func:`serve` on one authenticated TCP connection (accepted in a thread);
        the address to connect to."""
        ray = import_ray()  # a Ray actor: Ray is installed here
        listener = Listener((ray.util.get_node_ip_address(), 0), authkey=authkey)

        def accept_and_serve() -> None:
            with listener:
                conn = _no_delay(listener.accept())
            with conn:
                serve(conn, self.fitness)

        threading.Thread(target=accept_and_serve, daemon=True).start()
        return listener.address


class RayExecutor(_Connections, Executor):
    """``workers`` Ray actors (default: every CPU of the cluster), one CPU each.

    ``address=None`` starts a local Ray instance (unless Ray is already initialised in this
    process); otherwise it connects to ``address`` (``"auto"``, ``"ray://host:10001"``, ...).
    On a remote cluster, timegen must be installed on every node.

    Ray places the actors; with ``direct=True`` (the default) the generations then travel
    over one authenticated TCP connection per actor (``multiprocessing.connection``, the
    process pool's protocol) instead of Ray actor calls. On this project's 2-core machine a
    round of two no-op actor calls cost 4.8 ms of Ray's time, a quarter of a 20 ms
    generation; Ray's Compiled Graphs cut that to 1 ms but busy-wait a core in the driver.
    Where the driver cannot connect to an actor within ``connect_timeout`` seconds (a
    firewall), ordinary actor calls are used. Both give the same numbers.
    """

    kind = "ray"

    def __init__(
        self,
        fitness: FitnessFunction,
        workers: int | None = None,
        address: str | None = None,
        chunks_per_worker: int = 1,
        direct: bool = True,
        connect_timeout: float = 10.0,
    ):
        ray = self._ray = import_ray()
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
        self._conns = self._connect(connect_timeout) if direct else []

    def _connect(self, timeout: float) -> list[Connection]:
        """One connection per actor, or none (actor calls) where one cannot be made."""
        authkey = os.urandom(32)
        addresses = self._ray.get([a.listen.remote(authkey) for a in self._actors])
        conns: list[Connection | None] = [None] * len(addresses)

        def connect(k: int) -> None:
            with contextlib.suppress(OSError):
                conns[k] = _no_delay(Client(addresses[k], authkey=authkey))

        threads = [
            threading.Thread(target=connect, args=(k,), daemon=True) for k in range(len(conns))
        ]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout)
        made = [conn for conn in conns if conn is not None]
        if len(made) < len(conns) or any(thread.is_alive() for thread in threads):
            for conn in made:
                conn.close()
            return []
        return made

    @property
    def direct(self) -> bool:
        """Whether generations travel over direct connections (else Ray actor calls)."""
        return bool(self._conns)

    def _died(self, k: int) -> RuntimeError:
        return RuntimeError(f"ray worker {k} died or closed its connection")

    def submit(self, population: Population) -> Pending:
        if self._conns:
            return self._submit(population)
        ray = self._ray
        ref = ray.put(population)
        futures = [
            self._actors[c % self.workers].evaluate.remote(ref, a, b)
            for c, (a, b) in enumerate(split(population, self.chunks))
        ]
        return lambda: np.concatenate(ray.get(futures))

    def close(self) -> None:
        self._hang_up()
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
    "Candidates",
    "Executor",
    "FitnessFunction",
    "Pending",
    "ProcessExecutor",
    "RayExecutor",
    "SerialExecutor",
    "available_cores",
    "die_with_parent",
    "evaluate_slice",
    "make_executor",
    "serve",
    "single_threaded",
    "split",
]
