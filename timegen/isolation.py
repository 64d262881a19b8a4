"""Run third-party agent code in its own process, at close to in-process speed.

The agent lives in an :class:`~timegen.agent_process.AgentProcess` (one child process,
reused for every agent built in it: a submission's checkpoints and horizons) and talks to
timegen over shared memory (:mod:`timegen.channel`: an observation out and an action back
cost microseconds, not a pickled pipe message). :func:`build` calls a factory
(``module:callable``) there and returns an :class:`IsolatedAgent`, a Gymnasium-style agent
(``reset(seed)``, ``act(obs)``) whose actions come from the child; :func:`isolate` does the
same with a process of its own. Every number of a lifetime comes from timegen's process,
so an agent cannot fake its lifespan: the env steps there, or the child steps its own copy
and timegen replays its actions.

**Streamed.** Where the task offers an action replay (:mod:`timegen.replay`) the proxy runs
whole lifetimes (:meth:`IsolatedAgent.run_lifetimes`): the child steps its own copy of the
env and writes every action into a ring in the shared memory
(:meth:`IsolatedAgent.stream_actions`), at the speed of the agent and env in one process;
timegen reads the ring every :data:`STREAM_POLL` seconds and replays it.

**Batched.** When the child's agent offers ``batched(n)`` (it is
:class:`~timegen.agents.Batchable` there: ``batched(n)`` returns an object with
``reset(seeds)`` and ``act(obs)`` for ``obs`` shaped ``(n, ...)``, giving ``n`` actions) and
the action space is known, the proxy is a :class:`BatchableIsolatedAgent`: the scorer steps
the lifetimes of a checkpoint in lock-step, one round trip for all of them; where the task
offers a replay the child does the stepping instead, its batch in lock-step over copies of
the env, and streams the actions (one lifetime after another) for timegen to replay. Its actions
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
from collections.abc import Iterator, Sequence
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from timegen import channel as wire
from timegen import replay
from timegen.agent_process import (
    DEFAULT_LOG_LIMIT,
    AgentCrashed,
    AgentProcess,
    AgentTimeout,
    close_shared_processes,
    shared_process,
)
from timegen.channel import PeerGone, load_entry_point
from timegen.evaluate import check_action
from timegen.text import clean_text

DEFAULT_STEP_TIMEOUT = 10.0
DEFAULT_LIFETIME_TIMEOUT = 3600.0
STREAM_POLL = 0.02
"""Seconds between two reads of a streaming child's action ring (its reply at the end wakes
timegen at once; the ring holds about half a second of CartPole steps)."""
STREAM_SETUP = 10.0
"""Seconds a streaming child has beyond ``step_timeout`` for its first value: before the first
reset it builds its copies of the env (and the agent's batch), timegen's own work, which a
loaded machine can slow past a tight ``step_timeout``."""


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
        self._per_end = True  # each END of a stream restarts the lifetime clock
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

    @property
    def streams(self) -> bool:
        """Whether the child can stream its actions (:meth:`stream_actions`; x86 only)."""
        return not self.process.strict

    def run_lifetimes(self, env_id: str, horizon: int, seeds: Sequence[int],
                      max_lifetime: int) -> list[dict[str, Any]] | None:  # fmt: skip
        """The records of one lifetime per seed, computed by timegen's replay of the actions
        the child streams (:func:`timegen.replay.run_replayed`); None where the task offers
        no replay."""
        return replay.run_replayed(self, env_id, horizon, seeds, max_lifetime)

    def stream_actions(self, env: str, kwargs: dict[str, Any], seeds: Sequence[int],
                       max_lifetime: int, batched: bool = False,
                       ) -> Iterator[np.ndarray | InvalidAction]:  # fmt: skip
        """Have the child run one lifetime per seed on its own copy of ``env``
        (``module:callable``, built with ``kwargs``) and yield what it writes into the action
        ring as it comes (int64 arrays: actions, :data:`~timegen.channel.STARTED` and
        :data:`~timegen.channel.END` marks), last an :class:`InvalidAction` if it gave one.
        Each reset and action may take ``step_timeout`` (the first :data:`STREAM_SETUP` more),
        each lifetime ``lifetime_timeout``;
        past either, or when the child fails, :class:`AgentTimeout` or :class:`AgentCrashed`
        is raised (the child is stopped), after every value it wrote was yielded. A stream
        closed before its end, or one whose end came with fewer or more lifetimes ended than
        seeds, stops the child. ``batched``: the child runs the lifetimes at once through its
        agent's ``batched(n)`` (they may take ``n`` times ``lifetime_timeout`` together)."""
        if self._build != self.process.builds:
            raise AgentCrashed(f"agent {self.name!r} was replaced by a later build in its process")
        channel = self.process.channel
        ring = channel.action_ring()
        channel.ring_read(0)
        request = {"env": env, "kwargs": kwargs, "seeds": [int(s) for s in seeds],
                   "max_lifetime": int(max_lifetime), "batched": bool(batched)}  # fmt: skip
        channel.send(wire.STREAM, json.dumps(request).encode())
        read, phase, finished, ended = 0, "reset", False, 0
        self._start_lifetime(len(request["seeds"]) if batched else 1)
        self._per_end = not batched
        progress = time.monotonic() + STREAM_SETUP
        try:
            while True:
                deadline = min(progress + self.step_timeout, self._lifetime_end)
                try:
                    replied = channel.wait(min(time.monotonic() + STREAM_POLL, deadline))
                except PeerGone:
                    replied = True  # the call below says how it died
                written, _ = channel.ring_counts()
                if written > read:
                    values = _ring_values(ring, read, written)
                    read = written
                    channel.ring_read(read)
                    phase = self._marks(values, phase)
                    ended += int(np.count_nonzero((values == wire.END) | (values == wire.FAILED)))
                    progress = time.monotonic()
                    yield values
                    continue
                if not replied and time.monotonic() < deadline:
                    continue
                if not (replied or self._late(phase)):  # came just before the deadline
                    continue
                reply, value = self.process.call(0, None, phase, self.step_timeout,
                                                 name=self.name)  # fmt: skip
                # the child waits for requests after an invalid action or every lifetime
                finished = reply == wire.INVALID or ended == len(request["seeds"])
                if reply == wire.INVALID:
                    yield InvalidAction(bytes(value).decode("utf-8", "replace"))
                elif batched and value is not None and len(bytes(value)):
                    try:
                        failures = _batch_failures(bytes(value), len(request["seeds"]))
                    except ValueError as exc:
                        raise AgentCrashed(f"agent {self.name!r}: {exc}") from None
                    yield failures
                return
        finally:
            if not finished:
                self.process.kill()

    def _marks(self, values: np.ndarray, phase: str) -> str:
        """The phase after ``values`` (``act`` after a STARTED mark, ``reset`` after an END);
        every END starts the next lifetime's clock."""
        marks = values[values <= wire.LAST_MARK]
        if not marks.size:
            return phase
        if self._per_end and (marks != wire.STARTED).any():
            self._start_lifetime()
        return "act" if marks[-1] == wire.STARTED else "reset"

    def _late(self, phase: str) -> bool:
        """Past the deadline: False when a reply or ring values came in the meantime, else
        the child is stopped and :class:`AgentTimeout` raised."""
        channel = self.process.channel
        written, read = channel.ring_counts()
        if channel.wait(time.monotonic()) or written > read:
            return False
        self.process.kill()
        if time.monotonic() >= self._lifetime_end:
            raise AgentTimeout(self._lifetime_message())
        raise AgentTimeout(f"agent {self.name!r} did not answer {phase} within "
                           f"{self.step_timeout:g} s; it was stopped")  # fmt: skip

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

    def stream_actions(self, env: str, kwargs: dict[str, Any], seeds: Sequence[int],
                       max_lifetime: int, batched: bool = True,
                       ) -> Iterator[np.ndarray | InvalidAction]:  # fmt: skip
        """:meth:`IsolatedAgent.stream_actions`, the child's lifetimes run batched."""
        return super().stream_actions(env, kwargs, seeds, max_lifetime, batched)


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


def _batch_failures(payload: bytes, n: int) -> replay.BatchFailures:
    """A batched stream's final reply, checked (the child is untrusted): a ValueError names
    what is malformed."""
    data = json.loads(payload.decode("utf-8", "replace"))
    if not isinstance(data, dict):
        raise ValueError("a batched stream's reply is not a JSON object")
    invalid, wrong = data.get("invalid", {}), data.get("wrong")
    if not isinstance(invalid, dict) or not (wrong is None or isinstance(wrong, str)):
        raise ValueError("a batched stream's reply is not {invalid: {...}, wrong: text}")
    shown = {}
    for key, text in invalid.items():
        if not (key.isdigit() and int(key) < n and isinstance(text, str)):
            raise ValueError(f"a batched stream's reply names lifetime {key!r} of {n}")
        shown[int(key)] = InvalidAction(clean_text(text, 300))
    return replay.BatchFailures(shown, None if wrong is None else clean_text(wrong, 300))


def _ring_values(ring: np.ndarray, start: int, stop: int) -> np.ndarray:
    """A copy of the ring's values number ``start`` to ``stop`` (it wraps around)."""
    first, count = start % len(ring), stop - start
    if first + count <= len(ring):
        return ring[first : first + count].copy()
    return np.concatenate((ring[first:], ring[: first + count - len(ring)]))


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
