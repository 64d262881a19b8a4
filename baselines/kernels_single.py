"""Latency kernel: one individual's whole CartPole lifetime per call (and thread).

:func:`~timegen.baselines.kernels.cartpole_lifetimes` is built for throughput over a large
population (individuals innermost, in blocks); for one long lifetime (the uncapped
evaluation of a trained agent, up to 10M steps) most of its vector lanes are idle.
:func:`cartpole_lifetimes_single` runs each individual's lifetime in one compiled loop with
that individual's matrices contiguous (each stored as ``Wᵀ``, ``(pre, post)``), and runs
individuals on their own threads (``prange``) when ``P > 1``. For spiking networks it is
also the faster kernel at any population size (it skips the work of neurons that did not
spike), so :func:`fastest_cartpole_lifetimes` always picks it for SNNs.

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
  later operation can observe. Spikes are kept as index lists, built without branches;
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
from numba import njit, prange, uint64

from timegen.baselines.kernels import (
    ABCD,
    GAINS,
    HEBBIAN,
    OJA,
    ONE,
    RULE_CODES,
    STDP,
    TINY,
    ZERO,
    CartPoleLifetimes,
    _abcd_rule,
    _cartpole_step,
    _linear_rule,
    _score,
    _tanh,
    cartpole_arguments,
    cartpole_initial_states,
    cartpole_lifetimes,
    snn_constants,
)
from timegen.baselines.numerics import DTYPE
from timegen.envs.compiled import is_truncated as _is_truncated
from timegen.horizon import is_censored, is_truncated

INF = np.float32(np.inf)

# Layout. Every matrix is stored transposed, ``Wᵀ (pre, post)``, and the matrices of one
# individual are concatenated into one row of a 2-D array: ``w[p, off_k + j * n_post + i]``
# is ``W_k[i, j]`` (``off_k`` from :func:`_matrices`); rule coefficients likewise,
# ``c[p, m, off_k + ...]``. Activities are rows of 2-D arrays, ``x[k, i]``. The compiled
# functions index these arrays directly and never take slices inside the time loop: each
# slice is a new array view, and numba's reference counting of views (two atomic
# operations each) took half of the run time.


@njit(cache=True, inline="always")
def _flush(x):
    return ZERO if abs(x) < TINY else x


@njit(cache=True, inline="always")
def _finite(v):
    """Whether ``v`` is finite (a comparison, so that reductions over it vectorise)."""
    return abs(v) < INF


@njit(cache=True, inline="always")
def _u(i):
    """``i`` as an unsigned index: numba then skips its negative-index wrap-around, which
    would turn contiguous loads into gathers."""
    return uint64(i)


@njit(cache=True)
def _matvec(w, p, off, x, kx, out, n_post, n_pre):
    """``out[i] = Σ_j W[i, j] x[kx, j]``, j increasing, vectorised over i."""
    off, n_post, n_pre = _u(off), _u(n_post), _u(n_pre)
    for i in range(n_post):
        out[i] = ZERO
    for j in range(n_pre):
        xj = x[kx, j]
        base = off + j * n_post
        for i in range(n_post):
            out[i] += w[p, base + i] * xj


@njit(cache=True)
def _transposed_matvec(w, p, off, y, ky, out, n_pre, n_post):
    """``out[j] = Σ_i W[i, j] y[ky, i]`` (that is ``Wᵀ y``), i increasing, 4 rows of ``Wᵀ`` at
    a time (four independent sums)."""
    off, n_pre, n_post = _u(off), _u(n_pre), _u(n_post)
    four = _u(4)
    j = _u(0)
    while j + four <= n_pre:
        a0 = a1 = a2 = a3 = ZERO
        b0 = off + j * n_post
        b1 = b0 + n_post
        b2 = b1 + n_post
        b3 = b2 + n_post
        for i in range(n_post):
            yi = y[ky, i]
            a0 += w[p, b0 + i] * yi
            a1 += w[p, b1 + i] * yi
            a2 += w[p, b2 + i] * yi
            a3 += w[p, b3 + i] * yi
        out[j] = a0
        out[j + _u(1)] = a1
        out[j + _u(2)] = a2
        out[j + _u(3)] = a3
        j += four
    while j < n_pre:
        a = ZERO
        b0 = off + j * n_post
        for i in range(n_post):
            a += w[p, b0 + i] * y[ky, i]
        out[j] = a
        j += _u(1)


@njit(cache=True)
def _nonfinite(w, p, off, n):
    """Whether any of ``w[p, off : off + n]`` is not finite."""
    off, n = _u(off), _u(n)
    ok = True
    for q in range(off, off + n):
        ok &= _finite(w[p, q])
    return not ok


@njit(cache=True)
def _update(rule, w, c, p, off, pre, kpre, post, kpost, u, n_pre, n_post):
    """Dense activity/rate rule on one matrix (``pre[kpre]`` → ``post[kpost]``); returns
    whether a weight is non-finite."""
    off, n_pre, n_post = _u(off), _u(n_pre), _u(n_post)
    ok = True
    if rule in (HEBBIAN, OJA):  # ΔW = α (y vᵀ − W): v = x^(l-1), or x^(l-1) − Wᵀ y for Oja
        if rule == OJA:
            _transposed_matvec(w, p, off, post, kpost, u, n_pre, n_post)
            for j in range(n_pre):
                u[j] = pre[kpre, j] - u[j]
        else:
            for j in range(n_pre):
                u[j] = pre[kpre, j]
        for j in range(n_pre):
            vj = u[j]
            b = off + j * n_post
            for i in range(n_post):
                wij = w[p, b + i]
                v = _linear_rule(wij, c[p, 0, b + i], post[kpost, i], vj)
                w[p, b + i] = v
                ok &= _finite(v)
    elif rule == ABCD:
        for j in range(n_pre):
            x = pre[kpre, j]
            b = off + j * n_post
            for i in range(n_post):
                y = post[kpost, i]
                q = b + i
                v = _abcd_rule(
                    w[p, q], c[p, 0, q], c[p, 1, q], c[p, 2, q], c[p, 3, q], c[p, 4, q], y, x
                )
                w[p, q] = v
                ok &= _finite(v)
    return not ok


@njit(cache=True)
def _spike_list(s, k, n, idx, r):
    """Write the indices of the spikes among ``s[k, :n]`` (values 0 or 1) to ``idx[r]``, in
    increasing order; returns how many (branch-free)."""
    m = 0
    for i in range(n):
        idx[r, m] = i
        m += s[k, i] != ZERO
    return m


@njit(cache=True)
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


@njit(cache=True)
def _stdp(w, c, p, off, idx, r_pre, n_pre_spikes, r_post, n_post_spikes, xp, kx, yd, n_pre,
          n_post):  # fmt: skip
    """``W += A₊ (s_post x_preᵀ) − A₋ (y_post s_preᵀ)``, touching only the columns of
    postsynaptic spikes (first term), then the rows of presynaptic spikes (second term).

    Spikes are listed in ``idx[r_pre]`` and ``idx[r_post]``, ``x_pre = xp[kx]``,
    ``y_post = yd``. Returns whether an updated weight is non-finite.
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
        b = off + _u(idx[r_pre, q]) * n_post
        for i in range(n_post):
            v = w[p, b + i] - c[p, 1, b + i] * yd[i]  # s_pre = 1: A₋ y_post
            w[p, b + i] = v
            ok &= _finite(v)
    return not ok


