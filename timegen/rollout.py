"""One rollout loop for batched agents on Gymnasium envs, shared by training and scoring.

ES fitness (the reference agents' trainer) and scoring (:mod:`timegen.evaluate`) both step
a batched agent (:class:`timegen.agents.BatchedAgent`) in lockstep with one scalar env per
lifetime through :func:`run_batched`, so an individual is scored on the task it was trained
on: the same action mapping (:func:`env_action`), seeding and ending.

A lifetime ends when its env terminates or truncates, when the agent's plastic state
becomes non-finite (``diverged``; ``diverged_at``: that step is not taken), or when the
simulation returns a non-finite observation or gain (``unstable``: that step is not
survived and its gain is not counted).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

ENDINGS = ("terminated", "truncated", "diverged", "unstable")


def env_action(action: Any, space: gym.Space, units: str = "unit") -> Any:
    """A batched agent's action in the env's units.

    ``Discrete``: the int. ``Box`` with ``units="unit"`` (reference agents act in [-1, 1]):
    ``a ↦ low + (a + 1)/2 · (high − low)`` maps that onto the box (components with an
    infinite bound pass through); with ``units="env"`` the action is already in the box's
    units and only cast to its dtype.
    """
    if isinstance(space, gym.spaces.Discrete):
        return int(action)
    if units == "env":
        return np.asarray(action, space.dtype)
    a = np.asarray(action, np.float64)
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    finite = np.isfinite(low) & np.isfinite(high)
    with np.errstate(invalid="ignore"):
        scaled = low + (a + 1.0) * 0.5 * (high - low)
    return np.where(finite, scaled, a).astype(space.dtype)


@dataclass(frozen=True)
class Outcome:
    """How one lifetime of :func:`run_batched` ended."""

    steps: int
    """Env steps survived."""
    ending: str
    """One of :data:`ENDINGS`."""
    total: float
    """Sum of the per-step gain over the steps survived."""
    info: dict[str, Any] = field(default_factory=dict)
    """The ``info`` of the last step taken (empty if none was)."""


def run_batched(
    agent: Any,
    envs: Sequence[gym.Env],
    seeds: Sequence[int],
    gain: Callable[[float, dict[str, Any]], float] = lambda reward, info: reward,
    on_step: Callable[[], None] | None = None,
) -> list[Outcome]:
    """Run one lifetime per env, ``envs[i].reset(seed=seeds[i])``, the agent batched over them.

    ``gain(reward, info)``: what a step adds to :attr:`Outcome.total` (the reward by default).
    ``on_step`` is called after every step of the batch (a progress bar).
    """
    n = len(envs)
    units = agent.action_units
    obs = np.stack([_flat(env.reset(seed=int(s))[0]) for env, s in zip(envs, seeds, strict=True)])
    agent.reset([int(s) for s in seeds])
    outcomes: list[Outcome | None] = [None] * n
    totals = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    step = 0
    while alive.any():
        actions = agent.act(obs)
        diverged_at = np.asarray(agent.diverged_at)
        for i in np.flatnonzero(alive):
            if diverged_at[i] >= 0:
                outcomes[i] = Outcome(int(diverged_at[i]), "diverged", float(totals[i]))
                alive[i] = False
                continue
            action = env_action(actions[i], envs[i].action_space, units)
            o, reward, terminated, truncated, info = envs[i].step(action)
            g, o = float(gain(float(reward), info)), _flat(o)
            if not (np.isfinite(g) and np.isfinite(o).all()):
                outcomes[i] = Outcome(step, "unstable", float(totals[i]), info)
                alive[i] = False
                continue
            totals[i] += g
            obs[i] = o
            if terminated or truncated:
                ending = "terminated" if terminated else "truncated"
                outcomes[i] = Outcome(step + 1, ending, float(totals[i]), info)
                alive[i] = False
        step += 1
        if on_step is not None:
            on_step()
    return outcomes  # type: ignore[return-value]


def _flat(obs: Any) -> np.ndarray:
    return np.asarray(obs, np.float32).ravel()
