"""Metrics on hand-built lifetimes tables with known answers."""

import math

import numpy as np
import pandas as pd
import pytest

from tests.reference_metrics import per_resample_interval
from tests.tables import lifetime_row
from timegen import metrics
from timegen.lifetimes import COLUMNS, make_table, read_table, write_table

row = lifetime_row


def test_kaplan_meier_matches_a_hand_worked_censored_case():
    # Failures at 3, 5, 7; censored at 4 and 10. At risk: 5, then 3 (after 3 and 4), then 2.
    # S(3) = 4/5, S(5) = 4/5 * 2/3 = 8/15, S(7) = 8/15 * 1/2 = 4/15.
    lifespans = np.array([3, 4, 5, 7, 10])
    censored = np.array([False, True, False, False, True])
    times, survival = metrics.kaplan_meier(lifespans, censored)
    at = dict(zip(times.tolist(), survival.tolist(), strict=True))
    assert at[3] == pytest.approx(0.8)
    assert at[5] == pytest.approx(8 / 15)
    assert at[7] == pytest.approx(4 / 15)
    assert metrics.km_median_lifespan(lifespans, censored) == 7
    # Ignoring censoring would give the naive median 5: the estimator must not.
    assert np.median(lifespans) == 5


def test_km_median_is_infinite_when_most_lifetimes_are_censored():
    lifespans = np.array([50, 1000, 1000, 1000])
    censored = np.array([False, True, True, True])
    assert metrics.km_median_lifespan(lifespans, censored) == math.inf
    assert metrics.indefinite_fraction(censored) == 0.75


def test_horizon_regression_recovers_an_exact_line():
    # mean lifespan = 3 * H + 40 at H = 100, 200, 400 (two lifetimes per horizon).
    rows = [row(horizon=h, lifespan=3 * h + 40 + d) for h in (100, 200, 400) for d in (-10, 10)]
    fit = metrics.horizon_regression(make_table(rows)).iloc[0]
    assert fit["A"] == pytest.approx(3.0)
    assert fit["B"] == pytest.approx(40.0)
    assert fit["r2"] == pytest.approx(1.0)
    assert fit["A_low"] <= 3.0 <= fit["A_high"]
    assert fit["horizons"] == [100, 200, 400]


def test_fit_line_by_hand():
    slope, intercept, r2 = metrics.fit_line([0, 1, 2], [1, 2, 4])
    # Hand: x̄ = 1, ȳ = 7/3, Sxy = 3, Sxx = 2 -> A = 1.5, B = 7/3 - 1.5 = 5/6.
    assert slope == pytest.approx(1.5)
    assert intercept == pytest.approx(5 / 6)
    # SS_res = (1 - 5/6)^2 + (2 - 14/6)^2 + (4 - 23/6)^2 = 1/6; SS_tot = 14/3.
    assert r2 == pytest.approx(1 - (1 / 6) / (14 / 3))


def test_lifespan_by_horizon_ratios_and_indefinite_fraction():
    rows = [
        row(horizon=200, lifespan=100),
        row(horizon=200, lifespan=300),
        row(horizon=200, lifespan=1000, censored=True),
        row(horizon=200, lifespan=1000, censored=True),
    ]
    summary = metrics.lifespan_by_horizon(make_table(rows)).iloc[0]
    assert summary["n"] == 4
    assert summary["mean_lifespan"] == pytest.approx(600)
    assert summary["mean_lifespan_ratio"] == pytest.approx(3.0)
    assert summary["median_lifespan_ratio"] == pytest.approx(650 / 200)
    assert summary["indefinite_fraction"] == 0.5
    # KM: S(100) = 3/4, S(300) = 3/4 * 2/3 = 1/2 -> median 300.
    assert summary["km_median_lifespan"] == 300
    assert summary["km_median_lifespan_ratio"] == 1.5
    assert summary["mean_lifespan_low"] <= 600 <= summary["mean_lifespan_high"]


def test_interval_is_degenerate_for_constant_data_and_nan_for_one_sample():
    est = metrics.interval(np.mean, np.full(10, 4.0))
    assert (est.value, est.low, est.high) == (4.0, 4.0, 4.0)
    one = metrics.interval(np.mean, np.array([4.0]))
    assert one.value == 4.0 and math.isnan(one.low)


def test_interval_covers_the_mean_of_a_known_sample():
    values = np.random.default_rng(0).normal(10.0, 1.0, size=400)
    est = metrics.interval(np.mean, values)
    # The standard error is 0.05; a 95% interval is about +-0.1 around the sample mean.
    assert est.low < est.value < est.high
    assert 0.15 < est.high - est.low < 0.25


