"""``results.csv``: one row per submission × task, with the headline metrics and 95% CIs.

``status`` is ``ok`` (ranked), ``incomplete`` (scored, but some protocol horizon lacks
runs: ``missing`` says which), ``failed-kept`` (the latest rebuild failed, ``error`` says
why; the metrics are the previous result's) or ``failed`` (no result). ``frozen`` is true
for a reference agent scored as its frozen twin; ``fell_before_h`` counts the lifetimes that
ended before their training horizon H (on a reward task, an entry with any is ranked after
those without); ``ends`` says why the lifetimes ended (``cause=count; ...``, most frequent
first; empty for results scored before that was counted). Infinite values are written
``inf``, unknown ones empty.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from timegen.files import write_atomic
from timegen.metrics import LABELS
from timegen.protocol import VERSION
from timegen.tasks import get_task

from .entry import Entry, metric
from .ranking import rank, task_order

CSV_COLUMNS: tuple[str, ...] = (
    "task",
    "kind",
    "rank",
    "submission",
    "authors",
    "agent",
    "frozen",
    "horizons",
    "lifetimes",
    "fell_before_h",
    "ends",
    "status",
    *(f"{m}{s}" for m in LABELS for s in ("", "_low", "_high")),
    "protocol",
    "timegen_version",
    "scored_at",
    "missing",
    "error",
)


def agent_id(entry: Entry) -> str:
    """The agent exactly as the submission names it: a reference kind, an entry point or
    ``onnx`` (a policy exported to ONNX)."""
    agent = entry.submission.agent
    return str(agent.get("kind") or agent.get("entry_point") or ("onnx" if "onnx" in agent else ""))


def ends_field(summary: dict[str, Any]) -> str:
    """``summary["ends"]`` as ``cause=count; ...``, most frequent first (empty if absent)."""
    ends = sorted((summary.get("ends") or {}).items(), key=lambda item: (-int(item[1]), item[0]))
    return "; ".join(f"{cause}={int(n)}" for cause, n in ends)


def result_row(entry: Entry, position: int | None) -> dict[str, Any]:
    """The ``results.csv`` row of an entry."""
    sub, summary = entry.submission, entry.summary
    row: dict[str, Any] = {
        "task": sub.env_id,
        "kind": get_task(sub.env_id).kind,
        "rank": position,
        "submission": sub.name,
        "authors": "; ".join(sub.authors),
        "agent": agent_id(entry),
        "frozen": sub.is_frozen,
        "horizons": " ".join(map(str, sub.horizons)),
        "lifetimes": summary.get("lifetimes"),
        "fell_before_h": summary.get("fell_before_h"),
        "ends": ends_field(summary),
        "status": entry.state,
        "protocol": summary.get("protocol", VERSION),
        "timegen_version": summary.get("timegen_version"),
        "scored_at": summary.get("leaderboard", {}).get("scored_at"),
        "missing": "; ".join(entry.missing),
        "error": entry.error or "",
    }
    for name in LABELS:
        if name in summary.get("headline", {}):
            value, low, high = metric(summary, name)
            row.update({name: value, f"{name}_low": low, f"{name}_high": high})
    return row


def results_frame(entries: Sequence[Entry]) -> pd.DataFrame:
    """Ranked entries by task and rank, then the unranked ones (by task and name)."""
    board = rank(entries)
    rows = [result_row(e, r) for task in board for r, e in board[task]]
    others = sorted(
        (e for e in entries if not e.ranked),
        key=lambda e: (task_order(e.submission.env_id), e.name),
    )
    rows += [result_row(e, None) for e in others]
    frame = pd.DataFrame(rows, columns=list(CSV_COLUMNS))
    frame["rank"] = frame["rank"].astype("Int64")
    for column in ("lifetimes", "fell_before_h"):
        frame[column] = frame[column].astype("Int64")
    return frame


def write_csv(entries: Sequence[Entry], path: Path) -> Path:
    """Write ``results.csv`` (infinite values as ``inf``, unknown as empty)."""
    text = results_frame(entries).to_csv(index=False, na_rep="", float_format="%.6g")
    write_atomic(path, text)
    return path


def read_results(path: Path) -> pd.DataFrame:
    """Read a ``results.csv`` back (``inf`` parses as infinity)."""
    integers = dict.fromkeys(("rank", "lifetimes", "fell_before_h"), "Int64")
    return pd.read_csv(path, dtype={**integers, "ends": str}, keep_default_na=True)
