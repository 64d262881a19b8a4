"""Each kernel's speed as a ratio to the naive loop, on one thread, in CPU time.

One thread and CPU time (``time.process_time``), not wall time: other processes on the
machine then slow neither side, so the ratio is steady on a shared machine. Used by the
regression guard (``tests/baselines/test_kernel_speed.py``) and the benchmark that records
the ratios (``benchmarks/test_agents.py::test_kernel_ratios``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import contextmanager

import numba
import numpy as np

from tests.controllers import balancing_params
from tests.naive import naive_loop
from timegen.baselines import make_agent
from timegen.baselines.kernels import cartpole_lifetimes, cartpole_lifetimes_single

CASES = {  # name: (kernel, kind, population, horizon)
    "latency ann-hebbian ff": ("latency", "ann-hebbian", 1, 100_000),
    "latency ann-oja ff": ("latency", "ann-oja", 1, 100_000),
    "latency ann-abcd ff": ("latency", "ann-abcd", 1, 100_000),
    "latency snn-stdp ff": ("latency", "snn-stdp", 1, 50_000),
    "latency snn-oja ff": ("latency", "snn-oja", 1, 50_000),
    "latency snn-abcd ff": ("latency", "snn-abcd", 1, 50_000),
    "throughput ann-oja ff P=64": ("throughput", "ann-oja", 64, 2_000),
    "throughput snn-stdp ff P=64": ("throughput", "snn-stdp", 64, 1_000),
}
NAIVE_STEPS = 3_000
KERNELS = {"latency": cartpole_lifetimes_single, "throughput": cartpole_lifetimes}


@contextmanager
def one_thread():
    """numba's thread pool limited to one thread for the duration."""
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)


def cpu_rate(run: Callable[[], int], rounds: int) -> float:
    """Best of ``rounds`` of ``run`` (which returns its agent-steps), in agent-steps per
    CPU second."""
    best = np.inf
    for _ in range(rounds):
        start = time.process_time()
        steps = run()
        best = min(best, (time.process_time() - start) / steps)
    return 1.0 / best


def kernel_run(name: str) -> Callable[[], int]:
    """One round of case ``name``: whole lifetimes of hand-wired balancers (every lifetime
    lasts the horizon), compiled beforehand."""
    kernel, kind, pop, horizon = CASES[name]
    agent = make_agent(kind, 4, 2, True)
    params = np.tile(balancing_params(agent), (pop, 1))
    lifetimes = KERNELS[kernel]
    lifetimes(agent, params[:1], horizon=10)  # compile / load the cache

    def run() -> int:
        res = lifetimes(agent, params, horizon=horizon, seeds=list(range(pop)))
        assert (res.lifespan == horizon).all()
        return pop * horizon

    return run


def ratios(names, rounds: int = 5) -> dict[str, float]:
    """Each case's agent-steps per CPU second over the naive loop's, one thread: the median
    over ``rounds`` of a naive round and a kernel round timed back to back (the naive loop's
    own speed drifts by a third over a minute on a shared VM, so each ratio takes its
    denominator from the same moment)."""
    with one_thread():
        runs = {name: kernel_run(name) for name in names}
        naive_loop(100)  # warm up

        def naive() -> int:
            naive_loop(NAIVE_STEPS)
            return NAIVE_STEPS

        return {
            name: float(np.median([cpu_rate(run, 1) / cpu_rate(naive, 1) for _ in range(rounds)]))
            for name, run in runs.items()
        }
