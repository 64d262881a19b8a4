"""The faster kernel family for a training run, measured on the run's own lifetimes.

Which family is faster depends on the kind, the front end, the population and how evenly
its lifetimes end (a throughput block keeps stepping its fallen individuals until its last
one falls; the latency kernel's SNN cost follows the spikes): on the balancers at P = 192,
the throughput kernel was ×0.47-1.98 the latency kernel across SNN kinds and front ends
(BENCHMARKS.md). Both give the same bits (the tolerance contract's point 4), so
:class:`FasterKernel` may pick either without changing a number: it runs a call in both,
keeps the faster (by :data:`MARGIN`), and measures again after 1, 2, 4, ... calls (at most every
:data:`MAX_INTERVAL`), since lifetimes lengthen as a run learns. A measured call checks
that both families agreed, for free.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from timegen.baselines.kernels.common import CartPoleLifetimes
from timegen.baselines.kernels.latency import cartpole_lifetimes_single
from timegen.baselines.kernels.population import cartpole_lifetimes

KERNELS: dict[str, Callable[..., CartPoleLifetimes]] = {
    "latency": cartpole_lifetimes_single,
    "throughput": cartpole_lifetimes,
}
"""The two kernel families, by name."""
MAX_INTERVAL = 64
"""Most calls between two measurements (one measured call costs both families' time)."""
MARGIN = 1.1
"""The other family must be this much faster to replace the current one: on a shared VM
two near-equal families would otherwise trade places, and each change restarts the
measurements at every call."""
FIELDS = ("lifespan", "terminated", "truncated", "diverged")


class KernelMismatch(RuntimeError):
    """The two kernel families disagreed on a lifetime: a kernel bug, never expected."""


class FasterKernel:
    """``__call__`` = :func:`~timegen.baselines.kernels.cartpole_lifetimes`, in whichever
    family was faster when last measured. ``clock``: the timer, CPU seconds of the process
    by default (both families use the same threads; on a shared VM wall time also counts
    the other jobs' turns on the core)."""

    def __init__(self, kernels: dict[str, Callable[..., CartPoleLifetimes]] | None = None,
                 clock: Callable[[], float] = time.process_time):  # fmt: skip
        self.kernels = dict(kernels or KERNELS)
        self.clock = clock
        self.choice: str | None = None
        self.interval = 1
        self.until_measured = 0
        self.measurements: list[dict[str, float]] = []

    def __call__(self, agent, params: np.ndarray, horizon: int | None,
                 seeds: int | Sequence[int] = 0) -> CartPoleLifetimes:  # fmt: skip
        if self.choice is not None and self.until_measured > 0:
            self.until_measured -= 1
            return self.kernels[self.choice](agent, params, horizon, seeds=seeds)
        return self._measure(agent, params, horizon, seeds)

    def _measure(self, agent, params, horizon, seeds) -> CartPoleLifetimes:
        names = list(self.kernels)
        if len(self.measurements) % 2:  # alternate who runs first (warm caches)
            names.reverse()
        seconds, results = {}, {}
        for name in names:
            start = self.clock()
            results[name] = self.kernels[name](agent, params, horizon, seeds=seeds)
            seconds[name] = self.clock() - start
        first, *others = names
        kind = getattr(agent, "kind", agent)
        for name in others:
            for field in FIELDS:
                if not np.array_equal(getattr(results[first], field),
                                      getattr(results[name], field)):  # fmt: skip
                    raise KernelMismatch(
                        f"the {first} and {name} kernels gave different {field} for {kind}"
                    )
        faster = min(seconds, key=seconds.__getitem__)
        if self.choice is not None and seconds[self.choice] <= MARGIN * seconds[faster]:
            faster = self.choice
        self.interval = min(MAX_INTERVAL, self.interval * 2) if faster == self.choice else 1
        self.choice = faster
        self.until_measured = self.interval
        self.measurements.append(seconds)
        return results[faster]
