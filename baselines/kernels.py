"""Compiled hot loop: plastic network + rule (+ CartPole physics) for a whole population.

The numba kernels compute exactly what the numpy reference in ``networks.py`` computes,
operation for operation in float32 (tests hold them equal), with a different memory layout:
the population is cut into blocks of ``block`` individuals, and within a block the
individual is the last, contiguous axis (weights ``(n_blocks, post, pre, block)``,
activities ``(n_blocks, n, block)``), so the innermost loops run over individuals, start at
0 and vectorise. Blocks run in parallel (``prange``) on all cores; a population that is not
a multiple of ``block`` is padded with idle individuals.

:func:`cartpole_lifetimes` runs whole CartPole lifetimes (Gymnasium's ``CartPoleEnv``
physics and initial states, bit for bit) inside compiled code. :class:`KernelPopulation` is
the same network step behind the agent interface (``make_agent(..., backend="numba")``),
for other environments.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
from gymnasium.utils import seeding
from numba import njit, prange

from timegen.baselines.networks import Layout
from timegen.baselines.neurons import TIE_WEIGHT, SNNSettings, encode_observation
from timegen.baselines.numerics import DTYPE, TINY, fast_tanh
from timegen.baselines.rules import trace_decay
from timegen.envs.cartpole import cartpole_step as _cartpole_step
from timegen.envs.cartpole import end_causes_of_states
from timegen.envs.compiled import is_truncated as _is_truncated
from timegen.horizon import is_censored, is_truncated, step_limit

STATIC, HEBBIAN, OJA, ABCD, STDP = 0, 1, 2, 3, 4
GAINS = 8
"""Index in the SNN kernels' ``consts`` where the per-component input gains start
(:func:`snn_constants`)."""
RULE_CODES = {"static": STATIC, "hebbian": HEBBIAN, "oja": OJA, "abcd": ABCD, "stdp": STDP}

ONE = np.float32(1.0)
ZERO = np.float32(0.0)
_tanh = njit(cache=True, inline="always")(fast_tanh)


# ---------------------------------------------------------------- building blocks (one block)


@njit(cache=True)
def _matvec(w, x, out):
    """``out[i] = Σ_j w[i, j] x[j]`` summed over j in increasing order (as ``numerics.matvec``)."""
    nb = w.shape[2]
    for i in range(w.shape[0]):
        for p in range(nb):
            out[i, p] = ZERO
        for j in range(w.shape[1]):
            for p in range(nb):
                out[i, p] += w[i, j, p] * x[j, p]


@njit(cache=True)
def _flush(x):
    """Flush a subnormal float32 to zero (as ``numerics.flush_subnormal``)."""
    return ZERO if abs(x) < TINY else x


@njit(cache=True, inline="always")
def _linear_rule(w, alpha, y, v):
    """One weight of the Hebbian and Oja updates, ``flush(w + α (y v − w))`` (``v`` = the
    presynaptic activity, or Oja's ``x − Wᵀy``), as ``rules.hebbian`` / ``rules.oja``."""
    return _flush(w + alpha * (y * v - w))


@njit(cache=True, inline="always")
def _abcd_rule(w, a, b, c, d, eta, y, x):
    """One weight of the ABCD update, ``w + η (A y x + B y + C x + D)``, as ``rules.abcd``."""
    return w + eta * ((a * (y * x) + b * y + c * x) + d)


@njit(cache=True, inline="always")
def _two_rows_transposed(w0, w1, y0, y1, u):
    """``u += W_i y_i + W_(i+1) y_(i+1)`` (rows ``(pre, block)``), added in row order."""
    nj, nb = w0.shape[0], w0.shape[1]
    for j in range(nj):
        for p in range(nb):
            u[j, p] = (u[j, p] + w0[j, p] * y0[p]) + w1[j, p] * y1[p]


@njit(cache=True)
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


@njit(cache=True)
def _update(rule, w, c, pre, post, u):
    """One step of an activity/rate rule (hebbian, oja, abcd) on weights ``w`` (as ``rules``)."""
    ni, nj, nb = w.shape[0], w.shape[1], w.shape[2]
    if rule not in (HEBBIAN, OJA, ABCD):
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


@njit(cache=True)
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


@njit(cache=True, inline="always")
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True, inline="always")
def _score(count, v):
    """``n + ½·V/(1 + |V|)``: an output neuron's score (as ``neurons.output_score``)."""
    return count + TIE_WEIGHT * (v / (ONE + abs(v)))


@njit(cache=True)
def _trace(x, s, d):
    """``x = flush(d x + s)`` (as ``rules.stdp_trace``)."""
    nb = x.shape[1]
    for i in range(x.shape[0]):
        for p in range(nb):
            x[i, p] = _flush(d * x[i, p] + s[i, p])


