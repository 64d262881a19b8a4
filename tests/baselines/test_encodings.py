"""SNN observation front ends (``SNNSettings.encoding``): direct current injection and
population coding against hand-computed values, the compiled kernels against the numpy
reference under each, the default (the reference SNN, the screen's choice), and checkpoints
without the field loading as rate coding."""

import json
from pathlib import Path

import numpy as np
import pytest

from tests.baselines.options import CARTPOLE_OBS_SCALE, PRE_SCREEN
from tests.baselines.test_checkpoint import _rewrite
from tests.baselines.test_kernels import (
    check_lifetimes_equal_reference,
    check_steps_equal_reference,
)
from tests.baselines.test_kernels_single import (
    check_single_actions_equal_reference,
    check_single_equals_throughput,
)
from tests.baselines.test_rate_scale import _metadata
from timegen.baselines import load_checkpoint, make_agent, neurons, save_checkpoint, snn_screen
from timegen.baselines.agent_training import TrainConfig
from timegen.baselines.networks import SNN_RULES
from timegen.baselines.reproduce import shipped_checkpoints
from timegen.baselines.shipping import SCREEN_PREFIX

CONFIGS = [(f"snn-{rule}", topology, "lif") for rule in SNN_RULES for topology in ("ff", "rnn")]
CONFIGS += [("snn-stdp", "ff", "if"), ("snn-oja", "rnn", "if")]
"""``(kind, topology, neuron)`` the kernels are checked with under each new encoding: every
rule and topology with LIF neurons, and IF neurons under a spike rule and a rate rule
(direct encoding only: the hand-wired population-coded balancers need the LIF's leak to
live the 1,000 steps the latency test asks for). Population coding, whose layer 0 spikes
like the rate code's, is checked under every rule with LIF neurons, ff and rnn."""
ENCODED = [(*c, "direct") for c in CONFIGS]
POPULATION = [("snn-static", "ff"), ("snn-stdp", "rnn"), ("snn-oja", "ff"), ("snn-abcd", "rnn")]
ENCODED += [(kind, topology, "lif", "population") for kind, topology in POPULATION]
IDS = ["-".join(c) for c in ENCODED]
DEFAULT_RUN = {
    ("snn-stdp", "ff", "lif", "direct"),
    ("snn-oja", "rnn", "if", "direct"),
    ("snn-static", "ff", "lif", "population"),
    ("snn-abcd", "rnn", "lif", "population"),
}
"""The configurations of the default test run (a spike rule and a rate rule under each new
encoding, both neurons); the others run with ``-m slow`` (``.ci/run`` runs them)."""
CASES = [pytest.param(c, id=i, marks=() if c in DEFAULT_RUN else pytest.mark.slow)
         for c, i in zip(ENCODED, IDS, strict=True)]  # fmt: skip


def _settings(encoding: str) -> dict:
    """The encoding: ``direct`` at the reference's τ_m and gain (its hand-wired balancers
    scale with the gain); ``rate`` and ``population`` at the pre-screen τ_m and gain their
    balancers were tuned at, the population code with CartPole's observation scale (its
    balancers need it to balance)."""
    if encoding == "direct":
        return {"encoding": encoding}
    scale = {"obs_scale": CARTPOLE_OBS_SCALE} if encoding == "population" else {}
    return {**PRE_SCREEN, "encoding": encoding, **scale}


def test_the_default_front_end_is_the_one_the_screens_gate_chose():
    """The reference SNN: ``direct``, 4 sub-steps, τ_m 2, gain 5/3, as in the committed
    ``reproduction/snn-screen/gate.json``."""
    s = neurons.SNNSettings()
    assert (s.encoding, s.substeps, s.tau_m, s.input_gain) == ("direct", 4, 2.0, 5.0 / 3.0)
    screen = Path(__file__).resolve().parents[2] / "reproduction" / "snn-screen"
    gate = json.loads((screen / "gate.json").read_text())["gate"]
    assert gate["passed"] and gate["front_end"] == snn_screen.reference_front_end().name
    assert snn_screen.chosen_front_end(screen) == snn_screen.reference_front_end()
    with pytest.raises(ValueError, match=r"encoding must be one of \('rate', 'direct', 'po"):
        neurons.SNNSettings(encoding="latency")


