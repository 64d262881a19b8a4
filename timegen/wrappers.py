"""Horizon wrappers usable on any Gymnasium environment.

- :class:`TrainingHorizon` truncates every episode at exactly step ``H``.
- :class:`Uncapped` removes every ``TimeLimit`` in the stack and truncates only at
  ``max_lifetime`` (a *censored* lifetime).
- :class:`LifetimeRecorder` writes a per-episode record to ``info["timegen"]``.

None of them changes observations, rewards or termination. See :mod:`timegen.horizon`.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import TimeLimit

from timegen.horizon import DEFAULT_MAX_LIFETIME, check_horizon, check_max_lifetime

RETENTION_MULTIPLES = (1, 2, 5, 10)
"""Multiples k of the training horizon at which the cumulative return is always sampled."""


def remove_time_limits(env: gym.Env) -> gym.Env:
    """Return ``env`` with every ``TimeLimit`` wrapper spliced out of its stack.

    The stack is modified in place; the returned object is its new outermost layer.
    """
    while isinstance(env, TimeLimit):
        env = env.env
    layer = env
    while isinstance(layer, gym.Wrapper):
        inner = layer.env
        if isinstance(inner, TimeLimit):
            layer.env = inner.env
        else:
            layer = inner
    return env


class _TimegenWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Base of timegen's wrappers: records itself in ``env.spec`` unless a ``timegen/`` id
    applied it (then the id's own kwargs already rebuild it)."""

    part_of_registered_id = False

    @property
    def spec(self) -> gym.envs.registration.EnvSpec | None:
        if self.part_of_registered_id:
            return self.env.spec
        return super().spec


class _StepLimit(_TimegenWrapper):
    """Truncate at ``limit`` elapsed steps after removing any other time limit."""

    def __init__(self, env: gym.Env, limit: int, **record: Any):
        gym.utils.RecordConstructorArgs.__init__(self, **record)
        gym.Wrapper.__init__(self, remove_time_limits(env))
        self._limit = limit
        self._elapsed = 0

    @property
    def elapsed_steps(self) -> int:
        """Steps taken in the current episode."""
        return self._elapsed

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._elapsed += 1
        if self._elapsed >= self._limit:
            truncated = True
        return obs, reward, terminated, truncated, info

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._elapsed = 0
        return self.env.reset(**kwargs)


class TrainingHorizon(_StepLimit):
    """Truncate every episode at exactly step ``horizon`` (the training horizon).

    Any ``TimeLimit`` already in the stack (such as the one ``gym.make`` adds) is removed
    first, so ``horizon`` may exceed the environment's registered limit.
    """

    def __init__(self, env: gym.Env, horizon: int):
        checked = check_horizon(horizon)
        if checked is None:
            raise ValueError(
                "TrainingHorizon needs horizon to be a positive int; "
                "for an uncapped evaluation use timegen.wrappers.Uncapped"
            )
        super().__init__(env, checked, horizon=checked)
        self.horizon = checked


class Uncapped(_StepLimit):
    """Remove every ``TimeLimit`` in the stack; truncate only at ``max_lifetime`` (censored)."""

    def __init__(self, env: gym.Env, max_lifetime: int = DEFAULT_MAX_LIFETIME):
        checked = check_max_lifetime(max_lifetime)
        super().__init__(env, checked, max_lifetime=checked)
        self.max_lifetime = checked


