"""The throughput kernels' Python side: the reference network's state in block layout
(:class:`KernelPopulation`, any environment) and whole CartPole lifetimes of a population
(:func:`cartpole_lifetimes`)."""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from timegen.baselines.kernels.block_ann import _ann_cartpole, _ann_step_all
from timegen.baselines.kernels.block_snn import _snn_cartpole, _snn_step_all
from timegen.baselines.kernels.common import (
    GAINS,
    RULE_CODES,
    CartPoleLifetimes,
    cartpole_arguments,
    cartpole_initial_states,
    snn_constants,
    stdp_bound_table,
)
from timegen.baselines.networks import Layout
from timegen.baselines.neurons import SNNSettings, input_currents
from timegen.baselines.numerics import DTYPE
from timegen.horizon import is_censored, is_truncated

MAX_BLOCK = 128
"""Widest auto block. Each row of every matrix enters its vectorised loop once per block, so
wider blocks pay that set-up less often: width 128 against 64 was ×1.10–1.23 for every kind
on a Zen 5 (AVX-512) core, and 256 no better (BENCHMARKS.md)."""

BLOCK_BYTES = 2 << 20
"""Working set (weights + coefficients) of one block the auto width aims at: about an L2
(past it the streamed weights still measured as fast as at 64 wide)."""


