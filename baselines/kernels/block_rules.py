"""Building blocks of the throughput kernels, on one block of individuals.

Layout: the population is cut into blocks of ``block`` individuals, and within a block the
individual is the last, contiguous axis (weights ``(post, pre, block)``, activities
``(n, block)``), so the innermost loops run over individuals, start at 0 and vectorise.
Every function here works on one block.
"""

from __future__ import annotations

from timegen.baselines.kernels.common import (
    ABCD,
    HEBBIAN,
    OJA,
    OJA_PRINTED,
    ZERO,
    _abcd_rule,
    _linear_rule,
    kernel,
)
from timegen.envs.cartpole import cartpole_step as _cartpole_step

COLUMNS = 4
"""Columns j of ``W`` each pass over a row's block takes: the row's outputs are read and
written once per four terms instead of once per term (the block ``W x`` of a 32-32-2
network ×1.2 in isolation, BENCHMARKS.md). Still summed over j in increasing order, one
rounding per term, so the numbers are the same."""


@kernel()
def _matvec(w, x, out):
    """``out[i] = Σ_j w[i, j] x[j]`` summed over j in increasing order (as ``numerics.matvec``),
    :data:`COLUMNS` terms per pass."""
    ni, nj, nb = w.shape[0], w.shape[1], w.shape[2]
    for i in range(ni):
        for p in range(nb):
            out[i, p] = ZERO
        j = 0
        while j + COLUMNS <= nj:
            for p in range(nb):
                out[i, p] = (
                    ((out[i, p] + w[i, j, p] * x[j, p]) + w[i, j + 1, p] * x[j + 1, p])
                    + w[i, j + 2, p] * x[j + 2, p]
                ) + w[i, j + 3, p] * x[j + 3, p]
            j += COLUMNS
        while j < nj:
            for p in range(nb):
                out[i, p] += w[i, j, p] * x[j, p]
            j += 1


@kernel(inline="always")
def _two_rows_transposed(w0, w1, y0, y1, u):
    """``u += W_i y_i + W_(i+1) y_(i+1)`` (rows ``(pre, block)``), added in row order."""
    nj, nb = w0.shape[0], w0.shape[1]
    for j in range(nj):
        for p in range(nb):
            u[j, p] = (u[j, p] + w0[j, p] * y0[p]) + w1[j, p] * y1[p]


@kernel()
def _oja_input(w, pre, post, u):
    """Oja's presynaptic input ``u = x^(l-1) − Wᵀ x^(l)`` (``pre`` = x^(l-1), ``post`` =
    x^(l)); ``Wᵀy`` summed over i in increasing order, rows in pairs."""
    ni, nj, nb = w.shape[0], w.shape[1], w.shape[2]
    for j in range(nj):
        for p in range(nb):
            u[j, p] = ZERO
    for i in range(0, ni - 1, 2):
        _two_rows_transposed(w[i], w[i + 1], post[i], post[i + 1], u)
    for i in range(ni - ni % 2, ni):
        for j in range(nj):
            for p in range(nb):
                u[j, p] += w[i, j, p] * post[i, p]
    for j in range(nj):
        for p in range(nb):
            u[j, p] = pre[j, p] - u[j, p]


@kernel()
def _printed_oja_residual(w, pre, post, e):
    """The printed SNN-Oja's residual ``e = x^(l) − W x^(l-1)`` (``pre`` = x^(l-1), ``post``
    = x^(l)), ``W x`` summed over j in increasing order (as ``rules.rate_oja_printed``)."""
    _matvec(w, pre, e)
    for i in range(w.shape[0]):
        for p in range(w.shape[2]):
            e[i, p] = post[i, p] - e[i, p]


@kernel()
def _update(rule, w, c, pre, post, u):
    """One step of an activity/rate rule (hebbian, oja, abcd, oja-printed) on weights ``w``
    (as ``rules``)."""
    ni, nj, nb = w.shape[0], w.shape[1], w.shape[2]
    if rule not in (HEBBIAN, OJA, ABCD, OJA_PRINTED):
        return
    if rule == OJA_PRINTED:
        _printed_oja_residual(w, pre, post, u)
        for i in range(ni):
            for j in range(nj):
                for p in range(nb):
                    w[i, j, p] = _linear_rule(w[i, j, p], c[0, i, j, p], u[i, p], pre[j, p])
        return
    if rule == ABCD:
        for i in range(ni):
            for j in range(nj):
                for p in range(nb):
                    y, x = post[i, p], pre[j, p]
                    w[i, j, p] = _abcd_rule(
                        w[i, j, p],
                        c[0, i, j, p],
                        c[1, i, j, p],
                        c[2, i, j, p],
                        c[3, i, j, p],
                        c[4, i, j, p],
                        y,
                        x,
                    )
        return
    v = pre
    if rule == OJA:
        _oja_input(w, pre, post, u)
        v = u
    for i in range(ni):
        for j in range(nj):
            for p in range(nb):
                wij = w[i, j, p]
                w[i, j, p] = _linear_rule(wij, c[0, i, j, p], post[i, p], v[j, p])


