"""Kaplan–Meier survival of right-censored lifespans, and its median vectorised over resamples.

A lifespan is censored when the evaluation stopped it at ``max_lifetime`` (it did not fail).
:func:`kaplan_meier` is the curve of one sample (``scipy.stats.ecdf``);
:func:`km_median_lifespan` computes the median of many samples at once (one per bootstrap
resample, along ``axis``) with the same floating-point survival values as that curve, so a
bootstrap interval does not call ``ecdf`` once per resample.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats


def kaplan_meier(lifespans: np.ndarray, censored: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kaplan–Meier survival curve ``S(t)`` of lifespans with right-censoring.

    ``S(t) = prod_{t_i <= t} (1 - d_i / n_i)`` over the distinct failure times t_i, with
    d_i failures at t_i and n_i lifetimes still at risk (censored lifetimes leave the risk
    set without counting as failures). Computed by ``scipy.stats.ecdf``. Returns the step
    times and S just after each.
    """
    lifespans = np.asarray(lifespans, dtype=np.float64)
    censored = np.asarray(censored, dtype=bool)
    data = stats.CensoredData(uncensored=lifespans[~censored], right=lifespans[censored])
    sf = stats.ecdf(data).sf
    return np.asarray(sf.quantiles), np.asarray(sf.probabilities)


def km_median_lifespan(
    lifespans: np.ndarray, censored: np.ndarray, axis: int = -1
) -> float | np.ndarray:
    """Kaplan–Meier median lifespan: the first t with ``S(t) <= 0.5``; ``inf`` if S stays above.

    ``inf`` means more than half the lifetimes outlived every failure time observed (for
    instance all were censored at ``max_lifetime``).

    One median per sample along ``axis`` (a float for 1-D input). S is computed as
    ``scipy.stats.ecdf`` computes it, so each median equals that of :func:`kaplan_meier`'s
    curve exactly: ``S(t_i) = prod_{j <= i} (n_j - d_j) / n_j`` over the distinct times, or
    ``1 - (failures up to t_i) / n`` for a sample with nothing censored.
    """
    times = np.moveaxis(np.asarray(lifespans, dtype=np.float64), axis, -1)
    flags = np.moveaxis(np.asarray(censored, dtype=bool), axis, -1)
    times, flags = np.broadcast_arrays(times, flags)
    order = np.argsort(times, axis=-1)
    times = np.take_along_axis(times, order, axis=-1)
    died = ~np.take_along_axis(flags, order, axis=-1)
    n = times.shape[-1]
    first = np.diff(times, axis=-1, prepend=-np.inf) > 0  # first of each distinct time
    last = np.diff(times, axis=-1, append=np.inf) > 0  # last of each distinct time
    start = np.maximum.accumulate(np.where(first, np.arange(n), 0), axis=-1)
    at_risk = n - start  # n_i, lifetimes with lifespan >= t_i
    failed = np.cumsum(died, axis=-1)  # failures up to and including this position
    before = np.take_along_axis(failed - died, start, axis=-1)  # failures before t_i
    deaths = failed - before  # d_i at the last position of t_i
    product = np.cumprod(np.where(last, (at_risk - deaths) / at_risk, 1.0), axis=-1)
    uncensored = 1 - failed / n
    survival = np.where(flags.any(axis=-1, keepdims=True), product, uncensored)
    below = last & (survival <= 0.5)
    first_below = np.argmax(below, axis=-1)[..., None]
    median = np.where(
        below.any(axis=-1), np.take_along_axis(times, first_below, axis=-1)[..., 0], math.inf
    )
    return float(median) if median.ndim == 0 else median
