"""One set of windows: the recorder samples every edge the metrics read."""

import math

import numpy as np
import pytest

from timegen import metrics, windows
from timegen.lifetimes import encode_series
from timegen.windows import (
    RETENTION_KS,
    RETENTION_MULTIPLES,
    checkpoint_steps,
    collapse_windows,
    perturbation_window,
    recovery_windows,
    window_width,
)


@pytest.mark.parametrize(("horizon", "width"), [(1, 1), (9, 1), (10, 1), (25, 2), (500, 50)])
def test_window_width_is_a_tenth_of_the_horizon(horizon, width):
    assert window_width(horizon) == width


def test_collapse_windows_tile_h_to_10h():
    starts, ends = collapse_windows(20)
    assert starts.tolist() == list(range(20, 200, 2))
    assert (ends - starts == 2).all() and ends[-1] == 200


def test_recovery_and_perturbation_windows():
    starts, ends = recovery_windows(100, 50)
    assert starts.size == 100 and starts[0] == 100 and starts[-1] == 100 + 99 * 5
    assert (ends - starts == 5).all()
    assert perturbation_window(30, 50) == 30 and perturbation_window(100, 50) == 50


def test_the_metrics_use_these_windows():
    assert metrics.RETENTION_KS is RETENTION_KS
    assert (1, *RETENTION_KS) == RETENTION_MULTIPLES


@pytest.mark.parametrize("horizon", [4, 25, 37, 100])
def test_every_window_edge_is_sampled(horizon):
    steps = set(checkpoint_steps(10**6, horizon).tolist())
    starts, ends = collapse_windows(horizon)
    assert set(starts.tolist()) | set(ends.tolist()) <= steps
    assert {k * horizon for k in RETENTION_MULTIPLES} <= steps


@pytest.mark.parametrize(("horizon", "at"), [(25, 50), (100, 30), (37, 74)])
def test_every_perturbation_window_edge_is_sampled(horizon, at):
    steps = set(checkpoint_steps(10**6, horizon, perturbed_at=at).tolist())
    starts, ends = recovery_windows(at, horizon)
    width = perturbation_window(at, horizon)
    assert set(starts.tolist()) | set(ends.tolist()) <= steps
    assert {at - width, at + width} - {0} <= steps


def test_a_long_lifetime_needs_few_samples():
    assert checkpoint_steps(10**7, 1000, perturbed_at=2000).size < 400
    assert checkpoint_steps(10**7).size < 80


def _row(horizon: int, rate, lifespan: int) -> dict:
    """A reward-task row sampled where the recorder samples, for reward rate ``rate(t)``."""
    steps = np.append(checkpoint_steps(lifespan, horizon), lifespan)
    steps = np.unique(steps)
    cumulative = np.cumsum([rate(t) for t in range(1, lifespan + 1)])
    return {
        "horizon": horizon,
        "lifespan": lifespan,
        "censored": True,
        "checkpoint_steps": encode_series(steps.tolist()),
        "checkpoint_returns": encode_series(cumulative[steps - 1].tolist()),
    }


def test_collapse_time_sees_a_dip_between_the_tenths_of_the_horizon():
    """H = 25 (w = 2): no reward on steps 56 and 57 only. The block [55, 57] earns nothing,
    so the collapse is at 55; with samples every 2 steps from 0 (56, 58, ...) and not at the
    blocks' edges, the dip would be averaged away (no collapse at all)."""
    row = _row(25, lambda t: 0.0 if t in (56, 57) else 1.0, lifespan=400)
    assert metrics.collapse_time(row) == 55.0
    assert metrics.retention(row, 2) == pytest.approx(1.0)
    assert math.isclose(metrics.retention(row, 10), (250 - 25 - 2) / (9 * 25))


def test_windows_module_has_no_other_constants_for_the_multiples():
    assert max(RETENTION_KS) == windows.REWARD_SPAN


def test_a_lifetime_of_no_steps_has_no_checkpoint_steps():
    """A lifetime that diverged before its first step is sampled nowhere (log10(0) is -inf)."""
    for horizon in (None, 100):
        steps = windows.checkpoint_steps(0, horizon)
        assert steps.dtype == np.int64 and steps.size == 0
    assert windows.checkpoint_steps(1).tolist() == [1]
