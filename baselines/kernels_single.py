"""Latency kernel: one individual's whole CartPole lifetime per call (and thread).

:func:`~timegen.baselines.kernels.cartpole_lifetimes` is built for throughput over a large
population (individuals innermost, in blocks); for one long lifetime (the uncapped
evaluation of a trained agent, up to 10M steps) most of its vector lanes are idle.
:func:`cartpole_lifetimes_single` runs each individual's lifetime in one compiled loop with
that individual's matrices contiguous, ``(post, pre)`` (the reference layout), and runs
individuals on their own threads (``prange``) when ``P > 1``.

Same numbers as the throughput kernel and the numpy reference (tests hold lifespans and
outcome flags equal, and per-step actions equal to ``networks.py``): the same float32
operations in the same order, the same rational tanh, the same subnormal flushing, the same
initial states and physics. How, where the layout differs:

- matrix-vector products sum over the presynaptic index in increasing order (as
  ``numerics.matvec``); they are vectorised across rows (eight independent accumulators),
  never by reassociating a sum;
- SNNs exploit that spikes are exactly 0 or 1: ``Σ_j W_ij s_j`` adds only the columns of
  neurons that spiked (``w·1 = w``; ``acc + (±0) = acc`` since an accumulator started at +0
  is never −0), and STDP touches only the rows of postsynaptic spikes with a non-zero
  presynaptic trace and the columns of presynaptic spikes with a non-zero postsynaptic
  trace (all other synapses get ``w + (±0) − (±0)``: unchanged up to the sign of a zero
  weight, which no later operation can observe);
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
from numba import njit, prange

from timegen.baselines.kernels import (
    ABCD,
    HEBBIAN,
    OJA,
    ONE,
    RULE_CODES,
    STDP,
    TINY,
    ZERO,
    CartPoleLifetimes,
    _cartpole_step,
    _tanh,
    cartpole_arguments,
    cartpole_initial_states,
    cartpole_lifetimes,
)
from timegen.baselines.numerics import DTYPE
from timegen.baselines.rules import trace_decay

NAN = np.float32(np.nan)


@njit(cache=True, inline="always")
def _flush(x):
    return ZERO if abs(x) < TINY else x


@njit(cache=True)
def _matvec(w, x, out, n_post, n_pre):
    """``out[i] = Σ_j w[i, j] x[j]``, j increasing, eight rows at a time."""
    i = 0
    while i + 8 <= n_post:
        a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = ZERO
        for j in range(n_pre):
            xj = x[j]
            a0 += w[i, j] * xj
            a1 += w[i + 1, j] * xj
            a2 += w[i + 2, j] * xj
            a3 += w[i + 3, j] * xj
            a4 += w[i + 4, j] * xj
            a5 += w[i + 5, j] * xj
            a6 += w[i + 6, j] * xj
            a7 += w[i + 7, j] * xj
        out[i], out[i + 1], out[i + 2], out[i + 3] = a0, a1, a2, a3
        out[i + 4], out[i + 5], out[i + 6], out[i + 7] = a4, a5, a6, a7
        i += 8
    while i < n_post:
        a = ZERO
        for j in range(n_pre):
            a += w[i, j] * x[j]
        out[i] = a
        i += 1


@njit(cache=True)
def _spike_matvec(w, s, out, n_post, n_pre):
    """``out[i] = Σ_j w[i, j] s[j]`` for spikes ``s ∈ {0, 1}``: only spiking columns."""
    for i in range(n_post):
        out[i] = ZERO
    for j in range(n_pre):
        if s[j] != ZERO:
            for i in range(n_post):
                out[i] += w[i, j]


@njit(cache=True)
def _nonfinite(w):
    acc = ZERO
    for i in range(w.shape[0]):
        for j in range(w.shape[1]):
            acc += w[i, j] - w[i, j]
    return acc != acc


@njit(cache=True)
def _update(rule, w, c, pre, post, u):
    """Dense activity/rate rule on ``w (post, pre)``; returns whether a weight is non-finite."""
    ni, nj = w.shape[0], w.shape[1]
    chk = ZERO
    if rule == HEBBIAN:
        for i in range(ni):
            y = post[i]
            for j in range(nj):
                wij = w[i, j]
                v = _flush(wij + c[0, i, j] * (y * pre[j] - wij))
                w[i, j] = v
                chk += v - v
    elif rule == OJA:
        for j in range(nj):
            u[j] = ZERO
        for i in range(ni):
            y = post[i]
            for j in range(nj):
                u[j] += w[i, j] * y
        for j in range(nj):
            u[j] = pre[j] - u[j]
        for i in range(ni):
            y = post[i]
            for j in range(nj):
                wij = w[i, j]
                v = _flush(wij + c[0, i, j] * (y * u[j] - wij))
                w[i, j] = v
                chk += v - v
    elif rule == ABCD:
        for i in range(ni):
            y = post[i]
            for j in range(nj):
                x = pre[j]
                delta = c[0, i, j] * (y * x) + c[1, i, j] * y + c[2, i, j] * x
                v = w[i, j] + c[4, i, j] * (delta + c[3, i, j])
                w[i, j] = v
                chk += v - v
    return chk != chk


@njit(cache=True)
def _stdp(w, c, pre_s, post_s, pre_x, post_y, n_post, n_pre):
    """Sparse ``W += A₊ (s_post x_preᵀ) − A₋ (y_post s_preᵀ)``; returns non-finite flag."""
    chk = ZERO
    for i in range(n_post):
        if post_s[i] != ZERO:
            for j in range(n_pre):
                v = w[i, j] + c[0, i, j] * pre_x[j]
                w[i, j] = v
                chk += v - v
    for j in range(n_pre):
        if pre_s[j] != ZERO:
            for i in range(n_post):
                y = post_y[i]
                if y != ZERO:
                    v = w[i, j] - c[1, i, j] * y
                    w[i, j] = v
                    chk += v - v
    return chk != chk


@njit(cache=True)
def _argmax(x, n):
    best, arg = x[0], 0
    for i in range(1, n):
        if x[i] > best:
            best, arg = x[i], i
    return arg


@njit(cache=True)
def _ann_life(rule, rec, ws, rs, cw, cr, p, st, cap, actions):
    """One ANN lifetime of individual ``p``: ``(lifespan, terminated, diverged)``."""
    n_layers = len(ws)
    sizes = np.empty(n_layers + 1, np.int64)
    sizes[0] = ws[0].shape[2]
    for k in range(n_layers):
        sizes[k + 1] = ws[k].shape[1]
    wide = sizes.max()
    xs = np.zeros((n_layers + 1, wide), DTYPE)
    prev = np.zeros((n_layers + 1, wide), DTYPE)
    ac = np.zeros(wide, DTYPE)
    ac2 = np.zeros(wide, DTYPE)
    u = np.zeros(wide, DTYPE)
    n_rec = actions.shape[0]
    n_out = sizes[n_layers]
    t = 0
    while t < cap:
        for k in range(4):
            xs[0, k] = np.float32(st[k])
        ck = ZERO
        for k in range(n_layers):
            n_pre, n_post = sizes[k], sizes[k + 1]
            _matvec(ws[k][p], xs[k], ac, n_post, n_pre)
            if rec:
                _matvec(rs[k][p], prev[k + 1], ac2, n_post, n_post)
            x = xs[k + 1]
            for i in range(n_post):
                a = ac[i] + ac2[i] if rec else ac[i]
                ck += a - a
                x[i] = _tanh(a)
        for k in range(n_layers):
            _update(rule, ws[k][p], cw[k][p], xs[k], xs[k + 1], u)
            if rec:
                _update(rule, rs[k][p], cr[k][p], prev[k + 1], xs[k + 1], u)
        if rec:
            for k in range(1, n_layers + 1):
                for i in range(sizes[k]):
                    prev[k, i] = xs[k, i]
        if ck != ck:
            return t, False, True
        a = _argmax(xs[n_layers], n_out)
        if t < n_rec:
            actions[t] = a
        if _cartpole_step(st.reshape((4, 1)), 0, a):
            return t + 1, True, False
        t += 1
    return t, False, False


@njit(cache=True)
def _snn_life(rule, rec, ws, rs, cw, cr, p, st, cap, substeps, consts, actions):
    """One SNN lifetime of individual ``p``: ``(lifespan, terminated, diverged)``.

    ``consts`` = (decay, gain, bias, v_th, v_rest, d_plus, d_minus, 1/N, input gain).
    """
    decay, gain, bias, v_th, v_rest = consts[0], consts[1], consts[2], consts[3], consts[4]
    d_plus, d_minus, inv_n, in_gain = consts[5], consts[6], consts[7], consts[8]
    n_layers = len(ws)
    sizes = np.empty(n_layers + 1, np.int64)
    sizes[0] = ws[0].shape[2]
    for k in range(n_layers):
        sizes[k + 1] = ws[k].shape[1]
    wide = sizes.max()
    nfw = np.zeros(n_layers, np.bool_)
    nfr = np.zeros(n_layers, np.bool_)
    for k in range(n_layers):
        nfw[k] = _nonfinite(ws[k][p])
        if rec:
            nfr[k] = _nonfinite(rs[k][p])
    v = np.full((n_layers + 1, wide), v_rest, DTYPE)
    spk = np.zeros((n_layers + 1, wide), DTYPE)
    new = np.zeros((n_layers + 1, wide), DTYPE)
    xp = np.zeros((n_layers + 1, wide), DTYPE)
    ym = np.zeros((n_layers + 1, wide), DTYPE)
    cnt = np.zeros((n_layers + 1, wide), DTYPE)
    dlv = np.zeros((n_layers + 1, wide), DTYPE)
    cur = np.zeros((n_layers + 1, wide), DTYPE)  # row 0: input currents; row k: I of layer k
    ac2 = np.zeros(wide, DTYPE)
    yd = np.zeros(wide, DTYPE)
    u = np.zeros(wide, DTYPE)
    rate_rule = rule in (OJA, ABCD)
    n_rec = actions.shape[0]
    n_out = sizes[n_layers]
    n_obs = sizes[0] // 2
    t = 0
    while t < cap:
        for k in range(n_obs):
            o = np.float32(st[k])
            cur[0, k] = max(o, ZERO) * in_gain
            cur[0, k + n_obs] = max(-o, ZERO) * in_gain
        ck = ZERO
        for k in range(n_layers + 1):
            for i in range(sizes[k]):
                cnt[k, i] = ZERO
                dlv[k, i] = ZERO
        for _ in range(substeps):
            for k in range(n_layers + 1):
                n = sizes[k]
                if k > 0:
                    n_pre = sizes[k - 1]
                    ci = cur[k]
                    _spike_matvec(ws[k - 1][p], new[k - 1], ci, n, n_pre)
                    bad = nfw[k - 1]
                    if rec:
                        _spike_matvec(rs[k - 1][p], spk[k], ac2, n, n)
                        bad = bad or nfr[k - 1]
                        for i in range(n):
                            ci[i] = ci[i] + ac2[i]
                    for i in range(n):
                        ck += ci[i] - ci[i]
                    if bad:
                        ck = NAN
                vk, ik, sk = v[k], cur[k], new[k]
                for i in range(n):
                    vv = _flush(decay * vk[i] + gain * ik[i] + bias)
                    spike = vv > v_th
                    sk[i] = ONE if spike else ZERO
                    vk[i] = v_rest if spike else vv
                if rule == STDP:
                    if k > 0:
                        y = ym[k]
                        for i in range(n):
                            yd[i] = _flush(d_minus * y[i] + ZERO)
                        if _stdp(ws[k - 1][p], cw[k - 1][p], new[k - 1], sk, xp[k - 1], yd, n,
                                 sizes[k - 1]):  # fmt: skip
                            nfw[k - 1] = True
                        if rec and _stdp(rs[k - 1][p], cr[k - 1][p], spk[k], sk, xp[k], yd, n, n):
                            nfr[k - 1] = True
                        for i in range(n):
                            y[i] = _flush(d_minus * y[i] + sk[i])
                    x = xp[k]
                    for i in range(n):
                        x[i] = _flush(d_plus * x[i] + sk[i])
            for k in range(n_layers + 1):
                for i in range(sizes[k]):
                    cnt[k, i] += new[k, i]
                    dlv[k, i] += spk[k, i]
                    spk[k, i] = new[k, i]
        if rate_rule:
            for k in range(n_layers + 1):
                for i in range(sizes[k]):
                    cnt[k, i] = cnt[k, i] * inv_n  # rates (counts of the output kept below)
                    dlv[k, i] = dlv[k, i] * inv_n
            for k in range(n_layers):
                if _update(rule, ws[k][p], cw[k][p], cnt[k], cnt[k + 1], u):
                    nfw[k] = True
                if rec and _update(rule, rs[k][p], cr[k][p], dlv[k + 1], cnt[k + 1], u):
                    nfr[k] = True
        if ck != ck:
            return t, False, True
        a = _argmax(cnt[n_layers], n_out)  # rates = counts / N: same argmax
        if t < n_rec:
            actions[t] = a
        if _cartpole_step(st.reshape((4, 1)), 0, a):
            return t + 1, True, False
        t += 1
    return t, False, False


@njit(parallel=True, cache=True)
def _ann_lifetimes(rule, rec, ws, rs, cw, cr, state, cap, life, term, div, actions):
    for p in prange(life.shape[0]):
        life[p], term[p], div[p] = _ann_life(rule, rec, ws, rs, cw, cr, p, state[p], cap,
                                             actions[p])  # fmt: skip


@njit(parallel=True, cache=True)
def _snn_lifetimes(rule, rec, ws, rs, cw, cr, substeps, consts, state, cap, life, term, div,
                   actions):  # fmt: skip
    for p in prange(life.shape[0]):
        life[p], term[p], div[p] = _snn_life(rule, rec, ws, rs, cw, cr, p, state[p], cap,
                                             substeps, consts, actions[p])  # fmt: skip


def _matrices(agent, params: np.ndarray):
    """``(ws, rs, cw, cr)``: per-group ``(P, post, pre)`` weights, ``(P, C, post, pre)`` coefs."""
    layout = agent.layout
    mats = layout.unflatten(params)
    n_pop = params.shape[0]
    coef = layout.coefficients

    def coefficients(g) -> np.ndarray:
        if not coef:
            return np.zeros((n_pop, 0, *g.shape), DTYPE)
        return np.ascontiguousarray(np.stack([mats[f"{g.name}.{c}"] for c in coef], axis=1))

    ff = [g for g in layout.groups if not g.recurrent]
    rc = [g for g in layout.groups if g.recurrent]
    ws = tuple(mats[g.name] for g in ff)
    cw = tuple(coefficients(g) for g in ff)
    if rc:
        rs = tuple(mats[g.name] for g in rc)
        cr = tuple(coefficients(g) for g in rc)
    else:
        rs = tuple(np.zeros((n_pop, 0, 0), DTYPE) for _ in ff)
        cr = tuple(np.zeros((n_pop, 0, 0, 0), DTYPE) for _ in ff)
    return ws, rs, cw, cr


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
    ws, rs, cw, cr = _matrices(agent, params)
    state = np.ascontiguousarray(cartpole_initial_states(seeds).T)
    life = np.zeros(n_pop, np.int64)
    term = np.zeros(n_pop, np.bool_)
    div = np.zeros(n_pop, np.bool_)
    actions = np.full((n_pop, int(record_actions)), -1, np.int64)
    if agent.snn is None:
        _ann_lifetimes(code, rec, ws, rs, cw, cr, state, cap, life, term, div, actions)
    else:
        s = agent.snn
        decay, gain, bias = s.membrane_coefficients()
        consts = np.array(
            [decay, gain, bias, s.v_th, s.v_rest, trace_decay(s.tau_plus, s.dt),
             trace_decay(s.tau_minus, s.dt), 1.0 / s.substeps, s.input_gain],
            dtype=DTYPE,
        )  # fmt: skip
        _snn_lifetimes(code, rec, ws, rs, cw, cr, int(s.substeps), consts, state, cap, life,
                       term, div, actions)  # fmt: skip
    res = CartPoleLifetimes(life, term, ~(term | div), div)
    if record_actions:
        object.__setattr__(res, "actions", actions)
    return res


SINGLE_MAX_POPULATION = {"ann": 4, "snn": 8}
"""Per family, the largest population :func:`fastest_cartpole_lifetimes` gives the latency
kernel. Crossover measured on 2 (loaded) cores with the hand-wired balancers, 20k steps
(``kernels_single`` / throughput agent-steps/s): ann-oja x4.4 at P=1, x1.0 at 4, x0.6 at 8;
ann-abcd x3.5 at 1, x1.0 at 8, x0.3 at 16; snn-stdp x17 at 1, x2.6 at 8, x1.7 at 16, x1.1
at 64 (sparse spiking favours the latency kernel; denser networks cross over earlier);
snn-abcd x8 at 1, x2.3 at 4, x1.7 at 8, x0.7 at 16.
"""


def fastest_cartpole_lifetimes(
    agent,
    params: np.ndarray,
    horizon: int | None,
    max_lifetime: int = 10_000_000,
    seeds: int | Sequence[int] = 0,
) -> CartPoleLifetimes:
    """:func:`cartpole_lifetimes_single` for small populations, the throughput kernel else."""
    from timegen.baselines.agents import AgentSpec, make_agent

    if isinstance(agent, AgentSpec):
        agent = make_agent(**agent.to_dict())
    n_pop = np.atleast_2d(np.asarray(params)).shape[0]
    if n_pop <= SINGLE_MAX_POPULATION[agent.family]:
        return cartpole_lifetimes_single(agent, params, horizon, max_lifetime, seeds)
    return cartpole_lifetimes(agent, params, horizon, max_lifetime, seeds)


__all__ = [
    "SINGLE_MAX_POPULATION",
    "cartpole_lifetimes_single",
    "fastest_cartpole_lifetimes",
]