@njit(cache=True)
def _argmax(x, k, n):
    """Index of the largest ``x[k, :n]`` (first on ties, as ``np.argmax``)."""
    best, arg = x[k, 0], 0
    for i in range(1, n):
        if x[k, i] > best:
            best, arg = x[k, i], i
    return arg


RUNNING, DIVERGED, TERMINATED = 0, 1, 2


@njit(cache=True)
def _act(finite, out, k, n_out, st, p, t, actions):
    """End env step ``t`` of individual ``p``: DIVERGED if an input sum was not finite, else
    act on ``argmax out[k, :n_out]`` (recorded in ``actions[p, t]`` while there is room) and
    step CartPole column ``st[:, p]``: TERMINATED or RUNNING."""
    if not finite:
        return DIVERGED
    a = _argmax(out, k, n_out)
    if t < actions.shape[1]:
        actions[p, t] = a
    return TERMINATED if _cartpole_step(st, p, a) else RUNNING


@njit(cache=True)
def _ann_life(rule, rec, w, r, cw, cr, sizes, woff, roff, p, st, cap, actions):
    """One ANN lifetime of individual ``p`` (state column ``st[:, p]``):
    ``(lifespan, terminated, diverged)``."""
    n_layers = sizes.shape[0] - 1
    wide = sizes.max()
    xs = np.zeros((n_layers + 1, wide), DTYPE)
    prev = np.zeros((n_layers + 1, wide), DTYPE)
    ac = np.zeros(wide, DTYPE)
    ac2 = np.zeros(wide, DTYPE)
    u = np.zeros(wide, DTYPE)
    n_out = sizes[n_layers]
    t = 0
    while not _is_truncated(t, cap):
        for k in range(4):
            xs[0, k] = np.float32(st[k, p])
        finite = True  # every input sum of this step is finite
        for k in range(n_layers):
            n_pre, n_post = sizes[k], sizes[k + 1]
            _matvec(w, p, woff[k], xs, k, ac, n_post, n_pre)
            if rec:
                _matvec(r, p, roff[k], prev, k + 1, ac2, n_post, n_post)
            for i in range(n_post):
                a = ac[i] + ac2[i] if rec else ac[i]
                finite &= _finite(a)
                xs[k + 1, i] = _tanh(a)
        for k in range(n_layers):
            n_pre, n_post = sizes[k], sizes[k + 1]
            _update(rule, w, cw, p, woff[k], xs, k, xs, k + 1, u, n_pre, n_post)
            if rec:
                _update(rule, r, cr, p, roff[k], prev, k + 1, xs, k + 1, u, n_post, n_post)
        if rec:
            for k in range(1, n_layers + 1):
                for i in range(sizes[k]):
                    prev[k, i] = xs[k, i]
        outcome = _act(finite, xs, n_layers, n_out, st, p, t, actions)
        if outcome == DIVERGED:
            return t, False, True
        if outcome == TERMINATED:
            return t + 1, True, False
        t += 1
    return t, False, False


