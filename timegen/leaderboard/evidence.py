"""Results are evidence, not claims: the board's manifest and the checks a stored result
passes before the board uses it.

**The manifest** (``results/MANIFEST.json``, :data:`MANIFEST`) is written by
``timegen leaderboard build`` only, after each entry it scores and each scratch run it
keeps. Format :data:`FORMAT`::

    {"format": "timegen-board-manifest/1",
     "entries": {NAME: {"cache_key": ..., "agent": ..., "env_id": ..., "protocol": {...},
                        "runs": {"100": 3, ...}, "lifetimes": {"sha256": ..., "rows": 90},
                        "timegen": ..., "python": ..., "scored_at": ...}},
     "scratch": {NAME: {RUN_FILE: SHA256}}}

``cache_key`` is :func:`timegen.leaderboard.board.cache_key` (null when the scoring failed:
then the entry is never reused), ``agent`` the content key
(:func:`timegen.content.agent_key`), ``protocol`` the :class:`~timegen.protocol.TaskProtocol`
the lifetimes were scored under and ``runs`` how many trained agents each horizon had.
``scratch`` holds the SHA-256 of each run file kept in ``results/.NAME.new/runs/`` by an
interrupted or failed scoring.

**What the board believes.** Never a ``summary.json``: every summary it shows is computed
again from ``lifetimes.csv`` (:func:`summary_of`), and only from a lifetimes file that
:func:`verified` accepts: its SHA-256 is the manifest's, its columns and types are those of
:mod:`timegen.lifetimes`, and its rows are exactly the protocol's (one per episode of every
run at every horizon, seeds ``seed + e``, the protocol's ``max_lifetime``, the entry's name
and task). A scratch run file is read back only when its SHA-256 is the one the manifest
recorded when the build wrote it (:class:`ScratchLedger`). Anything else (a summary edited by
hand, a lifetimes file changed after the build, a planted run file) is not used: the entry is
scored again.

What this cannot stop alone: a process that outlives scoring and rewrites the manifest
itself along with the lifetimes; the agent sandbox (no survivors, no write access outside
its scratch folder) closes that.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from timegen import __version__
from timegen.files import write_atomic
from timegen.lifetimes import COLUMN_TYPES, COLUMNS, DEFAULTS, decoded, make_table
from timegen.protocol import TaskProtocol
from timegen.submission import Submission, sha256_file
from timegen.summary import summarize

MANIFEST = "MANIFEST.json"
"""The manifest's file name, in a board's ``results/`` folder."""
FORMAT = "timegen-board-manifest/1"
"""The manifest's format (a file in another format is not believed: every entry rescored)."""

_KINDS = {np.int64: "i", bool: "b", np.float64: "fi", str: "O"}
"""The numpy dtype kinds a CSV column may read back as, per column type of the table."""


@dataclass
class Manifest:
    """A board's manifest (see the module docstring), read from and written to ``path``."""

    path: Path
    entries: dict[str, dict[str, Any]] = field(default_factory=dict)
    scratch: dict[str, dict[str, str]] = field(default_factory=dict)

    @classmethod
    def load(cls, results: Path) -> Manifest:
        """The manifest of the ``results`` folder (empty when missing, unreadable or in
        another format)."""
        path = Path(results) / MANIFEST
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            data = {}
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            return cls(path)
        entries, scratch = data.get("entries"), data.get("scratch")
        return cls(
            path,
            {k: v for k, v in (entries or {}).items() if isinstance(v, dict)},
            {k: v for k, v in (scratch or {}).items() if isinstance(v, dict)},
        )

    def save(self) -> None:
        """Write the manifest atomically."""
        data = {"format": FORMAT, "entries": self.entries, "scratch": self.scratch}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(self.path, json.dumps(data, indent=1, sort_keys=True) + "\n")

    def record(self, name: str, entry: dict[str, Any]) -> None:
        """Record ``name``'s new result (its scratch runs are gone with it) and save."""
        self.entries[name] = entry
        self.scratch.pop(name, None)
        self.save()

    def keep_only(self, names: Iterable[str]) -> None:
        """Forget the entries and scratch runs of every name not in ``names``; save if any."""
        keep = set(names)
        gone = [n for n in (*self.entries, *self.scratch) if n not in keep]
        for name in gone:
            self.entries.pop(name, None)
            self.scratch.pop(name, None)
        if gone:
            self.save()


def result_record(submission: Submission, protocol: TaskProtocol, key: str | None,
                  agent: str, lifetimes: Path, scored_at: str) -> dict[str, Any]:  # fmt: skip
    """The manifest entry of a result just written (``key`` None: its scoring failed)."""
    rows = len(pd.read_csv(lifetimes, usecols=["agent"]))
    return {
        "cache_key": key,
        "submission": submission.path.name,
        "agent": agent,
        "env_id": submission.env_id,
        "protocol": asdict(protocol),
        "runs": {str(h): submission.runs(h) for h in submission.horizons},
        "lifetimes": {"sha256": sha256_file(lifetimes), "rows": rows},
        "timegen": __version__,
        "python": platform.python_version(),
        "scored_at": scored_at,
    }


@dataclass(frozen=True)
class Scratch:
    """:class:`timegen.scoring.RunLedger` of one entry's scratch runs: a run file is read
    back only when the manifest recorded its SHA-256 when the build wrote it."""

    manifest: Manifest
    name: str

    def trusts(self, path: Path) -> bool:
        """True when ``path`` is a run file this board's build wrote, unchanged since."""
        recorded = self.manifest.scratch.get(self.name, {}).get(path.name)
        return recorded is not None and recorded == sha256_file(path)

    def saved(self, path: Path) -> None:
        """Record the run file the build has just written."""
        self.manifest.scratch.setdefault(self.name, {})[path.name] = sha256_file(path)
        self.manifest.save()


