"""Throughput kernels of the plastic SNNs: one env step (all sub-steps) of a block, every
block in parallel, and whole CartPole lifetimes (layout:
:mod:`~timegen.baselines.kernels.block_rules`)."""

from __future__ import annotations

import numpy as np
from numba import prange

from timegen.baselines.kernels.block_rules import _cartpole_env_step, _matvec, _update
from timegen.baselines.kernels.common import (
    DIRECT,
    ENCODING,
    GAINS,
    ONE,
    POP_K,
    POPULATION,
    RATE_CODES,
    SPIKE_CODES,
    STDP_SOFT,
    ZERO,
    _clip_gain,
    _flush,
    _score,
    _soft_stdp_rule,
    _tuned,
    kernel,
)
from timegen.envs.compiled import is_truncated as _is_truncated


@kernel()
def _stdp(w, c, pre_s, post_s, pre_x, post_y):
    """``W += A₊ (s_post x_preᵀ) − A₋ (y_post s_preᵀ)`` (as ``rules.stdp``)."""
    nb = w.shape[2]
    for i in range(w.shape[0]):
        for j in range(w.shape[1]):
            for p in range(nb):
                w[i, j, p] = (
                    w[i, j, p]
                    + c[0, i, j, p] * (post_s[i, p] * pre_x[j, p])
                    - c[1, i, j, p] * (post_y[i, p] * pre_s[j, p])
                )


@kernel()
def _stdp_soft(w, c, pre_s, post_s, pre_x, post_y, inv_b):
    """Soft-bounded STDP, ``W += A₊(W) (s_post x_preᵀ) − A₋(W) (y_post s_preᵀ)`` with
    ``1/w_b = inv_b`` (as ``rules.stdp_soft``)."""
    nb = w.shape[2]
    for i in range(w.shape[0]):
        for j in range(w.shape[1]):
            for p in range(nb):
                w[i, j, p] = _soft_stdp_rule(w[i, j, p], c[0, i, j, p], c[1, i, j, p], inv_b,
                                             post_s[i, p] * pre_x[j, p],
                                             post_y[i, p] * pre_s[j, p])  # fmt: skip


@kernel(inline="always")
def _spike_rule(rule, w, c, pre_s, post_s, pre_x, post_y, inv_b):
    """The spike rule ``rule`` (``stdp`` or ``stdp-soft``) on one matrix of the block."""
    if rule == STDP_SOFT:
        _stdp_soft(w, c, pre_s, post_s, pre_x, post_y, inv_b)
    else:
        _stdp(w, c, pre_s, post_s, pre_x, post_y)


@kernel()
def _fire(v, cur, new, consts, free, keep):
    """Membrane step ``V = decay V + gain I + bias`` (flushed), spike where ``V > V_th``, reset.

    With ``keep``, the potentials before the reset are left in ``free`` (for the score).
    """
    decay, gain, bias, v_th, v_rest = consts[0], consts[1], consts[2], consts[3], consts[4]
    nb = v.shape[1]
    for i in range(v.shape[0]):
        for p in range(nb):
            vv = _flush(decay * v[i, p] + gain * cur[i, p] + bias)
            if keep:
                free[i, p] = vv
            spike = vv > v_th
            new[i, p] = ONE if spike else ZERO
            v[i, p] = v_rest if spike else vv


@kernel(inline="always")
def _tally(c, d, s_old, s_new, count, deliver):
    """After a layer's sub-step: ``count`` adds its spikes to ``c``; ``deliver`` adds the
    spikes its recurrent matrix delivered (the previous sub-step's) to ``d`` and keeps the
    new ones as the previous in ``s_old``. Only what a later read needs is kept."""
    nb = c.shape[1]
    for i in range(c.shape[0]):
        for p in range(nb):
            if count:
                c[i, p] += s_new[i, p]
            if deliver:
                d[i, p] += s_old[i, p]
                s_old[i, p] = s_new[i, p]


@kernel()
def _copy(src, dst):
    """``dst = src`` (layer 0's activity under direct encoding: the injected current)."""
    nb = src.shape[1]
    for i in range(src.shape[0]):
        for p in range(nb):
            dst[i, p] = src[i, p]


@kernel()
def _trace(x, s, d):
    """``x = flush(d x + s)`` (as ``rules.stdp_trace``)."""
    nb = x.shape[1]
    for i in range(x.shape[0]):
        for p in range(nb):
            x[i, p] = _flush(d * x[i, p] + s[i, p])


