"""The sampling windows of a lifetime: where the recorder samples the cumulative return.

The recorder (:class:`timegen.wrappers.LifetimeRecorder`) samples at
:func:`checkpoint_steps`; the metrics (:mod:`timegen.metrics`) read those samples.
"""

from __future__ import annotations

import numpy as np

RETENTION_MULTIPLES = (1, 2, 5, 10)
"""The multiples k of the training horizon H at which retention ``R(k)`` is reported."""


def checkpoint_steps(
    limit: int,
    horizon: int | None = None,
    per_decade: int = 10,
    perturbed_at: int | None = None,
) -> np.ndarray:
    """Steps at which a lifetime's cumulative return is sampled, up to ``limit``.

    The union of: log-spaced steps ``round(10 ** (i / per_decade))`` for i = 0, 1, ...;
    with a training horizon H, the multiples ``k * H`` for k in :data:`RETENTION_MULTIPLES`
    and a linear grid every ``max(1, H // 10)`` steps up to ``10 * H`` (for reward-over-time
    metrics). Sorted, unique, all <= ``limit``: a 10M-step lifetime needs under 200 samples.

    With a perturbation at step T, also ``T ± H`` and ``T + j · w`` for j = -10 ... 100
    (those >= 1), ``w = max(1, H // 10)`` (``max(1, T // 10)`` without H): the windows the
    recovery metrics of :mod:`timegen.metrics` read.
    """
    count = int(np.floor(np.log10(limit) * per_decade)) + 1
    steps = np.round(10.0 ** (np.arange(count) / per_decade)).astype(np.int64)
    if horizon is not None:
        multiples = np.asarray(RETENTION_MULTIPLES, dtype=np.int64) * horizon
        grid = np.arange(1, 101, dtype=np.int64) * max(1, horizon // 10)
        steps = np.concatenate([steps, multiples, grid[grid <= 10 * horizon]])
    if perturbed_at is not None:
        width = max(1, (horizon if horizon is not None else perturbed_at) // 10)
        around = perturbed_at + np.arange(-10, 101, dtype=np.int64) * width
        if horizon is not None:
            around = np.append(around, [perturbed_at - horizon, perturbed_at + horizon])
        steps = np.concatenate([steps, around[around >= 1]])
    steps = np.unique(steps)
    return steps[steps <= limit]
