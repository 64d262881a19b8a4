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
    # mean lifespan = 3 * H + 40 at H = 100, 200, 400 (two trained agents per horizon, one
    # lifetime each: 3H + 30 and 3H + 50).
    rows = [
        row(horizon=h, lifespan=3 * h + 40 + d, run=run)
        for h in (100, 200, 400)
        for run, d in enumerate((-10, 10))
    ]
    fit = metrics.horizon_regression(make_table(rows)).iloc[0]
    assert fit["A"] == pytest.approx(3.0)
    assert fit["B"] == pytest.approx(40.0)
    assert fit["r2"] == pytest.approx(1.0)
    assert fit["A_low"] < 3.0 < fit["A_high"]
    assert fit["horizons"] == [100, 200, 400]
    assert (fit["n"], fit["n_agents"]) == (6, 6)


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
    # All four lifetimes are one trained agent's (run 0): no spread between agents, no CI.
    assert summary["n_agents"] == 1
    assert math.isnan(summary["mean_lifespan_low"]) and math.isnan(summary["mean_lifespan_high"])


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


# ------------------------------------------ two-stage bootstrap: trained agents, lifetimes

TAIL = 100 * (1 - metrics.CONFIDENCE) / 2


def _unit_rows(values: dict, sizes: dict) -> tuple[np.ndarray, np.ndarray]:
    """Rows (value, unit label) with ``sizes[u]`` identical lifetimes ``values[u]`` per unit,
    shuffled so that a unit's rows are not adjacent."""
    labels = np.array([u for u in values for _ in range(sizes[u])])
    lifespans = np.array([float(values[u]) for u in labels])
    order = np.random.default_rng(11).permutation(labels.size)
    return lifespans[order], labels[order]


def _stage_one_interval(values: dict, sizes: dict, seed: int) -> tuple[float, float]:
    """Independently: the percentile interval of the size-weighted mean of the drawn units'
    values, units drawn as two_stage_interval's docstring says (first, sorted labels)."""
    labels = sorted(values)
    v = np.array([values[u] for u in labels], dtype=np.float64)
    n = np.array([sizes[u] for u in labels], dtype=np.float64)
    rng = np.random.default_rng(seed)
    chosen = rng.integers(0, len(labels), size=(metrics.N_RESAMPLES, len(labels)))
    means = (v[chosen] * n[chosen]).sum(axis=1) / n[chosen].sum(axis=1)
    low, high = np.percentile(means, [TAIL, 100 - TAIL])
    return float(low), float(high)


def test_two_stage_interval_with_identical_lifetimes_is_the_bootstrap_of_unit_means():
    values = {"s2": 900.0, "s0": 100.0, "s4": 2000.0, "s1": 350.0, "s3": 600.0}
    sizes = dict.fromkeys(values, 3)
    lifespans, units = _unit_rows(values, sizes)
    est = metrics.two_stage_interval(np.mean, lifespans, units=units, seed=5)
    assert est.value == pytest.approx(np.mean(list(values.values())))
    assert (est.low, est.high) == pytest.approx(_stage_one_interval(values, sizes, 5), rel=1e-12)
    # The same lifetimes treated as independent give a narrower interval: pseudo-replication.
    pooled = metrics.interval(np.mean, lifespans, seed=5)
    assert pooled.high - pooled.low < est.high - est.low


def test_two_units_by_hand_span_the_two_values():
    # Two agents: a resample's mean is 100 (both draws the first, p = 1/4), 200 or 300 (p =
    # 1/4); 2.5 % and 97.5 % of 2000 resamples lie at the extremes.
    lifespans, units = _unit_rows({"a": 100.0, "b": 300.0}, {"a": 4, "b": 4})
    est = metrics.two_stage_interval(np.mean, lifespans, units=units)
    assert (est.value, est.low, est.high) == (200.0, 100.0, 300.0)


def test_unbalanced_units_weight_each_resample_by_its_agents_lifetimes():
    values = {"a": 10.0, "b": 40.0, "c": 20.0, "d": 80.0}
    sizes = {"a": 1, "b": 2, "c": 4, "d": 3}
    lifespans, units = _unit_rows(values, sizes)
    est = metrics.two_stage_interval(np.mean, lifespans, units=units, seed=2)
    assert est.value == pytest.approx(np.mean(lifespans))
    assert (est.low, est.high) == pytest.approx(_stage_one_interval(values, sizes, 2), rel=1e-12)


