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

**Reward tasks: living to H comes first.** On a reward task an entry *lives to H* when every
scored lifetime lasted at least its training horizon H (``summary["fell_before_h"] == 0``,
:func:`timegen.summary.horizon_counts`). Entries that do not are ranked after every entry
that does, whatever their headline, and their row says why (:func:`fell_before_h_note`): a
lifetime that ends before H earns no reward after H, so its retention (or recovery) says
nothing about what happens after the horizon, and an agent that falls as soon as random
actions do must not outrank one that walked past H. Ranked after, rather than listed
apart, so that the table still shows every entry's numbers in one place. An entry whose
summary does not say (a hand-made one) counts as living to H. Lifespan tasks are unchanged:
their headline already measures how far past H an entry lives.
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


def fell_before_h(entry: Entry) -> int:
    """How many of the entry's lifetimes ended before their training horizon H (0 when its
    summary does not say)."""
    return int(entry.summary.get("fell_before_h") or 0)


def lives_to_h(entry: Entry) -> bool:
    """False for an entry of a reward task with a lifetime that ended before H (ranked after
    those that live to H); True otherwise, and always on a lifespan task."""
    return get_task(entry.submission.env_id).kind != "reward" or fell_before_h(entry) == 0


def fell_before_h_note(entry: Entry) -> str | None:
    """Why an entry is ranked after those that live to H, in words (None when it is not)."""
    if lives_to_h(entry):
        return None
    return (
        f"Fell before H in {fell_before_h(entry)} of {entry.summary.get('lifetimes', '?')} "
        "lifetimes: ranked after the entries that live to H."
    )


def rank_key(entry: Entry) -> tuple[float, ...]:
    """Sort key (ascending = better): on a reward task whether the entry lives to H first,
    then the task's headline metrics; unknown sorts last."""
    key = [0.0 if lives_to_h(entry) else 1.0]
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
    first = "Ranked by "
    if task.kind == "reward":
        first = (
            "Entries that live to H (every lifetime lasts at least its training horizon H) are "
            "ranked first, those with a lifetime that ended before H after them (it earned no "
            "reward after H; their row says so); within each group ranked by "
        )
    parts = []
    for i, name in enumerate(task.headline):
        order = " (lower is better)" if name in LOWER_IS_BETTER else ""
        parts.append((first if i == 0 else "then by ") + MEANINGS[name] + order)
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
