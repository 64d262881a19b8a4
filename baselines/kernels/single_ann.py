"""Latency kernel of the plastic ANNs: one individual's whole CartPole lifetime per thread
(layout: :mod:`~timegen.baselines.kernels.single_rules`)."""

from __future__ import annotations

import numpy as np
from numba import prange

from timegen.baselines.kernels.common import STATIC, _finite, _tanh, kernel
from timegen.baselines.kernels.single_rules import (
    DIVERGED,
    TERMINATED,
    _act,
    _hold_update,
    _matvec,
    _update,
    _update_matvec,
)
from timegen.baselines.numerics import DTYPE
from timegen.envs.compiled import is_truncated as _is_truncated


@kernel()
def _ann_life(rule, rec, w, r, cw, cr, sizes, woff, roff, p, st, cap, actions):
    """One ANN lifetime of individual ``p`` (state column ``st[:, p]``):
    ``(lifespan, terminated, diverged)``.

    Each feedforward update is deferred to the next step's forward pass (one pass over the
    weights instead of two, as in the throughput kernel): nothing reads ``W_k`` in between,
    so activities, actions and lifespans are the same; the recurrent updates stay immediate.
    """
    n_layers = sizes.shape[0] - 1
    wide = sizes.max()
    xs = np.zeros((n_layers + 1, wide), DTYPE)
    prev = np.zeros((n_layers + 1, wide), DTYPE)
    ac = np.zeros(wide, DTYPE)
    ac2 = np.zeros(wide, DTYPE)
    u = np.zeros(wide, DTYPE)
    hp = np.zeros((n_layers, wide), DTYPE)  # held inputs of the deferred updates
    hq = np.zeros((n_layers, wide), DTYPE)
    plastic = rule != STATIC
    n_out = sizes[n_layers]
    t = 0
    while not _is_truncated(t, cap):
        for k in range(4):
            xs[0, k] = np.float32(st[k, p])
        finite = True  # every input sum of this step is finite
        for k in range(n_layers):
            n_pre, n_post = sizes[k], sizes[k + 1]
            if plastic and t > 0:
                _update_matvec(rule, w, cw, p, woff[k], hp, hq, k, xs, k, ac, n_pre, n_post)
            else:
                _matvec(w, p, woff[k], xs, k, ac, n_post, n_pre)
            if rec:
                _matvec(r, p, roff[k], prev, k + 1, ac2, n_post, n_post)
            for i in range(n_post):
                a = ac[i] + ac2[i] if rec else ac[i]
                finite &= _finite(a)
                xs[k + 1, i] = _tanh(a)
        for k in range(n_layers):
            n_pre, n_post = sizes[k], sizes[k + 1]
            if plastic:
                _hold_update(rule, w, p, woff[k], xs, k, xs, k + 1, u, hp, hq, k, n_pre, n_post)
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


@kernel(parallel=True)
def _ann_lifetimes(rule, rec, w, r, cw, cr, sizes, woff, roff, state, cap, life, term, div,
                   actions):  # fmt: skip
    for p in prange(life.shape[0]):
        life[p], term[p], div[p] = _ann_life(rule, rec, w, r, cw, cr, sizes, woff, roff, p,
                                             state, cap, actions)  # fmt: skip
