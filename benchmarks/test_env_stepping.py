"""Environment stepping: timegen's vector CartPole and horizon wrappers against Gymnasium.

Run: ``pytest benchmarks/test_env_stepping.py --benchmark-enable``
"""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv as GymCartPoleEnv
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv as GymCartPoleVectorEnv

import timegen  # noqa: F401
from timegen.envs.cartpole import CartPoleVectorEnv
from timegen.wrappers import LifetimeRecorder, TrainingHorizon

NUM_ENVS = 256
VECTOR_STEPS = 500
SCALAR_STEPS = 5_000


def _actions(steps, num_envs):
    return np.random.default_rng(0).integers(0, 2, size=(steps, num_envs)).astype(np.int64)


def _step_vector(env, actions):
    env.reset(seed=0)
    for action in actions:
        env.step(action)


def _step_scalar(env, actions):
    env.reset(seed=0)
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()


@pytest.mark.benchmark(group="vector-cartpole")
def test_gymnasium_vector_cartpole(benchmark):
    env = GymCartPoleVectorEnv(num_envs=NUM_ENVS, max_episode_steps=500)
    benchmark.extra_info["items"] = NUM_ENVS * VECTOR_STEPS
    benchmark(_step_vector, env, _actions(VECTOR_STEPS, NUM_ENVS))


@pytest.mark.benchmark(group="vector-cartpole")
def test_timegen_vector_cartpole(benchmark):
    env = CartPoleVectorEnv(num_envs=NUM_ENVS, horizon=500)
    benchmark.extra_info.update(
        items=NUM_ENVS * VECTOR_STEPS, baseline="test_gymnasium_vector_cartpole", target=1.0
    )
    benchmark(_step_vector, env, _actions(VECTOR_STEPS, NUM_ENVS))


@pytest.mark.benchmark(group="vector-cartpole")
def test_timegen_vector_cartpole_uncapped(benchmark):
    env = CartPoleVectorEnv(num_envs=NUM_ENVS, horizon=None)
    benchmark.extra_info.update(
        items=NUM_ENVS * VECTOR_STEPS, baseline="test_gymnasium_vector_cartpole", target=1.0
    )
    benchmark(_step_vector, env, _actions(VECTOR_STEPS, NUM_ENVS))


def _scalar_actions():
    return [int(a) for a in _actions(SCALAR_STEPS, 1)[:, 0]]


@pytest.mark.benchmark(group="wrapper-overhead")
def test_bare_cartpole(benchmark):
    benchmark.extra_info["items"] = SCALAR_STEPS
    benchmark(_step_scalar, GymCartPoleEnv(), _scalar_actions())


@pytest.mark.benchmark(group="wrapper-overhead")
def test_recorder_and_horizon_on_bare_cartpole(benchmark):
    env = LifetimeRecorder(TrainingHorizon(GymCartPoleEnv(), 500), horizon=500)
    # target x0.87: at most 15% more time than the bare env (1 / 1.15)
    benchmark.extra_info.update(items=SCALAR_STEPS, baseline="test_bare_cartpole", target=0.87)
    benchmark(_step_scalar, env, _scalar_actions())


@pytest.mark.benchmark(group="wrapper-overhead")
def test_gym_make_cartpole(benchmark):
    benchmark.extra_info["items"] = SCALAR_STEPS
    benchmark(_step_scalar, gym.make("CartPole-v1"), _scalar_actions())


@pytest.mark.benchmark(group="wrapper-overhead")
def test_gym_make_timegen_cartpole(benchmark):
    benchmark.extra_info.update(items=SCALAR_STEPS, baseline="test_gym_make_cartpole", target=0.87)
    benchmark(_step_scalar, gym.make("timegen/CartPole-v1"), _scalar_actions())
