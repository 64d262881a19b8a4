"""The two SNN rule forms (``snn-oja-printed``, ``snn-stdp-soft``): their equations against
values worked out by hand, the compiled kernels (throughput and latency) against the numpy
reference bit for bit, training, checkpoints and the sensitivity setups."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

import timegen.baselines.reproduce as reproduce
from tests.baselines.options import CARTPOLE_OBS_SCALE, PRE_SCREEN, cartpole_options
from tests.baselines.test_frozen import _actions, _hand_wired
from tests.baselines.test_kernels_single import (
    check_single_actions_equal_reference,
    check_single_equals_throughput,
)
from tests.baselines.test_train_cli import _train
from tests.controllers import balancing_params
from timegen.baselines import load_checkpoint, make_agent, parameters, rules
from timegen.baselines.agents import AGENTS, VARIANTS, agent_class
from timegen.baselines.kernels import RULE_CODES, cartpole_initial_states, cartpole_lifetimes
from timegen.baselines.kernels.common import snn_constants, stdp_bound_table
from timegen.baselines.kernels.single_rules import _matrices
from timegen.baselines.kernels.single_snn import _snn_lifetimes
from timegen.baselines.networks import stdp_inverse_bounds
from timegen.baselines.reproduce import CARTPOLE, PAPER_KINDS, run_cell
from timegen.baselines.rule_forms import RULE_FORM_KINDS
from timegen.baselines.setups import RULE_FORM_SETUPS, with_rule_form
from timegen.cli import main
from timegen.horizon import step_limit
from timegen.lifetimes import read_table

f32 = np.float32
KINDS = ("snn-oja-printed", "snn-stdp-soft")


def batch(*arrays):
    """Add the population axis (P = 1) and cast to float32."""
    return [np.asarray(a, dtype=f32)[None] for a in arrays]


# A 2 (post) x 2 (pre) layer, as in test_rules.
W = [[0.5, -1.0], [2.0, 0.0]]
PRE = [1.0, 2.0]
POST = [0.5, -1.0]
ETA = [[0.1, 0.2], [0.5, 1.0]]


# ---------------------------------------------------------------- Eq. SNNOJA as printed


def test_printed_oja_by_hand():
    # W x̄_pre = [0.5·1 − 1·2, 2·1 + 0·2] = [−1.5, 2]; e = x̄_post − W x̄_pre = [2, −3]
    # e x̄_preᵀ = [[2, 4], [−3, −6]]; W' = (1 − η) W + η e x̄_preᵀ
    w, pre, post, eta = batch(W, PRE, POST, ETA)
    expected = [[0.9 * 0.5 + 0.1 * 2, 0.8 * -1.0 + 0.2 * 4], [0.5 * 2.0 + 0.5 * -3, 0.0 - 6.0]]
    out = rules.rate_oja_printed(w, pre, post, eta)
    np.testing.assert_allclose(out[0], expected, rtol=1e-6)
    np.testing.assert_allclose(out[0], [[0.65, 0.0], [-0.5, -6.0]], atol=1e-6)
    # the subspace form of snn-oja is another rule: [[0.5875, -0.55], [-0.375, -2.5]]
    assert not np.allclose(rules.rate_oja(w, pre, post, eta), out)


def test_printed_oja_over_env_steps_of_spike_counts():
    """Three env steps of N = 4 sub-steps: rates are counts / 4, and each update follows
    ``W_ij ← (1 − η_ij) W_ij + η_ij (x̄_post_i − Σ_k W_ik x̄_pre_k) x̄_pre_j``, written out
    per synapse."""
    counts_pre = [[4, 2], [0, 3], [1, 1]]
    counts_post = [[1, 3], [2, 0], [4, 4]]
    w = batch(W)[0]
    eta = batch(ETA)[0]
    expected = np.array(W, dtype=np.float64)
    for cp, cq in zip(counts_pre, counts_post, strict=True):
        pre, post = np.array(cp) / 4, np.array(cq) / 4
        residual = [post[i] - sum(expected[i, k] * pre[k] for k in range(2)) for i in range(2)]
        expected = np.array(
            [[(1 - ETA[i][j]) * expected[i, j] + ETA[i][j] * residual[i] * pre[j]
              for j in range(2)] for i in range(2)]
        )  # fmt: skip
        w = rules.rate_oja_printed(w, *batch(pre, post), eta)
    np.testing.assert_allclose(w[0], expected, rtol=1e-5)


def test_printed_oja_fixed_point_predicts_the_postsynaptic_rate():
    """With η = 1 the weights jump to ``e x̄_preᵀ``; where the residual is zero (x̄_post = W
    x̄_pre) only the ``(1 − η)`` decay acts."""
    w, pre = batch([[1.0, 0.5]], [0.5, 1.0])  # W x̄_pre = 1.0
    post = batch([1.0])[0]
    eta = batch([[0.25, 0.25]])[0]
    np.testing.assert_allclose(rules.rate_oja_printed(w, pre, post, eta)[0], [[0.75, 0.375]])


# ---------------------------------------------------------------- soft-bounded STDP


def test_soft_stdp_one_step_by_hand():
    w = batch(W)[0]
    pre_s, post_s = batch([1.0, 0.0], [0.0, 1.0])
    pre_x, post_y = batch([1.5, 0.25], [0.5, 2.0])
    a_plus, a_minus = batch([[0.1, 0.1], [0.2, 0.3]], [[0.01, 0.02], [0.03, 0.04]])
    # w_b = 4: W/w_b = [[.125, −.25], [.5, 0]], so 1 − W/w_b = [[.875, 1.25], [.5, 1]] and
    # 1 + W/w_b = [[1.125, .75], [1.5, 1]]. Post neuron 1 spikes: row 1 grows by
    # A₊(W)·x_pre = [0.2·0.5·1.5, 0.3·1·0.25]; pre neuron 0 spikes: column 0 shrinks by
    # A₋(W)·y_post = [0.01·1.125·0.5, 0.03·1.5·2.0].
    expected = [[0.5 - 0.005625, -1.0], [2.0 + 0.15 - 0.09, 0.0 + 0.075]]
    out = rules.stdp_soft(w, pre_s, post_s, pre_x, post_y, a_plus, a_minus, f32(0.25))
    np.testing.assert_allclose(out[0], expected, rtol=1e-6)
    additive = rules.stdp(w, pre_s, post_s, pre_x, post_y, a_plus, a_minus)
    np.testing.assert_allclose(additive[0], [[0.495, -1.0], [2.24, 0.075]], rtol=1e-6)


def test_soft_stdp_equals_additive_stdp_at_zero_weight():
    w = np.zeros((1, 2, 2), f32)
    args = [*batch([1.0, 1.0], [1.0, 1.0], [0.7, 1.3], [0.2, 0.9]), *batch(ETA, ETA)]
    np.testing.assert_array_equal(rules.stdp_soft(w, *args, f32(0.25)), rules.stdp(w, *args))


def test_soft_stdp_potentiation_approaches_w_max_geometrically():
    """Post after pre every step, no depression: ``w_b − W_n = (w_b − W_0)(1 − A₊ x/w_b)^n``,
    so W rises towards ``w_max = w_b`` and never passes it (additive STDP passes it)."""
    w_b, a, x = 4.0, 0.5, 2.0
    w = np.full((1, 1, 1), 1.0, f32)
    additive = w.copy()
    one, zero = np.ones((1, 1), f32), np.zeros((1, 1), f32)
    a_plus, a_minus = np.full((1, 1, 1), a, f32), np.zeros((1, 1, 1), f32)
    for n in range(1, 8):
        w = rules.stdp_soft(w, zero, one, 2 * one, zero, a_plus, a_minus, f32(1 / w_b))
        additive = rules.stdp(additive, zero, one, 2 * one, zero, a_plus, a_minus)
        np.testing.assert_allclose(w[0, 0, 0], w_b - 3.0 * (1 - a * x / w_b) ** n, rtol=1e-6)
        assert w[0, 0, 0] < w_b
    assert additive[0, 0, 0] == 1.0 + 7 * a * x > w_b


def test_soft_stdp_keeps_the_papers_signs_outside_the_bounds():
    """A weight above ``w_max`` gets no potentiation (only depression, ×(1 + W/w_b)), one
    below ``w_min`` no depression: potentiation never lowers a weight, depression never
    raises one, for any weight."""
    inv = f32(0.25)  # w_b = 4
    w = np.array([[[5.0, -5.0], [-12.0, 7.0]]], f32)
    both = batch([1.0, 1.0])[0]
    none = np.zeros((1, 2), f32)
    ones = np.ones((1, 2, 2), f32)
    up = rules.stdp_soft(w, none, both, both, none, ones, ones, inv) - w
    down = rules.stdp_soft(w, both, none, none, both, ones, ones, inv) - w
    np.testing.assert_allclose(up[0], [[0.0, 2.25], [4.0, 0.0]])  # [1 − W/4]₊
    np.testing.assert_allclose(down[0], [[-2.25, 0.0], [0.0, -2.75]])  # −[1 + W/4]₊
    rng = np.random.default_rng(0)
    w = rng.normal(0, 8, (1, 16, 16)).astype(f32)
    rand = lambda: rng.uniform(0, 1, (1, 16)).astype(f32)  # noqa: E731
    a = rng.uniform(0, 0.1, (1, 16, 16)).astype(f32)
    assert (rules.stdp_soft(w, none[:, :1].repeat(16, 1), rand(), rand(), rand(), a, a, inv)
            >= w).all()  # fmt: skip
    assert (rules.stdp_soft(w, rand(), none[:, :1].repeat(16, 1), rand(), rand(), a, a, inv)
            <= w).all()  # fmt: skip


def test_soft_stdp_over_a_spike_train_equals_the_equation_per_synapse():
    """Six sub-steps of a 2 × 2 synapse with traces, against the trace equations and
    ``ΔW_ij = A₊(1 − W_ij/w_b)₊ s_post_i x_j − A₋(1 + W_ij/w_b)₊ y_i s_pre_j`` written out."""
    pre = np.array([[1, 0], [0, 1], [1, 1], [0, 0], [1, 0], [0, 1]], f32)
    post = np.array([[0, 1], [1, 0], [1, 1], [1, 0], [0, 0], [0, 1]], f32)
    d_p, d_m = rules.trace_decay(3.0, 1.0), rules.trace_decay(5.0, 1.0)
    a_p, a_m, w_b = 0.3, 0.2, 2.0
    w = batch(W)[0]
    x, y = np.zeros((1, 2), f32), np.zeros((1, 2), f32)
    ap, am = np.full((1, 2, 2), a_p, f32), np.full((1, 2, 2), a_m, f32)
    ew, ex, ey = np.array(W, np.float64), np.zeros(2), np.zeros(2)
    for t in range(len(pre)):
        x = rules.stdp_trace(x, pre[t][None], d_p)
        y_decayed = rules.stdp_trace(y, f32(0.0), d_m)
        w = rules.stdp_soft(w, pre[t][None], post[t][None], x, y_decayed, ap, am, f32(1 / w_b))
        y = rules.stdp_trace(y, post[t][None], d_m)
        ex = float(d_p) * ex + pre[t]
        ey_decayed = float(d_m) * ey
        ew = np.array(
            [[ew[i, j] + a_p * max(1 - ew[i, j] / w_b, 0) * post[t, i] * ex[j]
              - a_m * max(1 + ew[i, j] / w_b, 0) * ey_decayed[i] * pre[t, j]
              for j in range(2)] for i in range(2)]
        )  # fmt: skip
        ey = ey_decayed + post[t]
    np.testing.assert_allclose(w[0], ew, rtol=1e-5)


def test_the_bound_is_four_units_of_the_snn_weight_scale():
    assert parameters.stdp_bound(36) == 4.0  # 4·6/√36
    np.testing.assert_allclose(parameters.stdp_bound(8), 24 / np.sqrt(8))
    agent = make_agent("snn-stdp-soft", 4, 2, True, "rnn", **PRE_SCREEN)  # sizes 8, 32, 32, 2
    inv = stdp_inverse_bounds(agent.layout)
    pre = {"W1": 8, "W2": 32, "W3": 32, "R1": 32, "R2": 32, "R3": 2}
    assert inv == {k: f32(1 / (24 / np.sqrt(n))) for k, n in pre.items()}
    np.testing.assert_array_equal(stdp_bound_table(agent.layout), [inv[k] for k in pre])


# ---------------------------------------------------------------- the kinds


def test_kinds_are_snn_variants_outside_the_reference_grid():
    assert RULE_FORM_KINDS == {"snn-oja-printed": "snn-oja", "snn-stdp-soft": "snn-stdp"}
    for kind, base in RULE_FORM_KINDS.items():
        assert kind in VARIANTS and kind not in AGENTS
        cls = agent_class(kind)
        assert (cls.family, cls.rule) == ("snn", kind.removeprefix("snn-"))
        new, old = make_agent(kind, 4, 2, True, "rnn"), make_agent(base, 4, 2, True, "rnn")
        assert new.layout.entries == old.layout.entries  # same parameters, same units
        np.testing.assert_array_equal(new.rate_mask, old.rate_mask)
    assert {RULE_CODES["oja-printed"], RULE_CODES["stdp-soft"]}.isdisjoint(
        RULE_CODES[r] for r in ("static", "hebbian", "oja", "abcd", "stdp")
    )


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("topology", ["ff", "rnn"])
def test_the_frozen_twin_equals_the_static_kind(kind, topology):
    plastic, static = _hand_wired("snn", kind.removeprefix("snn-"), topology)
    observations = np.random.default_rng(3).normal(0.0, 1.0, (200, 4))
    twin = _actions(plastic.frozen(), observations)
    np.testing.assert_array_equal(twin, _actions(static, observations))
    assert not np.array_equal(_actions(plastic, observations), twin)  # plasticity did act


# ---------------------------------------------------------------- kernels == reference


def _live_population(agent, seed: int, n: int = 6) -> np.ndarray:
    """Individuals with live plasticity (every rate θ ~ U(0, 5): rates up to 5·10⁻³): two
    hand-wired balancers with weight noise (long lifetimes), then random ones, the last
    half of them with weights ×3 (many outside soft STDP's bounds, so its clipped factors
    act)."""
    rng = np.random.default_rng(seed)
    mask = agent.rate_mask
    balancers = np.tile(balancing_params(agent), (2, 1))
    balancers[:, ~mask] += rng.normal(0.0, 0.1, (2, int((~mask).sum())))
    params = np.concatenate([balancers, agent.init_population(rng, n - 2)])
    params[:, mask] = rng.uniform(0.0, 5.0, (n, int(mask.sum())))
    params[n - (n - 2) // 2 :, ~mask] *= 3.0
    return params


def _settings(encoding: str) -> dict:
    """The encoding's settings; CartPole's observation scale for the population code, whose
    hand-wired balancers need it (the others balance without it, test_encodings)."""
    if encoding == "rate":
        return {}
    scale = {"obs_scale": CARTPOLE_OBS_SCALE} if encoding == "population" else {}
    return {"encoding": encoding, **scale}


MORE = [pytest.mark.slow, pytest.mark.configs]  # beyond the default run (tests/baselines/conftest)
CASES = [(k, t, "lif", "rate") for k in KINDS for t in ("ff", "rnn")]
CASES += [("snn-stdp-soft", "rnn", "lif", "population")]
CASES += [pytest.param(k, "rnn", "if", "rate", marks=MORE) for k in KINDS]
CASES += [pytest.param(k, "ff", "lif", "direct", marks=MORE) for k in KINDS]
CASE_IDS = ["-".join(c.values if hasattr(c, "values") else c) for c in CASES]


@pytest.mark.parametrize(("kind", "topology", "neuron", "encoding"), CASES, ids=CASE_IDS)
def test_throughput_kernel_equals_reference_bit_for_bit(kind, topology, neuron, encoding):
    """60 CartPole steps of live-plastic individuals: the same actions every step and the
    same weights and membrane potentials, bit for bit, and the weights did move."""
    opts = _settings(encoding)
    ref = make_agent(kind, 4, 2, True, topology, neuron, backend="numpy", **opts)
    fast = make_agent(kind, 4, 2, True, topology, neuron, backend="numba", **opts)
    params = _live_population(ref, 21)
    ref.set_params(params)
    fast.set_params(params)
    initial = {k: v.copy() for k, v in ref.net.mats.items()}
    envs = [CartPoleEnv() for _ in range(len(params))]
    obs = np.stack([e.reset(seed=40 + i)[0] for i, e in enumerate(envs)])
    for t in range(60):
        a_ref, a_fast = ref.act(obs), fast.act(obs)
        np.testing.assert_array_equal(a_ref, a_fast, err_msg=f"step {t}")
        for i, env in enumerate(envs):
            o, _, terminated, _, _ = env.step(int(a_ref[i]))
            obs[i] = env.reset()[0] if terminated else o
    for name, w in fast.net.matrices().items():
        np.testing.assert_array_equal(w, ref.net.mats[name], err_msg=name)
        assert not np.array_equal(w, initial[name]), f"{name} did not change"
    for v_ref, v_fast in zip(ref.net.v, fast.net.membranes(), strict=True):
        np.testing.assert_array_equal(v_fast, v_ref)
    np.testing.assert_array_equal(ref.diverged_at, fast.diverged_at)
    if kind == "snn-stdp-soft":  # the clipped factors were reached
        bound = 1 / stdp_inverse_bounds(ref.layout)["W2"]
        assert (np.abs(ref.net.mats["W2"]) > bound).any()


def _single_kernel_weights(agent, params: np.ndarray, steps: int, seeds: list[int]):
    """Run the latency kernel for up to ``steps`` steps: ``(lifespans, diverged, weights)``;
    the kernel updates its flat ``Wᵀ`` rows in place, here unpacked to ``{"W1": (P, post,
    pre), ...}``."""
    w, r, cw, cr, sizes, woff, roff = _matrices(agent, params)
    n = len(params)
    life, term, div = np.zeros(n, np.int64), np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    s = agent.snn
    consts = snn_constants(s, s.observation_size(int(sizes[0])))
    rec = any(g.recurrent for g in agent.layout.groups)
    _snn_lifetimes(RULE_CODES[agent.rule], rec, w, r, cw, cr, sizes, woff, roff,
                   int(s.substeps), consts, stdp_bound_table(agent.layout),
                   cartpole_initial_states(seeds), step_limit(steps, 10**7), life, term, div,
                   np.zeros((n, 0), np.int64))  # fmt: skip
    ff = [g for g in agent.layout.groups if not g.recurrent]
    rc = [g for g in agent.layout.groups if g.recurrent]
    out = {}
    for groups, flat, offsets in ((ff, w, woff), (rc, r, roff)):
        for g, off in zip(groups, offsets, strict=False):
            post, pre = g.shape
            out[g.name] = np.swapaxes(flat[:, off : off + pre * post].reshape(n, pre, post), 1, 2)
    return life, div, out


@pytest.mark.parametrize(("kind", "topology", "neuron", "encoding"), CASES, ids=CASE_IDS)
def test_latency_kernel_weights_equal_reference_bit_for_bit(kind, topology, neuron, encoding):
    """The latency kernel's sparse updates leave the weights the numpy reference computes on
    Gymnasium's CartPole over the same lifetime (up to 80 steps), bit for bit."""
    agent = make_agent(kind, 4, 2, True, topology, neuron, backend="numpy",
                       **_settings(encoding))  # fmt: skip
    params = _live_population(agent, 22)
    seeds = list(range(60, 60 + len(params)))
    life, div, weights = _single_kernel_weights(agent, params, 80, seeds)
    assert life.max() > 20 and not div.any()  # more than the first few steps, all finite
    changed = set()
    for p in range(len(params)):
        env = CartPoleEnv()
        obs, _ = env.reset(seed=seeds[p])
        agent.set_params(params[p])
        initial = {k: v.copy() for k, v in agent.net.mats.items()}
        for _ in range(life[p]):
            obs, _, _, _, _ = env.step(agent.act(obs))
        for g in agent.layout.groups:
            np.testing.assert_array_equal(weights[g.name][p], agent.net.mats[g.name][0],
                                          err_msg=f"{g.name} of individual {p}")  # fmt: skip
            if not np.array_equal(agent.net.mats[g.name], initial[g.name]):
                changed.add(g.name)
    assert changed == {g.name for g in agent.layout.groups}  # every matrix's update ran


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("topology", ["ff", "rnn"])
def test_latency_kernel_equals_throughput_kernel_and_reference(kind, topology):
    """The shared checks of every kind (long balancing lifetimes, random and diverging
    individuals; per-step actions against the numpy reference)."""
    check_single_equals_throughput(kind, topology, "lif")
    check_single_actions_equal_reference(kind, topology, "lif")


