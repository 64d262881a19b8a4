"""The registry table: one ``register(...)`` per ``timegen/`` benchmark id.

Every id takes ``horizon`` (int >= 1, or None for uncapped), ``max_lifetime`` (the cap on
an uncapped lifetime) and ``training_horizon`` (where the recorded return is split into
within / beyond the horizon; defaults to ``horizon``) and ``perturbation`` (a mid-life
change of the world, :mod:`timegen.perturbations`). The horizon is applied by timegen's
wrappers, so ``spec.max_episode_steps`` is None and ``gym.make`` adds no ``TimeLimit``.

The *perturbation suite* (:data:`timegen.perturbations.SUITE`) registers one id per
perturbed task: the base id's entry point with a fixed ``perturbation`` kwarg.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Literal

import gymnasium as gym

# importing the effect modules registers their perturbation kinds (timegen.perturbations.KINDS)
from timegen.envs import cartpole_effects, mujoco_effects  # noqa: F401
from timegen.horizon import DEFAULT_MAX_LIFETIME
from timegen.perturbations import SUITE

TaskKind = Literal["lifespan", "reward"]


@dataclass(frozen=True)
class Task:
    """What timegen knows about one registered id."""

    id: str
    """The registered id, ``timegen/<Name>-v<N>``."""
    kind: TaskKind
    """``lifespan``: ends by failing, scored by steps survived; ``reward``: scored by reward
    accumulated over time."""
    default_horizon: int
    """The training horizon used when ``horizon`` is not given."""
    entry_point: str
    """``module:callable`` building the scalar environment."""
    vector_entry_point: str | None = None
    """``module:callable`` building the vectorised environment, if timegen has one."""
    fitness_key: str | None = None
    """For reward tasks, the per-step ``info`` key whose sum is the ES fitness (None: the
    reward itself; lifespan tasks use steps survived)."""
    extra: str | None = None
    """The optional dependency group the id needs (``pip install "timegen[extra]"``)."""
    summary: str = ""
    """One line for ``timegen envs``."""
    perturbation: str | None = None
    """For a perturbation-suite id: the spec string its kwargs fix (None otherwise)."""
    base_id: str | None = None
    """For a perturbation-suite id: the unperturbed id (agents are trained on it)."""
    observation_scale: tuple[float, ...] | None = None
    """Per observation component, the size of its useful range, for agents that encode
    observations (spiking inputs); None: take the observation space's finite bounds."""

    @property
    def trained_on(self) -> str:
        """The id an agent for this task is trained on: ``base_id``, else the id itself."""
        return self.base_id or self.id


TASKS: dict[str, Task] = {
    task.id: task
    for task in (
        Task(
            "timegen/CartPole-v1",
            "lifespan",
            500,
            "timegen.envs.factories:make_cartpole",
            "timegen.envs.cartpole:CartPoleVectorEnv",
            summary="Gymnasium CartPole-v1 physics; the paper's balancing task",
            # the termination thresholds of position and angle; velocities rarely exceed 2
            observation_scale=(2.4, 2.0, 0.21, 2.0),
        ),
        Task(
            "timegen/Ant-v5",
            "reward",
            1000,
            "timegen.envs.mujoco:make_ant",
            "timegen.envs.mujoco:AntVectorEnv",
            fitness_key="reward_forward",
            summary="Gymnasium MuJoCo Ant-v5; the paper's quadruped (forward progress)",
        ),
        Task(
            "timegen/InvertedPendulum-v5",
            "lifespan",
            1000,
            "timegen.envs.mujoco:make_inverted_pendulum",
            summary="Gymnasium MuJoCo InvertedPendulum-v5; fails when the pole falls",
        ),
        Task(
            "timegen/InvertedDoublePendulum-v5",
            "lifespan",
            1000,
            "timegen.envs.mujoco:make_inverted_double_pendulum",
            summary="Gymnasium MuJoCo InvertedDoublePendulum-v5; fails when the tip drops",
        ),
        Task(
            "timegen/Hopper-v5",
            "lifespan",
            1000,
            "timegen.envs.mujoco:make_hopper",
            summary="Gymnasium MuJoCo Hopper-v5; fails when the hopper falls",
        ),
        Task(
            "timegen/PointMaze_UMaze-v3",
            "reward",
            300,
            "timegen.envs.robotics:make_point_maze",
            extra="robotics",
            summary="gymnasium-robotics PointMaze UMaze, continuing goals",
        ),
        Task(
            "timegen/AntMaze_UMaze-v5",
            "reward",
            700,
            "timegen.envs.robotics:make_ant_maze",
            extra="robotics",
            summary="gymnasium-robotics AntMaze UMaze, continuing goals",
        ),
    )
}


def _suite_task(entry: object) -> Task:
    base = TASKS[entry.base_id]  # type: ignore[attr-defined]
    return Task(
        entry.id,  # type: ignore[attr-defined]
        base.kind,
        base.default_horizon,
        base.entry_point,
        None,  # gym.make_vec falls back to one scalar env per copy, which perturbs correctly
        fitness_key=base.fitness_key,
        extra=base.extra,
        summary=entry.summary,  # type: ignore[attr-defined]
        perturbation=entry.perturbation,  # type: ignore[attr-defined]
        base_id=base.id,
    )


TASKS.update({entry.id: _suite_task(entry) for entry in SUITE.values()})


def get_task(env_id: str) -> Task:
    """Return the :class:`Task` of a registered id; the error suggests the closest ids."""
    try:
        return TASKS[env_id]
    except KeyError:
        close = difflib.get_close_matches(env_id, list(TASKS), n=3, cutoff=0.4)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise ValueError(
            f"unknown timegen env id {env_id!r}.{hint} Registered ids: {', '.join(TASKS)}"
        ) from None


def register_all() -> None:
    """Register every id in :data:`TASKS` with Gymnasium (idempotent)."""
    for task in TASKS.values():
        if task.id in gym.registry:
            continue
        gym.register(
            id=task.id,
            entry_point=task.entry_point,
            vector_entry_point=task.vector_entry_point,
            max_episode_steps=None,
            kwargs={
                "horizon": task.default_horizon,
                "max_lifetime": DEFAULT_MAX_LIFETIME,
                **({"perturbation": task.perturbation} if task.perturbation else {}),
            },
        )


__all__ = ["TASKS", "Task", "TaskKind", "get_task", "register_all"]
