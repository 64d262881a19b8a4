"""Continuing-goal mazes from gymnasium-robotics (extra ``robotics``).

Both tasks run gymnasium-robotics' maze in *continuing* mode: ``continuing_task=True``
(reaching the goal never terminates) and ``reset_target=True`` (each time the goal is
reached a new one is drawn, so a lifetime is a sequence of goals). In gymnasium-robotics'
code it is ``reset_target=True`` that draws the new goal; its docstrings say the opposite.

gymnasium-robotics is imported inside the entry points, so ``import timegen`` works
without it. (Its Fetch, ShadowHand and Kitchen tasks do not load with mujoco 4; the
mazes do.)
"""

from __future__ import annotations

import importlib
from typing import Any

import gymnasium as gym

from timegen.envs import ANT_MAZE, POINT_MAZE
from timegen.horizon import DEFAULT_MAX_LIFETIME
from timegen.wrappers import apply_horizon

INSTALL_HINT = 'pip install "timegen[robotics]"'

CONTINUING = {"continuing_task": True, "reset_target": True}
"""The maze options that make a task continuing: no termination, a new goal on each reach."""


def _maze_class(module: str, name: str) -> type[gym.Env]:
    """Import ``name`` from ``gymnasium_robotics.envs.maze.<module>``, naming the extra."""
    try:
        return getattr(importlib.import_module(f"gymnasium_robotics.envs.maze.{module}"), name)
    except ImportError as err:
        raise ImportError(
            f"this timegen id needs gymnasium-robotics, an optional extra: {INSTALL_HINT}"
        ) from err


def _continuing_maze(cls: type[gym.Env], kwargs: dict[str, Any]) -> gym.Env:
    """Build a maze in continuing mode; refuse options that would make it episodic."""
    for key in CONTINUING:
        if not kwargs.get(key, True):
            raise ValueError(f"{key} must be True: timegen's maze tasks are continuing")
    return cls(**{**kwargs, **CONTINUING})


def make_point_maze(
    horizon: int | None = 300,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``timegen/PointMaze_UMaze-v3``: gymnasium-robotics PointMaze UMaze, continuing goals.

    ## Description
    A force-actuated ball in gymnasium-robotics' U-shaped maze must reach a goal; when it
    does, a new goal is drawn at another free cell (with +-0.25 position noise) and the
    episode goes on. A *reward task*: the lifetime's score is the reward accumulated.

    ## Observation / Action Space
    ``Dict``: ``observation`` ``Box(4,)`` (ball x, y, vx, vy), ``achieved_goal`` ``Box(2,)``
    (ball x, y), ``desired_goal`` ``Box(2,)`` (the current goal). ``Box(-1, 1, (2,))``:
    force on the ball in x and y.

    ## Rewards
    ``reward_type="sparse"`` (default): 1 on a step that ends within 0.45 of the goal, else
    0; since the goal then moves, the return counts goals reached. ``"dense"``:
    exp(-distance to goal). ``info["success"]`` is True on a reaching step. The goal is
    relabelled at the end of that step: its observation, reward and ``success`` still refer
    to the goal just reached, and the new ``desired_goal`` appears from the next step on.

    ## Episode End
    Never terminated. Truncation is timegen's: at the training horizon, or at
    ``max_lifetime`` when uncapped (censored).

    ## Arguments
    ``horizon`` (default 300, gymnasium-robotics' limit), ``max_lifetime``,
    ``training_horizon``; other keywords go to ``PointMazeEnv`` (``maze_map``,
    ``reward_type``, ...). ``continuing_task`` and ``reset_target`` are fixed to True.

    ## Version History
    - v3: gymnasium-robotics PointMaze_UMaze-v3 in continuing mode; timegen horizons.
    """
    cls = _maze_class("point_maze", "PointMazeEnv")
    return apply_horizon(
        _continuing_maze(cls, kwargs), horizon, max_lifetime, training_horizon, task=POINT_MAZE.id
    )


def make_ant_maze(
    horizon: int | None = 700,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``timegen/AntMaze_UMaze-v5``: gymnasium-robotics AntMaze UMaze, continuing goals.

    ## Description
    Gymnasium's MuJoCo Ant in gymnasium-robotics' U-shaped maze (cells 4 m wide) must walk
    to a goal; when it reaches one, a new goal is drawn and the episode goes on. A *reward
    task*.

    ## Observation / Action Space
    ``Dict``: ``observation`` ``Box(105,)`` (Ant-v5's observation: qpos without x, y,
    qvel, clipped ``cfrc_ext``), ``achieved_goal`` ``Box(2,)`` (torso x, y),
    ``desired_goal`` ``Box(2,)``. ``Box(-1, 1, (8,), float32)``: hinge torques, as in Ant-v5.

    ## Rewards
    As PointMaze: ``sparse`` (default) 1 per step ending within 0.45 of the goal (so the
    return counts goals reached), or ``dense`` exp(-distance). ``info`` also carries the
    inner Ant-v5's terms (``reward_forward``, ...), which are not part of this reward.

    ## Episode End
    Never terminated (a flipped Ant is not ended: the maze ignores Ant-v5's health check).
    Truncation is timegen's: at the training horizon, or at ``max_lifetime`` when uncapped.

    ## Arguments
    ``horizon`` (default 700, gymnasium-robotics' limit), ``max_lifetime``,
    ``training_horizon``; other keywords go to ``AntMazeEnv``. ``continuing_task`` and
    ``reset_target`` are fixed to True.

    ## Version History
    - v5: gymnasium-robotics AntMaze_UMaze-v5 in continuing mode; timegen horizons.
    """
    cls = _maze_class("ant_maze_v5", "AntMazeEnv")
    return apply_horizon(
        _continuing_maze(cls, kwargs), horizon, max_lifetime, training_horizon, task=ANT_MAZE.id
    )
