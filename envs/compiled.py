"""The core's per-step rules compiled with numba, for the vector envs and the agents' kernels.

Each is the plain-Python function of :mod:`timegen.horizon` or :mod:`timegen.recording`,
compiled unchanged: one definition, run as Python by the scalar wrappers and as machine
code here.
"""

from __future__ import annotations

import numba

from timegen import horizon, recording

_NO_REFCOUNTS = {"_nrt": False}
"""Compiled without numba's reference counting: these functions allocate nothing and only
read and write the arrays they are given. Counting the references of the six arrays of
:func:`count_step` on every call cost ~20 ns per environment step (measured on 2,048
environments), ten times the counting itself. Not cached on their own (numba's cache
does not tell these flags apart): the cached kernels that call them hold their code, so
a kernel's cache must be refreshed (its file touched) after a change to the core
function it calls."""

is_truncated = numba.njit(**_NO_REFCOUNTS)(horizon.is_truncated)
""":func:`timegen.horizon.is_truncated`, compiled."""

reset_counts = numba.njit(**_NO_REFCOUNTS)(recording.reset_counts)
""":func:`timegen.recording.reset_counts`, compiled."""

count_step = numba.njit(**_NO_REFCOUNTS)(recording.count_step)
""":func:`timegen.recording.count_step`, compiled."""


@numba.njit(cache=True)
def count_steps(ids, steps, gains, horizon, schedule, total, at_horizon, taken, next_sample,
                samples):  # fmt: skip
    """:func:`count_step` for the lifetimes ``ids`` (``steps``, ``gains``: one per lifetime)."""
    for i in ids:
        count_step(i, steps[i], gains[i], horizon, schedule, total, at_horizon, taken,
                   next_sample, samples)  # fmt: skip


@numba.njit(cache=True)
def reset_all(ids, schedule, total, at_horizon, taken, next_sample):  # fmt: skip
    """:func:`reset_counts` for the lifetimes ``ids``."""
    for i in ids:
        reset_counts(i, schedule, total, at_horizon, taken, next_sample)
