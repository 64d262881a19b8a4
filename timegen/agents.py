"""What the core asks of agents, and where it finds the reference agents.

An **agent** lives one lifetime at a time: ``reset(seed)`` starts a lifetime (plastic state
re-initialised), ``act(obs)`` returns an action in the env's units and may update its
weights (:class:`Agent`). That is all the scorer needs. An agent may offer faster ways to
be run, as *capabilities* the scorer checks structurally (``isinstance`` against a
runtime-checkable :class:`~typing.Protocol`, never against a class or an id):

- :class:`Batchable`: ``batched(n)`` returns a :class:`BatchedAgent` acting for ``n``
  lifetimes at once (``obs`` shaped ``(n, ...)``), which the rollout steps in lock-step
  with ``n`` envs (:func:`timegen.rollout.run_batched`);
- :class:`ReportsFailures` (a batched agent): ``failures[i]`` says why lifetime ``i`` failed
  at its ``diverged_at`` step (an isolated agent that raised, hung or gave an invalid
  action); the scorer records an error there, not a divergence;
- :class:`RunsLifetimes`: ``run_lifetimes(...)`` runs whole unperturbed lifetimes itself
  (e.g. network, plasticity and physics in one compiled loop) and returns their records, or
  None for an env it cannot run. The results must equal the rollout's. An isolated
  third-party agent cannot report its own lifespan: its proxy offers this by replaying the
  actions its process streams through the task's trusted replay (:mod:`timegen.replay`),
  so every number still comes from timegen's code;
- :class:`Freezable`: ``frozen()`` returns the agent's *frozen twin*, the same agent with
  its plasticity switched off (the control every plastic agent is reported beside;
  ``load_agent(..., frozen=True)`` asks for it).

**Agent kinds** (``kind = "ann-oja"`` in a submission) come from packages through the
``timegen.agents`` entry-point group; each entry is an :class:`AgentKinds` object that names
its kinds and loads an agent from a checkpoint file. timegen's reference agents are one such
entry (``pyproject.toml``).
"""

from __future__ import annotations

import functools
from collections.abc import Collection, Mapping, Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

PLUGIN_GROUP = "timegen.agents"


class Agent(Protocol):
    """One lifetime at a time (what every scored agent offers)."""

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, obs: Any) -> Any: ...


class BatchedAgent(Protocol):
    """``n`` lifetimes at once, stepped in lock-step by :func:`timegen.rollout.run_batched`.

    ``reset(seeds)`` starts ``n`` lifetimes; ``act(obs)`` maps ``(n, ...)`` observations to
    ``n`` actions; ``diverged_at[i]`` is the step at which lifetime ``i``'s state became
    non-finite (-1 while it has not). ``action_units`` says how Box actions are expressed:
    ``"unit"`` in [-1, 1] per component (the rollout maps them onto the box), ``"env"`` in
    the env's own units.
    """

    action_units: Literal["unit", "env"]

    @property
    def diverged_at(self) -> np.ndarray: ...

    def reset(self, seeds: Sequence[int]) -> None: ...

    def act(self, obs: np.ndarray) -> Any: ...


@runtime_checkable
class Batchable(Protocol):
    """An agent that can act for several lifetimes at once."""

    def batched(self, n: int) -> BatchedAgent:
        """A copy of this agent (same parameters) acting for ``n`` lifetimes at once."""
        ...


@runtime_checkable
class ReportsFailures(Protocol):
    """A batched agent whose lifetimes can fail: ``failures[i]`` is why lifetime ``i`` ended
    at step ``diverged_at[i]`` (None: it did not fail)."""

    @property
    def failures(self) -> Sequence[str | None]: ...


@runtime_checkable
class RunsLifetimes(Protocol):
    """An agent that runs whole unperturbed lifetimes of some envs itself."""

    def run_lifetimes(self, env_id: str, horizon: int, seeds: Sequence[int],
                      max_lifetime: int) -> list[dict[str, Any]] | None:  # fmt: skip
        """Records (:func:`timegen.lifetimes.unit_reward_record` / the recorder's) of one
        uncapped lifetime per seed, each with its ``end`` (the task's termination cause,
        ``max_lifetime`` or ``diverged``), or None when this agent cannot run ``env_id``."""
        ...


@runtime_checkable
class Freezable(Protocol):
    """An agent with a frozen twin: the same parameters with plasticity switched off."""

    def frozen(self) -> Agent:
        """A new agent equal to this one except that it never changes its weights."""
        ...


class AgentLoadError(ValueError):
    """A checkpoint could not be read or does not match what the submission says."""


class AgentKinds(Protocol):
    """A family of agent kinds that a package provides (the ``timegen.agents`` entries)."""

    kinds: Collection[str]
    """The kind names, e.g. ``ann-oja``."""

    def load(self, kind: str, checkpoint: Path, env_id: str, horizon: int,
             expect: Mapping[str, Any]) -> Agent:  # fmt: skip
        """The agent stored in ``checkpoint``, checked to be ``kind`` trained on ``env_id``
        at ``horizon`` and to match ``expect`` (e.g. ``topology``); raises
        :class:`AgentLoadError` (or a subclass) naming the file and the mismatch."""
        ...


@functools.cache
def agent_kinds() -> dict[str, AgentKinds]:
    """Every installed agent kind, by name (from the ``timegen.agents`` entry points)."""
    kinds: dict[str, AgentKinds] = {}
    for plugin in entry_points(group=PLUGIN_GROUP):
        provider = plugin.load()
        kinds.update(dict.fromkeys(provider.kinds, provider))
    return kinds


def load_agent(kind: str, checkpoint: Path, env_id: str, horizon: int,
               expect: Mapping[str, Any] | None = None, frozen: bool = False) -> Agent:  # fmt: skip
    """Load an agent of a registered ``kind`` from ``checkpoint`` (see :class:`AgentKinds`);
    ``frozen``: its frozen twin (:class:`Freezable`; an agent that offers none is an
    :class:`AgentLoadError`)."""
    providers = agent_kinds()
    if kind not in providers:
        raise AgentLoadError(f"unknown agent kind {kind!r}; choose from {sorted(providers)}")
    agent = providers[kind].load(kind, Path(checkpoint), env_id, horizon, expect or {})
    if not frozen:
        return agent
    if not isinstance(agent, Freezable):
        raise AgentLoadError(
            f"{checkpoint}: agent kind {kind!r} offers no frozen twin (its agent has no "
            "frozen() method), so it cannot be evaluated with plasticity switched off"
        )
    return agent.frozen()


__all__ = [
    "Agent",
    "AgentKinds",
    "AgentLoadError",
    "Batchable",
    "BatchedAgent",
    "Freezable",
    "ReportsFailures",
    "RunsLifetimes",
    "agent_kinds",
    "load_agent",
]