@kernel(inline="always")
def _two_rows_linear(w0, w1, a0, a1, y0, y1, v, x, o0, o1):
    """Rows ``i`` and ``i+1`` of :func:`_update_matvec` for the linear rules, in one loop.

    ``w0``, ``w1``: the two rows of W ``(pre, block)``; ``a0``, ``a1``: their α; ``y0``,
    ``y1``: their postsynaptic activities; ``v``: the rule's presynaptic input; ``o0``,
    ``o1``: their input sums ``W x``. Two rows per pass share the loads of ``v`` and ``x`` and
    halve the loop entries, which cost most in narrow blocks (about 10 % faster); per weight
    the arithmetic is unchanged.
    """
    nj, nb = w0.shape[0], w0.shape[1]
    for p in range(nb):
        o0[p] = ZERO
        o1[p] = ZERO
    for j in range(nj):
        for p in range(nb):
            vj, xj = v[j, p], x[j, p]
            u0 = _linear_rule(w0[j, p], a0[j, p], y0[p], vj)
            u1 = _linear_rule(w1[j, p], a1[j, p], y1[p], vj)
            w0[j, p] = u0
            w1[j, p] = u1
            o0[p] += u0 * xj
            o1[p] += u1 * xj


@kernel()
def _update_matvec(rule, w, c, pre, post, x, out):
    """The activity rule's update of ``w`` (inputs ``pre``, ``post``; for Oja ``pre`` holds
    ``x^(l-1) − Wᵀ x^(l)``), then ``out = w x`` with the updated weights, in one pass.

    Per weight the same operations as :func:`_update` followed by :func:`_matvec` (sums over
    j in increasing order), so the same numbers. The linear rules take rows in pairs
    (:func:`_two_rows_linear`).
    """
    ni, nj, nb = w.shape[0], w.shape[1], w.shape[2]
    first = 0
    if rule != ABCD:
        for i in range(0, ni - 1, 2):
            _two_rows_linear(w[i], w[i + 1], c[0, i], c[0, i + 1], post[i], post[i + 1], pre,
                             x, out[i], out[i + 1])  # fmt: skip
        first = ni - ni % 2
    for i in range(first, ni):
        for p in range(nb):
            out[i, p] = ZERO
        for j in range(nj):
            for p in range(nb):
                wij = w[i, j, p]
                if rule != ABCD:  # the odd last row of a linear rule
                    wij = _linear_rule(wij, c[0, i, j, p], post[i, p], pre[j, p])
                else:
                    y, xj = post[i, p], pre[j, p]
                    wij = _abcd_rule(wij, c[0, i, j, p], c[1, i, j, p], c[2, i, j, p],
                                     c[3, i, j, p], c[4, i, j, p], y, xj)  # fmt: skip
                w[i, j, p] = wij
                out[i, p] += wij * x[j, p]


@kernel()
def _hold_update(rule, w, pre, post, hp, hq):
    """Keep what the deferred update of ``w`` needs: ``hp`` = ``pre`` (for Oja
    ``x^(l-1) − Wᵀ x^(l)``, with ``w`` before the update), ``hq`` = ``post``."""
    ni, nj, nb = w.shape[0], w.shape[1], w.shape[2]
    if rule == OJA:
        _oja_input(w, pre, post, hp)
    else:
        for j in range(nj):
            for p in range(nb):
                hp[j, p] = pre[j, p]
    for i in range(ni):
        for p in range(nb):
            hq[i, p] = post[i, p]


@kernel()
def _argmax(x, p):
    """Index of the largest ``x[:, p]`` (first on ties, as ``np.argmax``)."""
    best, arg = x[0, p], 0
    for i in range(1, x.shape[0]):
        if x[i, p] > best:
            best, arg = x[i, p], i
    return arg


@kernel()
def _cartpole_env_step(state, out, ck, life, term, div, t):
    """Act on the network output for one block: step, or end lifetimes; returns #ended."""
    ended = 0
    for p in range(ck.shape[0]):
        if life[p] >= 0:
            continue
        if ck[p] != ck[p]:
            div[p], life[p] = True, t
            ended += 1
        elif _cartpole_step(state, p, _argmax(out, p)):
            term[p], life[p] = True, t + 1
            ended += 1
    return ended
