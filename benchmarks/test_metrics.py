"""Bootstrap intervals: each statistic once per resample (the old path) against once for all.

Run: ``pytest benchmarks/test_metrics.py --benchmark-enable`` (figures in BENCHMARKS.md,
"Bootstrap intervals"). Data: the committed ``reproduction/cartpole/lifetimes.csv`` (the
shipped CartPole checkpoints, 12 agents x 6 horizons x 3 trained agents x 5 lifetimes).
Every interval is the two-stage bootstrap (:func:`timegen.metrics.two_stage_interval`:
trained agents, then lifetimes within each).

- ``per_horizon``: :func:`timegen.metrics.lifespan_by_horizon` and
  :func:`~timegen.metrics.horizon_regression` of one agent (6 horizons, 7 intervals each,
  plus the stratified slope and intercept refits), as ``timegen reproduce`` computes them
  per agent.
- ``pooled_km``: the Kaplan–Meier median of L/H over all 1080 lifetimes (216 trained
  agents) with its interval (the lifespan tasks' headline in ``summary.json``); the
  ``unbalanced`` variant leaves out every 7th lifetime, so trained agents have 4 or 5.

The old path calls each statistic once per resample (a statistic without ``axis``) with the
Kaplan–Meier median read off ``scipy.stats.ecdf``'s curve; the resamples are the same, so
each benchmark checks that both paths give the same numbers, then times them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from timegen import metrics
from timegen.lifetimes import read_table

TABLE = Path(__file__).resolve().parents[1] / "reproduction" / "cartpole" / "lifetimes.csv"


def _old_km_median(lifespans: np.ndarray, censored: np.ndarray) -> float:
    """The old statistic: first t with S(t) <= 0.5 on ``scipy.stats.ecdf``'s curve."""
    times, survival = metrics.kaplan_meier(lifespans, censored)
    below = np.flatnonzero(survival <= 0.5)
    return float(times[below[0]]) if below.size else math.inf


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    return read_table(TABLE)


@pytest.fixture
def old_path(monkeypatch):
    """Every statistic once per resample: none is taken to accept ``axis``."""
    monkeypatch.setattr(metrics, "_takes_axis", lambda statistic: False)
    monkeypatch.setattr(metrics, "km_median_lifespan", _old_km_median)


def _per_horizon(agent_table: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    return metrics.lifespan_by_horizon(agent_table), metrics.horizon_regression(agent_table)


def _pooled_km(table: pd.DataFrame) -> metrics.Estimate:
    ratio = metrics.lifespan_ratio(table).to_numpy(float)
    censored = table["censored"].to_numpy(bool)
    return metrics.two_stage_interval(
        metrics.km_median_lifespan, ratio, censored, units=metrics.trained_agents(table)
    )


def _unbalanced(table: pd.DataFrame) -> pd.DataFrame:
    return table[np.arange(len(table)) % 7 != 0]


def _one_agent(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["agent"] == sorted(table["agent"].unique())[0]]


@pytest.fixture(scope="module")
def reference(table) -> dict:
    """The new path's numbers, which the old path must reproduce."""
    return {
        "per_horizon": _per_horizon(_one_agent(table)),
        "pooled_km": _pooled_km(table),
        "unbalanced": _pooled_km(_unbalanced(table)),
    }


@pytest.mark.benchmark(group="intervals-per-horizon")
def test_per_horizon_old(benchmark, table, reference, old_path):
    result = benchmark.pedantic(_per_horizon, args=(_one_agent(table),), rounds=2, iterations=1)
    for old, new in zip(result, reference["per_horizon"], strict=True):
        pd.testing.assert_frame_equal(old, new)


@pytest.mark.benchmark(group="intervals-per-horizon")
def test_per_horizon_new(benchmark, table):
    benchmark.extra_info.update(baseline="test_per_horizon_old", target=20)
    benchmark.pedantic(_per_horizon, args=(_one_agent(table),), rounds=10, iterations=1)


@pytest.mark.benchmark(group="intervals-pooled-km")
def test_pooled_km_old(benchmark, table, reference, old_path):
    result = benchmark.pedantic(_pooled_km, args=(table,), rounds=2, iterations=1)
    assert result == reference["pooled_km"]


@pytest.mark.benchmark(group="intervals-pooled-km")
def test_pooled_km_new(benchmark, table):
    benchmark.extra_info.update(baseline="test_pooled_km_old", target=10)
    benchmark.pedantic(_pooled_km, args=(table,), rounds=10, iterations=1)


@pytest.mark.benchmark(group="intervals-pooled-km-unbalanced")
def test_pooled_km_unbalanced_old(benchmark, table, reference, old_path):
    result = benchmark.pedantic(_pooled_km, args=(_unbalanced(table),), rounds=2, iterations=1)
    assert result == reference["unbalanced"]


@pytest.mark.benchmark(group="intervals-pooled-km-unbalanced")
def test_pooled_km_unbalanced_new(benchmark, table):
    benchmark.extra_info.update(baseline="test_pooled_km_unbalanced_old", target=10)
    benchmark.pedantic(_pooled_km, args=(_unbalanced(table),), rounds=10, iterations=1)
