"""Building blocks of the latency kernels: one individual's matrices, contiguous.

Every matrix is stored transposed, ``Wᵀ (pre, post)``, and the matrices of one individual
are concatenated into one row of a 2-D array: ``w[p, off_k + j * n_post + i]`` is
``W_k[i, j]`` (``off_k`` from :func:`_matrices`); rule coefficients likewise,
``c[p, m, off_k + ...]``. Activities are rows of 2-D arrays, ``x[k, i]``. The compiled
functions index these arrays directly and never take slices inside the time loop: each
slice is a new array view, and numba's reference counting of views (two atomic operations
each) took half of the run time.
"""

from __future__ import annotations

import numpy as np
from numba import uint64

from timegen.baselines.kernels.common import (
    ABCD,
    HEBBIAN,
    OJA,
    OJA_PRINTED,
    ZERO,
    _abcd_rule,
    _finite,
    _linear_rule,
    kernel,
)
from timegen.baselines.numerics import DTYPE
from timegen.envs.cartpole import cartpole_step as _cartpole_step


@kernel(inline="always")
def _u(i):
    """``i`` as an unsigned index: numba then skips its negative-index wrap-around, which
    would turn contiguous loads into gathers."""
    return uint64(i)


ROWS = 4
"""Rows of ``Wᵀ`` (presynaptic neurons) each pass over the outputs takes: a pass reads and
writes ``out`` once for four rows instead of once per row, and enters its vectorised loop a
quarter as often, which dominated the run time (a 32×32 ``W x`` ×8 faster in isolation;
the ``ann-static`` ff latency kernel ×1.47, BENCHMARKS.md). The outputs are still summed
over j in increasing order, one rounding per term, so the numbers are the same."""


@kernel(inline="always")
def _rows(off, j, n_post):
    """Starts of rows ``j .. j+3`` of ``Wᵀ`` at ``off`` (rows ``n_post`` long)."""
    b0 = off + j * n_post
    return b0, b0 + n_post, b0 + _u(2) * n_post, b0 + _u(3) * n_post


@kernel()
def _matvec(w, p, off, x, kx, out, n_post, n_pre):
    """``out[i] = Σ_j W[i, j] x[kx, j]``, j increasing, vectorised over i, :data:`ROWS`
    rows of ``Wᵀ`` per pass."""
    off, n_post, n_pre = _u(off), _u(n_post), _u(n_pre)
    for i in range(n_post):
        out[i] = ZERO
    j = _u(0)
    while j + _u(ROWS) <= n_pre:
        b0, b1, b2, b3 = _rows(off, j, n_post)
        x0, x1 = x[kx, j], x[kx, j + _u(1)]
        x2, x3 = x[kx, j + _u(2)], x[kx, j + _u(3)]
        for i in range(n_post):
            out[i] = (((out[i] + w[p, b0 + i] * x0) + w[p, b1 + i] * x1)
                      + w[p, b2 + i] * x2) + w[p, b3 + i] * x3  # fmt: skip
        j += _u(ROWS)
    while j < n_pre:
        xj = x[kx, j]
        base = off + j * n_post
        for i in range(n_post):
            out[i] += w[p, base + i] * xj
        j += _u(1)


@kernel()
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


@kernel()
def _nonfinite(w, p, off, n):
    """Whether any of ``w[p, off : off + n]`` is not finite."""
    off, n = _u(off), _u(n)
    ok = True
    for q in range(off, off + n):
        ok &= _finite(w[p, q])
    return not ok


@kernel()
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
    elif rule == OJA_PRINTED:  # ΔW = η (e x^(l-1)ᵀ − W), e = x^(l) − W x^(l-1)
        _matvec(w, p, off, pre, kpre, u, n_post, n_pre)
        for i in range(n_post):
            u[i] = post[kpost, i] - u[i]
        for j in range(n_pre):
            xj = pre[kpre, j]
            b = off + j * n_post
            for i in range(n_post):
                v = _linear_rule(w[p, b + i], c[p, 0, b + i], u[i], xj)
                w[p, b + i] = v
                ok &= _finite(v)
    return not ok


@kernel()
def _hold_update(rule, w, p, off, pre, kpre, post, kpost, u, hp, hq, kh, n_pre, n_post):
    """Keep what the deferred update of one matrix needs, in row ``kh`` of ``hp``/``hq``:
    the rule's presynaptic input (``pre[kpre]``, or Oja's ``x − Wᵀy`` with the weights
    before the update) and the postsynaptic activity ``post[kpost]``."""
    if rule == OJA:
        _transposed_matvec(w, p, off, post, kpost, u, n_pre, n_post)
        for j in range(n_pre):
            hp[kh, j] = pre[kpre, j] - u[j]
    else:
        for j in range(n_pre):
            hp[kh, j] = pre[kpre, j]
    for i in range(n_post):
        hq[kh, i] = post[kpost, i]


@kernel()
def _update_matvec(rule, w, c, p, off, hp, hq, kh, x, kx, out, n_pre, n_post):
    """The deferred update of one matrix from the inputs held in row ``kh``
    (:func:`_hold_update`), then ``out = W x`` with the updated weights, in one pass over
    the weights: per weight the same operations as :func:`_update` then :func:`_matvec`
    (sums over j in increasing order), so the same numbers."""
    off, n_pre, n_post = _u(off), _u(n_pre), _u(n_post)
    for i in range(n_post):
        out[i] = ZERO
    for j in range(n_pre):
        xj, vj = x[kx, j], hp[kh, j]
        b = off + j * n_post
        if rule == ABCD:
            for i in range(n_post):
                q = b + i
                v = _abcd_rule(
                    w[p, q], c[p, 0, q], c[p, 1, q], c[p, 2, q], c[p, 3, q], c[p, 4, q],
                    hq[kh, i], vj,
                )  # fmt: skip
                w[p, q] = v
                out[i] += v * xj
        else:
            for i in range(n_post):
                v = _linear_rule(w[p, b + i], c[p, 0, b + i], hq[kh, i], vj)
                w[p, b + i] = v
                out[i] += v * xj


@kernel()
def _argmax(x, k, n):
    """Index of the largest ``x[k, :n]`` (first on ties, as ``np.argmax``)."""
    best, arg = x[k, 0], 0
    for i in range(1, n):
        if x[k, i] > best:
            best, arg = x[k, i], i
    return arg


RUNNING, DIVERGED, TERMINATED = 0, 1, 2


@kernel()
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