@njit(cache=True)
def _snn_step(
    rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2, ydec, u,
    chk, sc, substeps, consts, b,
):  # fmt: skip
    """One env step (``substeps`` sub-steps) of the SNN for block ``b``.

    ``cur0[b]`` holds the input currents; leaves spike counts in ``cnt``, the output scores
    in ``sc[b]`` (and, for the rate rules, rates in ``rt`` and delivered recurrent rates in
    ``dlv``). ``consts`` = (decay, gain, bias, v_th, v_rest, d_plus, d_minus, 1/N, input
    gain of each observation component).
    """
    n_layers = len(ws)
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
    for _ in range(substeps):
        _fire(v[0][b], cur0[b], new[0][b], consts, sc[b], False)
        if rule == STDP:
            _trace(xp[0][b], new[0][b], d_plus)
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
            if rule == STDP:
                y = ym[k][b]
                for i in range(n):
                    for p in range(nb):
                        yd[i, p] = _flush(d_minus * y[i, p] + ZERO)
                s_pre, s_post = new[k - 1][b], new[k][b]
                _stdp(ws[k - 1][b], cw[k - 1][b], s_pre, s_post, xp[k - 1][b], yd)
                if rec:
                    _stdp(rs[k - 1][b], cr[k - 1][b], spk[k][b], s_post, xp[k][b], yd)
                _trace(xp[k][b], s_post, d_plus)
                _trace(y, s_post, d_minus)
        for k in range(n_layers + 1):
            c, d, s_old, s_new = cnt[k][b], dlv[k][b], spk[k][b], new[k][b]
            for i in range(c.shape[0]):
                for p in range(nb):
                    c[i, p] += s_new[i, p]
                    d[i, p] += s_old[i, p]
                    s_old[i, p] = s_new[i, p]
    if rule in (OJA, ABCD):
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


@njit(parallel=True, cache=True)
def _ann_step_all(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk):
    """One env step of the ANN for every block (in parallel)."""
    none = np.zeros((0, 0, 0), DTYPE)  # no update is deferred: nothing held
    for b in prange(chk.shape[0]):
        _ann_step(rule, rec, ws, rs, cw, cr, xs, prev, acc, acc2, u, chk, b, False, none, none,
                  False)  # fmt: skip


@njit(parallel=True, cache=True)
def _snn_step_all(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2,
                  ydec, u, chk, sc, substeps, consts):  # fmt: skip
    """One env step of the SNN for every block (in parallel)."""
    for b in prange(chk.shape[0]):
        _snn_step(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2,
                  ydec, u, chk, sc, substeps, consts, b)  # fmt: skip


# ---------------------------------------------------------------- CartPole (Gymnasium physics)


@njit(cache=True)
def _argmax(x, p):
    """Index of the largest ``x[:, p]`` (first on ties, as ``np.argmax``)."""
    best, arg = x[0, p], 0
    for i in range(1, x.shape[0]):
        if x[i, p] > best:
            best, arg = x[i, p], i
    return arg


@njit(cache=True)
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


@njit(parallel=True, cache=True)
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


@njit(parallel=True, cache=True)
def _snn_cartpole(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc, acc2,
                  ydec, u, chk, sc, substeps, consts, state, cap, life, term, div):  # fmt: skip
    """Whole CartPole lifetimes of an SNN population (see :func:`cartpole_lifetimes`)."""
    for b in prange(chk.shape[0]):
        st, lf, cur, out = state[b], life[b], cur0[b], sc[b]
        nb = lf.shape[0]
        alive = 0
        for p in range(nb):
            alive += lf[p] < 0
        t = 0
        while not _is_truncated(t, cap) and alive > 0:
            for k in range(4):
                for p in range(nb):
                    o, g = np.float32(st[k, p]), consts[GAINS + k]
                    cur[k, p] = max(o, ZERO) * g
                    cur[k + 4, p] = max(-o, ZERO) * g
            _snn_step(rule, rec, ws, rs, cw, cr, cur0, v, spk, new, xp, ym, cnt, dlv, rt, acc,
                      acc2, ydec, u, chk, sc, substeps, consts, b)  # fmt: skip
            alive -= _cartpole_env_step(st, out, chk[b], lf, term[b], div[b], t)
            t += 1
        for p in range(nb):
            if lf[p] < 0:
                lf[p] = t


# ---------------------------------------------------------------- Python side


