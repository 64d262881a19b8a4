"""The benchmark protocol: what a score is measured on, fixed by timegen, not the submitter.

A score under protocol :data:`VERSION` of a task always uses the same training horizons,
evaluation episodes per trained agent, environment seeds and ``max_lifetime``, so two
scores of the same task and protocol are comparable. Each task's numbers live in its entry
of the task table (:class:`timegen.tasks.Task`: ``horizons``, ``episodes``,
``max_lifetime``); any change to them, or to the rules here, is a new version.
"""

from __future__ import annotations

from dataclasses import dataclass

VERSION = "v1"
PERTURBATION_VERSION = "perturb-v1"
"""Protocol version of the perturbation suite (scored and ranked separately)."""

EVAL_SEED = 1_000_000
"""Evaluation episodes use environment seeds ``EVAL_SEED + e``, away from training seeds."""


@dataclass(frozen=True)
class TaskProtocol:
    """How one task is scored (built from its task-table entry, :attr:`Task.protocol`)."""

    env_id: str
    horizons: tuple[int, ...]
    """Training horizons a submission provides checkpoints for (all of them, for a full
    score; the horizon regression needs at least two)."""
    episodes: int
    """Uncapped lifetimes per trained agent (checkpoint)."""
    max_lifetime: int
    """Cap of each uncapped lifetime; a lifetime reaching it is censored."""
    seed: int = EVAL_SEED
    """Seed of episode 0 (episode e uses ``seed + e``)."""
    version: str = VERSION
    """The protocol version this task's scores belong to."""
