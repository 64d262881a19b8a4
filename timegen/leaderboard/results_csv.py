"""``results.csv``: one row per submission × task, with the headline metrics and 95% CIs.

``status`` is ``ok`` (ranked), ``incomplete`` (scored, but some protocol horizon lacks
runs: ``missing`` says which), ``failed-kept`` (the latest rebuild failed, ``error`` says
why; the metrics are the previous result's) or ``failed`` (no result). Infinite values are
written ``inf``, unknown ones empty.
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
    "horizons",
    "lifetimes",
    "status",
    *(f"{m}{s}" for m in LABELS for s in ("", "_low", "_high")),
    "protocol",
    "timegen_version",
    "scored_at",
    "missing",
    "error",
)


def agent_id(entry: Entry) -> str:
    """The agent exactly as the submission names it: a reference kind or an entry point."""
    agent = entry.submission.agent
    return str(agent.get("kind") or agent.get("entry_point") or "")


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
        "horizons": " ".join(map(str, sub.horizons)),
        "lifetimes": summary.get("lifetimes"),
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
    frame["lifetimes"] = frame["lifetimes"].astype("Int64")
    return frame


def write_csv(entries: Sequence[Entry], path: Path) -> Path:
    """Write ``results.csv`` (infinite values as ``inf``, unknown as empty)."""
    text = results_frame(entries).to_csv(index=False, na_rep="", float_format="%.6g")
    write_atomic(path, text)
    return path


def read_results(path: Path) -> pd.DataFrame:
    """Read a ``results.csv`` back (``inf`` parses as infinity)."""
    return pd.read_csv(path, dtype={"rank": "Int64", "lifetimes": "Int64"}, keep_default_na=True)
