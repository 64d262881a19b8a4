"""Continuing-goal mazes from gymnasium-robotics, and the error without the extra."""

import importlib.util
import sys

import gymnasium as gym
import numpy as np
import pytest

import timegen  # noqa: F401 (registers the ids)

needs_robotics = pytest.mark.skipif(
    importlib.util.find_spec("gymnasium_robotics") is None, reason="needs timegen[robotics]"
)

MAZE_IDS = ["timegen/PointMaze_UMaze-v3", "timegen/AntMaze_UMaze-v5"]


def flat_rollout(env_id: str, seed: int, steps: int = 30) -> np.ndarray:
    env = gym.make(env_id)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    trace = [gym.spaces.flatten(env.observation_space, obs)]
    for _ in range(steps):
        obs, reward, *_ = env.step(env.action_space.sample())
        trace.append(np.append(gym.spaces.flatten(env.observation_space, obs), reward))
    return np.concatenate(trace)


@needs_robotics
@pytest.mark.parametrize("env_id", MAZE_IDS)
def test_maze_is_continuing_and_deterministic(env_id):
    env = gym.make(env_id, horizon=None)
    assert env.unwrapped.continuing_task and env.unwrapped.reset_target
    np.testing.assert_array_equal(flat_rollout(env_id, 4), flat_rollout(env_id, 4))


def steer(obs: dict[str, np.ndarray]) -> np.ndarray:
    """A PD controller that drives the point mass straight at the goal."""
    return np.clip(5 * (obs["desired_goal"] - obs["achieved_goal"]) - obs["observation"][2:], -1, 1)


@needs_robotics
def test_point_maze_draws_a_new_goal_each_time_one_is_reached_and_never_terminates():
    env = gym.make("timegen/PointMaze_UMaze-v3", horizon=None)
    maze = env.unwrapped
    # start next to the goal, in the same corridor, so the straight-line controller reaches it
    cells = {"reset_cell": np.array([1, 1]), "goal_cell": np.array([1, 2])}
    obs, _ = env.reset(seed=0, options=cells)
    reached = 0
    for _ in range(300):
        goal = obs["desired_goal"]
        obs, reward, terminated, truncated, info = env.step(steer(obs))
        assert not terminated and not truncated
        assert reward == float(info["success"])  # sparse: 1 on reaching the goal
        if info["success"]:
            reached += 1
            np.testing.assert_array_equal(obs["desired_goal"], goal)  # reached this one
            assert np.linalg.norm(maze.goal - obs["achieved_goal"]) > 0.45  # a new one
    assert reached >= 2


@needs_robotics
def test_episodic_maze_options_are_refused():
    with pytest.raises(ValueError, match="continuing_task"):
        gym.make("timegen/PointMaze_UMaze-v3", continuing_task=False)


@pytest.mark.parametrize("env_id", MAZE_IDS)
def test_without_gymnasium_robotics_the_error_names_the_extra(env_id, monkeypatch):
    for name in [m for m in sys.modules if m.split(".")[0] == "gymnasium_robotics"]:
        monkeypatch.setitem(sys.modules, name, None)  # None in sys.modules: ImportError
    monkeypatch.setitem(sys.modules, "gymnasium_robotics", None)
    with pytest.raises(ImportError, match=r'pip install "timegen\[robotics\]"'):
        gym.make(env_id)
