"""The benchmark protocol: what a score is measured on, fixed by timegen, not the submitter.

A score under protocol :data:`VERSION` of a task always uses the same training horizons,
evaluation episodes per trained agent, environment seeds and ``max_lifetime``, so two
scores of the same task and protocol are comparable. Each task's numbers live in its entry
of the task table (:class:`timegen.tasks.Task`: ``horizons``, ``episodes``,
``max_lifetime``); any change to them, or to the rules here, is a new version.

**Versions.** v1 ranked any subset of a task's horizons on the pooled headline, so a
submission could leave out the horizons it did badly at; v2 ranks only complete submissions
(:data:`MIN_RUNS_PER_HORIZON`). The perturbation suite follows the same rule, so it went from
perturb-v1 to perturb-v2. v3 (and perturb-v3) makes the trained agent the statistical unit:
every CI resamples trained agents (checkpoints), then lifetimes within each; each lifetime
records why it ended (the table's ``end``); and on a reward task an entry with a lifetime
that ended before H is ranked after every entry that lives to H. Results scored under an
earlier version are not comparable (the leaderboard's cached results are keyed by the
version, so they are scored again).
"""

from __future__ import annotations

from dataclasses import dataclass

VERSION = "v3"
"""Protocol version of the tasks outside the perturbation suite."""
PERTURBATION_VERSION = "perturb-v3"
"""Protocol version of the perturbation suite (scored and ranked separately)."""

MIN_RUNS_PER_HORIZON = 1
"""Only complete submissions are ranked: one with at least this many runs (trained agents,
one checkpoint each) at every training horizon of its task's protocol.

Why every horizon: the headline pools the lifetimes of all horizons, so leaving one out
changes what is measured (a weak controller scored KM median L/H 5.3 with all six CartPole
horizons and 38.0 with H = 100 alone). Why 1: one run already gives the protocol's
``episodes`` lifetimes at that horizon, and a third-party agent without checkpoint files
has exactly one run per horizon (an empty list), so a higher minimum would shut it out;
more runs narrow the intervals and are welcome, but not required.
"""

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
