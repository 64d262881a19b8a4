"""Who is ranked, in which order, and the rule in words.

**Complete submissions only.** A submission is ranked when it has every training horizon of
its task's protocol with at least :data:`timegen.protocol.MIN_RUNS_PER_HORIZON` runs
(trained agents; :func:`timegen.submission.missing_runs`); the others are listed as
incomplete with what they lack, so a subset of horizons chosen for a better pooled headline
cannot rank.

**Order.** Per task, by the task's headline metrics (:attr:`timegen.tasks.Task.headline`)
in turn, each best first (:data:`timegen.metrics.LOWER_IS_BETTER` ascending, the others
descending; an unknown value last); equal headline values share a rank (1, 1, 3). Tasks
appear in the task table's order, the paper's tasks first (CartPole, then Ant), then the
perturbation suite.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from timegen.metrics import LOWER_IS_BETTER, MEANINGS
from timegen.perturbations import Perturbation
from timegen.protocol import MIN_RUNS_PER_HORIZON, TaskProtocol
from timegen.tasks import TASKS, get_task

from .entry import Entry, metric


def task_order(env_id: str) -> tuple[bool, int, int]:
    """Sort key of a task on the board: the task table's order, the perturbation suite
    after the paper's tasks and grouped by base task."""
    task = get_task(env_id)
    order = list(TASKS)
    return (task.is_suite, order.index(task.trained_on), order.index(env_id))


def rank_key(entry: Entry) -> tuple[float, ...]:
    """Sort key (ascending = better) from the task's headline metrics; unknown sorts last."""
    key = []
    for name in get_task(entry.submission.env_id).headline:
        value = metric(entry.summary, name)[0]
        better_first = value if name in LOWER_IS_BETTER else -value
        key.append(math.inf if math.isnan(value) else better_first)
    return tuple(key)


def rank(entries: Iterable[Entry]) -> dict[str, list[tuple[int, Entry]]]:
    """Task -> ``(rank, entry)`` best first, for the ranked entries; tasks in board order."""
    tasks: dict[str, list[Entry]] = {}
    for entry in entries:
        if entry.ranked:
            tasks.setdefault(entry.submission.env_id, []).append(entry)
    board = {}
    for task in sorted(tasks, key=task_order):
        ordered = sorted(tasks[task], key=lambda e: (rank_key(e), e.name))
        rows: list[tuple[int, Entry]] = []
        for i, entry in enumerate(ordered):
            tied = rows and rank_key(rows[-1][1]) == rank_key(entry)
            rows.append((rows[-1][0] if tied else i + 1, entry))
        board[task] = rows
    return board


def incomplete(entries: Iterable[Entry]) -> list[Entry]:
    """The entries with a result that lack runs to be ranked, in board order."""
    waiting = (e for e in entries if e.has_result and e.missing)
    return sorted(waiting, key=lambda e: (task_order(e.submission.env_id), e.name))


def ranking_rule(env_id: str) -> str:
    """How ``env_id`` is ranked, in words, from the facts :func:`rank_key` uses."""
    task = get_task(env_id)
    parts = []
    for i, name in enumerate(task.headline):
        order = " (lower is better)" if name in LOWER_IS_BETTER else ""
        parts.append(("Ranked by " if i == 0 else "then by ") + MEANINGS[name] + order)
    rule = ", ".join(parts) + "."
    if not task.is_suite:
        return rule
    perturbation = Perturbation.parse(task.perturbation or "")
    when = perturbation.at if perturbation.at is not None else f"{perturbation.at_horizon:g}·H"
    return f"Perturbation `{perturbation}`: the world changes after step T = {when}. {rule}"


def completeness_rule(protocol: TaskProtocol) -> str:
    """Which submissions of a task are ranked, in words."""
    runs = "run" if MIN_RUNS_PER_HORIZON == 1 else "runs"
    return (
        f"Only complete submissions are ranked: at least {MIN_RUNS_PER_HORIZON} {runs} "
        f"(trained agent) at each horizon of protocol {protocol.version}."
    )
