"""timegen.jobs: ``map_jobs`` / ``iter_jobs`` give every job's result, in job order for
``map_jobs``, on the serial and process executors; bad executor options are refused."""

from __future__ import annotations

import os
import time

import pytest

from timegen.jobs import iter_jobs, map_jobs
from timegen.parallel import EXECUTORS

JOBS = [(0.4, 1), (0.0, 2), (0.2, 3), (0.0, 4)]
"""(seconds to sleep, x): the first job finishes last on a pool."""


def _square(job: tuple[float, int]) -> tuple[int, int]:
    """``(x², the pid that computed it)`` after sleeping (module level: workers import it)."""
    delay, x = job
    time.sleep(delay)
    return x * x, os.getpid()


def _fail_on_three(job: tuple[float, int]) -> int:
    if job[1] == 3:
        raise ValueError("job with x = 3 failed")
    return job[1]


def test_serial_runs_every_job_in_order_in_this_process():
    assert list(iter_jobs("serial", _square, JOBS)) == [
        (0, (1, os.getpid())),
        (1, (4, os.getpid())),
        (2, (9, os.getpid())),
        (3, (16, os.getpid())),
    ]
    assert map_jobs("serial", _square, JOBS) == [(x * x, os.getpid()) for _, x in JOBS]


def test_a_process_pool_returns_results_in_job_order_from_other_processes():
    # a pool takes seconds to start: one checks the order (the first job ends last) and pids
    results = map_jobs("process", _square, JOBS, workers=2)
    assert [square for square, _ in results] == [1, 4, 9, 16]
    pids = {pid for _, pid in results}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2


@pytest.mark.parametrize("kind", ["serial", "process"])
def test_a_failing_job_raises_its_error(kind):
    with pytest.raises(ValueError, match="x = 3 failed"):
        map_jobs(kind, _fail_on_three, JOBS, workers=2)


def test_no_jobs_need_no_workers():
    started = time.perf_counter()
    assert map_jobs("process", _square, []) == []
    assert list(iter_jobs("process", _square, [])) == []
    assert time.perf_counter() - started < 0.5  # no pool was started


def test_an_unknown_executor_names_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown executor 'slurm'; choose from") as error:
        map_jobs("slurm", _square, JOBS)
    for kind in EXECUTORS:
        assert repr(kind) in str(error.value)
    with pytest.raises(ValueError, match="unknown executor"):
        next(iter_jobs("Serial", _square, JOBS))  # names are case-sensitive


@pytest.mark.parametrize("kind", ["serial", "process"])
def test_an_address_needs_the_ray_executor(kind):
    with pytest.raises(ValueError, match="address is only used by the ray executor"):
        map_jobs(kind, _square, JOBS, address="auto")


@pytest.mark.slow  # Ray starts in seconds
def test_ray_tasks_return_results_in_job_order():
    pytest.importorskip("ray", reason='Ray is not installed (pip install "timegen[ray]")')
    results = map_jobs("ray", _square, JOBS, workers=2)
    assert [square for square, _ in results] == [1, 4, 9, 16]
