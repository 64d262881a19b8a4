"""A toy lifespan task registered the way every timegen task is: one :class:`Task` entry
(:data:`TOY`) plus this module (its entry point), for tests of the task table."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from timegen.horizon import DEFAULT_MAX_LIFETIME
from timegen.tasks import Task
from timegen.wrappers import apply_horizon


class ToyEnv(gym.Env):
    """Reward 1 per step; the lifetime ends (terminated) on the first action 0."""

    observation_space = gym.spaces.Box(0.0, np.inf, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple:
        super().reset(seed=seed)
        self._steps = 0
        return np.zeros(1, np.float32), {}

    def step(self, action: int) -> tuple:
        self._steps += 1
        return np.array([self._steps], np.float32), 1.0, action == 0, False, {}


def make_toy(horizon: int | None = 10, max_lifetime: int = DEFAULT_MAX_LIFETIME,
             training_horizon: int | None = None, perturbation: Any = None) -> gym.Env:  # fmt: skip
    """``timegen-test/Toy-v0``: :class:`ToyEnv` under timegen's horizon wrappers."""
    return apply_horizon(ToyEnv(), horizon, max_lifetime, training_horizon,
                         perturbation=perturbation, task=TOY.id)  # fmt: skip


def early_or_late(env: ToyEnv) -> str:
    """The ``end_cause`` of :data:`TWO_CAUSES`: ``early`` before step 3, ``late`` after."""
    return "early" if env._steps < 3 else "late"


TOY = Task(
    "timegen-test/Toy-v0", "lifespan", 10, "tests.toy_task:make_toy",
    horizons=(5, 10), episodes=3, max_lifetime=100, summary="a test's toy lifespan task",
    end_causes=("action_0",),
)  # fmt: skip
TWO_CAUSES = Task(
    "timegen-test/Toy-TwoCauses-v0", "lifespan", 10, "tests.toy_task:make_toy",
    horizons=(5,), episodes=1, max_lifetime=100, end_causes=("early", "late"),
    end_cause="tests.toy_task:early_or_late",
)  # fmt: skip
"""Not registered: a task whose terminations have two causes, told apart by its entry point."""


class LivesKTimesH:
    """A Gymnasium-style agent trained at H that lives exactly ``k · H`` steps (None: forever)."""

    def __init__(self, horizon: int, k: int | None):
        self.budget = None if k is None else k * horizon
        self.steps = 0

    def reset(self, seed: int | None = None) -> None:
        self.steps = 0

    def act(self, obs: np.ndarray) -> int:
        self.steps += 1
        return int(self.budget is None or self.steps < self.budget)
