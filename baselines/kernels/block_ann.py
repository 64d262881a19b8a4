"""Throughput kernels of the plastic ANNs: one env step of a block, every block in parallel,
and whole CartPole lifetimes (layout: :mod:`~timegen.baselines.kernels.block_rules`)."""

from __future__ import annotations

import numpy as np
from numba import prange

from timegen.baselines.kernels.block_rules import (
    _cartpole_env_step,
    _hold_update,
    _matvec,
    _update,
    _update_matvec,
)
from timegen.baselines.kernels.common import STATIC, ZERO, _tanh, kernel
from timegen.baselines.numerics import DTYPE
from timegen.envs.compiled import is_truncated as _is_truncated


@kernel()
def _ann_step(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk, b, deferred, held_pre,
              held_post, pending):  # fmt: skip
    """One env step of the ANN for block ``b``; ``xs[0][b]`` holds the observation.

    Leaves activities in ``xs``; ``chk[b, p]`` becomes NaN when a non-finite input sum is met.

    With ``deferred``, each feedforward update is deferred to the next step's forward pass:
    the update of ``W_k`` computed at this step is applied while ``W_k x`` of the next step
    is summed (one pass over ``W_k`` instead of two). Nothing reads ``W_k`` in between, so
    the activities and input sums are the same; the weights themselves lag one update behind
    (whole CartPole lifetimes only need the activities). ``held_pre``, ``held_post`` keep the
    rule's inputs; ``pending``: whether they hold an update not yet applied.
    """
    n_layers = len(ws)
    ac, ac2, ub, ck = acc[b], acc2[b], u[b], chk[b]
    nb = ck.shape[0]
    for p in range(nb):
        ck[p] = ZERO
    fused = deferred and pending and rule != STATIC
    for k in range(n_layers):
        if fused:
            _update_matvec(rule, ws[k][b], cw[k][b], held_pre[k], held_post[k], xs[k][b], ac)
        else:
            _matvec(ws[k][b], xs[k][b], ac)
        if rec:
            _matvec(rs[k][b], prev[k + 1][b], ac2)
        x = xs[k + 1][b]
        for i in range(x.shape[0]):
            for p in range(nb):
                a = ac[i, p] + ac2[i, p] if rec else ac[i, p]
                ck[p] += a - a
                x[i, p] = _tanh(a)
    for k in range(n_layers):
        if deferred:
            _hold_update(rule, ws[k][b], xs[k][b], xs[k + 1][b], held_pre[k], held_post[k])
        else:
            _update(rule, ws[k][b], cw[k][b], xs[k][b], xs[k + 1][b], ub)
        if rec:
            _update(rule, rs[k][b], cr[k][b], prev[k + 1][b], xs[k + 1][b], ub)
    if rec:
        for k in range(1, n_layers + 1):
            x, xp = xs[k][b], prev[k][b]
            for i in range(x.shape[0]):
                for p in range(nb):
                    xp[i, p] = x[i, p]


@kernel(parallel=True)
def _ann_step_all(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk):
    """One env step of the ANN for every block (in parallel)."""
    none = np.zeros((0, 0, 0), DTYPE)  # no update is deferred: nothing held
    for b in prange(chk.shape[0]):
        _ann_step(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk, b, False, none, none,
                  False)  # fmt: skip


@kernel(parallel=True)
def _ann_cartpole(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk, state, cap,
                  life, term, div):  # fmt: skip
    """Whole CartPole lifetimes of an ANN population (see :func:`cartpole_lifetimes`)."""
    n_out = len(xs) - 1
    wide = acc.shape[1]  # the widest layer
    for b in prange(chk.shape[0]):
        st, lf, obs, out = state[b], life[b], xs[0][b], xs[n_out][b]
        nb = lf.shape[0]
        held_pre = np.zeros((n_out, wide, nb), DTYPE)
        held_post = np.zeros((n_out, wide, nb), DTYPE)
        alive = 0
        for p in range(nb):
            alive += lf[p] < 0
        t = 0
        while not _is_truncated(t, cap) and alive > 0:
            for k in range(4):
                for p in range(nb):
                    obs[k, p] = np.float32(st[k, p])
            _ann_step(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk, b, True, held_pre,
                      held_post, t > 0)  # fmt: skip
            alive -= _cartpole_env_step(st, out, chk[b], lf, term[b], div[b], t)
            t += 1
        for p in range(nb):
            if lf[p] < 0:
                lf[p] = t
