"""Every registered ``timegen/`` id, checked without anyone writing a new test."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import timegen
from timegen.tasks import TASKS, get_task

IDS = list(TASKS)


def rollout(env_id, seed, steps=60, **kwargs):
    """Observations, rewards and flags of a seeded random-action rollout."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    trace = [gym.spaces.flatten(env.observation_space, obs)]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        trace.append(
            np.concatenate(
                [gym.spaces.flatten(env.observation_space, obs), [reward, terminated, truncated]]
            )
        )
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return np.concatenate(trace)


def test_every_id_is_registered_on_import():
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.namespace == "timegen"
        assert spec.max_episode_steps is None  # the horizon is timegen's, not a TimeLimit
        assert spec.kwargs["horizon"] == TASKS[env_id].default_horizon
        assert spec.kwargs["max_lifetime"] == timegen.DEFAULT_MAX_LIFETIME
        assert TASKS[env_id].kind in ("lifespan", "reward")


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
        check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout(env_id):
    np.testing.assert_array_equal(rollout(env_id, seed=5), rollout(env_id, seed=5))
    assert not np.array_equal(rollout(env_id, seed=5), rollout(env_id, seed=6))


@pytest.mark.parametrize("env_id", IDS)
def test_truncated_at_exactly_h_unless_terminated_first(env_id):
    horizon = 7
    env = gym.make(env_id, horizon=horizon)
    env.action_space.seed(0)
    env.reset(seed=0)
    for step in range(1, 100):  # noqa: B007 (read after the loop)
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    assert truncated == (step == horizon)
    assert info["timegen"]["lifespan"] == step
    assert info["timegen"]["censored"] == (truncated and not terminated)


@pytest.mark.parametrize("env_id", IDS)
def test_spec_rebuilds_the_same_env(env_id):
    env = gym.make(env_id, horizon=None, max_lifetime=123, training_horizon=50)
    rebuilt = gym.make(env.spec)
    assert rebuilt.spec.to_json() == env.spec.to_json()
    assert rebuilt.spec.kwargs["max_lifetime"] == 123


def test_unknown_id_suggests_the_closest():
    with pytest.raises(ValueError, match="Did you mean timegen/CartPole-v1"):
        get_task("timegen/CartPol-v1")
