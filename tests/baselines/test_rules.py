"""One step of every rule against values worked out by hand from the paper's equations."""

import numpy as np
import pytest

from timegen.baselines import rules
from timegen.baselines.numerics import fast_tanh, matvec, matvec_t

f32 = np.float32


def batch(*arrays):
    """Add the population axis (P = 1) and cast to float32."""
    return [np.asarray(a, dtype=f32)[None] for a in arrays]


# A 2 (post) x 2 (pre) layer used by the hand-worked examples below.
W = [[0.5, -1.0], [2.0, 0.0]]
PRE = [1.0, 2.0]
POST = [0.5, -1.0]
ALPHA = [[0.1, 0.2], [0.5, 1.0]]


def test_hebbian_by_hand():
    # (1-α)W + α (post preᵀ); post preᵀ = [[0.5, 1.0], [-1.0, -2.0]]
    w, pre, post, alpha = batch(W, PRE, POST, ALPHA)
    expected = [[0.9 * 0.5 + 0.1 * 0.5, 0.8 * -1.0 + 0.2 * 1.0], [0.5 * 2.0 + 0.5 * -1.0, -2.0]]
    np.testing.assert_allclose(rules.hebbian(w, pre, post, alpha)[0], expected, rtol=1e-6)


def test_oja_by_hand():
    # Wᵀ post = [0.5*0.5 + 2.0*-1.0, -1.0*0.5 + 0] = [-1.75, -0.5]
    # pre - Wᵀpost = [2.75, 2.5]; post (..)ᵀ = [[1.375, 1.25], [-2.75, -2.5]]
    w, pre, post, alpha = batch(W, PRE, POST, ALPHA)
    expected = [
        [0.9 * 0.5 + 0.1 * 1.375, 0.8 * -1.0 + 0.2 * 1.25],
        [0.5 * 2.0 + 0.5 * -2.75, 0.0 + 1.0 * -2.5],
    ]
    np.testing.assert_allclose(rules.oja(w, pre, post, alpha)[0], expected, rtol=1e-6)


def test_abcd_by_hand():
    w, pre, post, alpha = batch(W, PRE, POST, ALPHA)
    a, b, c, d = batch([[1, 0], [0, 1]], [[0, 1], [1, 0]], [[2, 0], [0, 0]], [[0, 0], [0, 3]])
    # Δ = A⊙post preᵀ + B⊙post 1ᵀ + C⊙1 preᵀ + D
    delta = [[1 * 0.5 + 0 + 2 * 1.0 + 0, 0 + 1 * 0.5 + 0 + 0], [0 + 1 * -1.0 + 0, -2.0 + 0 + 0 + 3]]
    expected = np.asarray(W) + np.asarray(ALPHA) * np.asarray(delta)
    np.testing.assert_allclose(rules.abcd(w, pre, post, a, b, c, d, alpha)[0], expected, rtol=1e-6)


def test_static_is_identity():
    w, pre, post = batch(W, PRE, POST)
    assert rules.static(w, pre, post) is w


def test_stdp_one_step_by_hand():
    w = batch(W)[0]
    pre_s, post_s = batch([1.0, 0.0], [0.0, 1.0])
    pre_x, post_y = batch([1.5, 0.25], [0.5, 2.0])
    a_plus, a_minus = batch([[0.1, 0.1], [0.2, 0.3]], [[0.01, 0.02], [0.03, 0.04]])
    # +A₊ where the post neuron spikes (row 1) times the pre trace; −A₋ where the pre neuron
    # spikes (column 0) times the post trace.
    expected = [[0.5 - 0.01 * 0.5, -1.0], [2.0 + 0.2 * 1.5 - 0.03 * 2.0, 0.0 + 0.3 * 0.25]]
    out = rules.stdp(w, pre_s, post_s, pre_x, post_y, a_plus, a_minus)
    np.testing.assert_allclose(out[0], expected, rtol=1e-6)


