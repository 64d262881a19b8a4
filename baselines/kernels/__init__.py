"""Compiled hot loops: plastic network + rule (+ CartPole physics), in numba.

Two families of kernels, each split into ANN and SNN:

- throughput (``block_*``, :mod:`~timegen.baselines.kernels.population`): a whole
  population, cut into blocks with the individual innermost so that loops vectorise over
  individuals; :func:`cartpole_lifetimes` (whole CartPole lifetimes) and
  :class:`KernelPopulation` (one step at a time, any environment);
- latency (``single_*``, :mod:`~timegen.baselines.kernels.latency`): one individual's
  whole lifetime per thread, its matrices contiguous; sparse in the spikes for SNNs;
  :func:`cartpole_lifetimes_single`.

:func:`fastest_cartpole_lifetimes` picks between them by kind and population size;
:class:`~timegen.baselines.kernels.choice.FasterKernel` (training) by timing both on the
run's own lifetimes. Shared pieces (rule codes, the numba
settings, one-weight rule updates, the result type) are in
:mod:`~timegen.baselines.kernels.common`, the family's building blocks in ``block_rules``
and ``single_rules``.

Tolerance contract
------------------
The numpy reference (``networks.py``, ``rules.py``, ``neurons.py``) is the definition of
every rule. The kernels compute the same float32 operations; they are bound to the
reference by the tolerances below, not by bit-identity, so that they may be compiled with
fused multiply-adds and reassociated sums (:data:`~timegen.baselines.kernels.common.FASTMATH`,
which says what is set today) and use any layout:

1. **Kernels against the reference, per step**: over the first 100 CartPole steps of the
   test populations the same action at every step, and weights and membrane potentials
   within a relative tolerance of ``STATE_RTOL`` (with an absolute floor ``STATE_ATOL`` for
   weights near zero) (``tests/baselines/test_kernels.py``).
2. **Kernels against the reference, per lifetime**: identical lifespans and outcomes on the
   test suite's fixed lifetimes (up to 1,500 steps, hand-wired balancers with live
   plasticity, random and diverging individuals).
3. **Over the protocol**: uncapped lifespans of shipped checkpoints statistically
   indistinguishable from the reference's (a two-sample test that fails on a kernel that
   is off by more than rounding; ``tests/baselines/test_tolerance.py``).
4. **Determinism**: the two kernel families give the same bits as each other (so the
   population size, the block width and the executor's split never change a number), and
   the same seed gives the same bits on one machine, every run. Across machines with other
   vector units the last bits may differ, within the tolerances above.
"""

from pathlib import Path

from timegen.baselines.kernels.cache import drop_stale_cache

drop_stale_cache(Path(__file__).parent)  # before any kernel below is loaded from the cache

from timegen.baselines.kernels.choice import FasterKernel, KernelMismatch  # noqa: E402
from timegen.baselines.kernels.common import (  # noqa: E402
    FASTMATH,
    RULE_CODES,
    CartPoleLifetimes,
    cartpole_initial_states,
    num_threads,
    snn_constants,
)
from timegen.baselines.kernels.latency import (  # noqa: E402
    SINGLE_MAX_POPULATION,
    cartpole_lifetimes_single,
    fastest_cartpole_lifetimes,
)
from timegen.baselines.kernels.population import (  # noqa: E402
    KernelPopulation,
    auto_block,
    cartpole_lifetimes,
)

STATE_RTOL = 1e-4
"""Relative tolerance of the kernels' per-step state against the numpy reference."""
STATE_ATOL = 1e-6
"""Absolute floor of that tolerance, for weights and potentials near zero."""

__all__ = [
    "FASTMATH",
    "RULE_CODES",
    "SINGLE_MAX_POPULATION",
    "STATE_ATOL",
    "STATE_RTOL",
    "CartPoleLifetimes",
    "FasterKernel",
    "KernelMismatch",
    "KernelPopulation",
    "auto_block",
    "cartpole_initial_states",
    "cartpole_lifetimes",
    "cartpole_lifetimes_single",
    "fastest_cartpole_lifetimes",
    "num_threads",
    "snn_constants",
]
