"""IF/LIF membranes against their closed-form solutions under constant input current."""

import math

import numpy as np
import pytest

from timegen.baselines import neurons
from timegen.baselines.neurons import SNNSettings


def run_membrane(settings: SNNSettings, current: float, steps: int):
    """Membrane trace and spike steps (1-based) of one neuron under a constant current."""
    v = np.full((1, 1), settings.v_rest, np.float32)
    trace, spikes = [], []
    for n in range(1, steps + 1):
        v = neurons.membrane_step(v, np.full((1, 1), current, np.float32), settings)
        s, v_after = neurons.fire(v, settings.v_th, settings.v_rest)
        trace.append(float(v[0, 0]))
        if s[0, 0]:
            spikes.append(n)
        v = v_after
    return np.array(trace), spikes


def test_lif_follows_closed_form_below_threshold():
    s = SNNSettings(neuron="lif", tau_m=5.0, r_m=2.0, v_rest=-0.5, v_th=100.0, dt=0.5)
    current = 1.5
    trace, spikes = run_membrane(s, current, 60)
    t = s.dt * np.arange(1, 61)
    # V(t) = v_rest + R I (1 − e^{−t/τ}) from V(0) = v_rest
    closed = s.v_rest + s.r_m * current * (1 - np.exp(-t / s.tau_m))
    np.testing.assert_allclose(trace, closed, rtol=1e-5, atol=1e-6)
    assert spikes == []


def test_if_follows_closed_form_below_threshold():
    s = SNNSettings(neuron="if", tau_m=5.0, r_m=2.0, v_th=100.0, dt=0.5)
    trace, _ = run_membrane(s, 1.5, 60)
    t = s.dt * np.arange(1, 61)
    np.testing.assert_allclose(trace, s.r_m * 1.5 * t / s.tau_m, rtol=1e-5)  # V = R I t / τ


@pytest.mark.parametrize("neuron", ["if", "lif"])
def test_spike_times_match_closed_form(neuron):
    s = SNNSettings(neuron=neuron, tau_m=4.0, r_m=1.0, v_th=1.0, dt=1.0)
    current = 1.7
    _, spikes = run_membrane(s, current, 100)
    if neuron == "if":
        t_star = s.tau_m * s.v_th / (s.r_m * current)  # R I t / τ = V_th
    else:
        t_star = -s.tau_m * math.log(1 - s.v_th / (s.r_m * current))  # R I (1 − e^{−t/τ}) = V_th
    period = math.floor(t_star / s.dt) + 1  # first sub-step with V > V_th, then reset to rest
    assert spikes == list(range(period, 101, period))


def test_encode_and_decode():
    obs = np.array([[0.5, -0.25]], np.float32)
    gains = np.float32([4.0, 4.0])
    np.testing.assert_allclose(neurons.encode_observation(obs, gains), [[2.0, 0.0, 0.0, 1.0]])
    scaled = neurons.SNNSettings(input_gain=4.0, obs_scale=(0.5, 2.0)).input_gains(2)
    np.testing.assert_allclose(neurons.encode_observation(obs, scaled), [[4.0, 0.0, 0.0, 0.5]])
    assert neurons.decode_discrete(np.array([[1, 3, 3]])).tolist() == [1]  # counts, V = 0
    # counts (4, 1 | 0, 3) with resting membranes: ((4 − 0)/5, (1 − 3)/5)
    score = neurons.output_score(np.float32([[4, 1, 0, 3]]), np.zeros((1, 4), np.float32))
    np.testing.assert_allclose(neurons.decode_continuous(score, 4), [[0.8, -0.4]])


def test_settings_validate():
    with pytest.raises(ValueError, match="neuron"):
        SNNSettings(neuron="hh")
    with pytest.raises(ValueError, match="substeps"):
        SNNSettings(substeps=0)