def reward_row(**kw):
    # H = 100: reward 1 per step until step 130, then nothing (C flat at 130).
    steps = [10 * i for i in range(1, 101)]
    returns = [float(min(s, 130)) for s in steps]
    return row(horizon=100, lifespan=1000, censored=True, steps=steps, returns=returns, **kw)


def test_retention_by_hand():
    r = reward_row()
    # k = 2: (C(200) - C(100)) / 100 = 30 / 100 = 0.3 per step; in-horizon 1 per step.
    assert metrics.retention(r, 2) == pytest.approx(0.3)
    assert metrics.retention(r, 5) == pytest.approx(30 / 400)
    assert metrics.retention(r, 10) == pytest.approx(30 / 900)


def test_collapse_time_is_the_first_block_below_half_rate():
    assert metrics.collapse_time(reward_row()) == 130
    steady = row(
        horizon=100,
        lifespan=1000,
        censored=True,
        steps=[10 * i for i in range(1, 101)],
        returns=[10.0 * i for i in range(1, 101)],
    )
    assert math.isnan(metrics.collapse_time(steady))
    assert metrics.retention(steady, 10) == pytest.approx(1.0)


def test_censored_before_k_h_gives_nan_retention_and_dead_agents_earn_nothing():
    short = row(horizon=100, lifespan=300, censored=True, steps=[100, 300], returns=[100.0, 300.0])
    assert metrics.retention(short, 2) == pytest.approx(1.0)
    assert math.isnan(metrics.retention(short, 5))
    dead = row(horizon=100, lifespan=150, censored=False, steps=[100, 150], returns=[100.0, 150.0])
    assert metrics.retention(dead, 2) == pytest.approx(0.5)
    assert metrics.collapse_time(dead) == 150


def test_reward_by_horizon_aggregates():
    table = make_table([reward_row(), reward_row(episode=1)])
    summary = metrics.reward_by_horizon(table).iloc[0]
    assert summary["retention_2"] == pytest.approx(0.3)
    assert summary["collapse_time"] == 130
    assert summary["collapsed_fraction"] == 1.0
    assert summary["reward_rate_within_h"] == pytest.approx(1.0)


def test_table_round_trips_through_csv(tmp_path):
    table = make_table([reward_row(), row(error="agent raised ValueError at step 3")])
    write_table(table, tmp_path / "lifetimes.csv")
    back = read_table(tmp_path / "lifetimes.csv")
    pd.testing.assert_frame_equal(back, table)
    assert list(back.columns) == list(COLUMNS)


def test_make_table_names_missing_columns():
    broken = row()
    del broken["lifespan"]
    with pytest.raises(ValueError, match="lifespan"):
        make_table([broken])


# --------------------------------------------- vectorised statistics and intervals


def _km_median_of_curve(lifespans, censored):
    """The reference: first t with S(t) <= 0.5 on scipy.stats.ecdf's curve (kaplan_meier)."""
    times, survival = metrics.kaplan_meier(lifespans, censored)
    below = np.flatnonzero(survival <= 0.5)
    return float(times[below[0]]) if below.size else math.inf


# Small fixed samples with ties, censoring at a shared max_lifetime and an uncensored one.
LIFESPANS = np.array([12.0, 40, 40, 95, 1000, 1000, 7, 40])
CENSORED = np.array([False, False, False, False, True, True, False, True])


def test_km_median_known_answers_along_an_axis():
    rows = np.array([[3.0, 4, 5, 7, 10], [50, 1000, 1000, 1000, 1000], [1, 2, 3, 4, 5]])
    flags = np.array([[0, 1, 0, 0, 1], [0, 1, 1, 1, 1], [0, 0, 0, 0, 0]], dtype=bool)
    # Row 0: the hand-worked case above (7). Row 1: S stays at 4/5 (inf). Row 2: S(3) = 2/5.
    assert metrics.km_median_lifespan(rows, flags).tolist() == [7.0, math.inf, 3.0]
    assert metrics.km_median_lifespan(rows.T, flags.T, axis=0).tolist() == [7.0, math.inf, 3.0]


def test_km_median_without_censoring_uses_one_minus_the_failure_share():
    # 24 failures: S(12) = 1 - 12/24 = 0.5 exactly, so the median is 12. The product
    # (23/24)(22/23)...(12/13) rounds to 0.5000000000000001 and would give 13.
    lifespans = np.arange(1.0, 25.0)
    assert metrics.km_median_lifespan(lifespans, np.zeros(24, bool)) == 12.0
    assert _km_median_of_curve(lifespans, np.zeros(24, bool)) == 12.0


def test_vectorised_km_median_equals_the_curve_on_every_resample():
    rng = np.random.default_rng(3)
    checked = 0
    for size in (2, 5, 8, 24):
        for share_censored in (0.0, 0.3, 0.8):
            lifespans = rng.integers(1, 8, size).astype(np.float64) * 10
            censored = rng.random(size) < share_censored
            index = rng.integers(0, size, (100, size))
            vectorised = metrics.km_median_lifespan(lifespans[index], censored[index])
            scalar = [_km_median_of_curve(lifespans[i], censored[i]) for i in index]
            assert vectorised.tolist() == scalar
            checked += len(scalar)
    assert checked == 1200


