"""Ant stepping: timegen's batched ``AntVectorEnv`` against Gymnasium's Ant-v5 in Python.

Run: ``pytest benchmarks/test_ant_stepping.py --benchmark-enable``

Both sides step ``NUM_ENVS`` Ants with the same random actions for ``STEPS`` steps, resetting
an Ant when it falls; the ratio table at the end of the run (``benchmarks/conftest.py``)
divides the medians measured in that same run. Target: the vector Ant at least 2x.
"""

import numpy as np
import pytest
from gymnasium.envs.mujoco.ant_v5 import AntEnv

from timegen.envs.mujoco import AntVectorEnv

NUM_ENVS = 64
STEPS = 50
ROUNDS = 5


def _actions() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform(-1, 1, size=(STEPS, NUM_ENVS, 8)).astype(np.float32)


def _step_gymnasium_ants(envs: list[AntEnv], actions: np.ndarray) -> None:
    for i, env in enumerate(envs):
        env.reset(seed=i)
    for step_actions in actions:
        for env, action in zip(envs, step_actions, strict=True):
            if env.step(action)[2]:
                env.reset()


def _step_vector_ant(env: AntVectorEnv, actions: np.ndarray) -> None:
    env.reset(seed=0)
    for step_actions in actions:
        env.step(step_actions)


@pytest.mark.benchmark(group="ant")
def test_gymnasium_ant_python_loop(benchmark):
    envs = [AntEnv() for _ in range(NUM_ENVS)]
    benchmark.extra_info["items"] = NUM_ENVS * STEPS
    benchmark.pedantic(_step_gymnasium_ants, (envs, _actions()), rounds=ROUNDS)


@pytest.mark.benchmark(group="ant")
def test_timegen_vector_ant(benchmark):
    env = AntVectorEnv(num_envs=NUM_ENVS, horizon=None, nthread=2)
    benchmark.extra_info.update(
        items=NUM_ENVS * STEPS, baseline="test_gymnasium_ant_python_loop", target=2.0
    )
    benchmark.pedantic(_step_vector_ant, (env, _actions()), rounds=ROUNDS)


@pytest.mark.benchmark(group="ant")
def test_timegen_vector_ant_one_thread(benchmark):
    env = AntVectorEnv(num_envs=NUM_ENVS, horizon=None, nthread=1)
    benchmark.extra_info.update(items=NUM_ENVS * STEPS, baseline="test_gymnasium_ant_python_loop")
    benchmark.pedantic(_step_vector_ant, (env, _actions()), rounds=ROUNDS)
