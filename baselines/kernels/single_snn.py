"""Latency kernel of the plastic SNNs: one individual's whole CartPole lifetime per thread,
sparse in the spikes (layout: :mod:`~timegen.baselines.kernels.single_rules`; why sparse
products give the dense numbers: :mod:`~timegen.baselines.kernels.latency`)."""

from __future__ import annotations

import numpy as np
from numba import prange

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
    _finite,
    _flush,
    _score,
    _soft_stdp_rule,
    _tuned,
    kernel,
)
from timegen.baselines.kernels.single_rules import (
    DIVERGED,
    TERMINATED,
    _act,
    _nonfinite,
    _u,
    _update,
)
from timegen.baselines.numerics import DTYPE
from timegen.envs.compiled import is_truncated as _is_truncated


@kernel()
def _spike_list(s, k, n, idx, r):
    """Write the indices of the spikes among ``s[k, :n]`` (values 0 or 1) to ``idx[r]``, in
    increasing order; returns how many (branch-free)."""
    m = 0
    for i in range(n):
        idx[r, m] = i
        m += s[k, i] != ZERO
    return m


@kernel()
def _spike_matvec(w, p, off, idx, r, n_spikes, out, ko, n_post):
    """``out[ko, i] = Σ_j W[i, j] s[j]`` for spikes ``s ∈ {0, 1}`` listed in ``idx[r]``
    (increasing): adds the rows of ``Wᵀ`` that spiked, in order."""
    off, n_post = _u(off), _u(n_post)
    for i in range(n_post):
        out[ko, i] = ZERO
    for q in range(n_spikes):
        b = off + _u(idx[r, q]) * n_post
        for i in range(n_post):
            out[ko, i] += w[p, b + i]


@kernel()
def _value_matvec(w, p, off, idx, r, n_active, vals, kv, out, ko, n_post):
    """``out[ko, i] = Σ_j W[i, j] a_j`` for the activities ``a = vals[kv]`` whose nonzero
    entries are listed in ``idx[r]`` (increasing): direct encoding's real-valued layer 0
    (a zero ``a_j`` adds ``±0``, which leaves the sum as it is)."""
    off, n_post = _u(off), _u(n_post)
    for i in range(n_post):
        out[ko, i] = ZERO
    for q in range(n_active):
        j = _u(idx[r, q])
        b, a = off + j * n_post, vals[kv, j]
        for i in range(n_post):
            out[ko, i] += w[p, b + i] * a


@kernel(inline="always")
def _stdp(w, c, p, off, idx, r_pre, n_pre_spikes, r_post, n_post_spikes, xp, kx, yd, n_pre,
          n_post, vals, weighted):  # fmt: skip
    """``W += A₊ (s_post x_preᵀ) − A₋ (y_post s_preᵀ)``, touching only the columns of
    postsynaptic spikes (first term), then the rows of presynaptic spikes (second term).
    Inlined into the lifetime loop (as is :func:`_stdp_soft`): as a call, its 17 arguments
    cost more than its work on a sparse sub-step (``snn-stdp`` ×1.27-1.39, BENCHMARKS.md).

    Spikes are listed in ``idx[r_pre]`` and ``idx[r_post]``, ``x_pre = xp[kx]``,
    ``y_post = yd``. ``weighted``: the presynaptic "spikes" are real values ``vals[kx]``
    (direct encoding's layer 0), so the second term is ``A₋ (y_post·s_pre)``. Returns
    whether an updated weight is non-finite.
    """
    off, n_pre, n_post = _u(off), _u(n_pre), _u(n_post)
    ok = True
    for q in range(n_post_spikes):
        i = _u(idx[r_post, q])
        for j in range(n_pre):
            at = off + j * n_post + i
            v = w[p, at] + c[p, 0, at] * xp[kx, j]  # s_post = 1: A₊ x_pre
            w[p, at] = v
            ok &= _finite(v)
    for q in range(n_pre_spikes):
        j = _u(idx[r_pre, q])
        b = off + j * n_post
        if weighted:
            s = vals[kx, j]
            for i in range(n_post):
                v = w[p, b + i] - c[p, 1, b + i] * (yd[i] * s)
                w[p, b + i] = v
                ok &= _finite(v)
        else:
            for i in range(n_post):
                v = w[p, b + i] - c[p, 1, b + i] * yd[i]  # s_pre = 1: A₋ y_post
                w[p, b + i] = v
                ok &= _finite(v)
    return not ok