@pytest.mark.parametrize(
    ("statistic", "samples"),
    [
        (np.mean, (LIFESPANS,)),
        (np.median, (LIFESPANS,)),
        (metrics.indefinite_fraction, (CENSORED,)),
        (metrics.km_median_lifespan, (LIFESPANS, CENSORED)),
        (metrics.km_median_lifespan, (LIFESPANS / 200, CENSORED)),
        (metrics.median_with_inf, (np.array([0.0, 10, 10, math.inf, 30, math.inf, 20]),)),
    ],
    ids=["mean", "median", "indefinite", "km-median", "km-median-ratio", "median-inf"],
)
def test_interval_equals_scipy_calling_the_statistic_per_resample(statistic, samples):
    est = metrics.interval(statistic, *samples, seed=7)
    assert (est.low, est.high) == per_resample_interval(statistic, *samples, seed=7)
    assert est.value == pytest.approx(float(statistic(*samples)))


def test_regression_intervals_equal_scipy_refitting_each_resample():
    # Stratified bootstrap at H = 100, 200, 400: the old statistic refits fit_line per resample.
    rows = [
        row(horizon=h, lifespan=int(v), episode=e)
        for h, values in ((100, [90, 150, 400]), (200, [300, 700, 520, 610]), (400, [800, 1900]))
        for e, v in enumerate(values)
    ]
    fit = metrics.horizon_regression(make_table(rows)).iloc[0]
    samples = ([90.0, 150, 400], [300.0, 700, 520, 610], [800.0, 1900])
    x = [100, 200, 400]

    def slope(*s):
        return metrics.fit_line(x, [np.mean(v) for v in s])[0]

    def intercept(*s):
        return metrics.fit_line(x, [np.mean(v) for v in s])[1]

    a_low, a_high = per_resample_interval(slope, *map(np.array, samples), paired=False)
    b_low, b_high = per_resample_interval(intercept, *map(np.array, samples), paired=False)
    assert (fit["A_low"], fit["A_high"]) == pytest.approx((a_low, a_high), rel=1e-12)
    assert (fit["B_low"], fit["B_high"]) == pytest.approx((b_low, b_high), rel=1e-12)
    assert fit["A_low"] < fit["A"] < fit["A_high"]


def test_interval_calls_an_axis_aware_statistic_once_for_all_resamples():
    shapes = []

    def mean(values, axis=-1):
        shapes.append(np.shape(values))
        return np.mean(values, axis=axis)

    metrics.interval(mean, LIFESPANS)
    assert shapes == [(8,), (metrics.N_RESAMPLES, 8)]  # the estimate, then every resample


def test_interval_is_seeded():
    first = metrics.interval(metrics.km_median_lifespan, LIFESPANS, CENSORED, seed=1)
    assert metrics.interval(metrics.km_median_lifespan, LIFESPANS, CENSORED, seed=1) == first
    other = metrics.interval(np.mean, LIFESPANS, seed=2)
    assert other != metrics.interval(np.mean, LIFESPANS, seed=3)


def _two_agent_table():
    rng = np.random.default_rng(0)
    return make_table(
        [
            row(agent=agent, horizon=h, lifespan=int(v), episode=e, censored=bool(v >= 900))
            for agent in ("a", "b")
            for h in (100, 300)
            for e, v in enumerate(np.minimum(rng.integers(50, 1200, 5), 900))
        ]
    )


def test_summaries_for_agents_equal_the_summaries_of_their_lifetimes():
    table = _two_agent_table()
    once = metrics.summaries(table, "lifespan")
    pd.testing.assert_frame_equal(once.by_horizon, metrics.lifespan_by_horizon(table))
    pd.testing.assert_frame_equal(once.regression, metrics.horizon_regression(table))
    alone = metrics.summaries(table[table["agent"] == "b"], "lifespan")
    pd.testing.assert_frame_equal(once.for_agents(["b"]).by_horizon, alone.by_horizon)
    pd.testing.assert_frame_equal(once.for_agents(["b"]).regression, alone.regression)
    reward = metrics.summaries(make_table([reward_row(), reward_row(episode=1)]), "reward")
    assert reward.by_horizon["retention_2"].iloc[0] == pytest.approx(0.3)
    assert reward.regression.empty


def test_summaries_names_the_kinds_it_knows():
    with pytest.raises(ValueError, match=r"unknown task kind 'score'.*'lifespan', 'reward'"):
        metrics.summaries(_two_agent_table(), "score")
