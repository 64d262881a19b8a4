"""Horizon wrappers usable on any Gymnasium environment.

- :class:`TrainingHorizon` truncates every episode at exactly step ``H``.
- :class:`Uncapped` removes every ``TimeLimit`` in the stack and truncates only at
  ``max_lifetime`` (a *censored* lifetime).
- :class:`LifetimeRecorder` writes a per-episode record to ``info["timegen"]``, saying
  why the lifetime ended (its ``end``).
- :class:`ApplyPerturbation` changes the world after step T of every lifetime
  (:mod:`timegen.perturbations`).

The horizon wrappers and the recorder never change observations, rewards or termination
(see :mod:`timegen.horizon`); only a perturbation does, and only from its step on.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
from gymnasium.wrappers import TimeLimit

from timegen import ends
from timegen.horizon import (
    DEFAULT_MAX_LIFETIME,
    check_horizon,
    check_max_lifetime,
    is_truncated,
    step_limit,
)
from timegen.perturbations import Perturbation, as_perturbation
from timegen.recording import LifetimeCounters, count_step
from timegen.tasks import get_task
from timegen.windows import checkpoint_steps

__all__ = [
    "ApplyPerturbation",
    "LifetimeRecorder",
    "TrainingHorizon",
    "Uncapped",
    "apply_horizon",
    "checkpoint_steps",
    "find_perturbation",
    "remove_time_limits",
    "truncation_of",
]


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
        if is_truncated(self._elapsed, self._limit):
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
        super().__init__(env, step_limit(checked, DEFAULT_MAX_LIFETIME), horizon=checked)
        self.horizon = checked


class Uncapped(_StepLimit):
    """Remove every ``TimeLimit`` in the stack; truncate only at ``max_lifetime`` (censored)."""

    def __init__(self, env: gym.Env, max_lifetime: int = DEFAULT_MAX_LIFETIME):
        checked = check_max_lifetime(max_lifetime)
        super().__init__(env, step_limit(None, checked), max_lifetime=checked)
        self.max_lifetime = checked


_CHECKPOINT_CEILING = 10**15
"""Largest step the recorder schedules a sample for (far beyond any lifetime)."""


class LifetimeRecorder(_TimegenWrapper):
    """At episode end, put the lifetime's record in ``info["timegen"]``.

    The record holds the lifetimes table's columns (:mod:`timegen.lifetimes`): ``lifespan``
    (steps taken), ``terminated`` (ended by the environment), ``censored`` (ended by
    truncation, so the true lifespan is at least ``lifespan``), ``total_return``,
    ``return_within_h`` (steps 1..H), ``return_beyond_h`` (steps after H),
    ``checkpoint_steps`` (int array) and ``checkpoint_returns`` (float array: the return
    summed over steps 1..step) at :func:`checkpoint_steps` and at the final step,
    ``perturbation``, ``perturbed_at`` and ``end`` (why it ended, :mod:`timegen.ends`); and
    ``horizon`` and ``reward_key``. Memory is O(log lifespan).
    :func:`timegen.lifetimes.row_from_record` makes it a table row.

    ``end`` of a terminated lifetime is the cause the task table gives for ``task`` (an id,
    :meth:`timegen.tasks.Task.terminated_by`; ``""`` without a task); of a truncated one,
    ``horizon`` below a :class:`TrainingHorizon`, ``max_lifetime`` below an
    :class:`Uncapped` (``""`` below neither).

    ``horizon`` is the training horizon that splits the return; with None the whole return
    counts as within the horizon. With ``reward_key``, every recorded return sums
    ``info[reward_key]`` instead of the reward (e.g. Ant's forward progress, without the
    survival bonus).

    When the stack below holds an :class:`ApplyPerturbation`, the record also names it:
    ``perturbation`` (its spec string) and ``perturbed_at`` (its step T; the change took
    effect in the lifetime when ``lifespan > T``), and the samples are denser around T
    (see :func:`checkpoint_steps`). Otherwise they are ``""`` and ``-1``.
    """

    def __init__(
        self,
        env: gym.Env,
        horizon: int | None = None,
        per_decade: int = 10,
        reward_key: str | None = None,
        task: str | None = None,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, horizon=horizon, per_decade=per_decade, reward_key=reward_key, task=task
        )
        gym.Wrapper.__init__(self, env)
        self.horizon = check_horizon(horizon)
        self.per_decade = per_decade
        self.reward_key = reward_key
        self.task = None if task is None else get_task(task)
        self.truncation = truncation_of(env)
        perturber = find_perturbation(env)
        self.perturbation = "" if perturber is None else str(perturber.perturbation)
        self.perturbed_at = -1 if perturber is None else perturber.at
        self._counts = LifetimeCounters(
            [self.horizon],
            _CHECKPOINT_CEILING,
            per_decade,
            None if perturber is None else perturber.at,
            python=True,
        )
        self._arguments = self._counts.arguments
        self._steps = 0

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        gain = float(reward if self.reward_key is None else info[self.reward_key])
        count_step(0, self._steps, gain, *self._arguments)
        if terminated or truncated:
            info = dict(info)
            info["timegen"] = self._record(bool(terminated), bool(truncated))
        return obs, reward, terminated, truncated, info

    def current_record(self) -> dict[str, Any]:
        """The record of the lifetime so far, as if it ended now without failing (its
        ``end`` unknown: the caller says why it stopped)."""
        return self._record(terminated=False, truncated=False)

    def _cause(self) -> str:
        """Which of the task's termination causes ended the lifetime just terminated."""
        return ends.UNKNOWN if self.task is None else self.task.terminated_by(self.env)

    def _record(self, terminated: bool, truncated: bool) -> dict[str, Any]:
        cause = self._cause() if terminated else ends.UNKNOWN
        end = ends.end_of(terminated, truncated, cause, self.truncation)
        return {
            **self._counts.record(0, self._steps, terminated, truncated, end),
            "perturbation": self.perturbation,
            "perturbed_at": self.perturbed_at,
            "horizon": self.horizon,
            "reward_key": self.reward_key,
        }

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._counts.reset([0])
        self._steps = 0
        return self.env.reset(**kwargs)


