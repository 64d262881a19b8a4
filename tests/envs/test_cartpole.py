"""timegen/CartPole-v1 against Gymnasium's own CartPole, scalar and vector."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv as GymCartPoleEnv
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv as GymCartPoleVectorEnv

import timegen  # noqa: F401
from tests.controllers import BALANCING_GAINS, WEAK_GAINS, lifespan_on_gymnasium
from timegen.envs.cartpole import CartPoleVectorEnv
from timegen.lifetimes import row_from_record


def test_scalar_physics_equal_gymnasium_step_for_step():
    ours = gym.make("timegen/CartPole-v1", horizon=None)
    theirs = GymCartPoleEnv()
    rng = np.random.default_rng(0)
    steps = 0
    for seed in range(20):
        a, _ = ours.reset(seed=seed)
        b, _ = theirs.reset(seed=seed)
        np.testing.assert_array_equal(a, b)
        for _ in range(1000):
            action = int(rng.integers(2)) if rng.random() < 0.3 else int(a[2] + a[3] > 0)
            a, ra, ta, _, _ = ours.step(action)
            b, rb, tb, _, _ = theirs.step(action)
            steps += 1
            np.testing.assert_array_equal(a, b)
            assert (ra, ta) == (rb, tb)
            if ta:
                break
    assert steps > 300


def test_default_horizon_is_500():
    env = gym.make("timegen/CartPole-v1")
    obs, _ = env.reset(seed=0)
    for step in range(1, 10_000):  # noqa: B007 (read after the loop)
        obs, _, terminated, truncated, info = env.step(int(np.dot(BALANCING_GAINS, obs) > 0))
        if terminated or truncated:
            break
    assert (step, terminated, truncated) == (500, False, True)
    assert info["timegen"]["lifespan"] == 500 and info["timegen"]["censored"]


def test_uncapped_balancing_reaches_max_lifetime_censored():
    env = gym.make("timegen/CartPole-v1", horizon=None, max_lifetime=20_000, training_horizon=400)
    obs, _ = env.reset(seed=2)
    for _ in range(30_000):
        obs, _, terminated, truncated, info = env.step(int(np.dot(BALANCING_GAINS, obs) > 0))
        if terminated or truncated:
            break
    record = info["timegen"]
    assert (terminated, truncated) == (False, True)
    assert record["lifespan"] == 20_000 and record["censored"]
    assert record["return_within_h"] == 400 and record["return_beyond_h"] == 19_600


def test_uncapped_weak_controller_dies_after_500_as_on_gymnasium():
    expected = lifespan_on_gymnasium(WEAK_GAINS, seed=1)
    env = gym.make("timegen/CartPole-v1", horizon=None)
    obs, _ = env.reset(seed=1)
    for _ in range(100_000):
        obs, _, terminated, truncated, info = env.step(int(np.dot(WEAK_GAINS, obs) > 0))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["timegen"]["lifespan"] == expected > 500
    assert not info["timegen"]["censored"]


@pytest.mark.parametrize("bad", [0, -1, 1.5, "400"])
def test_make_rejects_bad_horizon(bad):
    with pytest.raises((TypeError, ValueError), match="horizon must be"):
        gym.make("timegen/CartPole-v1", horizon=bad)


@pytest.mark.parametrize("bad", [0, 2.5, None])
def test_make_rejects_bad_max_lifetime(bad):
    with pytest.raises((TypeError, ValueError), match="max_lifetime must be"):
        gym.make("timegen/CartPole-v1", horizon=None, max_lifetime=bad)


def test_vector_env_equals_gymnasium_vector_env_including_autoreset():
    num_envs = 16
    ours = gym.make_vec("timegen/CartPole-v1", num_envs=num_envs, horizon=500)
    theirs = GymCartPoleVectorEnv(num_envs=num_envs, max_episode_steps=500)
    assert isinstance(ours, CartPoleVectorEnv)
    assert ours.metadata["autoreset_mode"] == theirs.metadata["autoreset_mode"]
    a, _ = ours.reset(seed=7)
    b, _ = theirs.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(3)
    ended = 0
    for _ in range(1500):
        explore = rng.random(num_envs) < 0.1
        action = np.where(explore, rng.integers(0, 2, num_envs), (a @ BALANCING_GAINS > 0))
        action = action.astype(np.int64)
        a, ra, ta, tra, _ = ours.step(action)
        b, rb, tb, trb, _ = theirs.step(action)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(tra, trb)
        ended += int((ta | tra).sum())
    assert ended > num_envs  # autoresets were exercised


def test_vector_env_with_one_env_equals_scalar_env():
    """Same steps, and the same lifetimes-table row from the two envs' records."""
    vec = gym.make_vec("timegen/CartPole-v1", num_envs=1, horizon=None, training_horizon=400)
    scalar = gym.make("timegen/CartPole-v1", horizon=None, training_horizon=400)
    a, _ = vec.reset(seed=1)
    b, _ = scalar.reset(seed=1)
    np.testing.assert_array_equal(a[0], b)
    for _ in range(3000):
        action = int(np.dot(WEAK_GAINS, b) > 0)
        a, _, ta, _, info = vec.step(np.array([action]))
        b, _, tb, _, record = scalar.step(action)
        np.testing.assert_array_equal(a[0], b)
        assert ta[0] == tb
        if tb:
            break
    assert tb
    assert info["_timegen"].tolist() == [True]
    identity = {"agent": "weak", "env_id": "timegen/CartPole-v1", "horizon": 400, "run": 0,
                "seed": 1, "episode": 0, "max_lifetime": 10_000_000}  # fmt: skip
    ours = row_from_record(info["timegen"][0], **identity)
    assert ours == row_from_record(record["timegen"], **identity)
    assert ours["lifespan"] == lifespan_on_gymnasium(WEAK_GAINS, seed=1) > 400
    assert (ours["return_within_h"], ours["return_beyond_h"]) == (400, ours["lifespan"] - 400)


