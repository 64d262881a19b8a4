"""Run third-party agent code in its own process, at close to in-process speed.

The agent lives in an :class:`~timegen.agent_process.AgentProcess` (one child process,
reused for every agent built in it: a submission's checkpoints and horizons) and talks to
timegen over shared memory (:mod:`timegen.channel`: an observation out and an action back
cost microseconds, not a pickled pipe message). :func:`build` calls a factory
(``module:callable``) there and returns an :class:`IsolatedAgent`, a Gymnasium-style agent
(``reset(seed)``, ``act(obs)``) whose actions come from the child; :func:`isolate` does the
same with a process of its own. The env always stays in timegen's process, so an agent
cannot fake its lifespan.

**Batched.** When the child's agent offers ``batched(n)`` (it is
:class:`~timegen.agents.Batchable` there: ``batched(n)`` returns an object with
``reset(seeds)`` and ``act(obs)`` for ``obs`` shaped ``(n, ...)``, giving ``n`` actions) and
the action space is known, the proxy is a :class:`BatchableIsolatedAgent`: the scorer steps
the lifetimes of a checkpoint in lock-step, one round trip for all of them. Its actions
are in the env's units (``action_units = "env"``), each validated as
:func:`timegen.evaluate.check_action` validates one; a lifetime whose agent raised, hung or
gave an invalid action ends at that step with the reason in ``failures``
(:class:`~timegen.agents.ReportsFailures`).

**Limits.** Every call waits at most ``step_timeout`` seconds and a lifetime may last at
most ``lifetime_timeout`` (a batch of ``n``: ``n`` times that); past either the child is
killed and :class:`AgentTimeout` raised. An exception inside the agent comes back as
:class:`AgentCrashed` with the child's traceback; a child that died is an
:class:`AgentCrashed` with its exit code, and the next build starts a new one. Only
observations, actions and plain text cross; timegen never unpickles what the child sends.

The child's standard output and error never reach timegen's: each build names its log
(a file, at most ``log_limit`` bytes, then a line saying the rest was dropped) or none.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from timegen import channel as wire
from timegen.agent_process import (
    DEFAULT_LOG_LIMIT,
    AgentCrashed,
    AgentProcess,
    AgentTimeout,
    close_shared_processes,
    shared_process,
)
from timegen.channel import load_entry_point
from timegen.evaluate import check_action
from timegen.text import clean_text

DEFAULT_STEP_TIMEOUT = 10.0
DEFAULT_LIFETIME_TIMEOUT = 3600.0


def build(process: AgentProcess, entry_point: str, kwargs: dict[str, Any] | None = None, *,
          name: str | None = None, step_timeout: float = DEFAULT_STEP_TIMEOUT,
          lifetime_timeout: float = DEFAULT_LIFETIME_TIMEOUT,
          action_space: gym.Space | None = None, log: str | os.PathLike[str] | None = None,
          log_limit: int = DEFAULT_LOG_LIMIT) -> IsolatedAgent:  # fmt: skip
    """The proxy of ``entry_point(**kwargs)`` built in ``process`` (it replaces the agent
    built there before): a :class:`BatchableIsolatedAgent` when the agent offers
    ``batched(n)`` and ``action_space`` is given. Raises :class:`AgentCrashed` when the
    factory raises, :class:`AgentTimeout` when it hangs."""
    name = name or entry_point
    batchable = process.build(entry_point, kwargs, name=name, log=log, log_limit=log_limit)
    options = {"name": name, "step_timeout": step_timeout, "lifetime_timeout": lifetime_timeout}
    if batchable and action_space is not None:
        return BatchableIsolatedAgent(process, action_space=action_space, **options)
    return IsolatedAgent(process, **options)


class IsolatedAgent:
    """A Gymnasium-style agent whose code runs in an :class:`AgentProcess`, with time limits
    (made by :func:`build`, or by :func:`isolate` with a process of its own).

    It is valid until the next build in its process.
    """

    def __init__(self, process: AgentProcess, *, name: str = "agent",
                 step_timeout: float = DEFAULT_STEP_TIMEOUT,
                 lifetime_timeout: float = DEFAULT_LIFETIME_TIMEOUT) -> None:  # fmt: skip
        if not (math.isfinite(step_timeout) and step_timeout > 0):
            raise ValueError(
                f"step_timeout must be a finite number of seconds > 0, got {step_timeout!r}"
            )
        self.process = process
        self.name = name
        self.step_timeout = step_timeout
        self.lifetime_timeout = lifetime_timeout
        self.owns_process = False
        self._build = process.builds
        self._start_lifetime()

    def _start_lifetime(self, lifetimes: int = 1) -> None:
        self._lifetime_end = time.monotonic() + self.lifetime_timeout * lifetimes

    def _call(self, kind: int, payload: Any, what: str) -> tuple[int, Any]:
        if self._build != self.process.builds:
            raise AgentCrashed(f"agent {self.name!r} was replaced by a later build in its process")
        now = time.monotonic()
        if now >= self._lifetime_end:
            self.process.kill()
            raise AgentTimeout(self._lifetime_message())
        deadline = min(now + self.step_timeout, self._lifetime_end)
        try:
            return self.process.call(kind, payload, what, self.step_timeout, deadline, self.name)
        except AgentTimeout:
            if time.monotonic() >= self._lifetime_end:
                raise AgentTimeout(self._lifetime_message()) from None
            raise

    def _lifetime_message(self) -> str:
        return (f"agent {self.name!r} exceeded the lifetime limit of "
                f"{self.lifetime_timeout:g} s per lifetime; it was stopped")  # fmt: skip

    def reset(self, seed: int | None = None) -> None:
        """Start a lifetime; restarts the lifetime clock."""
        self._start_lifetime()
        self._call(wire.RESET, json.dumps(seed).encode(), "reset")

    def act(self, obs: Any) -> Any:
        """The child agent's action for ``obs``, within the step and lifetime limits (an
        :class:`InvalidAction` when it is not numbers)."""
        array = obs if isinstance(obs, np.ndarray) else np.asarray(obs)
        reply, value = self._call(wire.ACT, array, "act")
        if reply == wire.INVALID:
            return InvalidAction(clean_text(bytes(value).decode("utf-8", "replace"), 300))
        return value.item() if value.ndim == 0 else value

    def close(self) -> None:
        """Stop the child process if this agent owns it (:func:`isolate`)."""
        if self.owns_process:
            self.process.close()

    def __enter__(self) -> IsolatedAgent:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class InvalidAction:
    """What an agent returned that is not numbers (its ``repr``, as the child wrote it)."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