def test_settings_stored_without_encoding_are_rate_coding():
    """Checkpoints and run identities written before the field existed, or at ``rate`` while
    it was left out there, have no ``encoding``: they are read as ``rate``, and a ``rate``
    run's identity still leaves it out, so those runs resume."""
    rate = neurons.SNNSettings(**PRE_SCREEN).to_dict()
    assert rate["encoding"] == "rate"  # written out: the default is direct now
    old = {k: v for k, v in rate.items() if k != "encoding"}
    assert neurons.stored_settings(old) == rate
    assert neurons.stored_settings({}) == {}  # an ANN's
    assert neurons.identity_settings(rate) == old
    direct = neurons.SNNSettings().to_dict()
    assert neurons.identity_settings(direct) == neurons.stored_settings(direct) == direct


def test_a_rate_agents_copies_are_rate_coded():
    """``make_agent(**spec.to_dict())`` (frozen twins, copies) rebuilds a ``rate`` agent as
    ``rate``, not as the default."""
    agent = make_agent("snn-stdp", 4, 2, True, **PRE_SCREEN)
    agent.set_params(agent.init_params(np.random.default_rng(0)))
    twin = agent.frozen()
    assert twin.snn == agent.snn and twin.sizes[0] == 8


def test_layer_zero_width():
    assert make_agent("snn-static", 4, 2, True).sizes == (4, 32, 32, 2)
    assert make_agent("snn-static", 4, 2, True, encoding="rate").sizes == (8, 32, 32, 2)
    assert make_agent("snn-static", 3, 2, True, encoding="population").sizes == (18, 32, 32, 2)
    assert neurons.SNNSettings().observation_size(4) == 4
    assert neurons.SNNSettings(encoding="rate").observation_size(8) == 4


def test_direct_current_is_the_scaled_signed_observation():
    gains = neurons.SNNSettings(input_gain=4.0, obs_scale=(0.5, 2.0)).input_gains(2)  # 8, 2
    obs = np.array([[0.25, -1.0]])
    np.testing.assert_allclose(neurons.direct_current(obs, gains), [[2.0, -2.0]])
    np.testing.assert_allclose(
        neurons.input_currents(obs, gains, neurons.SNNSettings(encoding="rate")),
        [[2.0, 0.0, 0.0, 2.0]],
    )


def test_population_currents_by_hand():
    """K = 6: centres −1, −0.6, −0.2, 0.2, 0.6, 1, width 0.4; G = 10, obs_scale 2."""
    assert neurons.POPULATION_NEURONS == 6
    gains = neurons.SNNSettings(input_gain=10.0, obs_scale=(2.0, 2.0)).input_gains(2)  # 5
    obs = np.array([[0.1, -5.0]])  # z = 0.05, and -2.5 clipped to -1
    want = [0, 0, 10 * (1 - 0.25 / 0.4), 10 * (1 - 0.15 / 0.4), 0, 0, 10, 0, 0, 0, 0, 0]
    got = neurons.population_current(obs, gains, 10.0)
    np.testing.assert_allclose(got, [want], rtol=1e-6, atol=1e-6)
    settings = neurons.SNNSettings(input_gain=10.0, encoding="population")
    np.testing.assert_array_equal(neurons.input_currents(obs, gains, settings), got)


def test_direct_encoding_feeds_the_first_hidden_layer_through_w1():
    """One sub-step by hand: ``V_1 = gain·W_1 (input_gain·o)``, the LIF gain ``1 − e^{−1/4}``."""
    agent = make_agent("snn-static", 2, 2, True, encoding="direct", substeps=1, input_gain=2.0,
                       tau_m=4.0)  # fmt: skip
    mats = {k: np.zeros((1, *shape)) for k, shape in agent.layout.entries}
    mats["W1"][0, 0] = [1.0, 0.5]
    mats["W1"][0, 1] = [-3.0, 0.0]
    agent.set_params(agent.layout.flatten(mats)[0])
    agent.act(np.array([0.2, 0.4]))
    lif_gain = 1.0 - np.exp(-0.25)
    current = np.array([1.0 * 0.4 + 0.5 * 0.8, -3.0 * 0.4])  # W1 @ (2·o)
    np.testing.assert_allclose(agent.net.v[1][0, :2], lif_gain * current, rtol=1e-6)
    assert agent.net.v[1][0, 2:].max() == 0