def read_lifetimes(path: Path) -> tuple[pd.DataFrame | None, str]:
    """``(table, "")``: the lifetimes table in ``path`` with every column of
    :data:`timegen.lifetimes.COLUMNS` of its type; else ``(None, why)``."""
    try:
        frame = pd.read_csv(path, dtype={c: str for c in ("error", "perturbation", "end")},
                            keep_default_na=False)  # fmt: skip
    except (OSError, ValueError) as exc:
        return None, f"{path.name} cannot be read as a table: {exc}"
    for column in COLUMNS:
        if column not in frame.columns:
            if column in DEFAULTS:
                continue
            return None, f"{path.name} lacks column {column!r}"
        if len(frame) and frame[column].dtype.kind not in _KINDS[COLUMN_TYPES[column]]:
            return None, (f"{path.name}: column {column!r} holds {frame[column].dtype} values, "
                          f"not {np.dtype(COLUMN_TYPES[column]).name}")  # fmt: skip
    table = make_table(frame.to_dict("records"))
    try:
        decoded(table)
    except (TypeError, ValueError) as exc:
        return None, f"{path.name}: a checkpoint series is not a JSON list of numbers: {exc}"
    return table, ""


def recorded_protocol(record: Mapping[str, Any]) -> TaskProtocol:
    """The protocol a manifest entry says its lifetimes were scored under."""
    settings = dict(record["protocol"])
    return TaskProtocol(**{**settings, "horizons": tuple(settings["horizons"])})


def protocol_problem(table: pd.DataFrame, record: Mapping[str, Any], name: str) -> str:
    """Why ``table`` is not exactly the lifetimes ``record`` (a manifest entry) says entry
    ``name`` was scored for, or ``""``: one row per episode ``e`` (seed ``seed + e``) of every
    run at every horizon, the protocol's cap, the entry's name and task, no error rows and
    lifespans within the cap."""
    protocol = recorded_protocol(record)
    if set(table["agent"]) - {name} or set(table["env_id"]) - {record["env_id"]}:
        return f"rows of another agent or task than {name!r} on {record['env_id']}"
    expected = {
        (int(h), run, e) for h, n in record["runs"].items() for run in range(int(n))
        for e in range(protocol.episodes)
    }  # fmt: skip
    found = list(zip(table["horizon"], table["run"], table["episode"], strict=True))
    if len(found) != len(expected) or set(found) != expected:
        return (f"{len(table)} rows, not the protocol's {len(expected)} (one per episode of "
                "every run at every horizon)")  # fmt: skip
    if (table["seed"] != protocol.seed + table["episode"]).any():
        return f"seeds other than the protocol's ({protocol.seed} + episode)"
    cap = protocol.max_lifetime
    if (table["max_lifetime"] != cap).any() or (table["lifespan"] > cap).any():
        return f"a cap other than the protocol's max_lifetime {cap}"
    if (table["lifespan"] < 0).any() or (table["censored"] & (table["lifespan"] != cap)).any():
        return "negative lifespans, or censored ones below max_lifetime"
    if (table["error"] != "").any():
        return "error rows (a failed scoring is never reused)"
    return ""


@dataclass(frozen=True)
class Evidence:
    """A stored result the board verified: its lifetimes and its manifest entry."""

    table: pd.DataFrame
    record: dict[str, Any]


def verified(results: Path, name: str, manifest: Manifest) -> Evidence | str:
    """``results/name``'s lifetimes when the manifest vouches for them and they are the
    protocol's (see the module docstring); else why not."""
    record = manifest.entries.get(name)
    if record is None:
        return "no manifest entry (not written by this board's build)"
    if not record.get("cache_key"):
        return "its scoring failed"
    path = results / name / "lifetimes.csv"
    try:
        actual = sha256_file(path)
    except OSError:
        return "lifetimes.csv is missing"
    if actual != record.get("lifetimes", {}).get("sha256"):
        return "lifetimes.csv is not the one the build wrote (its SHA-256 is not the manifest's)"
    table, why = read_lifetimes(path)
    if table is None:
        return why
    try:
        why = protocol_problem(table, record, name)
    except (KeyError, TypeError, ValueError) as exc:
        why = f"its manifest entry is malformed: {exc}"
    return why or Evidence(table, record)


def summary_of(evidence: Evidence, submission: Submission) -> dict[str, Any]:
    """The summary of ``evidence``, computed again from its lifetimes (never read from a
    ``summary.json``), with the provenance its manifest entry recorded."""
    record = evidence.record
    protocol = recorded_protocol(record)
    summary = summarize(evidence.table, record["env_id"], protocol)
    summary.update(
        submission=submission.name, authors=list(submission.authors), error=None, errors=[],
        timegen_version=record.get("timegen"), python=record.get("python"),
        leaderboard={"cache_key": record["cache_key"], "scored_at": record["scored_at"]},
    )  # fmt: skip
    return summary


__all__ = [
    "FORMAT",
    "MANIFEST",
    "Evidence",
    "Manifest",
    "Scratch",
    "protocol_problem",
    "read_lifetimes",
    "recorded_protocol",
    "result_record",
    "summary_of",
    "verified",
]
