"""The Ant's lifetime record measures forward progress, not the survival bonus."""

import gymnasium as gym
import numpy as np
import pytest

import timegen  # noqa: F401


def test_ant_record_sums_forward_reward_not_reward():
    env = gym.make("timegen/Ant-v5", horizon=30)
    env.action_space.seed(0)
    env.reset(seed=0)
    forward, rewards, info = [], [], {}
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        forward.append(info["reward_forward"])
        rewards.append(reward)
        if terminated or truncated:
            break
    record = info["timegen"]
    assert record["reward_key"] == "reward_forward"
    assert record["total_return"] == pytest.approx(np.sum(forward))
    assert record["total_return"] != pytest.approx(np.sum(rewards))  # survival bonus excluded
    np.testing.assert_allclose(record["checkpoint_returns"][-1], np.sum(forward), rtol=1e-12)