def test_a_statistic_without_axis_gives_the_same_interval_unbalanced_or_not():
    rng = np.random.default_rng(4)
    lifespans = rng.integers(50, 500, 23).astype(np.float64)
    censored = rng.random(23) < 0.3
    for units in (np.repeat([3, 1, 2], [7, 9, 7]), np.repeat([0, 1, 2, 3], [6, 6, 6, 5])):
        vectorised = metrics.two_stage_interval(
            metrics.km_median_lifespan, lifespans, censored, units=units, seed=9
        )
        scalar = metrics.two_stage_interval(
            lambda s, c: metrics.km_median_lifespan(s, c), lifespans, censored, units=units, seed=9
        )
        assert vectorised == scalar


def test_one_unit_gives_a_nan_interval():
    est = metrics.two_stage_interval(np.mean, np.array([1.0, 2.0, 6.0]), units=np.zeros(3))
    assert est.value == 3.0 and math.isnan(est.low) and math.isnan(est.high)


def test_paired_samples_stay_paired_and_an_infinite_median_is_kept():
    # Agent a: three failures at 100; agent b: three lifetimes censored at 1000. The KM median
    # of the pool is 100 (S(100) = 1/2); a resample of b alone has median ∞ (p = 1/4).
    lifespans = np.array([100.0, 1000, 100, 1000, 100, 1000])
    censored = np.array([False, True, False, True, False, True])
    units = np.array(["a", "b"] * 3)
    seen = []

    def km(values, flags, axis=-1):
        seen.append((values, flags))
        return metrics.km_median_lifespan(values, flags, axis=axis)

    est = metrics.two_stage_interval(km, lifespans, censored, units=units)
    assert (est.value, est.low, est.high) == (100.0, 100.0, math.inf)
    for values, flags in seen[1:]:
        assert ((values == 1000) == flags).all()  # every resampled row is a whole row


def test_two_stage_interval_is_seeded():
    lifespans, units = _unit_rows(
        {"a": 1.0, "b": 5.0, "c": 2.0, "d": 9.0}, dict.fromkeys("abcd", 2)
    )
    lifespans = lifespans + np.arange(lifespans.size)  # spread within units too
    first = metrics.two_stage_interval(np.mean, lifespans, units=units, seed=1)
    assert metrics.two_stage_interval(np.mean, lifespans, units=units, seed=1) == first
    assert metrics.two_stage_interval(np.mean, lifespans, units=units, seed=2) != first


def test_two_stage_interval_names_mismatched_units():
    with pytest.raises(ValueError, match=r"one label per row.*2 labels.*length \[3\]"):
        metrics.two_stage_interval(np.mean, np.ones(3), units=np.array([0, 1]))


def test_trained_agents_label_agent_horizon_and_run():
    table = make_table(
        [row(agent=a, horizon=h, run=r, episode=e) for a in "ab" for h in (100, 200)
         for r in (0, 1) for e in (0, 1)]
    )  # fmt: skip
    labels = metrics.trained_agents(table)
    assert np.unique(labels).size == 8 and metrics.n_agents(table) == 8
    assert (labels[::2] == labels[1::2]).all()  # the two episodes of one checkpoint


def test_lifespan_by_horizon_intervals_come_from_the_trained_agents():
    # H = 100: run 0 fails at 100 three times, run 1 is censored at 300 three times.
    # H = 200: one trained agent only.
    rows = [row(horizon=100, run=0, lifespan=100, episode=e) for e in range(3)]
    rows += [row(horizon=100, run=1, lifespan=300, censored=True, episode=e) for e in range(3)]
    rows += [row(horizon=200, run=0, lifespan=400 + 100 * e, episode=e) for e in range(3)]
    by_h = metrics.lifespan_by_horizon(make_table(rows)).set_index("horizon")
    two = by_h.loc[100]
    assert (two["n"], two["n_agents"]) == (6, 2)
    # By hand: a resample holds run 0 only (p = 1/4), run 1 only (1/4) or both.
    assert (two["mean_lifespan"], two["mean_lifespan_low"], two["mean_lifespan_high"]) == (
        200,
        100,
        300,
    )
    assert (two["median_lifespan_low"], two["median_lifespan_high"]) == (100, 300)
    assert (two["indefinite_fraction_low"], two["indefinite_fraction_high"]) == (0, 1)
    assert (two["km_median_lifespan"], two["km_median_lifespan_low"]) == (100, 100)
    assert two["km_median_lifespan_high"] == math.inf  # run 1 alone: all censored
    assert two["km_median_lifespan_ratio_low"] == 1.0
    one = by_h.loc[200]
    assert (one["n"], one["n_agents"], one["mean_lifespan"]) == (3, 1, 500)
    assert math.isnan(one["mean_lifespan_low"]) and math.isnan(one["km_median_lifespan_high"])