def checkpoint_steps(limit: int, horizon: int | None = None, per_decade: int = 10) -> np.ndarray:
    """Steps at which a lifetime's cumulative return is sampled, up to ``limit``.

    The union of: log-spaced steps ``round(10 ** (i / per_decade))`` for i = 0, 1, ...;
    with a training horizon H, the multiples ``k * H`` for k in :data:`RETENTION_MULTIPLES`
    and a linear grid every ``max(1, H // 10)`` steps up to ``10 * H`` (for reward-over-time
    metrics). Sorted, unique, all <= ``limit``: a 10M-step lifetime needs under 200 samples.
    """
    count = int(np.floor(np.log10(limit) * per_decade)) + 1
    steps = np.round(10.0 ** (np.arange(count) / per_decade)).astype(np.int64)
    if horizon is not None:
        multiples = np.asarray(RETENTION_MULTIPLES, dtype=np.int64) * horizon
        grid = np.arange(1, 101, dtype=np.int64) * max(1, horizon // 10)
        steps = np.concatenate([steps, multiples, grid[grid <= 10 * horizon]])
    steps = np.unique(steps)
    return steps[steps <= limit]


_CHECKPOINT_CEILING = 10**15
"""Largest step the recorder schedules a sample for (far beyond any lifetime)."""


class LifetimeRecorder(_TimegenWrapper):
    """At episode end, put the lifetime's record in ``info["timegen"]``.

    The record holds ``lifespan`` (steps taken), ``terminated`` (ended by the environment),
    ``censored`` (ended by truncation, so the true lifespan is at least ``lifespan``),
    ``total_return``, ``return_within_horizon`` (steps 1..H), ``return_beyond_horizon``
    (steps after H), ``horizon``, ``reward_key`` and ``checkpoints``: int array ``step`` and
    float array ``cumulative_return`` (return summed over steps 1..step) at
    :func:`checkpoint_steps` and at the final step. Memory is O(log lifespan).

    ``horizon`` is the training horizon that splits the return; with None the whole return
    counts as within the horizon. With ``reward_key``, every recorded return sums
    ``info[reward_key]`` instead of the reward (e.g. Ant's forward progress, without the
    survival bonus).
    """

    def __init__(
        self,
        env: gym.Env,
        horizon: int | None = None,
        per_decade: int = 10,
        reward_key: str | None = None,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, horizon=horizon, per_decade=per_decade, reward_key=reward_key
        )
        gym.Wrapper.__init__(self, env)
        self.horizon = check_horizon(horizon)
        self.per_decade = per_decade
        self.reward_key = reward_key
        self._schedule = checkpoint_steps(_CHECKPOINT_CEILING, self.horizon, per_decade)
        self._reset_counters()

    def _reset_counters(self) -> None:
        self._steps = 0
        self._return = 0.0
        self._return_at_horizon = 0.0
        self._sample_returns: list[float] = []
        self._next_sample = int(self._schedule[0])

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        self._return += float(reward if self.reward_key is None else info[self.reward_key])
        if self._steps == self.horizon:
            self._return_at_horizon = self._return
        if self._steps == self._next_sample:
            self._sample_returns.append(self._return)
            self._next_sample = int(self._schedule[len(self._sample_returns)])
        if terminated or truncated:
            info = dict(info)
            info["timegen"] = self._record(bool(terminated), bool(truncated))
        return obs, reward, terminated, truncated, info

    def current_record(self) -> dict[str, Any]:
        """The record of the lifetime so far, as if it ended now without failing."""
        return self._record(terminated=False, truncated=False)

    def _record(self, terminated: bool, truncated: bool) -> dict[str, Any]:
        sampled = len(self._sample_returns)
        steps = self._schedule[:sampled]
        returns = np.asarray(self._sample_returns, dtype=np.float64)
        if sampled == 0 or steps[-1] != self._steps:
            steps = np.append(steps, self._steps)
            returns = np.append(returns, self._return)
        within = (
            self._return
            if self.horizon is None or self._steps < self.horizon
            else self._return_at_horizon
        )
        return {
            "lifespan": self._steps,
            "terminated": terminated,
            "censored": truncated and not terminated,
            "total_return": self._return,
            "return_within_horizon": within,
            "return_beyond_horizon": self._return - within,
            "horizon": self.horizon,
            "reward_key": self.reward_key,
            "checkpoints": {"step": steps.astype(np.int64), "cumulative_return": returns},
        }

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._reset_counters()
        return self.env.reset(**kwargs)


def apply_horizon(
    env: gym.Env,
    horizon: int | None,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    reward_key: str | None = None,
) -> gym.Env:
    """Wrap ``env`` the way every ``timegen/`` id is wrapped (the id's entry points call this).

    ``TrainingHorizon(horizon)`` when ``horizon`` is an int, ``Uncapped(max_lifetime)`` when
    it is None, then ``LifetimeRecorder`` splitting returns at ``training_horizon``
    (default: ``horizon``) and summing ``info[reward_key]`` when given.
    """
    horizon = check_horizon(horizon)
    max_lifetime = check_max_lifetime(max_lifetime)
    training_horizon = check_horizon(training_horizon)
    limited = (
        Uncapped(env, max_lifetime=max_lifetime)
        if horizon is None
        else TrainingHorizon(env, horizon)
    )
    recorder = LifetimeRecorder(limited, horizon=training_horizon or horizon, reward_key=reward_key)
    limited.part_of_registered_id = recorder.part_of_registered_id = True
    return recorder
