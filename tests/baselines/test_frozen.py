"""The frozen twin (plasticity switched off, everything else kept): which entries of θ are
rates, the twin of a hand-wired plastic agent equals the static kind with the same weights
step for step, and loading a twin through the plugin interface."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import timegen.agents as core_agents
from tests.baselines.options import pre_screen
from timegen.agents import AgentLoadError, load_agent
from timegen.baselines import AGENTS, make_agent
from timegen.baselines.checkpoint import load_checkpoint
from timegen.baselines.networks import ANN_RULES, SNN_RULES

SHIPPED = Path(__file__).resolve().parents[2] / "baselines" / "checkpoints"
HIDDEN = (3,)
"""One hidden layer of 3: the synapse counts below are small enough to count by hand."""
SYNAPSES = {
    # ANN: 4 inputs -> 3 -> 2 outputs; rnn adds R1 (3×3) and R2 (2×2)
    ("ann", "ff"): 4 * 3 + 3 * 2,
    ("ann", "rnn"): 4 * 3 + 3 * 2 + 3 * 3 + 2 * 2,
    # SNN: 8 input neurons (each observation component split into + and −) -> 3 -> 2
    ("snn", "ff"): 8 * 3 + 3 * 2,
    ("snn", "rnn"): 8 * 3 + 3 * 2 + 3 * 3 + 2 * 2,
}
RATES_PER_SYNAPSE = {"static": 0, "hebbian": 1, "oja": 1, "abcd": 1, "stdp": 2}
"""α (Hebbian, Oja, ABCD), η (rate Oja) or A₊ and A₋ (STDP); ABCD's A–D are not rates."""
PLASTIC = [(f, r, t) for f, rules in (("ann", ANN_RULES), ("snn", SNN_RULES)) for r in rules
           if r != "static" for t in ("ff", "rnn")]  # fmt: skip


def _hand_wired(family: str, rule: str, topology: str, discrete: bool = False):
    """A plastic agent with weights and coefficients drawn by hand and every rate well above
    0 (so its weights do change), and the static kind holding the same initial weights."""
    rng = np.random.default_rng(7)
    plastic = make_agent(f"{family}-{rule}", 4, 2, discrete, topology, hidden=HIDDEN)
    values = {}
    for key, shape in plastic.layout.entries:
        name = key.split(".")[-1] if "." in key else "W"
        if name in ("alpha", "eta", "A_plus", "A_minus"):
            values[key] = np.full((1, *shape), 0.5)  # a strong rate
        else:
            values[key] = rng.normal(0.0, 1.0, (1, *shape))
    plastic.set_params(plastic.layout.flatten(values)[0])
    static = make_agent(f"{family}-static", 4, 2, discrete, topology, hidden=HIDDEN)
    weights = {key: values[key] for key, _ in static.layout.entries}
    static.set_params(static.layout.flatten(weights)[0])
    return plastic, static


def _actions(agent, observations: np.ndarray) -> np.ndarray:
    agent.reset(0)
    return np.stack([np.asarray(agent.act(obs), dtype=np.float64) for obs in observations])


@pytest.mark.parametrize(("family", "rule", "topology"), PLASTIC,
                         ids=[f"{f}-{r}-{t}" for f, r, t in PLASTIC])  # fmt: skip
def test_the_frozen_twin_equals_the_static_kind_step_for_step(family, rule, topology):
    plastic, static = _hand_wired(family, rule, topology)
    observations = np.random.default_rng(3).normal(0.0, 1.0, (200, 4))
    twin = _actions(plastic.frozen(), observations)
    np.testing.assert_array_equal(twin, _actions(static, observations))
    assert not np.array_equal(_actions(plastic, observations), twin)  # plasticity did act


@pytest.mark.parametrize("kind", sorted(AGENTS))
@pytest.mark.parametrize("topology", ["ff", "rnn"])
def test_the_rate_mask_marks_each_kinds_rates(kind, topology):
    agent = make_agent(kind, 4, 2, True, topology, hidden=HIDDEN, **pre_screen(kind))
    family, rule = kind.split("-")
    synapses = SYNAPSES[(family, topology)]
    coefficients = len((ANN_RULES if family == "ann" else SNN_RULES)[rule])
    assert agent.num_params == synapses * (1 + coefficients)
    assert agent.rate_mask.sum() == synapses * RATES_PER_SYNAPSE[rule]
    theta = np.arange(1.0, agent.num_params + 1.0)
    frozen = agent.layout.split(agent.frozen_params(theta)[None])
    for key, block in agent.layout.split(theta[None]).items():
        rate = key.split(".")[-1] in ("alpha", "eta", "A_plus", "A_minus")
        np.testing.assert_array_equal(frozen[key], 0.0 * block if rate else block, err_msg=key)


@pytest.mark.parametrize("kind", ["ann-static", "snn-static"])
def test_a_static_kinds_twin_is_itself(kind):
    agent = make_agent(kind, 4, 2, False, "rnn", hidden=HIDDEN)
    agent.set_params(agent.init_params(np.random.default_rng(0)))
    twin = agent.frozen()
    np.testing.assert_array_equal(twin.params, agent.params)
    observations = np.random.default_rng(1).normal(0.0, 1.0, (50, 4))
    np.testing.assert_array_equal(_actions(twin, observations), _actions(agent, observations))


def test_load_agent_frozen_gives_the_checkpoints_twin():
    path = SHIPPED / "ann-oja-ff-h800-s0.npz"
    twin = load_agent("ann-oja", path, "timegen/CartPole-v1", 800, frozen=True)
    plastic = load_agent("ann-oja", path, "timegen/CartPole-v1", 800)
    expected = load_checkpoint(path).make_agent(frozen=True)
    np.testing.assert_array_equal(twin.params, expected.params)
    assert (twin.params[:, plastic.rate_mask] == 0).all()
    assert (plastic.params[:, plastic.rate_mask] > 0).any()
    keep = ~plastic.rate_mask
    np.testing.assert_array_equal(twin.params[:, keep], plastic.params[:, keep])


def test_an_agent_without_a_twin_cannot_be_loaded_frozen(monkeypatch):
    class Opaque:
        kinds = ("opaque",)

        def load(self, kind, checkpoint, env_id, horizon, expect):
            return object()

    monkeypatch.setattr(core_agents, "agent_kinds", lambda: {"opaque": Opaque()})
    assert load_agent("opaque", Path("x.npz"), "timegen/CartPole-v1", 100) is not None
    with pytest.raises(AgentLoadError, match="offers no frozen twin"):
        load_agent("opaque", Path("x.npz"), "timegen/CartPole-v1", 100, frozen=True)
