"""Compiled hot loop: plastic network + rule (+ CartPole physics) for a whole population.

The numba kernels compute exactly what the numpy reference in ``networks.py`` computes,
operation for operation in float32 (tests hold them equal), with a different memory layout:
the population is the last, contiguous axis (``(post, pre, P)`` weights, ``(n, P)``
activities), so the innermost loops run over individuals and vectorise. The population is
cut into blocks of ``block`` individuals; blocks run in parallel (``prange``) on all cores.

:func:`cartpole_lifetimes` runs whole CartPole lifetimes (Gymnasium's ``CartPoleEnv``
physics and initial states, bit for bit) inside compiled code. :class:`KernelPopulation` is
the same network step behind the agent interface (``make_agent(..., backend="numba")``),
for other environments.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange
from timegen.baselines.networks import Layout
from timegen.baselines.neurons import SNNSettings, encode_observation
from timegen.baselines.numerics import DTYPE, TINY, fast_tanh
from timegen.baselines.rules import trace_decay

STATIC, HEBBIAN, OJA, ABCD, STDP = 0, 1, 2, 3, 4
RULE_CODES = {"static": STATIC, "hebbian": HEBBIAN, "oja": OJA, "abcd": ABCD, "stdp": STDP}

ONE = np.float32(1.0)
ZERO = np.float32(0.0)
_tanh = njit(cache=True, inline="always")(fast_tanh)


# ---------------------------------------------------------------- building blocks (one block)


@njit(cache=True)
def _matvec(w, x, out, p0, p1):
    """``out[i] = Σ_j w[i, j] x[j]`` summed over j in increasing order (as ``numerics.matvec``)."""
    for i in range(w.shape[0]):
        for p in range(p0, p1):
            out[i, p] = ZERO
        for j in range(w.shape[1]):
            for p in range(p0, p1):
                out[i, p] += w[i, j, p] * x[j, p]


@njit(cache=True)
def _flush(x):
    """Flush a subnormal float32 to zero (as ``numerics.flush_subnormal``)."""
    return ZERO if abs(x) < TINY else x


@njit(cache=True)
def _update(rule, w, c, pre, post, u, p0, p1):
    """One step of a rate/activity rule (hebbian, oja, abcd) on weights ``w`` (as ``rules``)."""
    ni, nj = w.shape[0], w.shape[1]
    if rule == HEBBIAN:
        for i in range(ni):
            for j in range(nj):
                for p in range(p0, p1):
                    a = c[0, i, j, p]
                    w[i, j, p] = _flush((ONE - a) * w[i, j, p] + a * (post[i, p] * pre[j, p]))
    elif rule == OJA:
        for j in range(nj):
            for p in range(p0, p1):
                u[j, p] = ZERO
        for i in range(ni):
            for j in range(nj):
                for p in range(p0, p1):
                    u[j, p] += w[i, j, p] * post[i, p]
        for i in range(ni):
            for j in range(nj):
                for p in range(p0, p1):
                    a = c[0, i, j, p]
                    new = (ONE - a) * w[i, j, p] + a * (post[i, p] * (pre[j, p] - u[j, p]))
                    w[i, j, p] = _flush(new)
    elif rule == ABCD:
        for i in range(ni):
            for j in range(nj):
                for p in range(p0, p1):
                    y, x = post[i, p], pre[j, p]
                    delta = c[0, i, j, p] * (y * x) + c[1, i, j, p] * y + c[2, i, j, p] * x
                    w[i, j, p] = w[i, j, p] + c[4, i, j, p] * (delta + c[3, i, j, p])


@njit(cache=True)
def _stdp(w, c, pre_s, post_s, pre_x, post_y, p0, p1):
    """``W += A₊ (s_post x_preᵀ) − A₋ (y_post s_preᵀ)`` (as ``rules.stdp``)."""
    for i in range(w.shape[0]):
        for j in range(w.shape[1]):
            for p in range(p0, p1):
                w[i, j, p] = (
                    w[i, j, p]
                    + c[0, i, j, p] * (post_s[i, p] * pre_x[j, p])
                    - c[1, i, j, p] * (post_y[i, p] * pre_s[j, p])
                )


@njit(cache=True)
def _ann_step(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk, p0, p1):
    """One env step of the ANN for individuals ``p0:p1``; ``xs[0]`` holds the observation.

    Leaves activities in ``xs``; ``chk[p]`` becomes NaN when a non-finite input sum is met.
    """
    n_layers = len(ws)
    for p in range(p0, p1):
        chk[p] = ZERO
    for k in range(n_layers):
        _matvec(ws[k], xs[k], acc, p0, p1)
        if rec:
            _matvec(rs[k], prev[k + 1], acc2, p0, p1)
        x = xs[k + 1]
        for i in range(x.shape[0]):
            for p in range(p0, p1):
                a = acc[i, p] + acc2[i, p] if rec else acc[i, p]
                chk[p] += a - a
                x[i, p] = _tanh(a)
    for k in range(n_layers):
        _update(rule, ws[k], cw[k], xs[k], xs[k + 1], u, p0, p1)
        if rec:
            _update(rule, rs[k], cr[k], prev[k + 1], xs[k + 1], u, p0, p1)
    if rec:
        for k in range(1, n_layers + 1):
            for i in range(xs[k].shape[0]):
                for p in range(p0, p1):
                    prev[k][i, p] = xs[k][i, p]


@njit(cache=True)
def _fire(v, cur, new, consts, p0, p1):
    """Membrane step ``V = decay V + gain I + bias`` (flushed), spike where ``V > V_th``, reset."""
    decay, gain, bias, v_th, v_rest = consts[0], consts[1], consts[2], consts[3], consts[4]
    for i in range(v.shape[0]):
        for p in range(p0, p1):
            vv = _flush(decay * v[i, p] + gain * cur[i, p] + bias)
            spike = vv > v_th
            new[i, p] = ONE if spike else ZERO
            v[i, p] = v_rest if spike else vv


@njit(cache=True)
def _trace(x, s, d, p0, p1):
    """``x = flush(d x + s)`` (as ``rules.stdp_trace``)."""
    for i in range(x.shape[0]):
        for p in range(p0, p1):
            x[i, p] = _flush(d * x[i, p] + s[i, p])


@njit(cache=True)
def _snn_step(
    rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2, ydec, u,
    chk, substeps, consts, p0, p1,
):  # fmt: skip
    """One env step (``substeps`` sub-steps) of the SNN for individuals ``p0:p1``.

    ``cur0`` holds the input currents; leaves spike counts in ``cnt`` (and, for the rate
    rules, rates in ``rt`` and delivered recurrent rates in ``dlv``).
    ``consts`` = (decay, gain, bias, v_th, v_rest, d_plus, d_minus, 1/N, input gain).
    """
    n_layers = len(ws)
    d_plus, d_minus, inv_n = consts[5], consts[6], consts[7]
    for p in range(p0, p1):
        chk[p] = ZERO
    for k in range(n_layers + 1):
        for i in range(cnt[k].shape[0]):
            for p in range(p0, p1):
                cnt[k][i, p] = ZERO
                dlv[k][i, p] = ZERO
    for _ in range(substeps):
        _fire(v[0], cur0, new[0], consts, p0, p1)
        if rule == STDP:
            _trace(xp[0], new[0], d_plus, p0, p1)
        for k in range(1, n_layers + 1):
            _matvec(ws[k - 1], new[k - 1], acc, p0, p1)
            if rec:
                _matvec(rs[k - 1], spk[k], acc2, p0, p1)
            n = v[k].shape[0]
            for i in range(n):
                for p in range(p0, p1):
                    a = acc[i, p] + acc2[i, p] if rec else acc[i, p]
                    chk[p] += a - a
                    acc[i, p] = a
            _fire(v[k], acc, new[k], consts, p0, p1)
            if rule == STDP:
                for i in range(n):
                    for p in range(p0, p1):
                        ydec[i, p] = _flush(d_minus * ym[k][i, p] + ZERO)
                _stdp(ws[k - 1], cw[k - 1], new[k - 1], new[k], xp[k - 1], ydec, p0, p1)
                if rec:
                    _stdp(rs[k - 1], cr[k - 1], spk[k], new[k], xp[k], ydec, p0, p1)
                _trace(xp[k], new[k], d_plus, p0, p1)
                _trace(ym[k], new[k], d_minus, p0, p1)
        for k in range(n_layers + 1):
            for i in range(cnt[k].shape[0]):
                for p in range(p0, p1):
                    cnt[k][i, p] += new[k][i, p]
                    dlv[k][i, p] += spk[k][i, p]
                    spk[k][i, p] = new[k][i, p]
    if rule in (OJA, ABCD):
        for k in range(n_layers + 1):
            for i in range(cnt[k].shape[0]):
                for p in range(p0, p1):
                    rt[k][i, p] = cnt[k][i, p] * inv_n
                    dlv[k][i, p] = dlv[k][i, p] * inv_n
        for k in range(n_layers):
            _update(rule, ws[k], cw[k], rt[k], rt[k + 1], u, p0, p1)
            if rec:
                _update(rule, rs[k], cr[k], dlv[k + 1], rt[k + 1], u, p0, p1)


# ---------------------------------------------------------------- CartPole (Gymnasium physics)

GRAVITY, MASSCART, MASSPOLE, LENGTH, FORCE_MAG, TAU = 9.8, 1.0, 0.1, 0.5, 10.0, 0.02
TOTAL_MASS = MASSPOLE + MASSCART
POLEMASS_LENGTH = MASSPOLE * LENGTH
THETA_THRESHOLD = 12 * 2 * math.pi / 360
X_THRESHOLD = 2.4


@njit(cache=True)
def _cartpole_step(s, p, action):
    """Gymnasium ``CartPoleEnv.step`` (euler) on ``s[:, p]``; returns ``terminated``."""
    x, x_dot, theta, theta_dot = s[0, p], s[1, p], s[2, p], s[3, p]
    force = FORCE_MAG if action == 1 else -FORCE_MAG
    costheta = math.cos(theta)
    sintheta = math.sin(theta)
    temp = (force + POLEMASS_LENGTH * (theta_dot * theta_dot) * sintheta) / TOTAL_MASS
    thetaacc = (GRAVITY * sintheta - costheta * temp) / (
        LENGTH * (4.0 / 3.0 - MASSPOLE * (costheta * costheta) / TOTAL_MASS)
    )
    xacc = temp - POLEMASS_LENGTH * thetaacc * costheta / TOTAL_MASS
    x = x + TAU * x_dot
    x_dot = x_dot + TAU * xacc
    theta = theta + TAU * theta_dot
    theta_dot = theta_dot + TAU * thetaacc
    s[0, p], s[1, p], s[2, p], s[3, p] = x, x_dot, theta, theta_dot
    return (
        x < -X_THRESHOLD or x > X_THRESHOLD or theta < -THETA_THRESHOLD or theta > THETA_THRESHOLD
    )


@njit(cache=True)
def _argmax(x, p):
    """Index of the largest ``x[:, p]`` (first on ties, as ``np.argmax``)."""
    best, arg = x[0, p], 0
    for i in range(1, x.shape[0]):
        if x[i, p] > best:
            best, arg = x[i, p], i
    return arg


@njit(parallel=True, cache=True)
def _ann_cartpole(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk, state, cap, block,
                  life, term, div):  # fmt: skip
    """Whole CartPole lifetimes of an ANN population (see :func:`cartpole_lifetimes`)."""
    n_pop = state.shape[1]
    n_blocks = (n_pop + block - 1) // block
    out = xs[len(xs) - 1]
    for b in prange(n_blocks):
        p0, p1 = b * block, min(n_pop, (b + 1) * block)
        alive = p1 - p0
        t = 0
        while t < cap and alive > 0:
            for p in range(p0, p1):
                for k in range(4):
                    xs[0][k, p] = np.float32(state[k, p])
            _ann_step(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk, p0, p1)
            for p in range(p0, p1):
                if life[p] >= 0:
                    continue
                if chk[p] != chk[p]:
                    div[p], life[p] = True, t
                    alive -= 1
                elif _cartpole_step(state, p, _argmax(out, p)):
                    term[p], life[p] = True, t + 1
                    alive -= 1
            t += 1
        for p in range(p0, p1):
            if life[p] < 0:
                life[p] = t


@njit(parallel=True, cache=True)
def _snn_cartpole(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2,
                  ydec, u, chk, substeps, consts, state, cap, block, life, term, div):  # fmt: skip
    """Whole CartPole lifetimes of an SNN population (see :func:`cartpole_lifetimes`)."""
    n_pop = state.shape[1]
    n_blocks = (n_pop + block - 1) // block
    gain = consts[8]
    out = cnt[len(cnt) - 1]
    for b in prange(n_blocks):
        p0, p1 = b * block, min(n_pop, (b + 1) * block)
        alive = p1 - p0
        t = 0
        while t < cap and alive > 0:
            for p in range(p0, p1):
                for k in range(4):
                    o = np.float32(state[k, p])
                    cur0[k, p] = max(o, ZERO) * gain
                    cur0[k + 4, p] = max(-o, ZERO) * gain
            _snn_step(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc,
                      acc2, ydec, u, chk, substeps, consts, p0, p1)  # fmt: skip
            for p in range(p0, p1):
                if life[p] >= 0:
                    continue
                if chk[p] != chk[p]:
                    div[p], life[p] = True, t
                    alive -= 1
                elif _cartpole_step(state, p, _argmax(out, p)):
                    term[p], life[p] = True, t + 1
                    alive -= 1
            t += 1
        for p in range(p0, p1):
            if life[p] < 0:
                life[p] = t


# ---------------------------------------------------------------- Python side


def _soa(a: np.ndarray) -> np.ndarray:
    """``(P, post, pre)`` -> contiguous ``(post, pre, P)``."""
    return np.ascontiguousarray(np.moveaxis(a, 0, -1), dtype=DTYPE)


class KernelPopulation:
    """The reference network's state in kernel layout, stepped by the compiled kernels.

    Same ``reset(params)`` / ``step(obs) -> (output, bad)`` interface as
    ``networks.AnnPopulation`` / ``SnnPopulation``, and the same numbers.
    """

    def __init__(self, layout: Layout, rule: str, sizes: tuple[int, ...], snn: SNNSettings | None):
        if len(sizes) != 4:
            raise ValueError(f"the numba kernels support two hidden layers, got sizes {sizes}")
        self.layout, self.rule, self.sizes, self.snn = layout, rule, sizes, snn
        self.code = RULE_CODES[rule]
        self.rec = any(g.recurrent for g in layout.groups)

    def reset(self, params: np.ndarray, block: int = 32) -> None:
        """Load ``params (P, M)`` and zero the dynamic state."""
        mats = self.layout.unflatten(params)
        n_pop = params.shape[0]
        self.n_pop, self.block = n_pop, block
        groups = self.layout.groups
        coef = self.layout.coefficients
        n = self.sizes

        def stack(name: str, shape: tuple[int, int]) -> np.ndarray:
            if not coef:
                return np.zeros((0, *shape, n_pop), DTYPE)
            return np.ascontiguousarray(np.stack([_soa(mats[f"{name}.{c}"]) for c in coef]))

        ff = [g for g in groups if not g.recurrent]
        rc = [g for g in groups if g.recurrent]
        self.ws = tuple(_soa(mats[g.name]) for g in ff)
        self.cw = tuple(stack(g.name, g.shape) for g in ff)
        if rc:
            self.rs = tuple(_soa(mats[g.name]) for g in rc)
            self.cr = tuple(stack(g.name, g.shape) for g in rc)
        else:
            self.rs = tuple(np.zeros((0, 0, n_pop), DTYPE) for _ in ff)
            self.cr = tuple(np.zeros((0, 0, 0, n_pop), DTYPE) for _ in ff)
        wide = max(n)

        def layers() -> tuple[np.ndarray, ...]:
            return tuple(np.zeros((k, n_pop), DTYPE) for k in n)

        self.acc, self.acc2 = np.zeros((wide, n_pop), DTYPE), np.zeros((wide, n_pop), DTYPE)
        self.u = np.zeros((wide, n_pop), DTYPE)
        self.chk = np.zeros(n_pop, DTYPE)
        if self.snn is None:
            self.xs, self.prev = layers(), layers()
            return
        s = self.snn
        decay, gain, bias = s.membrane_coefficients()
        self.substeps = int(s.substeps)
        self.consts = np.array(
            [decay, gain, bias, s.v_th, s.v_rest, trace_decay(s.tau_plus, s.dt),
             trace_decay(s.tau_minus, s.dt), 1.0 / s.substeps, s.input_gain],
            dtype=DTYPE,
        )  # fmt: skip
        self.cur0 = np.zeros((n[0], n_pop), DTYPE)
        self.v = tuple(np.full((k, n_pop), s.v_rest, DTYPE) for k in n)
        self.spk, self.new, self.xp, self.ym = layers(), layers(), layers(), layers()
        self.cnt, self.dlv, self.rt = layers(), layers(), layers()
        self.ydec = np.zeros((wide, n_pop), DTYPE)

    def _snn_args(self) -> tuple:
        return (
            self.code, self.rec, self.ws, self.rs, self.cw, self.cr, self.cur0, self.v, self.spk,
            self.new, self.xp, self.ym, self.cnt, self.dlv, self.rt, self.acc, self.acc2, self.ydec,
            self.u, self.chk, self.substeps, self.consts,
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
            self.xs[0][:] = obs.T
            _ann_step(*self._ann_args(), 0, self.n_pop)
            out = self.xs[-1]
        else:
            self.cur0[:] = encode_observation(obs, self.snn.input_gain).T
            _snn_step(*self._snn_args(), 0, self.n_pop)
            out = self.cnt[-1]
        return np.ascontiguousarray(out.T), np.isnan(self.chk)

    def matrices(self) -> dict[str, np.ndarray]:
        """Current weights in the reference layout ``{"W1": (P, post, pre), ...}``."""
        out = {}
        ff = [g for g in self.layout.groups if not g.recurrent]
        rc = [g for g in self.layout.groups if g.recurrent]
        for g, w in zip(ff, self.ws, strict=True):
            out[g.name] = np.moveaxis(w, -1, 0)
        for g, w in zip(rc, self.rs[: len(rc)], strict=True):
            out[g.name] = np.moveaxis(w, -1, 0)
        return out


@dataclass(frozen=True)
class CartPoleLifetimes:
    """Outcome of :func:`cartpole_lifetimes`, one entry per individual.

    ``lifespan``: steps survived (= CartPole reward). ``terminated``: the pole fell or the
    cart left the track on the last step. ``truncated``: reached the cap (``horizon``, or
    ``max_lifetime`` when uncapped: censored, not failed). ``diverged``: the plastic state
    became non-finite; the lifetime ended as a failure at step ``lifespan`` (that step was not
    taken). Exactly one of the three flags is true.
    """

    lifespan: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    diverged: np.ndarray

    @property
    def diverged_at(self) -> np.ndarray:
        """Step of divergence per individual, -1 where none."""
        return np.where(self.diverged, self.lifespan, -1)


def cartpole_initial_states(seeds: Sequence[int]) -> np.ndarray:
    """Initial states ``(4, P)`` exactly as ``CartPoleEnv.reset(seed=s)`` draws them."""
    from gymnasium.utils import seeding

    cols = [seeding.np_random(int(s))[0].uniform(low=-0.05, high=0.05, size=(4,)) for s in seeds]
    return np.ascontiguousarray(np.stack(cols, axis=1), dtype=np.float64)


def cartpole_lifetimes(
    agent,
    params: np.ndarray,
    horizon: int | None,
    max_lifetime: int = 10_000_000,
    seeds: int | Sequence[int] = 0,
    block: int = 32,
) -> CartPoleLifetimes:
    """Run one CartPole lifetime per row of ``params`` entirely in compiled code.

    ``agent``: a :class:`~timegen.baselines.agents.PlasticAgent` (or its ``spec``) built with
    ``obs_dim=4, action_dim=2, discrete=True``. ``params``: ``(P, M)`` or ``(M,)``.
    ``horizon``: truncate at this many steps (training); ``None`` runs uncapped up to
    ``max_lifetime``. ``seeds``: one int for every individual (common random numbers) or one
    per individual; the initial states are those of ``gymnasium``'s ``CartPoleEnv`` reset with
    that seed, and the physics is ``CartPoleEnv.step``'s. ``block``: individuals per
    vectorised block (blocks run in parallel on all cores).
    """
    from timegen.baselines.agents import AgentSpec, make_agent

    if isinstance(agent, AgentSpec):
        agent = make_agent(**agent.to_dict())
    if agent.obs_dim != 4 or agent.action_dim != 2 or not agent.discrete:
        raise ValueError("cartpole_lifetimes needs an agent with obs_dim=4, action_dim=2, discrete")
    params = np.atleast_2d(np.asarray(params, dtype=np.float64))
    n_pop = params.shape[0]
    seeds = [int(seeds)] * n_pop if np.ndim(seeds) == 0 else [int(s) for s in seeds]
    if len(seeds) != n_pop:
        raise ValueError(f"got {len(seeds)} seeds for {n_pop} individuals")
    cap = int(max_lifetime if horizon is None else min(horizon, max_lifetime))
    net = KernelPopulation(agent.layout, agent.rule, agent.sizes, agent.snn)
    net.reset(params, block)
    state = cartpole_initial_states(seeds)
    life = np.full(n_pop, -1, np.int64)
    term, div = np.zeros(n_pop, np.bool_), np.zeros(n_pop, np.bool_)
    if agent.snn is None:
        _ann_cartpole(*net._ann_args(), state, cap, block, life, term, div)
    else:
        _snn_cartpole(*net._snn_args(), state, cap, block, life, term, div)
    return CartPoleLifetimes(life, term, ~(term | div), div)


def num_threads() -> int:
    """Threads the kernels use (numba's thread pool)."""
    return numba.get_num_threads()