@pytest.mark.parametrize("kind", KINDS)
def test_kernels_agree_on_random_lifetimes(kind):
    """Random live-plastic individuals to H = 300: throughput (two block widths), latency
    kernel and the numpy agent on Gymnasium give the same lifespans."""
    agent = make_agent(kind, 4, 2, True, "rnn", **cartpole_options(kind))
    params = _live_population(agent, 23, n=10)
    seeds = list(range(10))
    a = cartpole_lifetimes(agent, params, 300, seeds=seeds, block=16)
    b = cartpole_lifetimes(agent, params, 300, seeds=seeds, block=3)
    single, _, _ = _single_kernel_weights(agent, params, 300, seeds)
    np.testing.assert_array_equal(a.lifespan, b.lifespan)
    np.testing.assert_array_equal(a.lifespan, single)
    for p in (0, 9):
        env = CartPoleEnv()
        obs, _ = env.reset(seed=seeds[p])
        agent.set_params(params[p])
        lived = 0
        while lived < 300:
            obs, _, terminated, _, _ = env.step(agent.act(obs))
            lived += 1
            if terminated:
                break
        assert a.lifespan[p] == lived


# ---------------------------------------------------------------- training and setups


@pytest.mark.parametrize("kind", KINDS)
def test_timegen_train_runs_and_its_checkpoints_load_and_evaluate(kind, tmp_path):
    args = _train(tmp_path, "--population", "4", "--generations", "2", "--executor", "serial",
                  "--hidden", "4,4", agent=kind, horizon="20")  # fmt: skip
    assert main(args) == 0
    for which in ("mean", "best"):
        ckpt = load_checkpoint(tmp_path / f"agent_{which}.npz", kind=kind, es_params=which)
        agent = ckpt.make_agent()
        assert agent.kind == kind and agent.rule == kind.removeprefix("snn-")
        assert agent.snn.obs_scale is not None  # trained as an SNN: CartPole's input scale
        agent.set_params(ckpt.params)
        assert agent.act(np.zeros(4)) in (0, 1)
        path = str(tmp_path / f"agent_{which}.npz")
        for frozen in ([], ["--frozen"]):  # the scorer's plugin loads the kind, and its twin
            assert main(["evaluate", path, "--episodes", "1", "--max-lifetime", "50", *frozen]) == 0


