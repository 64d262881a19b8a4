"""The benchmark protocol: what a score is measured on, fixed by timegen, not the submitter.

A score under protocol ``v1`` of a task always uses the same training horizons, evaluation
episodes per trained agent, environment seeds and ``max_lifetime``, so two scores of the
same task and protocol are comparable. Any change to these numbers is a new version.

Why these numbers: the paper trains CartPole at H = 100 ... 3000 and Ant at 250, 500, 1000.
The paper evaluated CartPole up to 10,000,000 steps; protocol v1 caps a scored lifetime at
1,000,000 steps (20,000 simulated seconds, 333 times the longest horizon) so a leaderboard
rebuild stays within minutes on two cores; ``timegen reproduce`` runs the paper's 10M.
Reward tasks are evaluated for 10·H_max steps so retention up to k = 10 is defined.
"""

from __future__ import annotations

from dataclasses import dataclass

VERSION = "v1"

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


def task_protocol(env_id: str) -> TaskProtocol:
    """The protocol of a task; a clear error for a task the protocol does not score."""
    try:
        return PROTOCOL[env_id]
    except KeyError:
        raise ValueError(
            f"protocol {VERSION} does not score {env_id!r}; scored tasks: {', '.join(PROTOCOL)}"
        ) from None