def test_vector_env_per_env_horizons_and_censoring():
    env = gym.make_vec("timegen/CartPole-v1", num_envs=3, horizon=[3, 5, None], max_lifetime=50)
    obs, _ = env.reset(seed=0)
    first_end = {}
    for step in range(1, 60):
        obs, _, terminated, truncated, info = env.step((obs @ BALANCING_GAINS > 0).astype(np.int64))
        assert not terminated.any()
        for i in np.flatnonzero(truncated):
            first_end.setdefault(int(i), (step, info["timegen"][i]["lifespan"]))
            assert info["_timegen"][i] and info["timegen"][i]["censored"]
        if truncated.any():
            assert all(info["timegen"][i] is None for i in np.flatnonzero(~truncated))
    assert first_end == {0: (3, 3), 1: (5, 5), 2: (50, 50)}


def test_vector_env_uncapped_counts_beyond_int32():
    env = CartPoleVectorEnv(num_envs=2, horizon=None)
    env.reset(seed=0)
    assert env.steps.dtype == np.int64
    assert env.limits.tolist() == [10_000_000, 10_000_000]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"horizon": 0}, "horizon must be"),
        ({"horizon": [1, 2]}, "one per environment"),
        ({"horizon": None, "max_lifetime": -1}, "max_lifetime must be"),
        ({"num_envs": 0}, "num_envs must be"),
    ],
)
def test_vector_env_rejects_bad_arguments(kwargs, message):
    kwargs = {"num_envs": 3, **kwargs}
    with pytest.raises((TypeError, ValueError), match=message):
        CartPoleVectorEnv(**kwargs)


def test_vector_env_rejects_bad_actions():
    env = CartPoleVectorEnv(num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be an int array of shape \(2,\)"):
        env.step(np.array([0, 2]))
