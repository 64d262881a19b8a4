"""Parameters in their own units, spiking input that sees small signals, unbiased decoding.

Known answers are computed by hand from the mapping of ``timegen.baselines.parameters``,
the LIF equation of the paper and the score of ``neurons.output_score``.
"""

import numpy as np
import pytest

from tests.baselines.options import CARTPOLE_OBS_SCALE as CARTPOLE_SCALE
from tests.baselines.options import PRE_SCREEN
from timegen.baselines import AGENTS, make_agent
from timegen.baselines.neurons import (
    SNNSettings,
    decode_continuous,
    decode_discrete,
    encode_observation,
    output_score,
)
from timegen.baselines.parameters import RATES, group_name, to_values


def _theta_with(agent, fill: dict[str, float]) -> np.ndarray:
    """θ ``(1, M)`` with every matrix of group ``name`` set to ``fill[name]``."""
    mats = agent.layout.split(np.zeros((1, agent.num_params)))
    for key, block in mats.items():
        block[...] = fill.get(group_name(key), 0.0)
    return np.concatenate([mats[k].reshape(1, -1) for k, _ in agent.layout.entries], axis=1)


def test_ann_mapping_by_hand():
    agent = make_agent("ann-abcd", 4, 2, True)
    theta = _theta_with(agent, {"W": 0.5, "A": -0.3, "B": 0.2, "C": 1.5, "D": -2.0, "alpha": 3.0})
    m = agent.layout.unflatten(theta)
    np.testing.assert_array_equal(m["W1"], np.float32(0.5))  # ANN weights: value = θ
    for name, want in (("A", -0.3), ("B", 0.2), ("C", 1.5), ("D", -2.0)):
        np.testing.assert_array_equal(m[f"W2.{name}"], np.float32(want))
    np.testing.assert_array_equal(m["W3.alpha"], np.float32(0.003))  # 0.001 · 3.0


def test_snn_mapping_by_hand():
    agent = make_agent("snn-stdp", 4, 2, True, "rnn", **PRE_SCREEN)
    theta = _theta_with(agent, {"W": 1.0, "A_plus": 2.0, "A_minus": -5.0})
    m = agent.layout.unflatten(theta)
    # W1 has 8 presynaptic neurons (two per observation), W2/W3 and R1 have 32
    np.testing.assert_array_equal(m["W1"], np.float32(6.0 / np.sqrt(8.0)))
    np.testing.assert_array_equal(m["W2"], np.float32(6.0 / np.sqrt(32.0)))
    np.testing.assert_array_equal(m["R1"], np.float32(6.0 / np.sqrt(32.0)))
    np.testing.assert_array_equal(m["R3"], np.float32(6.0 / np.sqrt(2.0)))  # 2 outputs
    np.testing.assert_array_equal(m["W1.A_plus"], np.float32(0.002))
    np.testing.assert_array_equal(m["W1.A_minus"], np.float32(0.0))  # negative θ: no rate


@pytest.mark.parametrize("kind", sorted(AGENTS))
def test_rates_never_negative(kind):
    """For any θ, however wild, every rate is >= 0 (so STDP's signs are the paper's)."""
    agent = make_agent(kind, 4, 2, True, "rnn")
    rng = np.random.default_rng(3)
    theta = rng.normal(0.0, 1e3, (16, agent.num_params))
    theta[0] = -np.inf
    theta[1] = -1e300
    with np.errstate(over="ignore"):  # weights of θ = ±1e300 overflow float32, as they should
        mats = agent.layout.unflatten(theta)
    for key, values in mats.items():
        if group_name(key) in RATES:
            assert (values >= 0).all(), key
            assert (values[:2] == 0).all(), key


def test_rate_mapping_rejects_no_theta():
    with pytest.raises(ValueError, match="non-negative"):
        make_agent("ann-oja", 4, 2, True).layout.flatten(
            {
                k: -np.ones((1, *s)) if "alpha" in k else np.zeros((1, *s))
                for k, s in make_agent("ann-oja", 4, 2, True).layout.entries
            }
        )
    assert to_values("W1.eta", np.array([[-1.0, 2.0]]), "snn").tolist() == [[0.0, 0.002]]


