"""What every kernel shares: rule codes, the numba settings, one-weight rule updates, neuron
pieces, and the Python side of CartPole lifetimes (arguments, initial states, result)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from gymnasium.utils import seeding
from numba import njit

from timegen.baselines.networks import Layout, stdp_inverse_bounds
from timegen.baselines.neurons import (
    POPULATION_NEURONS,
    TIE_WEIGHT,
    SNNSettings,
    population_constants,
)
from timegen.baselines.numerics import DTYPE, TINY, fast_tanh
from timegen.baselines.rules import trace_decay
from timegen.envs.cartpole import end_causes_of_states
from timegen.horizon import step_limit

STATIC, HEBBIAN, OJA, ABCD, STDP = 0, 1, 2, 3, 4
OJA_PRINTED, STDP_SOFT = 5, 6
"""The rule forms of :mod:`timegen.baselines.rule_forms` (``oja-printed``, ``stdp-soft``)."""
SPIKE_CODES = (STDP, STDP_SOFT)
RATE_CODES = (OJA, ABCD, OJA_PRINTED)


ENCODING = 8
"""Index in the SNN kernels' ``consts`` of the encoding code (:data:`ENCODING_CODES`)."""
ENCODING_CODES = {"rate": 0, "direct": 1, "population": 2}
DIRECT, POPULATION = 1, 2
POP_GAIN, POP_INV_W, POP_CENTRES = 9, 10, 11
"""Indices in ``consts`` of the population code's ``G``, ``1/w`` and first centre ``G·c_0``
(:func:`timegen.baselines.neurons.population_constants`; there for every encoding)."""
POP_K = POPULATION_NEURONS
"""Input neurons per component under population encoding (a compile-time constant)."""
GAINS = POP_CENTRES + POP_K
"""Index in the SNN kernels' ``consts`` where the per-component input gains start
(:func:`snn_constants`); the number of observation components is ``len(consts) - GAINS``."""


RULE_CODES = {"static": STATIC, "hebbian": HEBBIAN, "oja": OJA, "abcd": ABCD, "stdp": STDP,
              "oja-printed": OJA_PRINTED, "stdp-soft": STDP_SOFT}  # fmt: skip

ONE = np.float32(1.0)


ZERO = np.float32(0.0)
INF = np.float32(np.inf)

FASTMATH: frozenset[str] = frozenset()
"""LLVM fast-math flags the kernels are compiled with; the tolerance contract in
:mod:`timegen.baselines.kernels` allows ``contract`` (fused multiply-add) and ``reassoc``
(reassociated sums), never ``nnan``/``ninf`` (the kernels detect divergence by testing for
inf and NaN). None is set: ``contract`` made the kernels 1-8 % faster on this machine
(BENCHMARKS.md), and it fuses differently in the two kernel families, so that the population
size, and with it the executor's split, would change an individual's bits. Changing it
drops the on-disk cache (:mod:`~timegen.baselines.kernels.cache`)."""


def kernel(*, parallel: bool = False, inline: str = "never"):
    """``numba.njit`` with the kernels' settings: cached, :data:`FASTMATH`."""
    return njit(cache=True, fastmath=set(FASTMATH), parallel=parallel, inline=inline)


_tanh = kernel(inline="always")(fast_tanh)


@kernel(inline="always")
def _flush(x):
    return ZERO if abs(x) < TINY else x


@kernel(inline="always")
def _finite(v):
    """Whether ``v`` is finite (a comparison, so that reductions over it vectorise)."""
    return abs(v) < INF


@kernel(inline="always")
def _linear_rule(w, alpha, y, v):
    """One weight of the Hebbian and Oja updates, ``flush(w + α (y v − w))`` (``v`` = the
    presynaptic activity, or Oja's ``x − Wᵀy``), as ``rules.hebbian`` / ``rules.oja``."""
    return _flush(w + alpha * (y * v - w))


@kernel(inline="always")
def _abcd_rule(w, a, b, c, d, eta, y, x):
    """One weight of the ABCD update, ``w + η (A y x + B y + C x + D)``, as ``rules.abcd``."""
    return w + eta * ((a * (y * x) + b * y + c * x) + d)


@kernel(inline="always")
def _soft_stdp_rule(w, a_plus, a_minus, inv_b, up, down):
    """One weight of soft-bounded STDP, ``(w + A₊[1 − w/w_b]₊·up) − A₋[1 + w/w_b]₊·down`` with
    ``up = s_post x_pre``, ``down = y_post s_pre`` (as ``rules.stdp_soft``)."""
    u = w * inv_b
    return (w + (a_plus * max(ONE - u, ZERO)) * up) - (a_minus * max(ONE + u, ZERO)) * down


def stdp_bound_table(layout: Layout) -> np.ndarray:
    """The SNN kernels' ``bounds``: ``1/w_b`` of soft-bounded STDP, ``(2L,)`` float32, entry
    ``l − 1`` for ``W_l``, ``L + l − 1`` for ``R_l`` (1 where the network has no ``R``)
    (``networks.stdp_inverse_bounds``, the reference's numbers). One axis, so that no state
    array's zeroing (``KernelPopulation.zero``) can mistake it for a block."""
    inv = stdp_inverse_bounds(layout)
    n_layers = sum(not g.recurrent for g in layout.groups)
    table = np.ones(2 * n_layers, DTYPE)
    for g in layout.groups:
        table[n_layers * g.recurrent + g.layer - 1] = inv[g.name]
    return table