def test_reward_by_horizon_intervals_come_from_the_trained_agents():
    steady = {
        "steps": [10 * i for i in range(1, 101)],
        "returns": [10.0 * i for i in range(1, 101)],
    }
    rows = [reward_row(run=0, episode=e) for e in range(2)]
    rows += [row(horizon=100, lifespan=1000, censored=True, run=1, episode=e, **steady)
             for e in range(2)]  # fmt: skip
    summary = metrics.reward_by_horizon(make_table(rows)).iloc[0]
    # retention at 2H: 0.3 (run 0) and 1.0 (run 1), two lifetimes each.
    assert summary["n_agents"] == 2
    assert summary["retention_2"] == pytest.approx(0.65)
    assert (summary["retention_2_low"], summary["retention_2_high"]) == pytest.approx((0.3, 1.0))


def test_post_perturbation_intervals_come_from_the_trained_agents():
    # T = 100, H = 100: run 0 lives to 150 ((L - T)/H = 0.5), run 1 to 400 (3.0).
    rows = [
        row(horizon=100, lifespan=life, run=run, episode=e, perturbed_at=100,
            perturbation="pole_length:scale=2@1H")
        for run, life in ((0, 150), (1, 400)) for e in range(3)
    ]  # fmt: skip
    summary = metrics.post_perturbation_by_horizon(make_table(rows)).iloc[0]
    assert summary["n_agents"] == 2
    assert summary["mean_post_ratio"] == pytest.approx(1.75)
    low, high = summary["mean_post_ratio_low"], summary["mean_post_ratio_high"]
    assert (low, high) == pytest.approx((0.5, 3.0))


def _regression_table(values: dict[int, list[float]], lifetimes: int = 4) -> pd.DataFrame:
    """``lifetimes`` identical lifetimes per trained agent: ``values[H][run]``."""
    return make_table(
        [
            row(horizon=h, run=run, lifespan=int(v), episode=e)
            for h, runs in values.items()
            for run, v in enumerate(runs)
            for e in range(lifetimes)
        ]
    )


def test_slope_interval_spans_the_slopes_through_the_run_combinations():
    # Two agents per horizon: the resampled mean at H = 100 is 100, 200 or 300 and at H = 300
    # 500, 1000 or 1500 (extremes p = 1/4 each), so the extreme lines (p = 1/16) bound the
    # 95 % interval: A from (500 - 300) / 200 = 1 to (1500 - 100) / 200 = 7, B = 1.5 m(100) -
    # 0.5 m(300) from 1.5·100 - 0.5·1500 = -600 to 1.5·300 - 0.5·500 = 200.
    fit = metrics.horizon_regression(_regression_table({100: [100, 300], 300: [500, 1500]}))
    fit = fit.iloc[0]
    assert (fit["A"], fit["B"]) == pytest.approx((4.0, -200.0))
    assert (fit["A_low"], fit["A_high"]) == pytest.approx((1.0, 7.0))
    assert (fit["B_low"], fit["B_high"]) == pytest.approx((-600.0, 200.0))
    assert (fit["n"], fit["n_agents"]) == (16, 4)


def test_slope_interval_is_the_distribution_over_agents_at_each_horizon():
    # Three agents per horizon: a resampled mean is the mean of 3 draws of the 3 runs (27
    # equally likely), and the slope through two horizons takes 27² = 729 equally likely values.
    values = {100: [100.0, 400, 1300], 300: [200.0, 2600, 2900]}
    fit = metrics.horizon_regression(_regression_table(values)).iloc[0]
    means = [np.array(values[h])[list(np.ndindex(3, 3, 3))].mean(axis=1) for h in (100, 300)]
    slopes = np.sort(((means[1][None, :] - means[0][:, None]) / 200).ravel())

    def quantile(q):
        return slopes[int(q * slopes.size)]

    # The bootstrap's 2.5 % and 97.5 % quantiles (2000 resamples) lie within ±1 % of them.
    assert quantile(0.015) <= fit["A_low"] <= quantile(0.035)
    assert quantile(0.965) <= fit["A_high"] <= quantile(0.985)
    # Treating the 12 lifetimes per horizon as independent (a stratified bootstrap of
    # lifetimes) gives a narrower interval: the mean of 12 draws instead of 3 per horizon.
    samples = [np.repeat(values[h], 4) for h in (100, 300)]
    pooled = metrics.interval(lambda a, b: (b.mean() - a.mean()) / 200, *samples, paired=False)
    assert pooled.high - pooled.low < 0.75 * (fit["A_high"] - fit["A_low"])


def test_slope_interval_is_nan_when_a_horizon_has_one_trained_agent():
    fit = metrics.horizon_regression(_regression_table({100: [100, 300], 300: [900]})).iloc[0]
    assert fit["A"] == pytest.approx((900 - 200) / 200)
    assert math.isnan(fit["A_low"]) and math.isnan(fit["B_high"])
    assert fit["n_agents"] == 3