def test_unknown_kind_is_still_refused_by_train(tmp_path, capsys):
    assert main(_train(tmp_path, agent="snn-oja-avg")) == 2
    assert "unknown agent kind 'snn-oja-avg'" in capsys.readouterr().err


def test_rule_form_setups_replace_one_paper_kind_each():
    assert set(RULE_FORM_SETUPS) == {"snn-oja-as-printed", "stdp-soft-bound"}
    for setup, swap in RULE_FORM_SETUPS.items():
        ((old, new),) = swap.items()
        assert old in PAPER_KINDS and RULE_FORM_KINDS[new] == old
        grid = with_rule_form(CARTPOLE, setup)
        assert grid.kinds == (new,) and grid.name == f"cartpole-{setup}"
        assert (grid.horizons, grid.seeds, grid.es, grid.stop_at) == (
            CARTPOLE.horizons, CARTPOLE.seeds, CARTPOLE.es, CARTPOLE.stop_at
        )  # fmt: skip


def test_rule_form_setup_errors_name_the_choices():
    with pytest.raises(ValueError, match="choose from"):
        with_rule_form(CARTPOLE, "soft-oja")
    with pytest.raises(ValueError, match="none of which"):
        with_rule_form(replace(CARTPOLE, kinds=("ann-oja",), extensions=()), "stdp-soft-bound")


@pytest.mark.parametrize("setup", sorted(RULE_FORM_SETUPS))
def test_a_reduced_rule_form_grid_trains_and_evaluates_its_cells(setup, tmp_path):
    """The reproduction's cell jobs on a tiny rule-form grid: each trains the new kind and
    writes its plastic, frozen and best lifetimes under the new agent name."""
    tiny = replace(CARTPOLE, topologies=("ff",), horizons=(20,), seeds=(0,), generations=2,
                   episodes=1, max_lifetime=200, es=replace(CARTPOLE.es, population=4),
                   hidden=(4, 4))  # fmt: skip
    grid = with_rule_form(tiny, setup)
    (cell,) = grid.cells()
    (tmp_path / "cells").mkdir()  # run_experiment makes it
    timing = run_cell((cell, str(tmp_path), "test"))
    assert timing["generations"] >= 1 and not reproduce.pending(cell, tmp_path)
    for evaluation in ("mean", "frozen", "best"):
        table = read_table(reproduce.cell_file(tmp_path, cell, evaluation))
        assert set(table["agent"]) == {f"{grid.kinds[0]}-ff"} and len(table) == 1
