"""TrainingHorizon, Uncapped and LifetimeRecorder on plain Gymnasium environments."""

import gymnasium as gym
import numpy as np
import pytest

import timegen  # noqa: F401  (registers the ids)
from tests.controllers import (
    BALANCING_GAINS,
    WEAK_GAINS,
    lifespan_on_gymnasium,
    linear_policy,
)
from timegen.wrappers import (
    LifetimeRecorder,
    TrainingHorizon,
    Uncapped,
    checkpoint_steps,
    remove_time_limits,
)


def run_episode(env, policy, seed, max_steps=1_000_000):
    """Step until the episode ends; return (steps, terminated, truncated, last info)."""
    obs, _ = env.reset(seed=seed)
    for step in range(1, max_steps + 1):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            return step, terminated, truncated, info
    raise AssertionError("episode did not end")


def balance(obs):
    return linear_policy(BALANCING_GAINS, obs)


@pytest.mark.parametrize("horizon", [1, 37, 500, 1234])
def test_training_horizon_truncates_at_exactly_h(horizon):
    env = TrainingHorizon(gym.make("CartPole-v1"), horizon)
    steps, terminated, truncated, _ = run_episode(env, balance, seed=0)
    assert (steps, terminated, truncated) == (horizon, False, True)


def test_training_horizon_resets_its_count():
    env = TrainingHorizon(gym.make("CartPole-v1"), 20)
    for seed in range(3):
        assert run_episode(env, balance, seed=seed)[:3] == (20, False, True)


def test_uncapped_runs_past_gymnasiums_500_step_limit():
    plain = gym.make("CartPole-v1")
    assert run_episode(plain, balance, seed=0)[:3] == (500, False, True)
    env = Uncapped(gym.make("CartPole-v1"), max_lifetime=3000)
    assert run_episode(env, balance, seed=0)[:3] == (3000, False, True)


def test_uncapped_weak_controller_terminates_by_itself_after_500():
    expected = lifespan_on_gymnasium(WEAK_GAINS, seed=1)
    assert 500 < expected < 100_000
    env = Uncapped(gym.make("CartPole-v1"))
    steps, terminated, truncated, _ = run_episode(
        env, lambda obs: linear_policy(WEAK_GAINS, obs), seed=1
    )
    assert (steps, terminated, truncated) == (expected, True, False)


def test_remove_time_limits_splices_every_time_limit():
    env = gym.wrappers.TimeLimit(gym.wrappers.TimeLimit(gym.make("CartPole-v1"), 50), 60)
    stripped = remove_time_limits(env)
    layer = stripped
    while isinstance(layer, gym.Wrapper):
        assert not isinstance(layer, gym.wrappers.TimeLimit)
        layer = layer.env


def test_wrappers_change_no_observation_reward_or_termination():
    bare = gym.make("CartPole-v1").unwrapped
    wrapped = LifetimeRecorder(Uncapped(gym.make("CartPole-v1")), horizon=10)
    bare.reset(seed=3)
    wrapped.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        action = int(rng.integers(2))
        a = bare.step(action)
        b = wrapped.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:3] == b[1:3]
        if a[2]:
            break
    assert a[2], "random actions should topple the pole within 200 steps"


@pytest.mark.parametrize("limit", [1, 9, 10, 11, 1000, 10_000_000])
def test_checkpoint_steps_are_log_spaced_and_bounded(limit):
    steps = checkpoint_steps(limit, horizon=None)
    assert steps[0] == 1 and steps[-1] <= limit
    assert np.all(np.diff(steps) > 0)
    assert len(steps) <= 10 * np.log10(limit) + 1
    if limit == 10_000_000:
        assert steps[-1] == limit and len(steps) < 80


def test_recorder_splits_return_at_the_horizon():
    horizon = 30
    env = LifetimeRecorder(TrainingHorizon(gym.make("Pendulum-v1"), 100), horizon=horizon)
    env.reset(seed=0)
    rewards, info = [], {}
    rng = np.random.default_rng(1)
    truncated = False
    while not truncated:
        _, reward, _, truncated, info = env.step(rng.uniform(-2, 2, size=1).astype(np.float32))
        rewards.append(float(reward))
    record = info["timegen"]
    cumulative = np.cumsum(rewards)
    assert record["lifespan"] == 100 and record["censored"] and not record["terminated"]
    assert record["total_return"] == pytest.approx(cumulative[-1])
    assert record["return_within_h"] == pytest.approx(cumulative[horizon - 1])
    assert record["return_beyond_h"] == pytest.approx(cumulative[-1] - cumulative[29])
    steps = record["checkpoint_steps"]
    expected_steps = np.union1d(checkpoint_steps(100, horizon=horizon), [100])
    np.testing.assert_array_equal(steps, expected_steps)
    assert {30, 60} <= set(steps.tolist())
    np.testing.assert_allclose(record["checkpoint_returns"], cumulative[steps - 1])


