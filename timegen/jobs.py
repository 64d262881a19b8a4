"""Run many independent jobs (training cells, evaluations) on the executor kinds of the trainer.

``map_jobs(kind, fn, jobs)`` returns ``[fn(job) for job in jobs]`` in order, computed
in this process (``serial``), in a local pool of processes (``process``, the default; all
cores, one compiled thread each), as Ray tasks (``ray``; a local instance unless
``address`` is given) or in threads of this process (``thread``: for jobs that wait on
processes of their own, such as isolated agents streaming their actions). ``fn`` must be a
picklable module-level function and each job picklable. Results are the same whichever
kind runs them (every job is seeded).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from typing import Any, TypeVar

from timegen.parallel import (
    EXECUTORS,
    available_cores,
    die_with_parent,
    import_ray,
    single_threaded,
)

JOB_EXECUTORS = (*EXECUTORS, "thread")
"""Where :func:`iter_jobs` may run jobs: the executors, and threads of this process."""
Job = TypeVar("Job")
Result = TypeVar("Result")


def _single_threaded() -> None:
    die_with_parent()
    single_threaded()


def iter_jobs(
    kind: str,
    fn: Callable[[Job], Result],
    jobs: Sequence[Job],
    workers: int | None = None,
    address: str | None = None,
) -> Iterator[tuple[int, Result]]:
    """Yield ``(index, fn(jobs[index]))`` as each job finishes (any order)."""
    if kind not in JOB_EXECUTORS:
        raise ValueError(f"unknown executor {kind!r}; choose from {JOB_EXECUTORS}")
    if address is not None and kind != "ray":
        raise ValueError("address is only used by the ray executor")
    if kind == "serial" or not jobs:
        for index, job in enumerate(jobs):
            yield index, fn(job)
        return
    workers = int(workers or available_cores())
    if kind == "thread":
        with ThreadPoolExecutor(max_workers=min(workers, len(jobs))) as threads:
            futures = {threads.submit(fn, job): index for index, job in enumerate(jobs)}
            for future in as_completed(futures):
                yield futures[future], future.result()
        return
    if kind == "process":
        with ProcessPoolExecutor(
            max_workers=min(workers, len(jobs)),
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_single_threaded,
        ) as pool:
            futures = {pool.submit(fn, job): index for index, job in enumerate(jobs)}
            for future in as_completed(futures):
                yield futures[future], future.result()
        return
    ray = import_ray()
    owns = not ray.is_initialized()
    if owns:
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False)
        else:
            ray.init(address=address)
    try:
        remote = ray.remote(num_cpus=1)(_ray_call)
        pending = {remote.remote(fn, job): index for index, job in enumerate(jobs)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if owns:
            ray.shutdown()


def _ray_call(fn: Callable[[Any], Any], job: Any) -> Any:
    _single_threaded()
    return fn(job)


def map_jobs(
    kind: str,
    fn: Callable[[Job], Result],
    jobs: Sequence[Job],
    workers: int | None = None,
    address: str | None = None,
) -> list[Result]:
    """``[fn(job) for job in jobs]``, computed by the executor ``kind``."""
    results: list[Any] = [None] * len(jobs)
    for index, result in iter_jobs(kind, fn, jobs, workers, address):
        results[index] = result
    return results
