"""One rollout for training and scoring: the same individual and seed live the same life."""

import gymnasium as gym
import numpy as np
import pytest

from timegen.baselines import make_agent
from timegen.baselines.fitness import AgentFitness, episode_seeds
from timegen.evaluate import evaluate
from timegen.rollout import env_action

HORIZON = 300


def test_env_action_maps_the_unit_box_onto_the_action_space():
    box = gym.spaces.Box(low=np.array([-3.0, 0.0]), high=np.array([3.0, 1.0]), dtype=np.float32)
    np.testing.assert_allclose(env_action(np.array([0.5, -1.0]), box), [1.5, 0.0])
    np.testing.assert_allclose(env_action(np.array([-1.0, 1.0]), box), [-3.0, 1.0])
    assert env_action(np.array([0.5, 0.5]), box).dtype == np.float32
    unbounded = gym.spaces.Box(low=-np.inf, high=np.inf, shape=(1,), dtype=np.float64)
    np.testing.assert_array_equal(env_action(np.array([0.25]), unbounded), [0.25])
    assert env_action(np.int64(1), gym.spaces.Discrete(2)) == 1


@pytest.mark.parametrize(
    "env_id",
    ["timegen/InvertedPendulum-v5", "timegen/InvertedDoublePendulum-v5", "timegen/Hopper-v5"],
)
@pytest.mark.parametrize("kind", ["ann-abcd", "snn-stdp"])
def test_training_fitness_and_scoring_give_the_same_lifespans(env_id, kind):
    """Training (truncated at H) and scoring (uncapped) of one individual from one seed: the
    same lifespan up to H. Actions ±3 on InvertedPendulum made these differ when only training
    rescaled the agent's [-1, 1] actions."""
    fitness = AgentFitness(kind, env_id, HORIZON, agent_options={"hidden": (8, 8)})
    rng = np.random.default_rng(4)
    params = np.stack([fitness.init_params(rng) for _ in range(4)])
    trained = fitness(params, seed=9)
    (seed,) = episode_seeds(9, 1)
    for p, (steps, diverged) in zip(params, trained, strict=True):
        agent = make_agent(**fitness.agent.spec.to_dict())
        agent.set_params(p)
        (row,) = evaluate(agent, env_id, HORIZON, episodes=1, seed=seed,
                          max_lifetime=10 * HORIZON).itertuples()  # fmt: skip
        assert min(row.lifespan, HORIZON) == steps
        assert row.diverged == bool(diverged)
    assert len(set(trained[:, 0])) > 1  # the individuals live different lives


@pytest.mark.parametrize("kind", ["ann-abcd", "snn-abcd"])
def test_ant_training_fitness_is_the_scored_forward_return_within_h(kind):
    """On Ant the ES fitness (forward reward summed up to H) and the scored lifetime's return
    within H are one number: the same rollout, action mapping and reward key."""
    horizon = 40
    fitness = AgentFitness(kind, "timegen/Ant-v5", horizon, agent_options={"hidden": (8, 8)})
    rng = np.random.default_rng(5)
    params = np.stack([fitness.init_params(rng) for _ in range(3)])
    trained = fitness(params, seed=11)
    (seed,) = episode_seeds(11, 1)
    for p, (forward, diverged) in zip(params, trained, strict=True):
        agent = make_agent(**fitness.agent.spec.to_dict())
        agent.set_params(p)
        (row,) = evaluate(agent, "timegen/Ant-v5", horizon, episodes=1, seed=seed,
                          max_lifetime=2 * horizon).itertuples()  # fmt: skip
        assert row.return_within_h == forward
        assert row.diverged == bool(diverged)
    assert len(set(trained[:, 0])) > 1