class BatchableIsolatedAgent(IsolatedAgent):
    """An :class:`IsolatedAgent` whose child agent can act for ``n`` lifetimes at once."""

    def __init__(self, process: AgentProcess, *, action_space: gym.Space, **options: Any):
        super().__init__(process, **options)
        self.action_space = action_space

    def batched(self, n: int) -> IsolatedBatch:
        """``n`` lifetimes in lock-step, one round trip per step for all of them."""
        return IsolatedBatch(self, n)


class IsolatedBatch:
    """A :class:`~timegen.agents.BatchedAgent` (and :class:`~timegen.agents.ReportsFailures`)
    over a child's ``batched(n)``: a lifetime that fails ends at its step, with its reason."""

    action_units: Literal["env"] = "env"

    def __init__(self, agent: BatchableIsolatedAgent, n: int):
        self.agent, self.n = agent, int(n)
        self.failures: list[str | None] = [None] * self.n
        self._diverged = np.full(self.n, -1, dtype=np.int64)
        self._step = self._failed = 0
        self._idle = np.zeros(self.n, dtype=np.int64)

    @property
    def diverged_at(self) -> np.ndarray:
        """The step at which each lifetime failed (-1: it has not)."""
        return self._diverged

    def _fail(self, reason: str, which: Any = slice(None)) -> None:
        fresh = np.zeros(self.n, dtype=bool)
        fresh[which] = True
        for i in np.flatnonzero(fresh & (self._diverged < 0)):
            self._diverged[i] = self._step
            self.failures[i] = reason
            self._failed += 1

    def reset(self, seeds: Sequence[int]) -> None:
        """Start ``n`` lifetimes (the child builds its batch first)."""
        self.failures = [None] * self.n
        self._diverged[:] = -1
        self._step = self._failed = 0
        self.agent._start_lifetime(self.n)  # n lifetimes at once: n times the time
        try:
            self.agent._call(wire.BATCHED, np.asarray(self.n, np.int64), "batched")
            seeds = [int(s) for s in seeds]
            self.agent._call(wire.RESET_BATCH, json.dumps(seeds).encode(), "reset")
        except (AgentTimeout, AgentCrashed) as exc:
            self._fail(f"raised {type(exc).__name__}: {exc}")

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for every lifetime (those of failed lifetimes are never taken)."""
        try:
            return self._act(obs) if self._failed < self.n else self._idle
        finally:
            self._step += 1

    def _act(self, obs: np.ndarray) -> np.ndarray:
        try:
            reply, value = self.agent._call(wire.ACT_BATCH, obs, "act")
        except (AgentTimeout, AgentCrashed) as exc:
            self._fail(f"raised {type(exc).__name__}: {exc}")
            return self._idle
        if reply == wire.INVALID:
            text = clean_text(bytes(value).decode("utf-8", "replace"), 300)
            self._fail(f"invalid actions: expected {self.n} actions, got {text}")
            return self._idle
        if value.ndim == 0 or len(value) != self.n:
            self._fail(f"invalid actions: expected {self.n} actions (one per lifetime), "
                       f"got an array of shape {value.shape}")  # fmt: skip
            return self._idle
        space = self.agent.action_space
        if not all_valid(value, space):  # find which (None: not decided at once)
            for i in range(self.n):
                action = value[i].item() if value.ndim == 1 else value[i]  # a plain repr
                problem = check_action(action, space)
                if problem is not None:
                    self._fail(f"invalid action: {problem}", i)
        return value


def isolate(
    entry_point: str,
    kwargs: dict[str, Any] | None = None,
    *,
    paths: Sequence[str | os.PathLike[str]] = (),
    **options: Any,
) -> IsolatedAgent:
    """An agent built by ``entry_point(**kwargs)`` in a process of its own, which its
    ``close()`` stops (``options``: those of :func:`build`)."""
    process = AgentProcess(paths)
    try:
        agent = build(process, entry_point, kwargs, **options)
    except BaseException:
        process.close()
        raise
    agent.owns_process = True
    return agent


def all_valid(actions: np.ndarray, space: gym.Space) -> bool | None:
    """Whether :func:`~timegen.evaluate.check_action` accepts every row of ``actions``,
    decided for all at once (Discrete and Box spaces; None for others: check each)."""
    if isinstance(space, gym.spaces.Discrete):
        if actions.ndim != 1 or actions.dtype.kind not in "iu":
            return None
        return bool(actions.min() >= space.start and actions.max() < space.start + space.n)
    if isinstance(space, gym.spaces.Box):
        if actions.shape[1:] != space.shape or actions.dtype.kind not in "iuf":
            return None
        if not np.isfinite(actions).all():
            return False
        cast = actions.astype(space.dtype)
        return bool((cast >= space.low).all() and (cast <= space.high).all())
    return None


__all__ = [
    "DEFAULT_LIFETIME_TIMEOUT",
    "DEFAULT_LOG_LIMIT",
    "DEFAULT_STEP_TIMEOUT",
    "AgentCrashed",
    "AgentProcess",
    "AgentTimeout",
    "BatchableIsolatedAgent",
    "InvalidAction",
    "IsolatedAgent",
    "IsolatedBatch",
    "all_valid",
    "build",
    "close_shared_processes",
    "isolate",
    "load_entry_point",
    "shared_process",
]
