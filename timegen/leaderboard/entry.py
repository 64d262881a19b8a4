"""One submission on the board (:class:`Entry`), what a build did (:class:`BuildReport`), and
how a stored result's headline metrics are read (:func:`metric`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from timegen.metrics import INFINITE_WHEN_MISSING
from timegen.submission import Submission


@dataclass
class Entry:
    """One submission on the board and what became of it."""

    submission: Submission
    status: str = "pending"
    """``cached`` (result reused), ``scored`` (scored now) or ``failed``."""
    summary: dict[str, Any] = field(default_factory=dict)
    """The result's ``summary.json`` (for a failed rebuild: the previous result's, if any)."""
    error: str | None = None
    missing: tuple[str, ...] = ()
    """What the submission lacks to be ranked (horizons or runs of the protocol)."""
    previous: bool = False
    """True when this rebuild failed and ``summary`` is the result of an earlier one."""

    @property
    def name(self) -> str:
        """The submission's name."""
        return self.submission.name

    @property
    def has_result(self) -> bool:
        """True when the entry has a complete result to show: scored now, cached, or kept
        from an earlier build after this rebuild failed."""
        return self.status in ("cached", "scored") or (self.previous and bool(self.summary))

    @property
    def ranked(self) -> bool:
        """True when the entry has a result and every protocol horizon with enough runs."""
        return self.has_result and not self.missing

    @property
    def state(self) -> str:
        """``ok``, ``incomplete``, ``failed`` (no result) or ``failed-kept`` (this rebuild
        failed; the previous result is shown)."""
        if self.status == "failed":
            return "failed-kept" if self.has_result else "failed"
        return "incomplete" if self.missing else "ok"


@dataclass
class BuildReport:
    """What a build did: the entries, the problems found, the files written."""

    entries: list[Entry]
    problems: list[str]
    written: list[Path] = field(default_factory=list)

    def names(self, status: str) -> list[str]:
        """Names of the entries with ``status``."""
        return [e.name for e in self.entries if e.status == status]

    @property
    def ok(self) -> bool:
        """True when no problem was found."""
        return not self.problems


def metric(summary: Mapping[str, Any], name: str) -> tuple[float, float, float]:
    """``(value, low, high)`` of a headline metric; NaN when absent or undefined.

    summary.json writes an infinite value as ``"inf"``. Results written before that used
    ``null`` for an infinite KM median, so for those metrics
    (:data:`timegen.metrics.INFINITE_WHEN_MISSING`) ``null`` still reads as infinite (a
    ``null`` bound too, with at least two lifetimes: a CI is only undefined below two).
    """
    estimate = summary.get("headline", {}).get(name)
    if not estimate:
        return (math.nan, math.nan, math.nan)
    infinite = name in INFINITE_WHEN_MISSING
    enough = summary.get("lifetimes", 0) >= 2

    def number(value: Any, is_bound: bool) -> float:
        if value is not None:
            return float(value)  # numbers, and "inf" / "-inf"
        if infinite and (not is_bound or enough):
            return math.inf
        return math.nan

    return (
        number(estimate.get("value"), False),
        number(estimate.get("low"), True),
        number(estimate.get("high"), True),
    )
