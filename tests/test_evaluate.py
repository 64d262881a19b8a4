"""evaluate(): every path an agent can take gives the same lifetimes table."""

import numpy as np
import pytest

from tests.controllers import balancing_params
from timegen.baselines import make_agent
from timegen.evaluate import _batched, _identity, _sequential, evaluate

CARTPOLE = "timegen/CartPole-v1"


def ids(name, episodes, max_lifetime, horizon=100):
    return [_identity(name, CARTPOLE, horizon, 0, 0, e, max_lifetime) for e in range(episodes)]


@pytest.mark.parametrize(
    ("kind", "topology"), [("ann-oja", "ff"), ("ann-abcd", "rnn"), ("snn-stdp", "ff")]
)
def test_kernel_batched_and_sequential_paths_agree(kind, topology):
    agent = make_agent(kind, 4, 2, True, topology=topology)
    for seed in range(3):
        agent.set_params(agent.init_params(np.random.default_rng(seed)))
        kernel = evaluate(agent, CARTPOLE, 100, episodes=4, seed=0, max_lifetime=3000, name=kind)
        batched = _batched(agent, CARTPOLE, ids(kind, 4, 3000), 100, 3000, False)
        agent.set_params(agent.params[0])
        sequential = _sequential(agent, CARTPOLE, ids(kind, 4, 3000), 100, 3000, False)
        assert kernel.equals(batched), (kind, seed)
        assert kernel.equals(sequential), (kind, seed)


def test_a_balancing_snn_is_censored_at_max_lifetime():
    agent = make_agent("snn-stdp", 4, 2, True)
    agent.set_params(balancing_params(agent))
    table = evaluate(agent, CARTPOLE, 400, episodes=2, max_lifetime=50_000)
    assert table["censored"].all() and (table["lifespan"] == 50_000).all()
    assert (table["return_within_h"] == 400).all() and (table["return_beyond_h"] == 49_600).all()


def test_divergence_is_a_failure_at_its_step():
    agent = make_agent("ann-hebbian", 4, 2, True)
    params = agent.init_params(np.random.default_rng(0))
    layout = dict(agent.layout.entries)
    assert layout  # an agent has matrices
    params = params * 1e30  # weights overflow float32 in the first forward pass
    agent.set_params(params)
    kernel = evaluate(agent, CARTPOLE, 100, episodes=2, max_lifetime=1000)
    batched = _batched(agent, CARTPOLE, ids("ann-hebbian", 2, 1000), 100, 1000, False)
    assert kernel["diverged"].all() and not kernel["censored"].any()
    assert (kernel["lifespan"] == kernel["diverged_at"]).all()
    assert kernel[["lifespan", "diverged", "diverged_at"]].equals(
        batched[["lifespan", "diverged", "diverged_at"]]
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"horizon": None}, "training horizon"),
        ({"episodes": 0}, "episodes must be"),
        ({"env_id": "timegen/Nope-v0"}, "unknown timegen env id"),
        ({"max_lifetime": 0}, "max_lifetime must be"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    agent = make_agent("ann-oja", 4, 2, True)
    agent.set_params(agent.init_params(np.random.default_rng(0)))
    args = {"env_id": CARTPOLE, "horizon": 100, "episodes": 1, **kwargs}
    with pytest.raises((TypeError, ValueError), match=message):
        evaluate(agent, **args)