@kernel()
def _snn_step(
    rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2, ydec, u,
    chk, sc, substeps, consts, bounds, b,
):  # fmt: skip
    """One env step (``substeps`` sub-steps) of the SNN for block ``b``.

    ``cur0[b]`` holds the input currents; leaves spike counts in ``cnt``, the output scores
    in ``sc[b]`` (and, for the rate rules, rates in ``rt`` and delivered recurrent rates in
    ``dlv``). ``consts`` = (decay, gain, bias, v_th, v_rest, d_plus, d_minus, 1/N, encoding
    code, the population code's constants, input gain of each observation component); under
    direct encoding, layer 0's activity is ``cur0[b]`` itself (no input neurons).
    ``bounds``: soft-bounded STDP's ``1/w_b`` per matrix (:func:`stdp_bound_table`).
    """
    n_layers = len(ws)
    direct = consts[ENCODING] == DIRECT
    d_plus, d_minus, inv_n = consts[5], consts[6], consts[7]
    ac, ac2, yd, ub, ck = acc[b], acc2[b], ydec[b], u[b], chk[b]
    nb = ck.shape[0]
    for p in range(nb):
        ck[p] = ZERO
    for k in range(n_layers + 1):
        c, d = cnt[k][b], dlv[k][b]
        for i in range(c.shape[0]):
            for p in range(nb):
                c[i, p] = ZERO
                d[i, p] = ZERO
    rates = rule in RATE_CODES
    for _ in range(substeps):
        if direct:
            _copy(cur0[b], new[0][b])
        else:
            _fire(v[0][b], cur0[b], new[0][b], consts, sc[b], False)
        if rule in SPIKE_CODES:
            _trace(xp[0][b], new[0][b], d_plus)
        if rates:
            _tally(cnt[0][b], dlv[0][b], spk[0][b], new[0][b], True, False)
        for k in range(1, n_layers + 1):
            _matvec(ws[k - 1][b], new[k - 1][b], ac)
            if rec:
                _matvec(rs[k - 1][b], spk[k][b], ac2)
            n = v[k].shape[1]
            for i in range(n):
                for p in range(nb):
                    a = ac[i, p] + ac2[i, p] if rec else ac[i, p]
                    ck[p] += a - a
                    ac[i, p] = a
            _fire(v[k][b], ac, new[k][b], consts, sc[b], k == n_layers)
            if rule in SPIKE_CODES:
                y = ym[k][b]
                for i in range(n):
                    for p in range(nb):
                        yd[i, p] = _flush(d_minus * y[i, p] + ZERO)
                s_pre, s_post = new[k - 1][b], new[k][b]
                _spike_rule(rule, ws[k - 1][b], cw[k - 1][b], s_pre, s_post, xp[k - 1][b], yd,
                            bounds[k - 1])  # fmt: skip
                if rec:
                    _spike_rule(rule, rs[k - 1][b], cr[k - 1][b], spk[k][b], s_post, xp[k][b],
                                yd, bounds[n_layers + k - 1])  # fmt: skip
                _trace(xp[k][b], s_post, d_plus)
                _trace(y, s_post, d_minus)
            _tally(cnt[k][b], dlv[k][b], spk[k][b], new[k][b], rates or k == n_layers, rec)
    if rates:
        for k in range(n_layers + 1):
            c, d, r = cnt[k][b], dlv[k][b], rt[k][b]
            for i in range(c.shape[0]):
                for p in range(nb):
                    r[i, p] = c[i, p] * inv_n
                    d[i, p] = d[i, p] * inv_n
        for k in range(n_layers):
            _update(rule, ws[k][b], cw[k][b], rt[k][b], rt[k + 1][b], ub)
            if rec:
                _update(rule, rs[k][b], cr[k][b], dlv[k + 1][b], rt[k + 1][b], ub)
    c, so = cnt[n_layers][b], sc[b]  # sc held the output potentials before the last reset
    for i in range(c.shape[0]):
        for p in range(nb):
            so[i, p] = _score(c[i, p], so[i, p])


@kernel(parallel=True)
def _snn_step_all(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2,
                  ydec, u, chk, sc, substeps, consts, bounds):  # fmt: skip
    """One env step of the SNN for every block (in parallel)."""
    for b in prange(chk.shape[0]):
        _snn_step(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2,
                  ydec, u, chk, sc, substeps, consts, bounds, b)  # fmt: skip


@kernel(parallel=True)
def _snn_cartpole(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2,
                  ydec, u, chk, sc, substeps, consts, bounds, state, cap, life, term,
                  div):  # fmt: skip
    """Whole CartPole lifetimes of an SNN population (see :func:`cartpole_lifetimes`)."""
    for b in prange(chk.shape[0]):
        st, lf, cur, out = state[b], life[b], cur0[b], sc[b]
        nb = lf.shape[0]
        alive = 0
        for p in range(nb):
            alive += lf[p] < 0
        t = 0
        code = consts[ENCODING]
        while not _is_truncated(t, cap) and alive > 0:
            for k in range(4):
                for p in range(nb):
                    o, g = np.float32(st[k, p]), consts[GAINS + k]
                    if code == DIRECT:
                        cur[k, p] = o * g
                    elif code == POPULATION:
                        zc = _clip_gain(o, g, consts)
                        for j in range(POP_K):
                            cur[k * POP_K + j, p] = _tuned(zc, consts, j)
                    else:
                        cur[k, p] = max(o, ZERO) * g
                        cur[k + 4, p] = max(-o, ZERO) * g
            _snn_step(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc,
                      acc2, ydec, u, chk, sc, substeps, consts, bounds, b)  # fmt: skip
            alive -= _cartpole_env_step(st, out, chk[b], lf, term[b], div[b], t)
            t += 1
        for p in range(nb):
            if lf[p] < 0:
                lf[p] = t