@kernel(inline="always")
def _stdp_soft(w, c, p, off, idx, r_pre, n_pre_spikes, r_post, n_post_spikes, xp, kx, yd, n_pre,
               n_post, pre_vals, kv, post_vals, kp, inv_b):  # fmt: skip
    """Soft-bounded STDP, ``W += A₊(W) (s_post x_preᵀ) − A₋(W) (y_post s_preᵀ)``, touching
    only the synapses that a spike changes: first the rows of presynaptic spikes (both
    terms, every postsynaptic neuron), then the columns of postsynaptic spikes at the
    presynaptic neurons that did not spike (the potentiation term).

    Each touched weight is updated once, by the dense expression of
    :func:`~timegen.baselines.kernels.common._soft_stdp_rule` with ``A₊(W)``, ``A₋(W)`` from the
    weight before this update (so the order of the two passes cannot matter). Presynaptic
    activities are ``pre_vals[kv]`` (spikes, or direct encoding's real values), listed where
    nonzero in ``idx[r_pre]``; postsynaptic spikes ``post_vals[kp]``, listed in
    ``idx[r_post]``; ``x_pre = xp[kx]``, ``y_post = yd``, ``1/w_b = inv_b``. Returns whether an
    updated weight is non-finite.
    """
    off, n_pre, n_post = _u(off), _u(n_pre), _u(n_post)
    ok = True
    for q in range(n_pre_spikes):
        j = _u(idx[r_pre, q])
        b = off + j * n_post
        s, x = pre_vals[kv, j], xp[kx, j]
        for i in range(n_post):
            v = _soft_stdp_rule(w[p, b + i], c[p, 0, b + i], c[p, 1, b + i], inv_b,
                                post_vals[kp, i] * x, yd[i] * s)  # fmt: skip
            w[p, b + i] = v
            ok &= _finite(v)
    for q in range(n_post_spikes):
        i = _u(idx[r_post, q])
        for j in range(n_pre):
            if pre_vals[kv, j] != ZERO:
                continue  # a presynaptic spike: its row was updated above
            at = off + j * n_post + i
            v = _soft_stdp_rule(w[p, at], c[p, 0, at], c[p, 1, at], inv_b,
                                post_vals[kp, i] * xp[kx, j], yd[i] * pre_vals[kv, j])  # fmt: skip
            w[p, at] = v
            ok &= _finite(v)
    return not ok