@kernel(inline="always")
def _tuned(u, consts, j):
    """Population code: neuron ``j``'s current ``max(0, G − |u − G·c_j|·(1/w))`` for the
    clipped ``u`` (as ``neurons.population_current``)."""
    g, inv_w = consts[POP_GAIN], consts[POP_INV_W]
    return max(ZERO, g - abs(u - consts[POP_CENTRES + j]) * inv_w)


@kernel(inline="always")
def _clip_gain(o, g, consts):
    """``clip(g·o, −G, G)``: the population code's scaled, clipped observation."""
    big = consts[POP_GAIN]
    return min(max(o * g, -big), big)


@kernel(inline="always")
def _score(count, v):
    """``n + ½·V/(1 + |V|)``: an output neuron's score (as ``neurons.output_score``)."""
    return count + TIE_WEIGHT * (v / (ONE + abs(v)))


def snn_constants(s: SNNSettings, n_obs: int) -> np.ndarray:
    """The SNN kernels' ``consts``: (decay, gain, bias, v_th, v_rest, d₊, d₋, 1/N) of the
    membrane and trace equations, the encoding code (:data:`ENCODING`), the population
    code's constants (:data:`POP_GAIN`...), then the ``n_obs`` input gains
    (:meth:`~timegen.baselines.neurons.SNNSettings.input_gains`), float32."""
    decay, gain, bias = s.membrane_coefficients()
    head = np.array(
        [decay, gain, bias, s.v_th, s.v_rest, trace_decay(s.tau_plus, s.dt),
         trace_decay(s.tau_minus, s.dt), 1.0 / s.substeps, ENCODING_CODES[s.encoding]],
        dtype=DTYPE,
    )  # fmt: skip
    g, inv_w, centres = population_constants(s.input_gain)
    population = np.concatenate([np.array([g, inv_w], DTYPE), centres])
    return np.concatenate([head, population, s.input_gains(n_obs)])


@dataclass(frozen=True)
class CartPoleLifetimes:
    """Outcome of :func:`cartpole_lifetimes`, one entry per individual.

    ``lifespan``: steps survived (= CartPole reward). ``terminated``: the pole fell or the
    cart left the track on the last step. ``truncated``: reached the cap (``horizon``, or
    ``max_lifetime`` when uncapped: censored, not failed). ``diverged``: the plastic state
    became non-finite; the lifetime ended as a failure at step ``lifespan`` (that step was not
    taken). Exactly one of the three flags is true. ``final_state``: ``(4, P)`` float64, each
    lifetime's CartPole state when it ended (after its terminating step), which tells the
    pole from the cart (:attr:`causes`).
    """

    lifespan: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    diverged: np.ndarray
    final_state: np.ndarray | None = None

    @property
    def causes(self) -> np.ndarray:
        """Why each terminated lifetime ended, ``pole_angle`` or ``cart_position``
        (:func:`timegen.envs.cartpole.end_causes_of_states`); ``""`` where it did not
        terminate. An object array of str, ``(P,)``."""
        if self.final_state is None:
            raise ValueError("these lifetimes were built without their final states")
        return np.where(self.terminated, end_causes_of_states(self.final_state), "")

    @property
    def diverged_at(self) -> np.ndarray:
        """Step of divergence per individual, -1 where none."""
        return np.where(self.diverged, self.lifespan, -1)


def cartpole_initial_states(seeds: Sequence[int]) -> np.ndarray:
    """Initial states ``(4, P)`` exactly as ``CartPoleEnv.reset(seed=s)`` draws them."""
    seeds = [int(s) for s in seeds]
    draw = {s: seeding.np_random(s)[0].uniform(-0.05, 0.05, size=(4,)) for s in set(seeds)}
    return np.ascontiguousarray(np.stack([draw[s] for s in seeds], axis=1), dtype=np.float64)


def cartpole_arguments(
    agent, params: np.ndarray, horizon: int | None, max_lifetime: int, seeds: int | Sequence[int]
) -> tuple:
    """Checked arguments of the CartPole kernels: ``(agent, params (P, M), seeds, cap)``;
    ``cap`` is :func:`timegen.horizon.step_limit`, the step at which a lifetime is truncated."""
    if agent.obs_dim != 4 or agent.action_dim != 2 or not agent.discrete:
        raise ValueError("cartpole_lifetimes needs an agent with obs_dim=4, action_dim=2, discrete")
    params = np.atleast_2d(np.asarray(params, dtype=np.float64))
    n_pop = params.shape[0]
    seeds = [int(seeds)] * n_pop if np.ndim(seeds) == 0 else [int(s) for s in seeds]
    if len(seeds) != n_pop:
        raise ValueError(f"got {len(seeds)} seeds for {n_pop} individuals")
    return agent, params, seeds, step_limit(horizon, max_lifetime)


def num_threads() -> int:
    """Threads the kernels use (numba's thread pool)."""
    return numba.get_num_threads()
