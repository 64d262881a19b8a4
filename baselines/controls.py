"""The controls of a reproduction run, side by side per configuration × H: what plasticity
does (the plastic agent beside its frozen twin) and the best θ beside the mean θ.

Both tables compare two evaluations of the same trained agents on the same seeds, paired
row by row on ``(agent, horizon, run, episode)`` (:func:`paired`). Per configuration and H
(:func:`comparison`), for each side: the median lifespan with a 95 % two-stage bootstrap CI
whose unit is the trained agent (``run``; :func:`timegen.metrics.two_stage_interval`), the
share of lifetimes censored and the cap they were censored at; then the ratio of the two
medians (first over second), both sides' lifespans capped at the lower of their two caps
first, so that a frozen lifetime stopped at 10⁶ steps does not count as shorter than a
plastic one stopped at 10⁷. A median of lifetimes of which half or more are censored is a
lower bound. On reward tasks each side also has its in-horizon reward rate ``C(H)/H`` and
``retention_10`` (means of the lifetimes where they are defined, same CI).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from timegen import metrics

KEYS = ["agent", "horizon", "run", "episode"]
"""What makes two rows the same lifetime of the same trained agent."""


def paired(first: pd.DataFrame, second: pd.DataFrame, names: tuple[str, str]) -> pd.DataFrame:
    """Rows of ``first`` and ``second`` lived by the same agent on the same seed, side by
    side; every other column gets the suffix ``_<name>`` of its side."""
    return first.merge(second, on=KEYS, how="inner", suffixes=tuple(f"_{n}" for n in names))


def _estimate(name: str, estimate: metrics.Estimate) -> dict[str, float]:
    return {name: estimate.value, f"{name}_low": estimate.low, f"{name}_high": estimate.high}


def _median_ratio(first: np.ndarray, second: np.ndarray, axis: int = -1) -> float | np.ndarray:
    """Median of ``first`` over median of ``second`` (along ``axis``)."""
    return np.median(first, axis=axis) / np.median(second, axis=axis)


def _mean_where_defined(values: np.ndarray, units: np.ndarray) -> metrics.Estimate:
    finite = np.isfinite(values)
    if not finite.any():
        return metrics.Estimate(math.nan, math.nan, math.nan)
    return metrics.two_stage_interval(np.mean, values[finite], units=units[finite])


REWARD_METRICS = ("reward_rate_within_h", "retention_10")
"""The per-lifetime reward metrics a reward task's comparison adds, per side."""


def with_reward_metrics(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` with each lifetime's in-horizon reward rate ``C(H)/H`` and
    ``retention_10`` (:func:`timegen.metrics.retention`) as columns."""
    records = table.to_dict("records")
    rate = [metrics.cumulative_return(r, np.array([r["horizon"]]))[0] / r["horizon"]
            for r in records]  # fmt: skip
    kept = [metrics.retention(r, 10) for r in records]
    return table.assign(reward_rate_within_h=np.array(rate, dtype=np.float64),
                        retention_10=np.array(kept, dtype=np.float64))  # fmt: skip


def comparison(first: pd.DataFrame, second: pd.DataFrame, names: tuple[str, str],
               reward: bool = False) -> pd.DataFrame:  # fmt: skip
    """Per (agent, horizon) of the lifetimes both tables hold: ``cells`` (trained agents),
    ``lifetimes``, per side ``<name>_median_lifespan`` (+ ``_low``, ``_high``),
    ``<name>_censored``, ``<name>_cap``, then ``<first>_over_<second>`` (+ CI), the ratio of
    the medians at the common cap; with ``reward``, per side the in-horizon reward rate and
    ``retention_10`` (see the module docstring)."""
    ratio = f"{names[0]}_over_{names[1]}"
    if reward:
        first, second = with_reward_metrics(first), with_reward_metrics(second)
    rows = []
    for (agent, horizon), group in paired(first, second, names).groupby(["agent", "horizon"]):
        units = group["run"].to_numpy()
        row: dict[str, object] = {
            "agent": agent,
            "horizon": int(horizon),
            "cells": int(np.unique(units).size),
            "lifetimes": len(group),
        }
        cap = min(int(group[f"max_lifetime_{n}"].min()) for n in names)
        capped = []
        for n in names:
            lifespans = group[f"lifespan_{n}"].to_numpy(np.float64)
            row |= _estimate(
                f"{n}_median_lifespan",
                metrics.two_stage_interval(np.median, lifespans, units=units),
            )
            row[f"{n}_censored"] = float(group[f"censored_{n}"].mean())
            row[f"{n}_cap"] = int(group[f"max_lifetime_{n}"].max())
            capped.append(np.minimum(lifespans, cap))
        row |= _estimate(ratio, metrics.two_stage_interval(_median_ratio, *capped, units=units))
        for metric in REWARD_METRICS if reward else ():
            for n in names:
                values = group[f"{metric}_{n}"].to_numpy(np.float64)
                row |= _estimate(f"{n}_{metric}", _mean_where_defined(values, units))
        rows.append(row)
    return pd.DataFrame(rows)


def _ci(row: dict, name: str, spec: str) -> str:
    value, low, high = row[name], row[f"{name}_low"], row[f"{name}_high"]
    if math.isnan(value):
        return "-"
    if math.isnan(low):
        return f"{value:{spec}} (one agent: no CI)"
    return f"{value:{spec}} [{low:{spec}}, {high:{spec}}]"


def markdown(table: pd.DataFrame, names: tuple[str, str]) -> str:
    """A :func:`comparison` table as Markdown (``plasticity.md``, ``best.md``)."""
    ratio = f"{names[0]}_over_{names[1]}"
    reward = f"{names[0]}_reward_rate_within_h" in table
    header = ["configuration", "H", "trained agents (lifetimes)"]
    header += [f"{n} median lifespan (95 % CI)" for n in names]
    header += [f"{names[0]} / {names[1]} (median, common cap)"]
    header += [f"censored {n} (cap)" for n in names]
    if reward:
        header += [f"{n} reward/step within H" for n in names]
        header += [f"{n} retention_10" for n in names]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in table.to_dict("records"):
        cells = [f"`{row['agent']}`", str(row["horizon"]), f"{row['cells']} ({row['lifetimes']})"]
        cells += [_ci(row, f"{n}_median_lifespan", ",.0f") for n in names]
        cells += [_ci(row, ratio, ".2f")]
        cells += [f"{row[f'{n}_censored']:.0%} ({row[f'{n}_cap']:,})" for n in names]
        if reward:
            cells += [_ci(row, f"{n}_reward_rate_within_h", ".3f") for n in names]
            cells += [_ci(row, f"{n}_retention_10", ".2f") for n in names]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


__all__ = ["KEYS", "REWARD_METRICS", "comparison", "markdown", "paired", "with_reward_metrics"]
