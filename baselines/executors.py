"""Executors: where the fitness of an ES population is computed.

One interface (:class:`~timegen.baselines.workers.Executor`), three places:

- :class:`SerialExecutor`: in this process (numba may use every core);
- :class:`ProcessExecutor`: a local pool of worker processes (the default; all cores);
- :class:`RayExecutor`: Ray actors on a local or remote cluster (``pip install "timegen[ray]"``).

The pool and the actors speak the protocol of :mod:`timegen.baselines.workers` (candidates
rebuilt from seeds in the workers, noise computed ahead), so the fitnesses are bit-identical
whichever executor and however many workers compute them.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from collections.abc import Callable
from multiprocessing.connection import Client, Connection, Listener
from typing import Any

import numpy as np

from timegen.baselines.es import Population
from timegen.baselines.workers import (
    Candidates,
    Connections,
    Executor,
    FitnessFunction,
    Pending,
    evaluate_slice,
    init_worker,
    no_delay,
    serve,
    split,
    worker_loop,
)
from timegen.parallel import (
    EXECUTORS,
    available_cores,
    die_with_parent,
    import_ray,
    single_threaded,
)


class SerialExecutor(Executor):
    """Evaluates in this process, one slice."""

    kind = "serial"

    def __init__(self, fitness: FitnessFunction, workers: int | None = None):
        self.fitness = fitness
        self.workers = 1

    def submit(self, population: Population) -> Pending:
        return lambda: evaluate_slice(self.fitness, population, 0, population.size)


class ProcessExecutor(Connections, Executor):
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
                proc = context.Process(target=worker_loop, args=(child, fitness), daemon=True)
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
        init_worker(fitness)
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
                conn = no_delay(listener.accept())
            with conn:
                serve(conn, self.fitness)

        threading.Thread(target=accept_and_serve, daemon=True).start()
        return listener.address


class RayExecutor(Connections, Executor):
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
                conns[k] = no_delay(Client(addresses[k], authkey=authkey))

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