@pytest.mark.parametrize("config", CASES)
def test_kernels_equal_reference_per_step(config):
    check_steps_equal_reference(*config[:3], 100, **_settings(config[3]))


@pytest.mark.parametrize("config", CASES)
def test_kernel_lifetimes_equal_reference(config):
    check_lifetimes_equal_reference(*config[:3], **_settings(config[3]))


@pytest.mark.parametrize("config", CASES)
def test_latency_kernel_equals_throughput(config):
    check_single_equals_throughput(*config[:3], **_settings(config[3]))


@pytest.mark.parametrize("config", CASES)
def test_latency_kernel_actions_equal_reference(config):
    check_single_actions_equal_reference(*config[:3], **_settings(config[3]))


def test_a_checkpoint_without_the_field_loads_as_rate_coding(tmp_path):
    """Metadata written before the field existed (no ``encoding``, as in the shipped
    pre-screen checkpoints) gives the rate front end, not the default."""
    agent = make_agent("snn-stdp", 4, 2, True, **PRE_SCREEN)
    params = agent.init_params(np.random.default_rng(0))
    path = save_checkpoint(tmp_path / "a.npz", agent, params, "timegen/CartPole-v1", 200)
    settings = _metadata(path)["settings"]
    _rewrite(path, settings={k: v for k, v in settings.items() if k != "encoding"})
    loaded = load_checkpoint(path).make_agent()
    assert loaded.snn == agent.snn and loaded.sizes[0] == 8
    assert loaded.frozen().snn.encoding == "rate"


def test_a_direct_checkpoint_round_trips(tmp_path):
    agent = make_agent("snn-static", 4, 2, True, encoding="direct", tau_m=2.0)
    params = agent.init_params(np.random.default_rng(0))
    path = save_checkpoint(tmp_path / "d.npz", agent, params, "timegen/CartPole-v1", 200)
    loaded = load_checkpoint(path).make_agent()
    assert (loaded.snn.encoding, loaded.snn.tau_m, loaded.sizes[0]) == ("direct", 2.0, 4)


def test_shipped_snn_checkpoints_keep_their_settings():
    """Every shipped SNN checkpoint of the paper grid has the reference front end and its
    settings read back unchanged; the Ant's, written before the field existed, are rate
    coded (the SNN screen's checkpoints carry their own front ends)."""
    shipped = shipped_checkpoints()
    paths = sorted(p for p in shipped.glob("snn-*.npz") if not p.name.startswith(SCREEN_PREFIX))
    reference = neurons.SNNSettings()
    assert paths
    for path in paths[:6]:
        ckpt = load_checkpoint(path)
        agent = ckpt.make_agent()
        assert (agent.snn.encoding, agent.snn.tau_m, agent.snn.input_gain) == (
            reference.encoding, reference.tau_m, reference.input_gain), path.name  # fmt: skip
        assert agent.spec.settings == ckpt.spec.settings, path.name
    ant = sorted(shipped.glob("ant-snn-*.npz"))
    assert ant
    for path in ant:
        ckpt = load_checkpoint(path)
        assert "encoding" not in _metadata(path)["settings"]
        assert ckpt.make_agent().snn.encoding == "rate", path.name


def test_a_rate_runs_identity_is_as_it_was_before_the_default_changed():
    """A ``rate`` run identifies itself without ``encoding``, as every run did before the
    field existed, so its run folder resumes; a run at the reference front end records it."""
    rate = TrainConfig(agent="snn-static", hidden=(4,), **PRE_SCREEN)
    settings = rate.problem(rate.fitness())["agent"]["settings"]
    assert "encoding" not in settings and settings["tau_m"] == 4.0
    reference = TrainConfig(agent="snn-static", hidden=(4,))
    assert reference.problem(reference.fitness())["agent"]["settings"]["encoding"] == "direct"
