"""A reward task's yardsticks, evaluated beside the trained agents of a reproduction run:
uniform random actions and the zero action. An agent counts as walking only when its
forward reward per step within H clears the random one's."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from timegen.evaluate import evaluate
from timegen.lifetimes import write_table
from timegen.protocol import EVAL_SEED

if TYPE_CHECKING:  # the job's experiment type only; reproduce imports this module
    from timegen.baselines.reproduce import Experiment

BASELINE_AGENTS = ("random", "static")
"""Reward-task yardsticks evaluated beside the agents: uniform random actions, and the
zero action (:class:`YardstickAgent`)."""


class YardstickAgent:
    """A reward task's yardstick: ``random`` (uniform random actions, seeded per lifetime)
    or ``static`` (the zero action, the middle of the box)."""

    def __init__(self, name: str, action_space: gym.spaces.Box):
        if name not in BASELINE_AGENTS:
            raise ValueError(f"yardstick must be one of {BASELINE_AGENTS}, got {name!r}")
        self.name, self.space = name, action_space

    def reset(self, seed: int | None = None) -> None:
        """Start a lifetime; ``random`` draws its actions from ``seed``."""
        self.space.seed(seed)

    def act(self, obs: Any) -> np.ndarray:
        """A random action, or the centre of the action box."""
        if self.name == "random":
            return self.space.sample()
        return ((self.space.low + self.space.high) / 2).astype(self.space.dtype)


def run_yardstick(job: tuple[Experiment, str, int, str]) -> dict[str, Any]:
    """Evaluate one yardstick at one horizon (a picklable job); ``cells/<name>-h<H>.csv``."""
    exp, name, horizon, out = job
    env = gym.make(exp.env_id, horizon=horizon)
    agent = YardstickAgent(name, env.action_space)
    env.close()
    table = evaluate(agent, exp.env_id, horizon, episodes=exp.episodes, seed=EVAL_SEED,
                     max_lifetime=exp.max_lifetime, name=name)  # fmt: skip
    write_table(table, Path(out) / "cells" / f"{name}-h{horizon}.csv")
    return {"cell": f"{name}-h{horizon}"}


__all__ = ["BASELINE_AGENTS", "YardstickAgent", "run_yardstick"]
