"""The windows of a lifetime: where the recorder samples and where the metrics look.

One set, read by both sides: the recorder (:class:`timegen.wrappers.LifetimeRecorder`, the
vector envs) samples the cumulative return ``C(t)`` at :func:`checkpoint_steps`, which
holds every edge of every window here; the metrics (:mod:`timegen.metrics`) read ``C(t)``
at those edges (exactly, never between two samples).

- Retention ``R(k)`` compares the reward rate in ``[H, k·H]`` with the one in ``[0, H]``,
  for k in :data:`RETENTION_KS`.
- Collapse windows: consecutive blocks of :func:`window_width` steps from H to ``10·H``
  (:func:`collapse_windows`).
- Around a perturbation at step T: the windows ``[T - W, T]`` and ``[T, T + W]``,
  ``W = min(H, T)`` (:func:`perturbation_window`), and recovery blocks of
  :func:`window_width` steps from T (:func:`recovery_windows`).
"""

from __future__ import annotations

import numpy as np

RETENTION_KS = (2, 5, 10)
"""The multiples k of the training horizon H at which retention ``R(k)`` is reported."""

RETENTION_MULTIPLES = (1, *RETENTION_KS)
"""The multiples k of H at which ``C(k·H)`` is read (k = 1: the in-horizon return)."""

WINDOWS_PER_HORIZON = 10
"""Blocks per training horizon: a block is ``H // 10`` steps (at least 1)."""

REWARD_SPAN = 10
"""Collapse windows cover ``[H, REWARD_SPAN · H]``."""

RECOVERY_WINDOWS = 100
"""Recovery blocks after a perturbation: ``T + j·w`` for j = 0 ... 99 (up to ``T + 10·H``)."""

PRE_PERTURBATION_SAMPLES = 10
"""Blocks sampled before a perturbation, ``T - j·w`` for j = 1 ... 10 (for plots)."""


def window_width(horizon: int) -> int:
    """Width ``w`` of one block, ``max(1, H // 10)``."""
    return max(1, int(horizon) // WINDOWS_PER_HORIZON)


def collapse_windows(horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """``(starts, ends)`` of the collapse blocks: ``t = H + j·w < 10·H``, ending at ``t + w``."""
    width = window_width(horizon)
    starts = np.arange(horizon, REWARD_SPAN * horizon, width, dtype=np.int64)
    return starts, starts + width


def perturbation_window(at: int, horizon: int) -> int:
    """Width ``W = min(H, T)`` of the windows just before and just after a perturbation at T."""
    return min(int(horizon), int(at))


def recovery_windows(at: int, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """``(starts, ends)`` of the recovery blocks: ``t = T + j·w`` (j < 100), ending at ``t + w``."""
    width = window_width(horizon)
    starts = at + np.arange(RECOVERY_WINDOWS, dtype=np.int64) * width
    return starts, starts + width


def checkpoint_steps(
    limit: int,
    horizon: int | None = None,
    per_decade: int = 10,
    perturbed_at: int | None = None,
) -> np.ndarray:
    """Steps at which a lifetime's cumulative return is sampled, up to ``limit``.

    The union of: log-spaced steps ``round(10 ** (i / per_decade))`` for i = 0, 1, ...;
    with a training horizon H, the multiples ``k · H`` for k in :data:`RETENTION_MULTIPLES`,
    a linear grid every ``w = max(1, H // 10)`` steps up to ``10 · H`` (for reward curves)
    and the edges of :func:`collapse_windows`. Sorted, unique, all <= ``limit``: a 10M-step
    lifetime needs under 200 samples.

    With a perturbation at step T, also ``T ± H``, ``T ± W`` (:func:`perturbation_window`),
    the edges of :func:`recovery_windows` and ``T - j · w`` for j = 1 ... 10 (those >= 1);
    without H, ``w = max(1, T // 10)`` and the recovery blocks use it. A ``limit`` below 1
    (a lifetime that diverged before its first step, e.g. from NaN parameters) has none.
    """
    if limit < 1:
        return np.empty(0, dtype=np.int64)
    count = int(np.floor(np.log10(limit) * per_decade)) + 1
    parts = [np.round(10.0 ** (np.arange(count) / per_decade)).astype(np.int64)]
    if horizon is not None:
        grid = np.arange(1, REWARD_SPAN * WINDOWS_PER_HORIZON + 1) * window_width(horizon)
        starts, ends = collapse_windows(horizon)
        multiples = np.asarray(RETENTION_MULTIPLES, dtype=np.int64) * horizon
        parts += [multiples, grid[grid <= REWARD_SPAN * horizon], starts, ends]
    if perturbed_at is not None:
        scale = horizon if horizon is not None else perturbed_at
        starts, ends = recovery_windows(perturbed_at, scale)
        before = perturbed_at - np.arange(1, PRE_PERTURBATION_SAMPLES + 1) * window_width(scale)
        parts += [starts, ends, before]
        if horizon is not None:
            width = perturbation_window(perturbed_at, horizon)
            edges = [perturbed_at - horizon, perturbed_at + horizon]
            parts.append(np.array([*edges, perturbed_at - width, perturbed_at + width]))
    steps = np.unique(np.concatenate(parts).astype(np.int64))
    return steps[(steps >= 1) & (steps <= limit)]