def auto_block(n_pop: int, bytes_per_individual: int = 0) -> int:
    """Block width for ``n_pop`` individuals.

    Up to 8 individuals: one block of exactly ``n_pop`` (no padding). Otherwise the
    population split over the threads into equal blocks of at most :data:`MAX_BLOCK`, each
    rounded up to a multiple of 16 (shorter inner loops do not vectorise; equal blocks waste
    the least on padding), capped so that a block's weights and coefficients stay near
    :data:`BLOCK_BYTES` where that still leaves 16.
    """
    if n_pop <= 8:
        return max(1, n_pop)
    per_thread = -(-n_pop // numba.get_num_threads())
    per_block = -(-per_thread // -(-per_thread // MAX_BLOCK))
    width = -(-per_block // 16) * 16
    cap = BLOCK_BYTES // max(1, bytes_per_individual) // 16 * 16
    return int(max(16, min(width, cap)))


def to_blocks(a: np.ndarray, block: int) -> np.ndarray:
    """``(P, *rest)`` -> contiguous ``(n_blocks, *rest, block)``, zero-padded past ``P``."""
    n_pop = a.shape[0]
    n_blocks = -(-n_pop // block)
    pad = n_blocks * block - n_pop
    if pad:
        a = np.concatenate([a, np.zeros((pad, *a.shape[1:]), a.dtype)])
    a = a.reshape(n_blocks, block, *a.shape[1:])
    return np.ascontiguousarray(np.moveaxis(a, 1, -1))


def from_blocks(a: np.ndarray, n_pop: int) -> np.ndarray:
    """Inverse of :func:`to_blocks`: ``(n_blocks, *rest, block)`` -> ``(P, *rest)``."""
    a = np.moveaxis(a, -1, 1)
    return a.reshape(-1, *a.shape[2:])[:n_pop]


class KernelPopulation:
    """The reference network's state in kernel layout, stepped by the compiled kernels.

    Same ``reset(params)`` / ``step(obs) -> (output, bad)`` interface as
    ``networks.AnnPopulation`` / ``SnnPopulation``, and the same numbers.
    """

    def __init__(
        self,
        layout: Layout,
        rule: str,
        sizes: tuple[int, ...],
        snn: SNNSettings | None,
        block: int | None = None,
    ):
        if len(sizes) != 4:
            raise ValueError(f"the numba kernels support two hidden layers, got sizes {sizes}")
        self.layout, self.rule, self.sizes, self.snn = layout, rule, sizes, snn
        self.code = RULE_CODES[rule]
        self.rec = any(g.recurrent for g in layout.groups)
        self.fixed_block = block

    def reset(self, params: np.ndarray) -> None:
        """Load ``params (P, M)`` and zero the dynamic state."""
        mats = self.layout.unflatten(params)
        n_pop = params.shape[0]
        per_individual = 4 * self.layout.size
        self.block = block = self.fixed_block or auto_block(n_pop, per_individual)
        self.n_pop = n_pop
        nbk = -(-n_pop // block)
        coef = self.layout.coefficients
        n = self.sizes

        def weights(g) -> np.ndarray:
            return to_blocks(mats[g.name], block)

        def coefficients(g) -> np.ndarray:
            if not coef:
                return np.zeros((nbk, 0, *g.shape, block), DTYPE)
            return to_blocks(np.stack([mats[f"{g.name}.{c}"] for c in coef], axis=1), block)

        ff = [g for g in self.layout.groups if not g.recurrent]
        rc = [g for g in self.layout.groups if g.recurrent]
        self.ws = tuple(weights(g) for g in ff)
        self.cw = tuple(coefficients(g) for g in ff)
        if rc:
            self.rs = tuple(weights(g) for g in rc)
            self.cr = tuple(coefficients(g) for g in rc)
        else:
            self.rs = tuple(np.zeros((nbk, 0, 0, block), DTYPE) for _ in ff)
            self.cr = tuple(np.zeros((nbk, 0, 0, 0, block), DTYPE) for _ in ff)
        wide = max(n)

        def layers() -> tuple[np.ndarray, ...]:
            return tuple(np.zeros((nbk, k, block), DTYPE) for k in n)

        self.acc = np.zeros((nbk, wide, block), DTYPE)
        self.acc2 = np.zeros((nbk, wide, block), DTYPE)
        self.u = np.zeros((nbk, wide, block), DTYPE)
        self.chk = np.zeros((nbk, block), DTYPE)
        if self.snn is None:
            self.xs, self.prev = layers(), layers()
            return
        s = self.snn
        self.substeps = int(s.substeps)
        self.consts = snn_constants(s, s.observation_size(n[0]))
        self.bounds = stdp_bound_table(self.layout)
        self.gains = self.consts[GAINS:]  # for encoding observations on the Python side
        self.cur0 = np.zeros((nbk, n[0], block), DTYPE)
        self.score = np.zeros((nbk, n[-1], block), DTYPE)
        self.v = tuple(np.full((nbk, k, block), s.v_rest, DTYPE) for k in n)
        self.spk, self.new, self.xp, self.ym = layers(), layers(), layers(), layers()
        self.cnt, self.dlv, self.rt = layers(), layers(), layers()
        self.ydec = np.zeros((nbk, wide, block), DTYPE)

    def _snn_args(self) -> tuple:
        return (
            self.code, self.rec, self.ws, self.rs, self.cw, self.cr, self.cur0, self.v, self.spk,
            self.new, self.xp, self.ym, self.cnt, self.dlv, self.rt, self.acc, self.acc2,
            self.ydec, self.u, self.chk, self.score, self.substeps, self.consts, self.bounds,
        )  # fmt: skip

    def _ann_args(self) -> tuple:
        return (
            self.code, self.rec, self.ws, self.rs, self.cw, self.cr, self.xs, self.prev,
            self.acc, self.acc2, self.u, self.chk,
        )  # fmt: skip

    def step(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One env step for all individuals: ``(output (P, n_L), bad (P,))``."""
        obs = np.asarray(obs, dtype=DTYPE)
        if self.snn is None:
            self.xs[0][:] = to_blocks(obs, self.block)
            _ann_step_all(*self._ann_args())
            out = self.xs[-1]
        else:
            currents = input_currents(obs, self.gains, self.snn)
            self.cur0[:] = to_blocks(currents, self.block)
            _snn_step_all(*self._snn_args())
            out = self.score
        bad = np.isnan(from_blocks(self.chk, self.n_pop))
        return np.ascontiguousarray(from_blocks(out, self.n_pop)), bad

    def zero(self, rows: np.ndarray) -> None:
        """Zero every state array of the individuals ``rows`` (bool ``(P,)``)."""
        idx = [divmod(int(r), self.block) for r in np.flatnonzero(rows)]
        for value in vars(self).values():
            arrays = value if isinstance(value, tuple) else (value,)
            for a in arrays:
                if isinstance(a, np.ndarray) and a.ndim >= 2 and a.shape[-1] == self.block:
                    for b, q in idx:
                        a[b, ..., q] = 0

    def matrices(self) -> dict[str, np.ndarray]:
        """Current weights in the reference layout ``{"W1": (P, post, pre), ...}``."""
        ff = [g for g in self.layout.groups if not g.recurrent]
        rc = [g for g in self.layout.groups if g.recurrent]
        out = {g.name: from_blocks(w, self.n_pop) for g, w in zip(ff, self.ws, strict=True)}
        out.update({g.name: from_blocks(w, self.n_pop) for g, w in zip(rc, self.rs, strict=False)})
        return out

    def membranes(self) -> list[np.ndarray]:
        """SNN membrane potentials per layer in the reference layout ``(P, n)``."""
        return [from_blocks(v, self.n_pop) for v in self.v]


def cartpole_lifetimes(
    agent,
    params: np.ndarray,
    horizon: int | None,
    max_lifetime: int = 10_000_000,
    seeds: int | Sequence[int] = 0,
    block: int | None = None,
) -> CartPoleLifetimes:
    """Run one CartPole lifetime per row of ``params`` entirely in compiled code.

    ``agent``: a :class:`~timegen.baselines.agents.PlasticAgent` (or its ``spec``) built with
    ``obs_dim=4, action_dim=2, discrete=True``. ``params``: ``(P, M)`` or ``(M,)``.
    ``horizon``: truncate at this many steps (training); ``None`` runs uncapped up to
    ``max_lifetime``. ``seeds``: one int for every individual (common random numbers) or one
    per individual; the initial states are those of ``gymnasium``'s ``CartPoleEnv`` reset with
    that seed, and the physics is ``CartPoleEnv.step``'s. ``block``: individuals per
    vectorised block (blocks run in parallel on all cores); default :func:`auto_block`.
    """
    agent, params, seeds, cap = cartpole_arguments(agent, params, horizon, max_lifetime, seeds)
    n_pop = params.shape[0]
    net = KernelPopulation(agent.layout, agent.rule, agent.sizes, agent.snn, block)
    net.reset(params)
    block = net.block
    state = to_blocks(cartpole_initial_states(seeds).T, block)
    life = to_blocks(np.full(n_pop, -1, np.int64), block)  # padding gets 0: idle, never run
    term = np.zeros(life.shape, np.bool_)
    div = np.zeros(life.shape, np.bool_)
    if agent.snn is None:
        _ann_cartpole(*net._ann_args(), state, cap, life, term, div)
    else:
        _snn_cartpole(*net._snn_args(), state, cap, life, term, div)
    life, term, div = (from_blocks(a, n_pop) for a in (life, term, div))
    truncated = is_censored(term | div, is_truncated(life, cap))
    return CartPoleLifetimes(life, term, truncated, div, from_blocks(state, n_pop).T.copy())
