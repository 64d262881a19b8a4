"""The benchmark protocol: what a score is measured on, fixed by timegen, not the submitter.

A score under protocol ``v1`` of a task always uses the same training horizons, evaluation
episodes per trained agent, environment seeds and ``max_lifetime``, so two scores of the
same task and protocol are comparable. Any change to these numbers is a new version.

Why these numbers: the paper trains CartPole at H = 100 ... 3000 and Ant at 250, 500, 1000.
The paper evaluated CartPole up to 10,000,000 steps; protocol v1 caps a scored lifetime at
1,000,000 steps (20,000 simulated seconds, 333 times the longest horizon) so a leaderboard
rebuild stays within minutes on two cores; ``timegen reproduce`` runs the paper's 10M.
Reward tasks are evaluated for 10·H_max steps so retention up to k = 10 is defined.

**The perturbation suite** (:data:`timegen.perturbations.SUITE`, an extension beyond the
paper) has its own version, :data:`PERTURBATION_VERSION`: each suite id uses its base
task's horizons (so the same checkpoints are scored) and changes the world at 2·H. Lifespan
tasks run to 50,000 steps (CartPole, pendulums; >= 14·H_max after the change) or 10,000
(Hopper); Ant to 10,000 (the recovery window [2H, 3H] and 7·H_max of search for the time to
recover fit). A change to the suite's perturbations or numbers is a new version.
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
    """How one task is scored."""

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


PROTOCOL: dict[str, TaskProtocol] = {
    p.env_id: p
    for p in (
        TaskProtocol("timegen/CartPole-v1", (100, 200, 400, 800, 1600, 3000), 5, 1_000_000),
        TaskProtocol("timegen/Ant-v5", (250, 500, 1000), 2, 10_000),
        TaskProtocol("timegen/InvertedPendulum-v5", (100, 200, 400, 800), 5, 100_000),
        TaskProtocol("timegen/InvertedDoublePendulum-v5", (100, 200, 400, 800), 5, 100_000),
        TaskProtocol("timegen/Hopper-v5", (250, 500, 1000), 3, 10_000),
        TaskProtocol("timegen/PointMaze_UMaze-v3", (300,), 3, 3_000),
        TaskProtocol("timegen/AntMaze_UMaze-v5", (700,), 2, 7_000),
    )
}

_SUITE_SETTINGS: dict[str, tuple[int, int]] = {
    "timegen/CartPole-v1": (5, 50_000),
    "timegen/Ant-v5": (2, 10_000),
    "timegen/InvertedPendulum-v5": (5, 50_000),
    "timegen/InvertedDoublePendulum-v5": (5, 50_000),
    "timegen/Hopper-v5": (3, 10_000),
}
"""Base id -> (episodes, max_lifetime) of its perturbation-suite tasks."""


def _suite_protocols() -> dict[str, TaskProtocol]:
    from timegen.perturbations import SUITE

    return {
        task.id: TaskProtocol(
            task.id,
            PROTOCOL[task.base_id].horizons,
            *_SUITE_SETTINGS[task.base_id],
            version=PERTURBATION_VERSION,
        )
        for task in SUITE.values()
    }


PROTOCOL.update(_suite_protocols())


def task_protocol(env_id: str) -> TaskProtocol:
    """The protocol of a task; a clear error for a task the protocol does not score."""
    try:
        return PROTOCOL[env_id]
    except KeyError:
        raise ValueError(
            f"protocols {VERSION} and {PERTURBATION_VERSION} do not score {env_id!r}; scored "
            f"tasks: {', '.join(PROTOCOL)}"
        ) from None
