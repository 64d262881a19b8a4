"""Latency kernel: one individual's whole CartPole lifetime per call (and thread).

:func:`~timegen.baselines.kernels.cartpole_lifetimes` is built for throughput over a large
population (individuals innermost, in blocks); for one long lifetime (the uncapped
evaluation of a trained agent, up to 10M steps) most of its vector lanes are idle.
:func:`cartpole_lifetimes_single` runs each individual's lifetime in one compiled loop with
that individual's matrices contiguous (each stored as ``Wᵀ``, ``(pre, post)``), and runs
individuals on their own threads (``prange``) when ``P > 1``. For spiking networks it skips
the work of neurons that did not spike, which made it the faster kernel at any population
size on the machine :data:`SINGLE_MAX_POPULATION` was measured on, so
:func:`fastest_cartpole_lifetimes` picks it for SNNs; on a Zen 5 core with 128-wide blocks
the throughput kernel is faster for some kinds and front ends (BENCHMARKS.md), and training
picks by timing both (:class:`~timegen.baselines.kernels.choice.FasterKernel`).

Same numbers as the throughput kernel and the numpy reference (tests hold lifespans and
outcome flags equal, and per-step actions equal to ``networks.py``): the same float32
operations in the same order, the same rational tanh, the same subnormal flushing, the same
initial states and physics. How, where the layout differs:

- matrix-vector products sum over the presynaptic index in increasing order (as
  ``numerics.matvec``), vectorised across the postsynaptic neurons, never by reassociating
  a sum (``Wᵀy`` for Oja's rule: four independent row sums at a time);
- SNNs exploit that spikes are exactly 0 or 1: ``Σ_j W_ij s_j`` adds only the rows of
  ``Wᵀ`` of neurons that spiked (``w·1 = w``; ``acc + (±0) = acc`` since an accumulator
  started at +0 is never −0), and STDP touches only the columns of postsynaptic spikes
  (``w + A₊ x_pre``) and then the rows of presynaptic spikes (``w − A₋ y_post``): all other
  synapses get ``w + (±0) − (±0)``, unchanged up to the sign of a zero weight, which no
  later operation can observe. Soft-bounded STDP touches the same synapses, each once with
  the dense per-weight expression (its factors read the weight before the update). Spikes
  are kept as index lists, built without branches;
- divergence: the reference flags a non-finite input sum; any non-finite weight makes its
  row's sum non-finite (``inf·0`` is NaN), which a sparse sum would not see, so each matrix
  carries a flag set when an update (or the initial parameters) left a non-finite weight,
  and a product with a flagged matrix counts as non-finite. Individuals whose SNN
  parameters are not all finite (where ``inf·0`` in a skipped term would matter) are run by
  the throughput kernel instead.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from timegen.baselines.kernels.common import (
    RULE_CODES,
    CartPoleLifetimes,
    cartpole_arguments,
    cartpole_initial_states,
    snn_constants,
    stdp_bound_table,
)
from timegen.baselines.kernels.population import cartpole_lifetimes
from timegen.baselines.kernels.single_ann import _ann_lifetimes
from timegen.baselines.kernels.single_rules import _matrices
from timegen.baselines.kernels.single_snn import _snn_lifetimes
from timegen.horizon import is_censored, is_truncated


def cartpole_lifetimes_single(
    agent,
    params: np.ndarray,
    horizon: int | None,
    max_lifetime: int = 10_000_000,
    seeds: int | Sequence[int] = 0,
    record_actions: int = 0,
) -> CartPoleLifetimes:
    """Same as :func:`~timegen.baselines.kernels.cartpole_lifetimes`, one thread per individual.

    Arguments and result as there. ``record_actions``: when > 0, the actions of the first
    ``record_actions`` steps of each lifetime are stored in the result's ``actions``
    attribute (``(P, record_actions)`` int64, −1 past the end of a lifetime), for tests.
    """
    agent, params, seeds, cap = cartpole_arguments(agent, params, horizon, max_lifetime, seeds)
    if len(agent.sizes) != 4:
        raise ValueError(f"the numba kernels support two hidden layers, got sizes {agent.sizes}")
    n_pop = params.shape[0]
    if agent.snn is not None and not np.isfinite(params).all():
        # sparse SNN products would skip inf·0 terms: leave such individuals to the dense kernel
        res = cartpole_lifetimes(agent, params, horizon, max_lifetime, seeds)
        if record_actions:
            raise ValueError("record_actions needs finite SNN parameters")
        return res
    code = RULE_CODES[agent.rule]
    rec = any(g.recurrent for g in agent.layout.groups)
    w, r, cw, cr, sizes, woff, roff = _matrices(agent, params)
    state = cartpole_initial_states(seeds)  # (4, P)
    life = np.zeros(n_pop, np.int64)
    term = np.zeros(n_pop, np.bool_)
    div = np.zeros(n_pop, np.bool_)
    actions = np.full((n_pop, int(record_actions)), -1, np.int64)
    if agent.snn is None:
        _ann_lifetimes(code, rec, w, r, cw, cr, sizes, woff, roff, state, cap, life, term, div,
                       actions)  # fmt: skip
    else:
        s = agent.snn
        consts = snn_constants(s, s.observation_size(int(sizes[0])))
        bounds = stdp_bound_table(agent.layout)
        _snn_lifetimes(code, rec, w, r, cw, cr, sizes, woff, roff, int(s.substeps), consts,
                       bounds, state, cap, life, term, div, actions)  # fmt: skip
    truncated = is_censored(term | div, is_truncated(life, cap))
    res = CartPoleLifetimes(life, term, truncated, div, state)
    if record_actions:
        object.__setattr__(res, "actions", actions)
    return res


SINGLE_MAX_POPULATION: dict[str, int | None] = {"ann": 16, "snn": None}
"""Per family, the largest population :func:`fastest_cartpole_lifetimes` gives the latency
kernel (None: any). Measured on 2 cores with the hand-wired balancers (``kernels_single`` /
throughput agent-steps/s, 2,000-20,000 steps): ann-oja ff x3.5 at P=4, x1.26 at 16, x0.75
at 32 (rnn x3.5, x1.5, x0.94); ann-abcd ff x3.1, x3.7, x1.9 (rnn x5.4, x2.0, x1.8);
ann-hebbian ff x4.6, x1.4, x0.93; snn-stdp ff x12 at 4, x4.8 at 16, x3.5 at 64, x2.9 at
256; snn-oja ff x8.0, x2.3, x0.97, x1.17; snn-abcd ff x5.9, x3.3, x1.5, x1.14; snn rnn at
64: x1.1-3.6.
"""


def fastest_cartpole_lifetimes(
    agent,
    params: np.ndarray,
    horizon: int | None,
    max_lifetime: int = 10_000_000,
    seeds: int | Sequence[int] = 0,
) -> CartPoleLifetimes:
    """:func:`cartpole_lifetimes_single` for small populations, the throughput kernel else."""
    n_pop = np.atleast_2d(np.asarray(params)).shape[0]
    limit = SINGLE_MAX_POPULATION[agent.family]
    if limit is None or n_pop <= limit:
        return cartpole_lifetimes_single(agent, params, horizon, max_lifetime, seeds)
    return cartpole_lifetimes(agent, params, horizon, max_lifetime, seeds)