def test_trace_decays_exponentially():
    tau, dt = 4.0, 1.0
    decay = rules.trace_decay(tau, dt)
    x = np.array([[1.0, 3.0]], f32)
    for n in range(1, 50):
        x = rules.stdp_trace(x, f32(0.0), decay)
        np.testing.assert_allclose(x[0], np.array([1.0, 3.0]) * np.exp(-n * dt / tau), rtol=1e-5)


def test_trace_flushes_subnormals():
    x = np.array([[1.0]], f32)
    for _ in range(400):
        x = rules.stdp_trace(x, f32(0.0), rules.trace_decay(1.0, 1.0))
        assert x[0, 0] == 0 or abs(x[0, 0]) >= np.finfo(f32).tiny
    assert x[0, 0] == 0


def test_online_stdp_equals_pairwise_window():
    """Summed over a spike train, the trace rule equals ΔW = Σ_pre Σ_post P(t_post − t_pre)."""
    rng = np.random.default_rng(0)
    tau_p, tau_m, a_p, a_m, steps = 3.0, 5.0, 0.1, 0.05, 60
    pre = (rng.random(steps) < 0.3).astype(f32)
    post = (rng.random(steps) < 0.3).astype(f32)
    d_p, d_m = rules.trace_decay(tau_p, 1.0), rules.trace_decay(tau_m, 1.0)
    w = np.zeros((1, 1, 1), f32)
    x = np.zeros((1, 1), f32)
    y = np.zeros((1, 1), f32)
    ap, am = np.full((1, 1, 1), a_p, f32), np.full((1, 1, 1), a_m, f32)
    for t in range(steps):
        x = rules.stdp_trace(x, pre[t], d_p)
        y_decayed = rules.stdp_trace(y, f32(0.0), d_m)
        w = rules.stdp(w, pre[t][None, None], post[t][None, None], x, y_decayed, ap, am)
        y = rules.stdp_trace(y, post[t], d_m)
    t_pre, t_post = np.flatnonzero(pre), np.flatnonzero(post)
    pairs = t_post[:, None] - t_pre[None, :]
    expected = rules.stdp_window(pairs, a_p, a_m, tau_p, tau_m).sum()
    np.testing.assert_allclose(w[0, 0, 0], expected, rtol=1e-4)


def test_rate_rules_use_spike_rates():
    w, alpha = batch(W, ALPHA)
    counts_pre, counts_post = batch([4, 2], [1, 3])
    r_pre, r_post = counts_pre / 4, counts_post / 4
    np.testing.assert_array_equal(
        rules.rate_oja(w, r_pre, r_post, alpha), rules.oja(w, r_pre, r_post, alpha)
    )
    a = batch(np.ones((2, 2)))[0]
    np.testing.assert_array_equal(
        rules.rate_abcd(w, r_pre, r_post, a, a, a, a, alpha),
        rules.abcd(w, r_pre, r_post, a, a, a, a, alpha),
    )


@pytest.mark.parametrize("fn", [matvec, matvec_t])
def test_ordered_matvec_matches_numpy(fn):
    rng = np.random.default_rng(1)
    w = rng.normal(size=(3, 5, 7)).astype(f32)
    if fn is matvec:
        v = rng.normal(size=(3, 7)).astype(f32)
        expected = np.einsum("pij,pj->pi", w, v)
    else:
        v = rng.normal(size=(3, 5)).astype(f32)
        expected = np.einsum("pij,pi->pj", w, v)
    np.testing.assert_allclose(fn(w, v), expected, rtol=1e-5, atol=1e-5)


def test_fast_tanh_close_to_tanh():
    x = np.linspace(-20, 20, 20001, dtype=f32)
    y = fast_tanh(x)
    assert y.dtype == f32
    assert np.abs(y - np.tanh(x.astype(np.float64))).max() < 1e-4
    assert np.all(np.abs(y) < 1)
