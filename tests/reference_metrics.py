"""Reference paths the metrics are checked and benchmarked against."""

from __future__ import annotations

import warnings

import numpy as np
from scipy import stats

from timegen import metrics


def per_resample_interval(statistic, *samples, paired=True, seed=0,
                          n_resamples=metrics.N_RESAMPLES) -> tuple[float, float]:  # fmt: skip
    """``scipy.stats.bootstrap`` calling ``statistic`` once per resample (the old path of
    :func:`timegen.metrics.interval`): the 95 % percentile interval ``(low, high)``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = stats.bootstrap(
            samples,
            statistic,
            paired=paired,
            vectorized=False,
            n_resamples=n_resamples,
            confidence_level=metrics.CONFIDENCE,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    return tuple(float(v) for v in result.confidence_interval)