class ApplyPerturbation(_TimegenWrapper):
    """Change the world right after step ``T`` of every lifetime (a mid-life perturbation).

    ``perturbation`` is a spec string or :class:`~timegen.perturbations.Perturbation`
    (e.g. ``"pole_length:scale=2@2H"``); ``horizon`` is the training horizon H that resolves
    a step given as a multiple of H. After the T-th ``step`` the kind's effect is applied
    (physics kinds edit the model; from then on sensor kinds transform every observation,
    starting with the one step T returns), so step T + 1 is the first transition under the
    change; ``T = 0`` applies it at reset. ``info["perturbed"]`` is True on step T (or in
    the reset info for T = 0). Every reset restores the unperturbed model first. Rewards
    and termination are the environment's own, under the changed model.
    """

    def __init__(self, env: gym.Env, perturbation: str | Perturbation, horizon: int | None = None):
        checked = as_perturbation(perturbation)
        if checked is None:
            raise ValueError("ApplyPerturbation needs a perturbation (a spec string)")
        horizon = check_horizon(horizon)
        gym.utils.RecordConstructorArgs.__init__(self, perturbation=str(checked), horizon=horizon)
        gym.Wrapper.__init__(self, env)
        self.perturbation = checked
        self.horizon = horizon
        self.at = checked.step(horizon)
        self.effect = checked.effect(env)
        self.active = False
        self._steps = 0

    def _activate(self, info: dict[str, Any]) -> dict[str, Any]:
        self.effect.apply()
        self.active = True
        return {**info, "perturbed": True}

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        if self._steps == self.at and not self.active:
            info = self._activate(info)
        if self.active:
            obs = self.effect.observation(obs)
        return obs, reward, terminated, truncated, info

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        if self.active:
            self.effect.restore()
            self.active = False
        obs, info = self.env.reset(**kwargs)
        self._steps = 0
        self.effect.reset(kwargs.get("seed"))
        if self.at == 0:
            info = self._activate(info)
            obs = self.effect.observation(obs)
        return obs, info

    def close(self) -> None:
        if self.active:
            self.effect.restore()
            self.active = False
        super().close()


def truncation_of(env: gym.Env) -> str:
    """Why a lifetime of ``env`` that truncates ends (:mod:`timegen.ends`): ``horizon``
    when its stack holds a :class:`TrainingHorizon`, ``max_lifetime`` for an
    :class:`Uncapped`, ``""`` (unknown) for neither."""
    limit = outermost(env, (TrainingHorizon, Uncapped))
    if limit is None:
        return ends.UNKNOWN
    return ends.HORIZON if isinstance(limit, TrainingHorizon) else ends.MAX_LIFETIME


def find_perturbation(env: gym.Env) -> ApplyPerturbation | None:
    """The :class:`ApplyPerturbation` in ``env``'s wrapper stack (None if there is none)."""
    return outermost(env, (ApplyPerturbation,))


def outermost(env: gym.Env, kinds: tuple[type, ...]) -> Any:
    """The outermost layer of ``env``'s wrapper stack that is one of ``kinds`` (None if none)."""
    layer = env
    while isinstance(layer, gym.Wrapper):
        if isinstance(layer, kinds):
            return layer
        layer = layer.env
    return None


def apply_horizon(
    env: gym.Env,
    horizon: int | None,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    reward_key: str | None = None,
    perturbation: str | Perturbation | None = None,
    task: str | None = None,
) -> gym.Env:
    """Wrap ``env`` the way every ``timegen/`` id is wrapped (the id's entry points call this).

    With a ``perturbation``, first :class:`ApplyPerturbation` (a step given as a multiple
    of H resolves against ``training_horizon``, default ``horizon``). Then
    ``TrainingHorizon(horizon)`` when ``horizon`` is an int, ``Uncapped(max_lifetime)`` when
    it is None, then ``LifetimeRecorder`` splitting returns at ``training_horizon``
    (default: ``horizon``), summing ``info[reward_key]`` when given and naming a terminated
    lifetime's ``end`` by ``task``'s causes (an id of the task table). Without a
    perturbation the stack is exactly the unperturbed one.
    """
    horizon = check_horizon(horizon)
    max_lifetime = check_max_lifetime(max_lifetime)
    training_horizon = check_horizon(training_horizon)
    checked = as_perturbation(perturbation)
    if checked is not None:
        env = ApplyPerturbation(env, checked, horizon=training_horizon or horizon)
        env.part_of_registered_id = True
    limited = (
        Uncapped(env, max_lifetime=max_lifetime)
        if horizon is None
        else TrainingHorizon(env, horizon)
    )
    recorder = LifetimeRecorder(
        limited, horizon=training_horizon or horizon, reward_key=reward_key, task=task
    )
    limited.part_of_registered_id = recorder.part_of_registered_id = True
    return recorder
