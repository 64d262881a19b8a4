"""evaluate(): every path an agent can take gives the same lifetimes table."""

from pathlib import Path

import numpy as np
import pytest

from tests.controllers import balancing_params
from timegen.baselines import make_agent
from timegen.baselines.checkpoint import load_checkpoint
from timegen.evaluate import AgentError, _batched, _identity, _sequential, evaluate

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
    assert (table["end"] == "max_lifetime").all()  # the cap, not a termination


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
    assert kernel[["lifespan", "diverged", "diverged_at", "end"]].equals(
        batched[["lifespan", "diverged", "diverged_at", "end"]]
    )
    assert (kernel["end"] == "diverged").all()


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


SHIPPED = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints"


@pytest.mark.parametrize(
    ("name", "ends"),
    [
        ("ann-oja-ff-h100-s0", {"cart_position"}),  # its cart drifts off every time
        ("snn-oja-ff-h100-s0", {"pole_angle", "cart_position"}),
    ],
)
def test_the_kernel_and_the_gymnasium_path_end_a_shipped_agent_alike(name, ends):
    """The compiled kernel (final state) and Gymnasium's env under the numpy network (the
    recorder) give identical rows, lifespans and ends, for the protocol's seeds."""
    checkpoint = load_checkpoint(SHIPPED / f"{name}.npz")
    seed, episodes, cap = 1_000_000, 10, 20_000
    kernel = evaluate(checkpoint.make_agent(backend="numba"), CARTPOLE, checkpoint.horizon,
                      episodes, seed, cap, name=name)  # fmt: skip
    identity = [_identity(name, CARTPOLE, checkpoint.horizon, 0, seed, e, cap)
                for e in range(episodes)]  # fmt: skip
    numpy_path = _batched(checkpoint.make_agent(backend="numpy"), CARTPOLE, identity,
                          checkpoint.horizon, cap, False)  # fmt: skip
    assert kernel.equals(numpy_path)
    assert set(kernel["end"]) == ends and kernel["terminated"].all()


def test_an_agent_that_raises_is_an_error_row():
    class Raises:
        def reset(self, seed):
            pass

        def act(self, obs):
            raise RuntimeError("no")

    with pytest.raises(AgentError) as caught:
        evaluate(Raises(), CARTPOLE, 100, episodes=1, max_lifetime=100)
    assert caught.value.table["end"].tolist() == ["error"]