def snn_constants(s: SNNSettings, n_obs: int) -> np.ndarray:
    """The SNN kernels' ``consts``: (decay, gain, bias, v_th, v_rest, d₊, d₋, 1/N) of the
    membrane and trace equations, then the ``n_obs`` input gains
    (:meth:`~timegen.baselines.neurons.SNNSettings.input_gains`), float32."""
    decay, gain, bias = s.membrane_coefficients()
    head = np.array(
        [decay, gain, bias, s.v_th, s.v_rest, trace_decay(s.tau_plus, s.dt),
         trace_decay(s.tau_minus, s.dt), 1.0 / s.substeps],
        dtype=DTYPE,
    )  # fmt: skip
    return np.concatenate([head, s.input_gains(n_obs)])


BLOCK_BYTES = 1 << 20
"""Working set (weights + coefficients) of one block the auto width aims at: half an L2."""


def auto_block(n_pop: int, bytes_per_individual: int = 0) -> int:
    """Block width for ``n_pop`` individuals.

    Up to 8 individuals: one block of exactly ``n_pop`` (no padding). Otherwise the
    population split over the threads, a multiple of 16 in ``[16, 64]`` (shorter inner loops
    do not vectorise), capped so that a block's weights and coefficients stay near
    :data:`BLOCK_BYTES` where that still leaves 16.
    """
    if n_pop <= 8:
        return max(1, n_pop)
    per_thread = -(-n_pop // numba.get_num_threads())
    width = min(64, -(-per_thread // 16) * 16)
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
        self.consts = snn_constants(s, n[0] // 2)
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
            self.ydec, self.u, self.chk, self.score, self.substeps, self.consts,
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
            self.cur0[:] = to_blocks(encode_observation(obs, self.gains), self.block)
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


@dataclass(frozen=True)
class CartPoleLifetimes:
    """Outcome of :func:`cartpole_lifetimes`, one entry per individual.

    ``lifespan``: steps survived (= CartPole reward). ``terminated``: the pole fell or the
    cart left the track on the last step. ``truncated``: reached the cap (``horizon``, or
    ``max_lifetime`` when uncapped: censored, not failed). ``diverged``: the plastic state
    became non-finite; the lifetime ended as a failure at step ``lifespan`` (that step was not
    taken). Exactly one of the three flags is true. ``final_state``: ``(4, P)`` float64, each
    lifetime's CartPole state when it ended (after its terminating step), which tells the
    pole from the cart (:attr:`causes`).
    """

    lifespan: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    diverged: np.ndarray
    final_state: np.ndarray | None = None

    @property
    def causes(self) -> np.ndarray:
        """Why each terminated lifetime ended, ``pole_angle`` or ``cart_position``
        (:func:`timegen.envs.cartpole.end_causes_of_states`); ``""`` where it did not
        terminate. An object array of str, ``(P,)``."""
        if self.final_state is None:
            raise ValueError("these lifetimes were built without their final states")
        return np.where(self.terminated, end_causes_of_states(self.final_state), "")

    @property
    def diverged_at(self) -> np.ndarray:
        """Step of divergence per individual, -1 where none."""
        return np.where(self.diverged, self.lifespan, -1)


def cartpole_initial_states(seeds: Sequence[int]) -> np.ndarray:
    """Initial states ``(4, P)`` exactly as ``CartPoleEnv.reset(seed=s)`` draws them."""
    seeds = [int(s) for s in seeds]
    draw = {s: seeding.np_random(s)[0].uniform(-0.05, 0.05, size=(4,)) for s in set(seeds)}
    return np.ascontiguousarray(np.stack([draw[s] for s in seeds], axis=1), dtype=np.float64)


def cartpole_arguments(
    agent, params: np.ndarray, horizon: int | None, max_lifetime: int, seeds: int | Sequence[int]
) -> tuple:
    """Checked arguments of the CartPole kernels: ``(agent, params (P, M), seeds, cap)``;
    ``cap`` is :func:`timegen.horizon.step_limit`, the step at which a lifetime is truncated."""
    if agent.obs_dim != 4 or agent.action_dim != 2 or not agent.discrete:
        raise ValueError("cartpole_lifetimes needs an agent with obs_dim=4, action_dim=2, discrete")
    params = np.atleast_2d(np.asarray(params, dtype=np.float64))
    n_pop = params.shape[0]
    seeds = [int(seeds)] * n_pop if np.ndim(seeds) == 0 else [int(s) for s in seeds]
    if len(seeds) != n_pop:
        raise ValueError(f"got {len(seeds)} seeds for {n_pop} individuals")
    return agent, params, seeds, step_limit(horizon, max_lifetime)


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


def num_threads() -> int:
    """Threads the kernels use (numba's thread pool)."""
    return numba.get_num_threads()