@njit(cache=True)
def _snn_life(rule, rec, w, r, cw, cr, sizes, woff, roff, p, st, cap, substeps, consts,
              actions):  # fmt: skip
    """One SNN lifetime of individual ``p`` (state column ``st[:, p]``):
    ``(lifespan, terminated, diverged)``.

    ``consts`` = (decay, gain, bias, v_th, v_rest, d_plus, d_minus, 1/N, input gain of each
    observation component).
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
    # spike index lists: row k for this sub-step's spikes of layer k, the last row for the
    # previous sub-step's spikes of the layer being computed (rnn)
    idx = np.zeros((n_layers + 2, wide), np.int64)
    n_spk = np.zeros(n_layers + 1, np.int64)
    r_prev = n_layers + 1
    n_prev = 0
    rate_rule = rule in (OJA, ABCD)
    n_out = sizes[n_layers]
    n_obs = sizes[0] // 2
    t = 0
    while not _is_truncated(t, cap):
        for k in range(n_obs):
            o, g = np.float32(st[k, p]), consts[GAINS + k]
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
                for i in range(n):
                    a = cur[k, i]
                    finite &= unchecked | _finite(a)
                    vv = _flush(decay * v[k, i] + gain * a + bias)
                    if k == n_layers:
                        sc[0, i] = vv  # the output potential before the reset (score)
                    spike = vv > v_th
                    s = ONE if spike else ZERO
                    new[k, i] = s
                    v[k, i] = v_rest if spike else vv
                    cnt[k, i] += s
                n_spk[k] = _spike_list(new, k, n, idx, k)
                if rule == STDP:
                    if k > 0:
                        for i in range(n):
                            decayed = _flush(d_minus * ym[k, i] + ZERO)
                            yd[i] = decayed
                            # = flush(d₋ y + s): traces are >= 0, and 1 + (subnormal) = 1
                            ym[k, i] = _flush(decayed + new[k, i])
                        if _stdp(w, cw, p, woff[k - 1], idx, k - 1, n_spk[k - 1], k, n_spk[k],
                                 xp, k - 1, yd, n_pre, n):  # fmt: skip
                            nfw[k - 1] = True
                        if rec and _stdp(r, cr, p, roff[k - 1], idx, r_prev, n_prev, k,
                                         n_spk[k], xp, k, yd, n, n):  # fmt: skip
                            nfr[k - 1] = True
                    if k < n_layers or rec:  # x₊ is read as a presynaptic trace only
                        for i in range(n):
                            xp[k, i] = _flush(d_plus * xp[k, i] + new[k, i])
                if rec:  # the previous sub-step's spikes: recurrent input and delivered rates
                    for i in range(n):
                        dlv[k, i] += spk[k, i]
                        spk[k, i] = new[k, i]
        for i in range(n_out):  # the scores come from the counts, before they become rates
            sc[0, i] = _score(cnt[n_layers, i], sc[0, i])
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


@njit(parallel=True, cache=True)
def _ann_lifetimes(rule, rec, w, r, cw, cr, sizes, woff, roff, state, cap, life, term, div,
                   actions):  # fmt: skip
    for p in prange(life.shape[0]):
        life[p], term[p], div[p] = _ann_life(rule, rec, w, r, cw, cr, sizes, woff, roff, p,
                                             state, cap, actions)  # fmt: skip


@njit(parallel=True, cache=True)
def _snn_lifetimes(rule, rec, w, r, cw, cr, sizes, woff, roff, substeps, consts, state, cap,
                   life, term, div, actions):  # fmt: skip
    for p in prange(life.shape[0]):
        life[p], term[p], div[p] = _snn_life(rule, rec, w, r, cw, cr, sizes, woff, roff, p,
                                             state, cap, substeps, consts, actions)  # fmt: skip


def _matrices(agent, params: np.ndarray) -> tuple:
    """The kernel layout of ``params (P, M)``: ``(w, r, cw, cr, sizes, woff, roff)``.

    ``w (P, Σ pre·post)``: every individual's feedforward ``Wᵀ`` flattened and concatenated,
    matrix k at ``woff[k]``; ``cw (P, C, ·)``: its C rule coefficients alike; ``r``, ``cr``,
    ``roff``: the recurrent matrices (empty for ff); ``sizes``: neurons per layer.
    """
    layout = agent.layout
    mats = layout.unflatten(params)
    n_pop = params.shape[0]
    coef = layout.coefficients

    def flat(groups, name=lambda g: g.name) -> np.ndarray:
        """``(P, Σ)`` of the named matrices, each transposed then flattened."""
        parts = [np.swapaxes(mats[name(g)], -1, -2).reshape(n_pop, -1) for g in groups]
        return np.ascontiguousarray(np.concatenate(parts, axis=1), dtype=DTYPE)

    def stacked(groups) -> np.ndarray:
        """``(P, C, Σ)`` of the groups' rule coefficients."""
        width = sum(g.shape[0] * g.shape[1] for g in groups)
        if not coef or not groups:
            return np.zeros((n_pop, len(coef), width), DTYPE)
        per = [flat(groups, lambda g, c=c: f"{g.name}.{c}") for c in coef]
        return np.ascontiguousarray(np.stack(per, axis=1))

    def offsets(groups) -> np.ndarray:
        ends = np.cumsum([0] + [g.shape[0] * g.shape[1] for g in groups])
        return ends[:-1].astype(np.int64) if groups else np.zeros(len(ff), np.int64)

    ff = [g for g in layout.groups if not g.recurrent]
    rc = [g for g in layout.groups if g.recurrent]
    w, cw = flat(ff), stacked(ff)
    r = flat(rc) if rc else np.zeros((n_pop, 0), DTYPE)
    cr = stacked(rc)
    sizes = np.array([ff[0].shape[1]] + [g.shape[0] for g in ff], np.int64)
    return w, r, cw, cr, sizes, offsets(ff), offsets(rc)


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
        consts = snn_constants(s, int(sizes[0]) // 2)
        _snn_lifetimes(code, rec, w, r, cw, cr, sizes, woff, roff, int(s.substeps), consts,
                       state, cap, life, term, div, actions)  # fmt: skip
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


__all__ = [
    "SINGLE_MAX_POPULATION",
    "cartpole_lifetimes_single",
    "fastest_cartpole_lifetimes",
]
