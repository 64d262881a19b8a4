"""Why a lifetime ended: the values of the lifetimes table's ``end`` column.

A lifetime that the environment terminated ended by one of its task's termination causes
(:attr:`timegen.tasks.Task.end_causes`, e.g. ``pole_angle``, ``cart_position``,
``unhealthy``). Every other ending has a name of its own, the same on every task:

- :data:`MAX_LIFETIME`: truncated at the cap of an uncapped lifetime (censored);
- :data:`HORIZON`: truncated at the training horizon H;
- :data:`DIVERGED`: the agent's state (or the simulation) became non-finite;
- :data:`ERROR`: the agent failed (raised, hung, gave an invalid action);
- :data:`UNKNOWN` (``""``): not recorded (a table written before the column existed).

A lifetime terminated on the step it was also truncated ended by its termination cause.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import Any

import numpy as np

MAX_LIFETIME = "max_lifetime"
HORIZON = "horizon"
DIVERGED = "diverged"
ERROR = "error"
UNKNOWN = ""

GENERAL: tuple[str, ...] = (MAX_LIFETIME, HORIZON, DIVERGED, ERROR)
"""The ends every task has; a task's termination causes must not reuse these names."""

UNKNOWN_LABEL = "unknown"
"""How :func:`count_ends` names :data:`UNKNOWN` (a JSON key that reads)."""


def truncation_end(horizon: int | None) -> str:
    """Why a lifetime truncated under ``horizon`` ended: :data:`HORIZON` for an int H,
    :data:`MAX_LIFETIME` for None (uncapped, so truncated only at the cap)."""
    return MAX_LIFETIME if horizon is None else HORIZON


def end_of(terminated: bool, truncated: bool, cause: str, truncation: str) -> str:
    """The end of a lifetime that ended ``terminated`` (by ``cause``) or ``truncated`` (by
    ``truncation``, :func:`truncation_end`); termination wins when both hold."""
    if terminated:
        return cause
    return truncation if truncated else UNKNOWN


def ends_of(terminated: Any, truncated: Any, causes: Any, truncations: Any) -> np.ndarray:
    """:func:`end_of` for arrays, one entry per lifetime (an object array of str)."""
    out = np.where(truncated, np.asarray(truncations, dtype=object), UNKNOWN)
    return np.where(terminated, np.asarray(causes, dtype=object), out).astype(object)


def count_ends(ends: Iterable[str]) -> dict[str, int]:
    """``{end: number of lifetimes}``, the most frequent first (ties by name);
    :data:`UNKNOWN` is counted as :data:`UNKNOWN_LABEL`."""
    counts = Counter(str(e) or UNKNOWN_LABEL for e in ends)
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


__all__ = [
    "DIVERGED",
    "ERROR",
    "GENERAL",
    "HORIZON",
    "MAX_LIFETIME",
    "UNKNOWN",
    "UNKNOWN_LABEL",
    "count_ends",
    "end_of",
    "ends_of",
    "truncation_end",
]
