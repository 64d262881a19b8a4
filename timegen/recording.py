"""Counting a lifetime's return as it runs: one implementation for every recorder.

The scalar recorder (:class:`timegen.wrappers.LifetimeRecorder`) and the vector envs count
with the same two functions, :func:`reset_counts` and :func:`count_step`: plain Python
that runs on lists (one lifetime, stepped in Python) and on numpy arrays (the vector envs
run them compiled, through ``numba.njit``). :class:`LifetimeCounters` holds the counts of
``n`` lifetimes and gives the records of those that ended
(:func:`timegen.lifetimes.lifetime_record`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from timegen import ends
from timegen.horizon import NO_HORIZON
from timegen.lifetimes import lifetime_record
from timegen.windows import checkpoint_steps


def reset_counts(i: int, schedule: Any, total: Any, at_horizon: Any, taken: Any,
                 next_sample: Any) -> None:  # fmt: skip
    """Start lifetime ``i`` again: no return yet, no sample taken."""
    total[i] = 0.0
    at_horizon[i] = 0.0
    taken[i] = 0
    next_sample[i] = schedule[i][0]


def count_step(i: int, step: int, gain: float, horizon: Any, schedule: Any, total: Any,
               at_horizon: Any, taken: Any, next_sample: Any, samples: Any) -> None:  # fmt: skip
    """Lifetime ``i`` took its step number ``step`` (1, 2, ...) and gained ``gain``.

    Adds it to ``total[i]``; at step ``horizon[i]`` keeps the return so far in
    ``at_horizon[i]``; at its next sampling step (``next_sample[i]``, which is
    ``schedule[i][taken[i]]``) stores ``C(step)`` in ``samples[i]`` and counts it in
    ``taken[i]``.
    """
    t = total[i] + gain
    total[i] = t
    if step == horizon[i]:
        at_horizon[i] = t
    if step == next_sample[i]:
        k = taken[i]
        samples[i][k] = t
        taken[i] = k + 1
        next_sample[i] = schedule[i][k + 1]


class LifetimeCounters:
    """The counts of ``n`` lifetimes, one per entry of ``horizons`` (the training horizon
    that splits its return; None: not split), sampled at
    :func:`~timegen.windows.checkpoint_steps` up to ``limit``.

    The attributes ``horizon``, ``schedule``, ``total``, ``at_horizon``, ``taken``,
    ``next_sample`` and ``samples`` (in that order, :attr:`arguments`) are what
    :func:`count_step` updates: numpy arrays for compiled code, or lists with
    ``python=True`` (faster for one lifetime counted in Python). Every schedule ends with a
    0, which no step matches.
    """

    def __init__(
        self,
        horizons: Sequence[int | None],
        limit: int,
        per_decade: int = 10,
        perturbed_at: int | None = None,
        python: bool = False,
    ):
        made = {h: checkpoint_steps(limit, h, per_decade, perturbed_at) for h in set(horizons)}
        width = max(s.size for s in made.values()) + 1
        n = len(horizons)
        schedule = np.zeros((n, width), dtype=np.int64)
        for i, h in enumerate(horizons):
            schedule[i, : made[h].size] = made[h]
        horizon = np.array([NO_HORIZON if h is None else h for h in horizons], dtype=np.int64)
        arrays: tuple[Any, ...] = (
            horizon,
            schedule,
            np.zeros(n),
            np.zeros(n),
            np.zeros(n, dtype=np.int64),
            schedule[:, 0].copy(),
            np.zeros((n, width)),
        )
        self._schedule = schedule  # an array, for slicing, whatever counts
        if python:
            arrays = tuple(a.tolist() for a in arrays)
        (self.horizon, self.schedule, self.total, self.at_horizon, self.taken,
         self.next_sample, self.samples) = arrays  # fmt: skip
        self.arguments = arrays
        """:func:`count_step`'s arguments after ``i, step, gain``."""

    def reset(self, ids: Iterable[int]) -> None:
        """Start the lifetimes ``ids`` again (:func:`reset_counts`)."""
        for i in ids:
            reset_counts(i, *self.resetting)

    @property
    def resetting(self) -> tuple:
        """:func:`reset_counts`' arguments after ``i``."""
        return self.schedule, self.total, self.at_horizon, self.taken, self.next_sample

    def record(self, i: int, lifespan: int, terminated: bool, truncated: bool,
               end: str = ends.UNKNOWN) -> dict:  # fmt: skip
        """The record of lifetime ``i``, which ended after ``lifespan`` steps, ``terminated``
        or ``truncated``, by ``end`` (:func:`~timegen.lifetimes.lifetime_record`)."""
        taken = int(self.taken[i])
        return lifetime_record(
            int(lifespan),
            bool(terminated),
            bool(truncated),
            float(self.total[i]),
            float(self.at_horizon[i]),
            int(self.horizon[i]),
            self._schedule[i, : taken + 1].copy(),
            np.array(self.samples[i][: taken + 1], dtype=np.float64),
            taken,
            end,
        )

    def records(self, ended: np.ndarray, lifespan: np.ndarray, terminated: np.ndarray,
                truncated: np.ndarray, why: np.ndarray) -> np.ndarray:  # fmt: skip
        """One record per lifetime where ``ended`` (None elsewhere), an object array: a
        vector env's ``info["timegen"]``. The arrays have one entry per lifetime; ``why``
        holds each one's ``end`` (:func:`timegen.ends.ends_of`)."""
        out = np.empty(len(ended), dtype=object)  # all None
        ids = np.flatnonzero(ended)
        ended_values = zip(
            ids.tolist(),
            *(a[ids].tolist() for a in (lifespan, terminated, truncated, self.total,
                                        self.at_horizon, self.horizon, self.taken)),
            self._schedule[ids],  # copies, kept by the records
            self.samples[ids],
            np.asarray(why, dtype=object)[ids],
            strict=True,
        )  # fmt: skip
        for i, life, term, trunc, total, at_horizon, horizon, taken, at, got, end in ended_values:
            out[i] = lifetime_record(life, term, trunc, total, at_horizon, horizon, at, got,
                                     taken, str(end))  # fmt: skip
        return out
