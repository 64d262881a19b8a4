"""Trusted replay of CartPole lifetimes from their actions alone (the task's replay entry).

An isolated agent may step its own copy of CartPole (Gymnasium's ``CartPoleEnv``, which
timegen's scalar env *is*) and send back only its actions
(:mod:`timegen.replay`); :class:`CartPoleReplay` replays them here, in compiled code, and
every number of the lifetime's record comes from this replay: the physics of
:func:`~timegen.envs.cartpole.cartpole_step` (bit-identical to Gymnasium's), the counts of
:mod:`timegen.recording`, the end of :func:`~timegen.envs.cartpole.end_causes_of_states`.
A lifetime starts in the state ``CartPoleEnv.reset(seed=seed)`` gives, so its record equals
the one the scalar id's recorder gives for the same seed and actions.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from timegen import ends
from timegen.envs.cartpole import CartPoleEnv, cartpole_step, end_causes_of_states
from timegen.envs.compiled import count_step, is_truncated
from timegen.horizon import check_horizon, check_max_lifetime
from timegen.recording import LifetimeCounters

AGENT_ENV = "gymnasium.envs.classic_control.cartpole:CartPoleEnv"
"""The copy an isolated agent steps in its own process: Gymnasium's class, importable
without timegen (the agent's process never imports timegen)."""


@numba.njit(cache=True)
def replay_steps(state, actions, steps, limit, horizon, schedule, total, at_horizon, taken,
                 next_sample, samples):  # fmt: skip
    """Take ``actions`` (0 or 1 each) from ``state (4, 1)`` after ``steps`` steps, counting
    every step (reward 1), until the pole falls, the cart leaves the track or ``limit`` steps
    are reached. Returns ``(actions taken, steps, terminated)``."""
    for j in range(actions.shape[0]):
        terminated = cartpole_step(state, 0, actions[j])
        steps += 1
        count_step(0, steps, 1.0, horizon, schedule, total, at_horizon, taken, next_sample,
                   samples)  # fmt: skip
        if terminated or is_truncated(steps, limit):
            return j + 1, steps, terminated
    return actions.shape[0], steps, False


class CartPoleReplay:
    """Replays lifetimes of ``timegen/CartPole-v1`` evaluated uncapped (to ``max_lifetime``)
    with the return split at ``horizon`` (:class:`timegen.replay.ActionReplay`)."""

    agent_env = AGENT_ENV
    agent_env_kwargs: dict[str, Any] = {}  # noqa: RUF012 (read only)

    def __init__(self, horizon: int, max_lifetime: int):
        self.horizon = check_horizon(horizon)
        self.max_lifetime = check_max_lifetime(max_lifetime)
        self._resets = CartPoleEnv()
        self.action_space = self._resets.action_space
        self._counts = LifetimeCounters([self.horizon], self.max_lifetime)
        self._state = np.zeros((4, 1))
        self.steps = 0
        self.ended = False
        self.terminated = False

    def start(self, seed: int) -> None:
        """Begin a lifetime in the state ``CartPoleEnv.reset(seed=seed)`` gives."""
        self._resets.reset(seed=int(seed))
        self._state[:, 0] = self._resets.state
        self._counts.reset([0])
        self.steps, self.ended, self.terminated = 0, False, False

    def feed(self, actions: np.ndarray) -> int:
        """Take the next ``actions`` (int64, each 0 or 1) until the lifetime ends; returns
        how many were taken."""
        if self.ended:
            return 0
        taken, self.steps, terminated = replay_steps(
            self._state, actions, self.steps, self.max_lifetime, *self._counts.arguments
        )
        self.terminated = bool(terminated)
        self.ended = self.terminated or self.steps >= self.max_lifetime
        return int(taken)

    def record(self) -> dict[str, Any]:
        """The lifetime's record: its end if it ended, else as if it stopped now (``end``
        unknown: the caller says why)."""
        truncated = self.ended and not self.terminated
        if self.terminated:
            end = str(end_causes_of_states(self._state)[0])
        else:
            end = ends.MAX_LIFETIME if truncated else ends.UNKNOWN
        return self._counts.record(0, self.steps, self.terminated, truncated, end)
