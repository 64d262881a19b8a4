"""Generalisation-to-time metrics: pure functions of the lifetimes table.

Every metric the README defines is here with its formula (lifespan, reward and
perturbation metrics, in that order), past the ~400-line guide so that one module is the
single place a reader looks a metric up; the survival estimator lives in
:mod:`timegen.survival` and the windows in :mod:`timegen.windows`.

Every function reads the table described in :mod:`timegen.lifetimes` (one row per
lifetime, with ``agent``, ``horizon``, ``lifespan``, ``censored``, ``terminated``,
``diverged`` and the cumulative-return checkpoints) and returns plain numbers or a small
DataFrame. Notation: H is the training horizon, L a lifespan, C(t) the cumulative return
after t steps (constant after the lifetime ended: a dead agent earns nothing).

Confidence intervals are 95% percentile intervals of a two-stage bootstrap in which the
trained agent (checkpoint: one ``agent``, ``horizon``, ``run``) is the statistical unit
(:data:`CI_METHOD`): a resample draws trained agents with replacement, then lifetimes within
each drawn agent, because the lifetimes of one agent are not independent samples. Per
(agent, horizon) the units are that horizon's runs; the horizon regression resamples them
within each horizon. A group with one trained agent has a NaN interval, and every table
says how many there were (``n_agents`` beside ``n``). In the spirit of rliable, one
higher-order function, :func:`two_stage_interval`, turns any statistic into an estimate with
its interval; :func:`interval` (``scipy.stats.bootstrap``) is the one-stage bootstrap for
samples that are independent draws (not a lifetimes table's). The statistics here take an
``axis`` and compute many resamples in one call. :func:`summaries` computes a table's
per-horizon results once, for the results files and every figure drawn from them.
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from functools import partial

import numpy as np
import pandas as pd
from scipy import stats

from timegen.lifetimes import decode_series
from timegen.survival import kaplan_meier, km_median_lifespan  # also metrics.kaplan_meier
from timegen.windows import (
    RETENTION_KS,
    collapse_windows,
    perturbation_window,
    recovery_windows,
    window_width,
)

CONFIDENCE = 0.95
N_RESAMPLES = 2000


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its bootstrap confidence interval."""

    value: float
    low: float
    high: float

    def as_dict(self) -> dict[str, float]:
        """``{"value", "low", "high"}``, for JSON."""
        return asdict(self)


def _estimate_row(row: dict, name: str, estimate: Estimate) -> None:
    """Put ``estimate`` in ``row`` as columns ``name``, ``name_low``, ``name_high``."""
    row[name] = estimate.value
    row[f"{name}_low"] = estimate.low
    row[f"{name}_high"] = estimate.high


