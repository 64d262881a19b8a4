"""timegen/CartPole-v1 against Gymnasium's own CartPole, scalar and vector."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv as GymCartPoleEnv
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv as GymCartPoleVectorEnv

import timegen  # noqa: F401
from tests.controllers import BALANCING_GAINS, WEAK_GAINS, lifespan_on_gymnasium, linear_policy
from timegen.envs.cartpole import (
    THETA_THRESHOLD,
    X_THRESHOLD,
    CartPoleVectorEnv,
    end_causes_of_states,
)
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


# ---------------------------------------------------------------- why a lifetime ended

THETA_BEYOND, X_BEYOND = 0.2095, 2.4001  # just past Gymnasium's 12° (0.20944 rad) and 2.4


@pytest.mark.parametrize(
    ("state", "end"),
    [
        ((0.0, 0.0, THETA_BEYOND, 0.0), "pole_angle"),
        ((0.0, 0.0, -THETA_BEYOND, 0.0), "pole_angle"),
        ((X_BEYOND, 0.0, 0.0, 0.0), "cart_position"),
        ((-X_BEYOND, 0.0, 0.1, 0.0), "cart_position"),
        ((X_BEYOND, 0.0, -THETA_BEYOND, 0.0), "pole_angle"),  # both: the pole is named
        ((2.4, 0.0, 0.2094, 0.0), ""),  # at the thresholds: not terminated
    ],
)
def test_end_cause_of_a_constructed_terminal_state(state, end):
    column = np.array(state, dtype=np.float64).reshape(4, 1)
    assert end_causes_of_states(column).tolist() == [end]


def test_the_thresholds_are_gymnasiums():
    gymnasium = GymCartPoleEnv()
    read = (gymnasium.x_threshold, gymnasium.theta_threshold_radians)
    assert read == (X_THRESHOLD, THETA_THRESHOLD)
    assert abs(THETA_THRESHOLD - 0.2095) < 1e-4  # 12° in radians


# one step from these states: x + 0.02·ẋ and θ + 0.02·θ̇ cross exactly the named thresholds
ONE_STEP_FROM = {
    "pole_angle": (0.0, 0.0, 0.2, 1.0),  # θ 0.2 -> 0.22, x stays 0
    "cart_position": (2.39, 1.0, 0.0, 0.0),  # x 2.39 -> 2.41, θ stays small
    "both": (-2.39, -1.0, -0.2, -1.0),  # both cross: the pole is named
}


@pytest.mark.parametrize("which", ONE_STEP_FROM)
def test_scalar_and_vector_envs_name_the_cause_of_a_constructed_state(which):
    expected = "cart_position" if which == "cart_position" else "pole_angle"
    state = np.array(ONE_STEP_FROM[which])
    scalar = gym.make("timegen/CartPole-v1", horizon=None)
    scalar.reset(seed=0)
    scalar.unwrapped.state = state.copy()
    _, _, terminated, _, info = scalar.step(0)
    assert terminated and info["timegen"]["end"] == expected
    assert info["timegen"]["lifespan"] == 1
    vec = CartPoleVectorEnv(num_envs=2, horizon=None)
    vec.reset(seed=0)
    vec.state[:, 0] = state
    _, _, terminated, _, info = vec.step(np.array([0, 0]))
    assert terminated.tolist() == [True, False]
    assert info["timegen"][0]["end"] == expected and info["timegen"][1] is None


@pytest.mark.parametrize(
    ("gains", "end"), [(WEAK_GAINS, "cart_position"), (0 * WEAK_GAINS, "pole_angle")]
)
def test_vector_and_scalar_envs_end_a_lifetime_alike(gains, end):
    """Same seeds, same controller: the same lifespan and end; the weak controller lets the
    cart drift off the track, pushing left always drops the pole."""
    for seed in range(3):
        vec = CartPoleVectorEnv(num_envs=1, horizon=None)
        scalar = gym.make("timegen/CartPole-v1", horizon=None)
        a, _ = vec.reset(seed=seed)
        b, _ = scalar.reset(seed=seed)
        for _ in range(100_000):
            action = linear_policy(gains, b)
            a, _, ta, _, info = vec.step(np.array([action]))
            b, _, tb, _, record = scalar.step(action)
            np.testing.assert_array_equal(a[0], b)
            if tb:
                break
        assert ta[0] and tb
        assert info["timegen"][0]["end"] == record["timegen"]["end"] == end
        assert info["timegen"][0]["lifespan"] == record["timegen"]["lifespan"]


def test_truncation_ends_at_the_horizon_or_the_cap():
    env = gym.make_vec("timegen/CartPole-v1", num_envs=2, horizon=[3, None], max_lifetime=5)
    obs, _ = env.reset(seed=0)
    ended = {}
    for _ in range(5):
        obs, _, _, truncated, info = env.step((obs @ BALANCING_GAINS > 0).astype(np.int64))
        for i in np.flatnonzero(truncated):
            ended.setdefault(int(i), info["timegen"][i]["end"])
    assert ended == {0: "horizon", 1: "max_lifetime"}
    for horizon, cap, end in [(3, 100, "horizon"), (None, 3, "max_lifetime")]:
        scalar = gym.make("timegen/CartPole-v1", horizon=horizon, max_lifetime=cap)
        obs, _ = scalar.reset(seed=0)
        for _ in range(3):
            obs, _, _, truncated, info = scalar.step(linear_policy(BALANCING_GAINS, obs))
        assert truncated and info["timegen"]["end"] == end and info["timegen"]["censored"]
