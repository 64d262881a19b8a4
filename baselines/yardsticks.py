"""The yardsticks evaluated beside the trained agents of a reproduction run: uniform random
actions (``random``) and a constant action (``static``: the zero action of a Box, action 0
of a Discrete space). On a reward task an agent counts as walking only when its forward
reward per step within H clears the random one's; on CartPole they show how long a
controller that does not look lives.

Their lifetimes are independent at every horizon: horizon H uses the environment seeds
:func:`yardstick_seeds` (``YARDSTICK_SEED + H·SEEDS_PER_HORIZON + e``), a range of its own
that never meets another horizon's nor the agents' evaluation seeds
(:data:`timegen.protocol.EVAL_SEED` + e). Each lifetime is its own ``run`` (the unit a
two-stage bootstrap resamples): nothing was trained, so no two lifetimes share anything.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from timegen.evaluate import evaluate
from timegen.lifetimes import write_table

if TYPE_CHECKING:  # the job's experiment type only; reproduce imports this module
    from timegen.baselines.reproduce import Experiment

BASELINE_AGENTS = ("random", "static")
"""The yardsticks evaluated beside the agents: uniform random actions, and a constant
action (:class:`YardstickAgent`). Their names in the lifetimes table."""

YARDSTICK_SEED = 2_000_000
"""Yardstick seeds start here, above the agents' evaluation seeds (1,000,000 + e)."""
SEEDS_PER_HORIZON = 1_000
"""Each horizon's seed range is this long: at most this many yardstick lifetimes per H."""


class YardstickAgent:
    """A yardstick: ``random`` (uniform random actions, seeded per lifetime) or ``static``
    (the middle of a Box, the first action of a Discrete space)."""

    def __init__(self, name: str, action_space: gym.spaces.Box | gym.spaces.Discrete):
        if name not in BASELINE_AGENTS:
            raise ValueError(f"yardstick must be one of {BASELINE_AGENTS}, got {name!r}")
        if not isinstance(action_space, gym.spaces.Box | gym.spaces.Discrete):
            raise TypeError(f"a yardstick acts in a Box or Discrete space, got {action_space}")
        self.name, self.space = name, action_space

    def reset(self, seed: int | None = None) -> None:
        """Start a lifetime; ``random`` draws its actions from ``seed``."""
        self.space.seed(seed)

    def act(self, obs: Any) -> np.ndarray | int:
        """A random action, or the constant one."""
        if self.name == "random":
            return self.space.sample()
        if isinstance(self.space, gym.spaces.Discrete):
            return int(self.space.start)
        return ((self.space.low + self.space.high) / 2).astype(self.space.dtype)


def yardstick_seeds(horizon: int, episodes: int) -> range:
    """The environment seeds of the yardstick lifetimes at ``horizon``:
    ``YARDSTICK_SEED + horizon·SEEDS_PER_HORIZON + e`` for ``e < episodes``."""
    if not 0 < episodes <= SEEDS_PER_HORIZON:
        raise ValueError(
            f"yardstick_episodes must be 1 to {SEEDS_PER_HORIZON} (the seeds of one horizon), "
            f"got {episodes}"
        )
    first = YARDSTICK_SEED + horizon * SEEDS_PER_HORIZON
    return range(first, first + episodes)


def yardstick_file(out: Path, name: str, horizon: int) -> Path:
    """Where one yardstick's lifetimes at one horizon are kept in a run folder."""
    return out / "cells" / f"yardstick-{name}-h{horizon}.csv"


def run_yardstick(job: tuple[Experiment, str, int, str]) -> dict[str, Any]:
    """Evaluate one yardstick at one horizon (a picklable job): ``exp.yardstick_episodes``
    independent lifetimes on :func:`yardstick_seeds`, capped at ``exp.max_lifetime``."""
    exp, name, horizon, out = job
    env = gym.make(exp.env_id, horizon=horizon)
    agent = YardstickAgent(name, env.action_space)
    env.close()
    seeds = yardstick_seeds(horizon, exp.yardstick_episodes)
    table = evaluate(agent, exp.env_id, horizon, episodes=len(seeds), seed=seeds.start,
                     max_lifetime=exp.max_lifetime, name=name)  # fmt: skip
    table["run"] = table["episode"]  # independent lifetimes: each is its own unit
    write_table(table, yardstick_file(Path(out), name, horizon))
    return {"cell": f"{name}-h{horizon}"}


__all__ = [
    "BASELINE_AGENTS",
    "SEEDS_PER_HORIZON",
    "YARDSTICK_SEED",
    "YardstickAgent",
    "run_yardstick",
    "yardstick_file",
    "yardstick_seeds",
]