def interval(
    statistic: Callable[..., float],
    *samples: np.ndarray,
    paired: bool = True,
    seed: int = 0,
    n_resamples: int = N_RESAMPLES,
) -> Estimate:
    """``statistic(*samples)`` with a 95% percentile bootstrap CI (``scipy.stats.bootstrap``)
    over independent draws: for lifetimes use :func:`two_stage_interval` (their unit is the
    trained agent).

    A statistic that takes an ``axis`` keyword (``np.mean``, ``np.median`` and this module's
    statistics) is called once on all resamples, any other once per resample; the
    resamples, hence the interval for a given ``seed``, are the same either way.
    ``paired=True`` resamples rows of equally long samples together (e.g. lifespans with
    their censoring flags); ``paired=False`` resamples each sample independently
    (stratified, e.g. one sample per training horizon). With fewer than two observations,
    or a statistic that is constant, the interval collapses to the value (or NaN).
    """
    value = float(statistic(*samples))
    if min(len(s) for s in samples) < 2:
        return Estimate(value, math.nan, math.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = stats.bootstrap(
            samples,
            statistic,
            paired=paired,
            vectorized=None,  # True when statistic takes `axis`
            n_resamples=n_resamples,
            confidence_level=CONFIDENCE,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    low, high = result.confidence_interval
    return Estimate(value, float(low), float(high))


def _takes_axis(statistic: Callable[..., float]) -> bool:
    """Whether ``statistic`` takes an ``axis`` keyword (then it is called on many resamples)."""
    try:
        return "axis" in inspect.signature(statistic).parameters
    except (TypeError, ValueError):  # no signature to read: call it once per resample
        return False


def _unit_members(units: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows grouped by unit: ``(order, starts, sizes)``; unit ``u``'s rows are
    ``order[starts[u] : starts[u] + sizes[u]]`` (units in sorted label order)."""
    _, inverse = np.unique(units, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    sizes = np.bincount(inverse)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    return order, starts, sizes


def two_stage_resamples(
    units: np.ndarray, n_resamples: int, rng: np.random.Generator
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Two-stage bootstrap resamples of rows labelled ``units``, grouped by length:
    ``(which, index)`` with ``index[i]`` the row indices of resample ``which[i]``.

    Stage 1 draws as many units as there are, with replacement (``rng.integers(0, n_units,
    (n_resamples, n_units))``, units in sorted label order, drawn first); stage 2 draws, for
    each drawn unit, as many of its rows as it has, with replacement. Resamples are as long as
    the rows of their units, so unbalanced units give resamples of several lengths: one
    ``index`` matrix per length (one, ``(n_resamples, rows)``, when units are balanced).
    """
    order, starts, sizes = _unit_members(np.asarray(units))
    chosen = rng.integers(0, sizes.size, size=(n_resamples, sizes.size))
    drawn_sizes = sizes[chosen].ravel()
    unit_of_row = np.repeat(chosen.ravel(), drawn_sizes)
    within = rng.integers(0, sizes[unit_of_row])
    flat = order[starts[unit_of_row] + within]
    lengths = drawn_sizes.reshape(n_resamples, -1).sum(axis=1)
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    for length in np.unique(lengths):
        which = np.flatnonzero(lengths == length)
        yield which, flat[offsets[which, None] + np.arange(length)]


def two_stage_distribution(
    statistic: Callable[..., float],
    samples: Sequence[np.ndarray],
    units: np.ndarray,
    rng: np.random.Generator,
    n_resamples: int = N_RESAMPLES,
) -> np.ndarray:
    """``statistic`` on each of ``n_resamples`` two-stage resamples of the rows of ``samples``
    (:func:`two_stage_resamples`; rows of the samples stay paired): its bootstrap
    distribution, shape ``(n_resamples,)``. A statistic that takes an ``axis`` keyword is
    called once per resample length, any other once per resample; the values are the same."""
    samples = [np.asarray(s) for s in samples]
    values = np.empty(n_resamples)
    vectorised = _takes_axis(statistic)
    for which, index in two_stage_resamples(units, n_resamples, rng):
        if vectorised:
            values[which] = statistic(*(s[index] for s in samples), axis=-1)
        else:
            values[which] = [statistic(*(s[i] for s in samples)) for i in index]
    return values


def percentile_interval(distribution: np.ndarray) -> tuple[float, float]:
    """The 95% percentile interval of a bootstrap distribution, computed as
    ``scipy.stats.bootstrap`` computes it (``scipy.stats.quantile``: an infinite resample
    counts as larger than every finite one; a NaN one makes the interval NaN)."""
    tail = (1 - CONFIDENCE) / 2
    low, high = stats.quantile(np.asarray(distribution, np.float64), np.array([tail, 1 - tail]))
    return float(low), float(high)


def _check_units(samples: Sequence[np.ndarray], units: np.ndarray) -> np.ndarray:
    """``units`` as an array, after checking it labels every row of every sample."""
    units = np.asarray(units)
    if units.ndim != 1 or any(len(s) != len(units) for s in samples):
        lengths = sorted({len(s) for s in samples})
        raise ValueError(
            f"two_stage_interval: units must be one label per row of the samples; got "
            f"{units.shape[0] if units.ndim else 'a scalar'} labels for samples of length "
            f"{lengths}"
        )
    return units


def two_stage_interval(
    statistic: Callable[..., float],
    *samples: np.ndarray,
    units: np.ndarray,
    seed: int = 0,
    n_resamples: int = N_RESAMPLES,
) -> Estimate:
    """``statistic(*samples)`` with a 95% percentile CI from a two-stage bootstrap in which
    the trained agent is the statistical unit.

    ``units[i]`` names the trained agent (checkpoint) that lived row ``i`` of the equally long
    ``samples``. Each resample draws as many units as there are, with replacement (stage 1),
    then for each drawn unit as many of its rows as it has, with replacement (stage 2), and
    evaluates ``statistic`` on the pooled rows (rows of ``samples`` stay paired;
    :func:`two_stage_resamples`). Lifetimes of one agent are not independent samples: with
    identical lifetimes within each unit the interval comes from the spread between units
    alone. Fewer than two units give a NaN interval (one trained agent says nothing of
    another's spread). A statistic that takes an ``axis`` keyword is called once per
    resample length, any other once per resample; the interval is the same either way.
    """
    units = _check_units(samples, units)
    value = float(statistic(*samples))
    if np.unique(units).size < 2:
        return Estimate(value, math.nan, math.nan)
    rng = np.random.default_rng(seed)
    distribution = two_stage_distribution(statistic, samples, units, rng, n_resamples)
    return Estimate(value, *percentile_interval(distribution))


TRAINED_AGENT: tuple[str, ...] = ("agent", "horizon", "run")
"""The lifetimes table's columns that name one trained agent (checkpoint): the CIs' unit."""

CI_METHOD = (
    "95% two-stage percentile bootstrap: trained agents (checkpoints), then lifetimes within each"
)
"""How every CI computed from a lifetimes table is made, in words (``summary.json``'s ``ci``)."""


def trained_agents(table: pd.DataFrame) -> np.ndarray:
    """Per row: a label of the trained agent (checkpoint) that lived it, one per distinct
    (``agent``, ``horizon``, ``run``): the units of :func:`two_stage_interval`."""
    return table.groupby(list(TRAINED_AGENT), sort=True).ngroup().to_numpy()


def n_agents(table: pd.DataFrame) -> int:
    """How many trained agents (checkpoints) lived the lifetimes of ``table``."""
    return int(np.unique(trained_agents(table)).size)


def _group_row(agent: str, horizon: int, group: pd.DataFrame) -> dict:
    """A per-(agent, horizon) row started: ``agent``, ``horizon``, lifetimes ``n`` and
    ``n_agents``, the trained agents they came from (the CIs' unit)."""
    return {"agent": agent, "horizon": int(horizon), "n": len(group), "n_agents": n_agents(group)}


def defined_interval(
    statistic: Callable[..., float], values: np.ndarray, units: np.ndarray, seed: int = 0
) -> Estimate:
    """:func:`two_stage_interval` of ``statistic`` over the rows where ``values`` is finite
    (their units alone), NaN when there are none."""
    finite = np.isfinite(values)
    if not finite.any():
        return Estimate(math.nan, math.nan, math.nan)
    return two_stage_interval(statistic, values[finite], units=units[finite], seed=seed)


# ---------------------------------------------------------------- lifespan tasks


def lifespan_ratio(table: pd.DataFrame) -> pd.Series:
    """Per lifetime: ``L / H``, the uncapped lifespan over the training horizon."""
    return table["lifespan"] / table["horizon"]


def indefinite_fraction(censored: np.ndarray, axis: int = -1) -> float | np.ndarray:
    """Share of lifetimes censored at ``max_lifetime``: ``mean(censored)`` (along ``axis``)."""
    fraction = np.mean(np.asarray(censored, dtype=np.float64), axis=axis)
    return float(fraction) if fraction.ndim == 0 else fraction


def fell_before_horizon(table: pd.DataFrame) -> pd.Series:
    """Per lifetime: True when it ended before its training horizon, ``L < H``."""
    return table["lifespan"] < table["horizon"]


def failure_fraction(table: pd.DataFrame) -> float:
    """Share of lifetimes that ended by failing (terminated or diverged)."""
    return float((table["terminated"] | table["diverged"]).mean())


def lifespan_by_horizon(table: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """Per (agent, horizon): lifetimes ``n`` and trained agents ``n_agents``, mean and median
    ``L`` and ``L/H``, the indefinite fraction, and the Kaplan–Meier median ``L`` and ``L/H``,
    each with a two-stage CI over the trained agents (runs) of that horizon (NaN with one).

    Means of censored lifespans are lower bounds of the true means; the Kaplan–Meier median
    treats censoring correctly.
    """
    rows = []
    for (agent, horizon), group in table.groupby(["agent", "horizon"], sort=True):
        lifespans = group["lifespan"].to_numpy(np.float64)
        censored = group["censored"].to_numpy(bool)
        ratio = lifespans / horizon
        ci = partial(two_stage_interval, units=trained_agents(group), seed=seed)
        km = ci(km_median_lifespan, lifespans, censored)
        row = _group_row(agent, horizon, group)
        for name, estimate in (
            ("mean_lifespan", ci(np.mean, lifespans)),
            ("median_lifespan", ci(np.median, lifespans)),
            ("mean_lifespan_ratio", ci(np.mean, ratio)),
            ("median_lifespan_ratio", ci(np.median, ratio)),
            ("indefinite_fraction", ci(indefinite_fraction, censored)),
            ("km_median_lifespan", km),
            ("km_median_lifespan_ratio", Estimate(*(v / horizon for v in asdict(km).values()))),
        ):
            _estimate_row(row, name, estimate)
        rows.append(row)
    return pd.DataFrame(rows)


def fit_line(horizons: Sequence[float], lifespans: Sequence[float]) -> tuple[float, float, float]:
    """Least-squares ``y = A·x + B`` of mean lifespan y on training horizon x, and its R².

    ``R² = 1 - SS_res / SS_tot``; with a single horizon the slope is undefined (NaN).
    """
    x = np.asarray(horizons, dtype=np.float64)
    y = np.asarray(lifespans, dtype=np.float64)
    if np.unique(x).size < 2:
        return math.nan, math.nan, math.nan
    slope, intercept = np.polyfit(x, y, 1)
    residual = y - (slope * x + intercept)
    total = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residual**2)) / total if total > 0 else math.nan
    return float(slope), float(intercept), r2


def _resampled_means(group: pd.DataFrame, seed: int, n_resamples: int) -> np.ndarray:
    """Mean lifespan per horizon of ``group`` (one agent) on ``n_resamples`` stratified
    two-stage resamples, shape ``(horizons, n_resamples)``: within each horizon (ascending),
    its trained agents are resampled, then each drawn agent's lifetimes."""
    rng = np.random.default_rng(seed)
    return np.stack(
        [
            two_stage_distribution(
                np.mean, [g["lifespan"].to_numpy(np.float64)], trained_agents(g), rng, n_resamples
            )
            for _, g in group.groupby("horizon", sort=True)
        ]
    )


def horizon_regression(
    table: pd.DataFrame, seed: int = 0, n_resamples: int = N_RESAMPLES
) -> pd.DataFrame:
    """The paper's horizon regression, per agent: ``mean L = A·H + B`` over the horizons the
    agent was trained at (A is the paper's "x14.78"), with R², lifetimes ``n``, trained
    agents ``n_agents`` and CIs for A and B.

    The CIs come from a stratified two-stage bootstrap: within each horizon its trained agents
    (runs) are resampled, then each drawn agent's lifetimes; the mean lifespan per horizon is
    taken and the line refitted. They are NaN unless every horizon has at least two trained
    agents (the spread between agents is the unit of the CI). Censored lifespans enter at
    their censored value, so A is a lower bound when some lifetimes are censored (see
    ``indefinite_fraction``).
    """
    rows = []
    for agent, group in table.groupby("agent", sort=True):
        by_h = group.groupby("horizon", sort=True)
        horizons = np.array(sorted(by_h.groups), dtype=np.float64)
        a_hat, b_hat, r2 = fit_line(horizons, by_h["lifespan"].mean().to_numpy(np.float64))
        a = b = (math.nan, math.nan)
        if horizons.size >= 2 and min(n_agents(g) for _, g in by_h) >= 2:
            means = _resampled_means(group, seed, n_resamples)
            slopes, intercepts = np.polyfit(horizons, means, 1)
            a, b = percentile_interval(slopes), percentile_interval(intercepts)
        rows.append(
            {
                "agent": agent,
                "horizons": [int(h) for h in horizons],
                "n": len(group),
                "n_agents": n_agents(group),
                "A": a_hat,
                "A_low": a[0],
                "A_high": a[1],
                "B": b_hat,
                "B_low": b[0],
                "B_high": b[1],
                "r2": r2,
            }
        )
    return pd.DataFrame(rows)


def survival_curves(table: pd.DataFrame) -> dict[tuple[str, int], tuple[np.ndarray, np.ndarray]]:
    """Kaplan–Meier curve (times, S) per (agent, horizon)."""
    return {
        (agent, int(horizon)): kaplan_meier(group["lifespan"], group["censored"])
        for (agent, horizon), group in table.groupby(["agent", "horizon"], sort=True)
    }


# ------------------------------------------------------------------ reward tasks


def cumulative_return(row: pd.Series | dict, steps: np.ndarray) -> np.ndarray:
    """``C(t)`` of one lifetime at ``steps``: linear between its checkpoints, ``C(0) = 0``,
    and constant after the lifetime ended. NaN beyond a *censored* lifetime's end (unknown).
    """
    at = np.concatenate([[0.0], decode_series(row["checkpoint_steps"])])
    returns = np.concatenate([[0.0], decode_series(row["checkpoint_returns"])])
    steps = np.asarray(steps, dtype=np.float64)
    values = np.interp(steps, at, returns)
    if row["censored"]:
        values = np.where(steps > row["lifespan"], math.nan, values)
    return values


def retention(row: pd.Series | dict, k: int) -> float:
    """Reward per step in ``[H, k·H]`` over reward per step in ``[0, H]``:

    ``retention_k = ((C(kH) - C(H)) / ((k - 1) H)) / (C(H) / H)``.

    1 means the in-horizon reward rate was kept; 0 that reward stopped at H; negative that
    it was lost. NaN when ``C(H) <= 0`` (no in-horizon rate to retain) or when the
    evaluation was censored before ``k·H``.
    """
    horizon = int(row["horizon"])
    c_h, c_kh = cumulative_return(row, np.array([horizon, k * horizon]))
    if not c_h > 0 or math.isnan(c_kh):
        return math.nan
    return float(((c_kh - c_h) / ((k - 1) * horizon)) / (c_h / horizon))


def collapse_time(row: pd.Series | dict) -> float:
    """First step after H at which the windowed reward rate falls below half its in-horizon
    rate; NaN if it never does within ``min(lifespan, 10·H)``.

    Windows are consecutive blocks of ``w = max(1, H // 10)`` steps starting at H:
    the collapse time is the first block start ``t = H + j·w`` with
    ``(C(t + w) - C(t)) / w < 0.5 · C(H) / H``. A lifetime that ended early earns nothing
    afterwards, so its collapse is at most the block where it died.
    """
    horizon = int(row["horizon"])
    width = window_width(horizon)
    starts, ends = (w.astype(np.float64) for w in collapse_windows(horizon))
    if row["censored"]:
        keep = ends <= row["lifespan"]
        starts, ends = starts[keep], ends[keep]
    c_h = cumulative_return(row, np.array([horizon]))[0]
    rates = (cumulative_return(row, ends) - cumulative_return(row, starts)) / width
    below = np.flatnonzero(rates < 0.5 * c_h / horizon)
    return float(starts[below[0]]) if below.size else math.nan


def reward_by_horizon(table: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """Per (agent, horizon): lifetimes ``n`` and trained agents ``n_agents``, in-horizon reward
    rate ``C(H)/H``, retention at k = 2, 5, 10 and the collapse time (median over lifetimes;
    NaN ones excluded), each with a two-stage CI over the trained agents (runs) of that
    horizon that have a defined value (NaN with one)."""
    rows = []
    for (agent, horizon), group in table.groupby(["agent", "horizon"], sort=True):
        records = group.to_dict("records")
        units = trained_agents(group)
        row = _group_row(agent, horizon, group)
        rate = np.array([cumulative_return(r, np.array([horizon]))[0] / horizon for r in records])
        metrics = {"reward_rate_within_h": rate}
        for k in RETENTION_KS:
            metrics[f"retention_{k}"] = np.array([retention(r, k) for r in records])
        collapse = np.array([collapse_time(r) for r in records])
        metrics["collapse_time"] = collapse
        for name, values in metrics.items():
            statistic = np.median if name == "collapse_time" else np.mean
            _estimate_row(row, name, defined_interval(statistic, values, units, seed))
        row["collapsed_fraction"] = float(np.mean(np.isfinite(collapse)))
        rows.append(row)
    return pd.DataFrame(rows)


def reward_curves(table: pd.DataFrame, steps: np.ndarray) -> pd.DataFrame:
    """Mean cumulative return ``C(t)`` per (agent, horizon) at ``steps`` (for plots)."""
    rows = []
    for (agent, horizon), group in table.groupby(["agent", "horizon"], sort=True):
        curves = np.array([cumulative_return(r, steps) for r in group.to_dict("records")])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(curves, axis=0)
        rows.extend(
            {"agent": agent, "horizon": int(horizon), "step": int(s), "cumulative_return": m}
            for s, m in zip(steps, mean, strict=True)
        )
    return pd.DataFrame(rows)


# ---------------------------------------------------------- computed once, reused

KINDS = ("lifespan", "reward")


@dataclass(frozen=True)
class Summaries:
    """A lifetimes table's per-horizon results with their CIs, computed once by
    :func:`summaries` for the results files and every figure drawn from them.

    ``by_horizon``: :func:`lifespan_by_horizon` (lifespan tasks) or :func:`reward_by_horizon`
    (reward tasks); ``regression``: :func:`horizon_regression` (empty for reward tasks).
    """

    kind: str
    by_horizon: pd.DataFrame
    regression: pd.DataFrame

    def for_agents(self, agents: Iterable[str]) -> Summaries:
        """The rows of ``agents`` only: equal to :func:`summaries` of their lifetimes, since
        every row is computed from its own agent's lifetimes (and the same seed)."""
        agents = list(agents)

        def rows(frame: pd.DataFrame) -> pd.DataFrame:
            if frame.empty:
                return frame
            return frame[frame["agent"].isin(agents)].reset_index(drop=True)

        return Summaries(self.kind, rows(self.by_horizon), rows(self.regression))


def summaries(table: pd.DataFrame, kind: str, seed: int = 0) -> Summaries:
    """Per-horizon results (and, for lifespan tasks, the horizon regression) of ``table``."""
    if kind == "lifespan":
        return Summaries(kind, lifespan_by_horizon(table, seed), horizon_regression(table, seed))
    if kind == "reward":
        return Summaries(kind, reward_by_horizon(table, seed), pd.DataFrame())
    raise ValueError(f"summaries: unknown task kind {kind!r}; expected one of {KINDS}")


# ------------------------------------------------------------ perturbation tasks
#
# Rows of a perturbed evaluation carry ``perturbed_at`` = T, the step after which the world
# changed (:mod:`timegen.perturbations`); T = -1 marks an unperturbed row. A lifetime was
# changed by the perturbation only if it lived past T (``lifespan > T``).

RECOVERY_FRACTION = 0.8
"""Share of the pre-perturbation reward rate a lifetime must regain to have recovered."""


def reached_perturbation(table: pd.DataFrame) -> pd.Series:
    """Per lifetime: True when it lived past the perturbation, ``T >= 0 and L > T``."""
    return (table["perturbed_at"] >= 0) & (table["lifespan"] > table["perturbed_at"])


def post_perturbation_ratio(table: pd.DataFrame) -> pd.Series:
    """Per lifetime: lifespan after the perturbation over the training horizon,
    ``max(L - T, 0) / H`` (0 for a lifetime that died before T; NaN when unperturbed).

    Censored where the lifetime is (a censored lifetime has ``L = max_lifetime > T``).
    """
    after = (table["lifespan"] - table["perturbed_at"]).clip(lower=0) / table["horizon"]
    return after.where(table["perturbed_at"] >= 0)


def _rate(row: pd.Series | dict, start: float, end: float) -> float:
    """Reward per step in ``[start, end]``: ``(C(end) - C(start)) / (end - start)``."""
    c_start, c_end = cumulative_return(row, np.array([start, end]))
    return float((c_end - c_start) / (end - start))


def pre_perturbation_rate(row: pd.Series | dict) -> float:
    """Reward per step in the window before the perturbation, ``[T - W, T]`` with
    ``W = min(H, T)``; NaN when unperturbed, when T = 0 or when the lifetime ended by T."""
    at, horizon = int(row["perturbed_at"]), int(row["horizon"])
    if at <= 0 or row["lifespan"] <= at:
        return math.nan
    return _rate(row, at - perturbation_window(at, horizon), at)


def recovery(row: pd.Series | dict) -> float:
    """Reward rate in a window after the perturbation over the rate in one before it:

    ``recovery = ((C(T + W) - C(T)) / W) / ((C(T) - C(T - W)) / W)``, ``W = min(H, T)``.

    1: the change cost nothing; 0: reward stopped (a lifetime that dies earns nothing
    afterwards). NaN when the lifetime did not live past T, when the rate before was not
    positive, or when the evaluation was censored before ``T + W``.
    """
    before = pre_perturbation_rate(row)
    if not before > 0:
        return math.nan
    at = int(row["perturbed_at"])
    width = perturbation_window(at, int(row["horizon"]))
    return _rate(row, at, at + width) / before


def recovery_time(row: pd.Series | dict, fraction: float = RECOVERY_FRACTION) -> float:
    """Steps after the perturbation until the reward rate is back to ``fraction`` (80%) of
    its pre-perturbation rate; ``inf`` if that never happens within ``10·H`` steps.

    Windows are consecutive blocks of ``w = max(1, H // 10)`` steps starting at T: the
    recovery time is ``t - T`` for the first block start ``t = T + j·w`` (j = 0 ... 99) with
    ``(C(t + w) - C(t)) / w >= fraction · pre_perturbation_rate`` (0 when the change cost
    less than 20%). A censored evaluation is searched only up to its end. NaN when the
    pre-perturbation rate is undefined or not positive (see :func:`recovery`).
    """
    before = pre_perturbation_rate(row)
    if not before > 0:
        return math.nan
    at, horizon = int(row["perturbed_at"]), int(row["horizon"])
    width = window_width(horizon)
    starts, ends = (w.astype(np.float64) for w in recovery_windows(at, horizon))
    if row["censored"]:
        keep = ends <= row["lifespan"]
        starts, ends = starts[keep], ends[keep]
    rates = (cumulative_return(row, ends) - cumulative_return(row, starts)) / width
    hit = np.flatnonzero(rates >= fraction * before)
    return float(starts[hit[0]] - at) if hit.size else math.inf


def median_with_inf(values: np.ndarray, axis: int = -1) -> float | np.ndarray:
    """Median that keeps ``inf`` (never recovered) as larger than every finite value
    (along ``axis``)."""
    values = np.asarray(values, dtype=np.float64)
    median = np.quantile(values, 0.5, axis=axis, method="inverted_cdf")
    return float(median) if median.ndim == 0 else median


def _perturbed_groups(
    table: pd.DataFrame, seed: int
) -> Iterator[tuple[pd.DataFrame, np.ndarray, dict]]:
    """Perturbed lifetimes per (agent, horizon), each with its trained-agent labels and its
    row started: ``agent``, ``horizon``, ``n``, ``n_agents``, ``perturbed_at`` and
    ``reached_fraction`` (with its two-stage CI)."""
    perturbed = table[table["perturbed_at"] >= 0]
    for (agent, horizon), group in perturbed.groupby(["agent", "horizon"], sort=True):
        units = trained_agents(group)
        row = {
            **_group_row(agent, horizon, group),
            "perturbed_at": int(group["perturbed_at"].iloc[0]),
        }
        reached = reached_perturbation(group).to_numpy(np.float64)
        _estimate_row(
            row, "reached_fraction", two_stage_interval(np.mean, reached, units=units, seed=seed)
        )
        yield group, units, row


def post_perturbation_by_horizon(table: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """Lifespan tasks, per (agent, horizon): lifetimes ``n``, step ``T``, the share that lived
    past T, the mean and Kaplan–Meier median of ``max(L - T, 0) / H``
    (:func:`post_perturbation_ratio`) and the indefinite fraction, each with a two-stage CI
    over the trained agents (``n_agents``) of that horizon. Unperturbed rows are left out."""
    rows = []
    for group, units, row in _perturbed_groups(table, seed):
        ratio = post_perturbation_ratio(group).to_numpy(np.float64)
        censored = group["censored"].to_numpy(bool)
        for name, statistic, samples in (
            ("mean_post_ratio", np.mean, (ratio,)),
            ("km_median_post_ratio", km_median_lifespan, (ratio, censored)),
            ("indefinite_fraction", indefinite_fraction, (censored,)),
        ):
            estimate = two_stage_interval(statistic, *samples, units=units, seed=seed)
            _estimate_row(row, name, estimate)
        rows.append(row)
    return pd.DataFrame(rows)


def recovery_by_horizon(table: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """Reward tasks, per (agent, horizon): lifetimes ``n``, step ``T``, the share that lived
    past T, the pre-perturbation rate and :func:`recovery` (means over the lifetimes where
    they are defined), the median :func:`recovery_time` in steps and over H (``inf``: more
    than half never recovered) and the share that recovered, each with a two-stage CI over
    the trained agents (``n_agents``) of that horizon that have a defined value. Unperturbed
    rows are left out."""
    rows = []
    for group, units, row in _perturbed_groups(table, seed):
        records = group.to_dict("records")
        for name, values in (
            ("pre_perturbation_rate", np.array([pre_perturbation_rate(r) for r in records])),
            ("recovery", np.array([recovery(r) for r in records])),
        ):
            _estimate_row(row, name, defined_interval(np.mean, values, units, seed))
        times = np.array([recovery_time(r) for r in records])
        defined = ~np.isnan(times)
        if defined.any():
            estimate = two_stage_interval(
                median_with_inf, times[defined], units=units[defined], seed=seed
            )
            _estimate_row(row, "recovery_time", estimate)
            _estimate_row(
                row,
                "recovery_time_ratio",
                Estimate(*(v / row["horizon"] for v in asdict(estimate).values())),
            )
            row["recovered_fraction"] = float(np.mean(np.isfinite(times[defined])))
        else:
            for name in ("recovery_time", "recovery_time_ratio"):
                _estimate_row(row, name, Estimate(math.nan, math.nan, math.nan))
            row["recovered_fraction"] = math.nan
        rows.append(row)
    return pd.DataFrame(rows)


# ------------------------------------------------------------- headline metrics
#
# How the headline metrics (``summary["headline"]``; each task ranks by those of
# :attr:`timegen.tasks.Task.headline`, in order) are named, described and read.

LABELS: dict[str, str] = {
    "indefinite_fraction": "Indefinite fraction",
    "km_median_lifespan_ratio": "KM median L/H",
    "retention_10": "Retention at 10·H",
    "km_median_post_ratio": "KM median (L−T)/H",
    "recovery": "Recovery",
    "recovery_time_ratio": "Time to recover / H",
}
"""Headline metric -> its short name in tables."""

MEANINGS: dict[str, str] = {
    "indefinite_fraction": "indefinite fraction (share of lifetimes that reached max_lifetime)",
    "km_median_lifespan_ratio": "the Kaplan–Meier median lifespan ratio L/H (∞: more than "
    "half the lifetimes outlived every observed failure)",
    "retention_10": "mean retention at 10·H (reward per step in [H, 10·H] over [0, H])",
    "km_median_post_ratio": "the Kaplan–Meier median lifespan after the perturbation "
    "(L − T)/H (0 for a lifetime that died before T)",
    "recovery": "mean recovery (reward per step in [T, T+H] over [T−H, T])",
    "recovery_time_ratio": f"the median time to regain {RECOVERY_FRACTION:.0%} of the "
    "pre-perturbation rate, over H (∞: more than half never did within 10·H)",
}
"""Headline metric -> what it measures, in words (the leaderboard's ranking rule)."""

LOWER_IS_BETTER = frozenset({"recovery_time_ratio"})
"""Headline metrics ranked ascending (all others: higher is better)."""

INFINITE_WHEN_MISSING = frozenset(
    {"km_median_lifespan_ratio", "km_median_post_ratio", "recovery_time_ratio"}
)
"""Headline metrics that can be infinite: results written before summary.json wrote
``"inf"`` used ``null`` for it, which therefore still reads as infinite."""
