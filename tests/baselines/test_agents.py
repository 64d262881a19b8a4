"""The agent interface: registry, parameters, single vs batched form, divergence, long runs."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from timegen.baselines import AGENTS, make_agent

KINDS = [
    "ann-static", "ann-hebbian", "ann-oja", "ann-abcd",
    "snn-static", "snn-stdp", "snn-oja", "snn-abcd",
]  # fmt: skip


def test_registry_has_every_kind():
    assert sorted(AGENTS) == sorted(KINDS)
    for kind, cls in AGENTS.items():
        assert cls.kind == kind
        assert cls.family == kind.split("-")[0]


def test_unknown_kind_and_bad_arguments():
    with pytest.raises(ValueError, match="unknown agent kind"):
        make_agent("ann-foo", 4, 2, True)
    with pytest.raises(ValueError, match="topology"):
        make_agent("ann-oja", 4, 2, True, topology="lstm")
    with pytest.raises(TypeError, match="no settings"):
        make_agent("ann-oja", 4, 2, True, substeps=3)
    agent = make_agent("ann-oja", 4, 2, True)
    with pytest.raises(ValueError, match="params must be shaped"):
        agent.set_params(np.zeros(agent.num_params + 1))


def test_parameter_layout_round_trip(agent_config):
    kind, topology, neuron = agent_config
    agent = make_agent(kind, 4, 2, True, topology, neuron)
    params = agent.init_population(np.random.default_rng(0), 3)
    mats = agent.layout.unflatten(params)
    assert all(m.shape[0] == 3 for m in mats.values())
    theta = agent.layout.flatten(mats)  # values -> θ -> the same float32 values
    np.testing.assert_allclose(theta, params, rtol=1e-6, atol=1e-12)
    for key, values in agent.layout.unflatten(theta).items():
        np.testing.assert_array_equal(values, mats[key], err_msg=key)
    assert agent.num_params == params.shape[1]


def test_single_and_batched_forms_agree(agent_config):
    kind, topology, neuron = agent_config
    rng = np.random.default_rng(1)
    batched = make_agent(kind, 4, 2, True, topology, neuron)
    single = make_agent(kind, 4, 2, True, topology, neuron)
    params = batched.init_population(rng, 3)
    batched.set_params(params)
    single.set_params(params[1])
    batched.reset(0)
    single.reset(0)
    for _ in range(30):
        obs = rng.normal(size=(3, 4)).astype(np.float32) * 0.5
        a = batched.act(obs)
        b = single.act(obs[1])
        assert isinstance(b, int)
        assert a[1] == b


def _valid(action, agent) -> bool:
    if agent.discrete:
        return np.issubdtype(np.asarray(action).dtype, np.integer) and np.all(
            (action >= 0) & (action < agent.action_dim)
        )
    action = np.asarray(action)
    return action.dtype == np.float32 and np.all(np.abs(action) <= 1) and np.isfinite(action).all()


@pytest.mark.slow
def test_runs_10000_cartpole_steps(agent_config):
    """Random parameters, 10,000 steps of one lifetime (the env resets when the pole falls).

    A soak test: the numba path is held equal to the numpy one step by step on CartPole in
    ``test_kernels.py`` and on Ant's shapes in :func:`test_numba_equals_numpy_on_ant_shapes`.
    """
    kind, topology, neuron = agent_config
    agent = make_agent(kind, 4, 2, True, topology, neuron, backend="numba")
    agent.set_params(agent.init_population(np.random.default_rng(2), 2))
    envs = [CartPoleEnv(), CartPoleEnv()]
    obs = np.stack([e.reset(seed=i)[0] for i, e in enumerate(envs)])
    for _ in range(10_000):
        actions = agent.act(obs)
        assert _valid(actions, agent)
        for i, env in enumerate(envs):
            o, _, terminated, _, _ = env.step(int(actions[i]))
            obs[i] = env.reset()[0] if terminated else o
    assert agent.steps == 10_000


def _ant_env():
    try:
        import timegen  # noqa: F401  (registers timegen/ ids)

        return gym.make("timegen/Ant-v5")
    except Exception:  # the timegen id is optional here
        return gym.make("Ant-v5")


@pytest.mark.slow
def test_runs_1000_ant_steps(agent_config):
    """A soak test on the Ant env (see :func:`test_numba_equals_numpy_on_ant_shapes`)."""
    kind, topology, neuron = agent_config
    env = _ant_env()
    obs_dim, action_dim = env.observation_space.shape[0], env.action_space.shape[0]
    assert (obs_dim, action_dim) == (105, 8)
    agent = make_agent(kind, obs_dim, action_dim, False, topology, neuron, backend="numba")
    agent.set_params(agent.init_params(np.random.default_rng(3)))
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        action = agent.act(obs)
        assert action.shape == (8,) and _valid(action, agent)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()


def test_numba_equals_numpy_on_ant_shapes(agent_config):
    """105 observations, 8 continuous actions: the same actions and weights from both
    backends, every action valid, and every step counted."""
    kind, topology, neuron = agent_config
    ref = make_agent(kind, 105, 8, False, topology, neuron, backend="numpy")
    fast = make_agent(kind, 105, 8, False, topology, neuron, backend="numba")
    params = ref.init_population(np.random.default_rng(3), 2)
    ref.set_params(params)
    fast.set_params(params)
    rng = np.random.default_rng(4)
    for t in range(20):
        obs = rng.normal(size=(2, 105))
        a_ref, a_fast = ref.act(obs), fast.act(obs)
        assert a_fast.shape == (2, 8) and _valid(a_fast, fast)
        np.testing.assert_array_equal(a_ref, a_fast, err_msg=f"step {t}")
    for name, w in fast.net.matrices().items():
        np.testing.assert_array_equal(ref.net.mats[name], w, err_msg=name)
    assert fast.steps == ref.steps == 20


def test_ant_numpy_reference_runs():
    """The numpy path on Ant's shapes (the numba path is held equal to it elsewhere)."""
    rng = np.random.default_rng(4)
    for kind in KINDS:
        agent = make_agent(kind, 105, 8, False, "rnn")
        agent.set_params(agent.init_population(rng, 2))
        for _ in range(5):
            actions = agent.act(rng.normal(size=(2, 105)))
            assert actions.shape == (2, 8) and _valid(actions, agent)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_divergence_is_recorded_and_actions_stay_valid(backend):
    agent = make_agent("ann-oja", 4, 2, True, backend=backend)
    rng = np.random.default_rng(5)
    params = agent.init_population(rng, 3)
    alpha = np.concatenate(
        [k.endswith("alpha") * np.ones(r * c) for k, (r, c) in agent.layout.entries]
    )
    params[1] = np.where(alpha > 0, 1e12, params[1])  # individual 1 blows up
    agent.set_params(params)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning from NaN arithmetic either
        for _ in range(50):
            actions = agent.act(rng.normal(size=(3, 4)))
            assert _valid(actions, agent)
    assert agent.diverged_at[0] == -1 and agent.diverged_at[2] == -1
    assert 0 < agent.diverged_at[1] < 10
    assert agent.diverged.tolist() == [False, True, False]
    agent.reset()
    assert (agent.diverged_at == -1).all()


def test_continuous_actions_in_range():
    rng = np.random.default_rng(6)
    for kind in ("ann-abcd", "snn-abcd"):
        agent = make_agent(kind, 3, 2, False)
        agent.set_params(agent.init_population(rng, 4) * 3)
        for _ in range(20):
            a = agent.act(rng.normal(size=(4, 3)) * 5)
            assert a.shape == (4, 2) and _valid(a, agent)


def test_spec_rebuilds_the_agent():
    agent = make_agent("snn-stdp", 4, 2, True, "rnn", "if", substeps=3, tau_plus=2.0)
    again = make_agent(**agent.spec.to_dict())
    assert again.spec == agent.spec
    assert again.snn.substeps == 3 and again.neuron == "if"