def test_recorder_marks_failures_uncensored():
    env = LifetimeRecorder(Uncapped(gym.make("CartPole-v1")), horizon=100)
    steps, terminated, _, info = run_episode(env, lambda obs: 0, seed=0)
    record = info["timegen"]
    assert terminated and record["terminated"] and not record["censored"]
    assert record["lifespan"] == steps < 100
    assert record["return_within_h"] == steps and record["return_beyond_h"] == 0


def test_recorder_names_the_end_by_its_task_and_its_step_limit():
    """Gymnasium's CartPole-v1 is timegen's physics, so timegen's task can name its causes;
    without a task a termination's cause is unknown (""), the truncations are still named."""
    drops = lambda obs: 0  # noqa: E731 (pushing left drops the pole)
    named = LifetimeRecorder(Uncapped(gym.make("CartPole-v1")), task="timegen/CartPole-v1")
    assert run_episode(named, drops, seed=0)[3]["timegen"]["end"] == "pole_angle"
    drifts = LifetimeRecorder(Uncapped(gym.make("CartPole-v1")), task="timegen/CartPole-v1")
    weak = lambda obs: linear_policy(WEAK_GAINS, obs)  # noqa: E731
    assert run_episode(drifts, weak, seed=1)[3]["timegen"]["end"] == "cart_position"
    unnamed = LifetimeRecorder(Uncapped(gym.make("CartPole-v1")))
    assert run_episode(unnamed, drops, seed=0)[3]["timegen"]["end"] == ""
    at_h = LifetimeRecorder(TrainingHorizon(gym.make("CartPole-v1"), 15))
    assert run_episode(at_h, balance, seed=0)[3]["timegen"]["end"] == "horizon"
    capped = LifetimeRecorder(Uncapped(gym.make("CartPole-v1"), max_lifetime=15))
    assert run_episode(capped, balance, seed=0)[3]["timegen"]["end"] == "max_lifetime"
    time_limit = LifetimeRecorder(gym.make("CartPole-v1", max_episode_steps=15))
    assert run_episode(time_limit, balance, seed=0)[3]["timegen"]["end"] == ""


def test_recorder_state_is_per_episode():
    env = LifetimeRecorder(TrainingHorizon(gym.make("CartPole-v1"), 15), horizon=15)
    first = run_episode(env, balance, seed=0)[3]["timegen"]
    second = run_episode(env, balance, seed=1)[3]["timegen"]
    assert first["lifespan"] == second["lifespan"] == 15
    assert second["total_return"] == 15.0


def test_wrappers_record_themselves_in_the_spec():
    env = LifetimeRecorder(TrainingHorizon(gym.make("CartPole-v1"), 42), horizon=42)
    names = [w.name for w in env.spec.additional_wrappers]
    assert names == ["TrainingHorizon", "LifetimeRecorder"]
    rebuilt = gym.make(env.spec)
    assert run_episode(rebuilt, balance, seed=0)[:3] == (42, False, True)


def test_uncapped_spec_rebuilds_an_uncapped_env():
    env = Uncapped(gym.make("CartPole-v1"), max_lifetime=800)
    rebuilt = gym.make(env.spec)
    assert run_episode(rebuilt, balance, seed=0)[:3] == (800, False, True)


@pytest.mark.parametrize("bad", [0, -5, 2.0, "100", None])
def test_training_horizon_rejects_bad_horizon(bad):
    with pytest.raises((TypeError, ValueError), match="horizon"):
        TrainingHorizon(gym.make("CartPole-v1"), bad)


@pytest.mark.parametrize("bad", [0, -5, 2.0, "100", None])
def test_uncapped_rejects_bad_max_lifetime(bad):
    with pytest.raises((TypeError, ValueError), match="max_lifetime"):
        Uncapped(gym.make("CartPole-v1"), max_lifetime=bad)