@kernel()
def _snn_life(rule, rec, w, r, cw, cr, sizes, woff, roff, p, st, cap, substeps, consts, bounds,
              actions):  # fmt: skip
    """One SNN lifetime of individual ``p`` (state column ``st[:, p]``):
    ``(lifespan, terminated, diverged)``.

    ``consts`` = (decay, gain, bias, v_th, v_rest, d_plus, d_minus, 1/N, encoding code,
    the population code's constants, input gain of each observation component); under
    direct encoding layer 0 holds the injected activity ``g_k o_k`` instead of input
    neurons' spikes. ``bounds``: soft-bounded STDP's ``1/w_b`` per matrix
    (:func:`~timegen.baselines.kernels.common.stdp_bound_table`).
    """
    decay, gain, bias, v_th, v_rest = consts[0], consts[1], consts[2], consts[3], consts[4]
    d_plus, d_minus, inv_n = consts[5], consts[6], consts[7]
    n_layers = sizes.shape[0] - 1
    wide = sizes.max()
    nfw = np.zeros(n_layers, np.bool_)  # matrix k holds a non-finite weight
    nfr = np.zeros(n_layers, np.bool_)
    for k in range(n_layers):
        n_post = sizes[k + 1]
        nfw[k] = _nonfinite(w, p, woff[k], sizes[k] * n_post)
        if rec:
            nfr[k] = _nonfinite(r, p, roff[k], n_post * n_post)
    v = np.full((n_layers + 1, wide), v_rest, DTYPE)
    spk = np.zeros((n_layers + 1, wide), DTYPE)  # the previous sub-step's spikes (rnn)
    new = np.zeros((n_layers + 1, wide), DTYPE)  # this sub-step's spikes
    xp = np.zeros((n_layers + 1, wide), DTYPE)
    ym = np.zeros((n_layers + 1, wide), DTYPE)
    cnt = np.zeros((n_layers + 1, wide), DTYPE)
    dlv = np.zeros((n_layers + 1, wide), DTYPE)
    cur = np.zeros((n_layers + 1, wide), DTYPE)  # row 0: input currents; row k: I of layer k
    ac2 = np.zeros((1, wide), DTYPE)  # recurrent input sums
    yd = np.zeros(wide, DTYPE)
    u = np.zeros(wide, DTYPE)
    sc = np.zeros((1, wide), DTYPE)  # output scores
    vpre = np.zeros((n_layers + 1, wide), DTYPE)  # potentials before the reset
    # spike index lists: row k for this sub-step's spikes of layer k, the last row for the
    # previous sub-step's spikes of the layer being computed (rnn)
    idx = np.zeros((n_layers + 2, wide), np.int64)
    n_spk = np.zeros(n_layers + 1, np.int64)
    r_prev = n_layers + 1
    n_prev = 0
    rate_rule = rule in RATE_CODES
    spike_rule = rule in SPIKE_CODES
    n_out = sizes[n_layers]
    n_obs = consts.shape[0] - GAINS
    code = consts[ENCODING]
    direct = code == DIRECT
    t = 0
    while not _is_truncated(t, cap):
        for k in range(n_obs):
            o, g = np.float32(st[k, p]), consts[GAINS + k]
            if direct:
                cur[0, k] = o * g
            elif code == POPULATION:
                zc = _clip_gain(o, g, consts)
                for j in range(POP_K):
                    cur[0, k * POP_K + j] = _tuned(zc, consts, j)
            else:
                cur[0, k] = max(o, ZERO) * g
                cur[0, k + n_obs] = max(-o, ZERO) * g
        finite = True  # every input sum of this step is finite
        for k in range(n_layers + 1):
            for i in range(sizes[k]):
                cnt[k, i] = ZERO
                dlv[k, i] = ZERO
        for _ in range(substeps):
            for k in range(n_layers + 1):
                n = sizes[k]
                if k > 0:
                    n_pre = sizes[k - 1]
                    if direct and k == 1:
                        _value_matvec(w, p, woff[0], idx, 0, n_spk[0], new, 0, cur, 1, n)
                    else:
                        _spike_matvec(w, p, woff[k - 1], idx, k - 1, n_spk[k - 1], cur, k, n)
                    if nfw[k - 1]:
                        finite = False
                    if rec:
                        n_prev = _spike_list(spk, k, n, idx, r_prev)
                        _spike_matvec(r, p, roff[k - 1], idx, r_prev, n_prev, ac2, 0, n)
                        if nfr[k - 1]:
                            finite = False
                        for i in range(n):
                            cur[k, i] = cur[k, i] + ac2[0, i]
                unchecked = k == 0  # only input sums (layers >= 1) are checked
                if direct and k == 0:  # no input neurons: the activity is the current
                    for i in range(n):
                        new[0, i] = cur[0, i]
                        cnt[0, i] += cur[0, i]
                else:
                    for i in range(n):
                        a = cur[k, i]
                        finite &= unchecked | _finite(a)
                        vv = _flush(decay * v[k, i] + gain * a + bias)
                        vpre[k, i] = vv  # every layer: no branch in the loop (the score reads L)
                        spike = vv > v_th
                        s = ONE if spike else ZERO
                        new[k, i] = s
                        v[k, i] = v_rest if spike else vv
                        cnt[k, i] += s
                n_spk[k] = _spike_list(new, k, n, idx, k)
                if spike_rule:
                    if k > 0:
                        for i in range(n):
                            decayed = _flush(d_minus * ym[k, i] + ZERO)
                            yd[i] = decayed
                            # = flush(d₋ y + s): traces are >= 0, and 1 + (subnormal) = 1
                            ym[k, i] = _flush(decayed + new[k, i])
                        if rule == STDP_SOFT:
                            if _stdp_soft(w, cw, p, woff[k - 1], idx, k - 1, n_spk[k - 1], k,
                                          n_spk[k], xp, k - 1, yd, n_pre, n, new, k - 1, new, k,
                                          bounds[k - 1]):  # fmt: skip
                                nfw[k - 1] = True
                            if rec and _stdp_soft(r, cr, p, roff[k - 1], idx, r_prev, n_prev, k,
                                                  n_spk[k], xp, k, yd, n, n, spk, k, new, k,
                                                  bounds[n_layers + k - 1]):  # fmt: skip
                                nfr[k - 1] = True
                        else:
                            if _stdp(w, cw, p, woff[k - 1], idx, k - 1, n_spk[k - 1], k,
                                     n_spk[k], xp, k - 1, yd, n_pre, n, new,
                                     direct and k == 1):  # fmt: skip
                                nfw[k - 1] = True
                            if rec and _stdp(r, cr, p, roff[k - 1], idx, r_prev, n_prev, k,
                                             n_spk[k], xp, k, yd, n, n, new, False):  # fmt: skip
                                nfr[k - 1] = True
                    if k < n_layers or rec:  # x₊ is read as a presynaptic trace only
                        for i in range(n):
                            xp[k, i] = _flush(d_plus * xp[k, i] + new[k, i])
                if rec:  # the previous sub-step's spikes: recurrent input and delivered rates
                    for i in range(n):
                        dlv[k, i] += spk[k, i]
                        spk[k, i] = new[k, i]
        for i in range(n_out):  # the scores come from the counts, before they become rates
            sc[0, i] = _score(cnt[n_layers, i], vpre[n_layers, i])
        if rate_rule:
            for k in range(n_layers + 1):
                for i in range(sizes[k]):
                    cnt[k, i] = cnt[k, i] * inv_n  # rates
                    dlv[k, i] = dlv[k, i] * inv_n
            for k in range(n_layers):
                n_pre, n_post = sizes[k], sizes[k + 1]
                if _update(rule, w, cw, p, woff[k], cnt, k, cnt, k + 1, u, n_pre, n_post):
                    nfw[k] = True
                if rec and _update(rule, r, cr, p, roff[k], dlv, k + 1, cnt, k + 1, u, n_post,
                                   n_post):  # fmt: skip
                    nfr[k] = True
        outcome = _act(finite, sc, 0, n_out, st, p, t, actions)
        if outcome == DIVERGED:
            return t, False, True
        if outcome == TERMINATED:
            return t + 1, True, False
        t += 1
    return t, False, False


@kernel(parallel=True)
def _snn_lifetimes(rule, rec, w, r, cw, cr, sizes, woff, roff, substeps, consts, bounds, state,
                   cap, life, term, div, actions):  # fmt: skip
    for p in prange(life.shape[0]):
        life[p], term[p], div[p] = _snn_life(rule, rec, w, r, cw, cr, sizes, woff, roff, p,
                                             state, cap, substeps, consts, bounds,
                                             actions)  # fmt: skip