def test_small_observation_spikes():
    """A nearly balanced pole (θ = 0.02 rad) makes its input neuron spike within one step.

    Scaled by 0.21, the current is 20 · 0.02/0.21 = 1.905; the LIF membrane from rest
    after n sub-steps is 1.905 (1 − e^{−n/4}): 0.421, 0.750, 1.007 > V_th at n = 3.
    Unscaled (the old encoding) the current 0.4 never reaches V_th = 1.
    """
    settings = SNNSettings(obs_scale=CARTPOLE_SCALE, **PRE_SCREEN)
    current = encode_observation(np.array([[0.0, 0.0, 0.02, 0.0]]), settings.input_gains(4))
    np.testing.assert_allclose(current[0, 2], 20 * 0.02 / 0.21, rtol=1e-6)
    assert current[0, 6] == 0  # the negative-part neuron of the angle is silent
    agent = make_agent("snn-static", 4, 2, True, obs_scale=CARTPOLE_SCALE, **PRE_SCREEN)
    agent.set_params(np.zeros(agent.num_params))
    agent.act(np.array([0.0, 0.0, 0.02, 0.0], np.float32))
    assert agent.net.spikes[0][0, 2] == 0  # 3rd sub-step spiked and reset; 4th: 0.421 again
    v = np.float32(0.0)
    decay, gain, _ = settings.membrane_coefficients()
    fired = []
    for _ in range(4):
        v = decay * v + gain * np.float32(current[0, 2])
        fired.append(bool(v > 1))
        v = np.float32(0.0) if v > 1 else v
    assert fired == [False, False, True, False]
    unscaled = encode_observation(np.array([[0.0, 0.0, 0.02, 0.0]]), SNNSettings().input_gains(4))
    assert unscaled[0, 2] * settings.r_m < settings.v_th  # the old dead zone: never spikes


def test_obs_scale_is_checked():
    with pytest.raises(ValueError, match="obs_scale"):
        SNNSettings(obs_scale=(1.0, 0.0))
    with pytest.raises(ValueError, match="4 components"):
        SNNSettings(obs_scale=CARTPOLE_SCALE).input_gains(3)


def test_decoder_breaks_ties_by_membrane():
    counts = np.array([[0, 0], [0, 0], [4, 4], [2, 1], [1, 2]], np.float32)
    v = np.array([[0.2, 0.7], [0.5, -0.1], [1.3, 2.5], [-3.0, 0.9], [0.0, 0.0]], np.float32)
    score = output_score(counts, v)
    np.testing.assert_allclose(score[0], [0.5 * 0.2 / 1.2, 0.5 * 0.7 / 1.7], rtol=1e-6)
    # silent tie -> the one closer to firing; saturated tie -> the one driven harder;
    # a spike more always wins whatever the potentials
    assert decode_discrete(score).tolist() == [1, 0, 1, 0, 1]
    a = decode_continuous(score, substeps=4)
    np.testing.assert_allclose(a[:, 0], (score[:, 0] - score[:, 1]) / 5, rtol=1e-6)
    assert (np.abs(decode_continuous(output_score(counts, 1e30 * v), 4)) < 1).all()


def test_silent_outputs_are_not_action_zero():
    """An SNN whose outputs never fire still acts on its membranes, both ways."""
    agent = make_agent("snn-static", 4, 2, True, obs_scale=CARTPOLE_SCALE, **PRE_SCREEN)
    mats = {k: np.zeros((2, *s)) for k, s in agent.layout.entries}
    mats["W1"][:, 0, 2] = 3.0  # hidden_0 fires for a positive angle
    mats["W2"][:, 0, 0] = 3.0
    mats["W3"][0, 1, 0] = 0.1  # individual 0: output 1 gets a sub-threshold push
    mats["W3"][1, 0, 0] = 0.1  # individual 1: output 0 does
    agent.set_params(agent.layout.flatten(mats))
    obs = np.tile(np.array([0.0, 0.0, 0.1, 0.0], np.float32), (2, 1))
    actions = [agent.act(obs) for _ in range(5)][-1]
    assert agent.net.spikes[-1].sum() == 0  # the outputs stayed silent
    assert actions.tolist() == [1, 0]


STATIC_MORE = [pytest.mark.slow, pytest.mark.configs]  # a static kind has no rule to blow up


@pytest.mark.parametrize(
    "kind", [pytest.param(k, marks=STATIC_MORE) if "static" in k else k for k in sorted(AGENTS)]
)
@pytest.mark.parametrize("topology", ["ff", "rnn"])
@pytest.mark.parametrize(
    "length", [2_000, pytest.param(10_000, marks=pytest.mark.slow, id="10000-slow")]
)
def test_fresh_agents_stay_finite(kind, topology, length):
    """θ₀ and 16 σ = 0.1 perturbations of it run ``length`` steps with finite weights
    (2,000 by default, 10,000 behind ``-m slow``).

    The observations sweep CartPole's ranges (a pole that falls would end the lifetime
    within ~10 steps, so they are fed directly), keeping every rule active.
    """
    options = {"obs_scale": CARTPOLE_SCALE} if kind.startswith("snn") else {}
    agent = make_agent(kind, 4, 2, True, topology, backend="numba", **options)
    rng = np.random.default_rng(7)
    theta = agent.init_params(rng)
    agent.set_params(theta + 0.1 * rng.standard_normal((16, theta.size)))
    agent.reset(0)
    steps = np.arange(length)[:, None, None]
    phase = rng.uniform(0, 2 * np.pi, (1, 16, 4))
    obs = (np.array(CARTPOLE_SCALE) * np.sin(0.01 * steps * np.arange(1, 5) + phase)).astype(
        np.float32
    )
    for o in obs:
        agent.act(o)
    assert not agent.diverged.any()
    for key, w in agent.net.matrices().items():
        assert np.isfinite(w).all(), key
