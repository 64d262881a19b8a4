"""A scored lifetimes table turned into every metric of its task with 95 % CIs: the
``summary.json`` of ``timegen score`` and ``timegen evaluate``.

:func:`summarize` gives the task kind's metrics per horizon, the headline and what produced
them (protocol, versions, the env spec the lifetimes ran with, how many lifetimes ended
each way); a perturbation-suite task adds :func:`perturbation_summary`, whose headline
replaces the base task's. Values are JSON-ready (:func:`json_ready`): an infinite value is
written ``"inf"``, an undefined one ``null``. Every CI resamples trained agents
(checkpoints), then lifetimes within each (:func:`timegen.metrics.two_stage_interval`;
``summary["ci"]`` says so): per horizon the units are that horizon's runs, for the headline
(pooled over horizons) every (horizon, run); a group with one trained agent has a NaN
(``null``) interval, and ``n_agents`` beside ``n`` says how many there were.
"""

from __future__ import annotations

import json
import math
import platform
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from timegen import __version__, ends, metrics
from timegen.protocol import TaskProtocol
from timegen.tasks import get_task


def _finite(value: float) -> float | None:
    return value if isinstance(value, float | int) and math.isfinite(value) else None


INFINITY = "inf"
"""How summary.json writes an infinite value (a KM median that never falls to ½, no
collapse): JSON has no infinity, and ``null`` means "undefined"; ``float("inf")`` reads it."""


def json_ready(obj: Any) -> Any:
    """JSON-ready values: ±inf as ``"inf"``/``"-inf"``, NaN (undefined) as None, numpy
    scalars as Python."""
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if hasattr(obj, "item"):
        obj = obj.item()
    if isinstance(obj, float) and math.isinf(obj):
        return INFINITY if obj > 0 else f"-{INFINITY}"
    if isinstance(obj, float):
        return _finite(obj)
    return obj


def summary_json(summary: dict[str, Any]) -> str:
    """The text of a ``summary.json`` (indented, sorted keys, a final newline)."""
    return json.dumps(summary, indent=2, sort_keys=True) + "\n"


def scored_spec(env_id: str, protocol: TaskProtocol) -> dict[str, Any]:
    """The registered spec of ``env_id`` with the keyword arguments the lifetimes were
    actually run with (uncapped, the protocol's cap, split at each training horizon)."""
    spec = json.loads(gym.spec(env_id).to_json())
    spec["kwargs"].update(
        horizon=None, max_lifetime=protocol.max_lifetime, training_horizon=list(protocol.horizons)
    )
    return spec


def summarize(table: pd.DataFrame, env_id: str, protocol: TaskProtocol) -> dict[str, Any]:
    """Every metric of the task's kind, with 95% CIs, plus what produced them.

    ``ends`` counts why the lifetimes ended, ``{end: lifetimes}`` over every scored lifetime
    (:func:`timegen.ends.count_ends`: the ``end`` column, ``""`` counted as ``unknown``).

    Every task: ``failure_fraction``, ``diverged_fraction`` and ``fell_before_h``
    (:func:`horizon_counts`). Lifespan tasks: per horizon
    (:func:`metrics.lifespan_by_horizon`), the horizon regression, and the headline pooled
    over all lifetimes: indefinite fraction and the Kaplan–Meier median of the lifespan ratio
    L/H. Reward tasks: per horizon
    (:func:`metrics.reward_by_horizon`) and the headline, mean retention at k = 10. A
    perturbation-suite task adds ``perturbation`` and takes its headline from
    :func:`perturbation_summary`. ``ci`` names how the CIs were made and ``n_agents`` how many
    trained agents (checkpoints) the lifetimes came from: the headline's units.
    """

    task = get_task(env_id)
    summary: dict[str, Any] = {
        "env_id": env_id,
        "kind": task.kind,
        "protocol": protocol.version,
        "protocol_settings": {
            "horizons": list(protocol.horizons),
            "episodes": protocol.episodes,
            "max_lifetime": protocol.max_lifetime,
            "seed": protocol.seed,
        },
        "timegen_version": __version__,
        "python": platform.python_version(),
        "env_spec": scored_spec(env_id, protocol),
        "ci": metrics.CI_METHOD,
        "lifetimes": len(table),
        "n_agents": metrics.n_agents(table),
        "horizons_scored": sorted(int(h) for h in table["horizon"].unique()),
        "ends": ends.count_ends(table["end"]),
    }
    if table.empty:
        summary["headline"] = {}
        return json_ready(summary)
    summary["failure_fraction"] = metrics.failure_fraction(table)
    summary["diverged_fraction"] = float(table["diverged"].mean())
    units = metrics.trained_agents(table)
    summary.update(horizon_counts(table))
    if task.kind == "lifespan":
        ratio = metrics.lifespan_ratio(table).to_numpy(float)
        censored = table["censored"].to_numpy(bool)
        summary["by_horizon"] = metrics.lifespan_by_horizon(table).to_dict("records")
        regression = metrics.horizon_regression(table).to_dict("records")
        summary["horizon_regression"] = regression[0] if regression else {}
        summary["headline"] = _lifespan_headline(ratio, censored, units, "km_median_lifespan_ratio")
    else:
        summary["by_horizon"] = metrics.reward_by_horizon(table).to_dict("records")
        retention = np.array([metrics.retention(r, 10) for r in table.to_dict("records")])
        summary["headline"] = {
            "retention_10": metrics.defined_interval(np.mean, retention, units).as_dict()
        }
    if task.perturbation is not None or (table["perturbed_at"] >= 0).any():
        summary["perturbation"] = perturbation_summary(table, task.kind)
        summary["headline"] = summary["perturbation"]["headline"]
    return json_ready(summary)


def ci_note(summary: dict[str, Any]) -> str:
    """How the headline's CIs were made and from how many trained agents, in words ("" for a
    summary written before ``ci`` existed)."""
    if "ci" not in summary or summary.get("n_agents") is None:
        return ""
    n = summary["n_agents"]
    if n < 2:
        return (
            f"no CI: {n} trained agent (checkpoint); a CI's unit is the trained agent, so it "
            "needs two or more"
        )
    return f"CIs: {summary['ci']} ({n} trained agents)"


def horizon_counts(table: pd.DataFrame) -> dict[str, int]:
    """``fell_before_h``: how many lifetimes ended before their training horizon H
    (:func:`metrics.fell_before_horizon`; the board ranks a reward-task entry with any such
    lifetime after those that live to H)."""
    return {"fell_before_h": int(metrics.fell_before_horizon(table).sum())}


def perturbation_summary(table: pd.DataFrame, kind: str) -> dict[str, Any]:
    """The perturbation metrics of a perturbed evaluation, with 95% CIs.

    ``spec`` (the perturbation's spec strings), ``by_horizon`` and the headline pooled over
    every perturbed lifetime. Lifespan tasks (:func:`metrics.post_perturbation_by_horizon`):
    indefinite fraction, then the Kaplan–Meier median of ``max(L - T, 0) / H``. Reward tasks
    (:func:`metrics.recovery_by_horizon`): mean recovery (reward rate in ``[T, T + W]`` over
    ``[T - W, T]``), then the median time to recover to 80% over H (``inf``, written null:
    more than half never recovered within 10·H).
    """
    perturbed = table[table["perturbed_at"] >= 0]
    out: dict[str, Any] = {
        "spec": sorted(perturbed["perturbation"].unique().tolist()),
        "reached_fraction": float(metrics.reached_perturbation(perturbed).mean())
        if len(perturbed)
        else None,
    }
    if perturbed.empty:
        return {**out, "by_horizon": [], "headline": {}}
    units = metrics.trained_agents(perturbed)
    if kind == "lifespan":
        out["by_horizon"] = metrics.post_perturbation_by_horizon(perturbed).to_dict("records")
        ratio = metrics.post_perturbation_ratio(perturbed).to_numpy(float)
        censored = perturbed["censored"].to_numpy(bool)
        out["headline"] = _lifespan_headline(ratio, censored, units, "km_median_post_ratio")
        return out
    out["by_horizon"] = metrics.recovery_by_horizon(perturbed).to_dict("records")
    records = perturbed.to_dict("records")
    recovery = np.array([metrics.recovery(r) for r in records])
    times = np.array([metrics.recovery_time(r) / int(r["horizon"]) for r in records])
    defined = ~np.isnan(times)  # keeps inf: never recovered
    time_ratio = (
        metrics.two_stage_interval(metrics.median_with_inf, times[defined], units=units[defined])
        if defined.any()
        else metrics.Estimate(math.nan, math.nan, math.nan)
    )
    out["headline"] = {
        "recovery": metrics.defined_interval(np.mean, recovery, units).as_dict(),
        "recovery_time_ratio": time_ratio.as_dict(),
    }
    return out


def _lifespan_headline(
    ratio: np.ndarray, censored: np.ndarray, units: np.ndarray, km_name: str
) -> dict[str, dict[str, float]]:
    """The lifespan headline pooled over horizons: the indefinite fraction and the
    Kaplan–Meier median of ``ratio`` (named ``km_name``), with two-stage CIs over ``units``."""
    return {
        "indefinite_fraction": metrics.two_stage_interval(
            metrics.indefinite_fraction, censored, units=units
        ).as_dict(),
        km_name: metrics.two_stage_interval(
            metrics.km_median_lifespan, ratio, censored, units=units
        ).as_dict(),
    }


__all__ = [
    "INFINITY",
    "ci_note",
    "json_ready",
    "perturbation_summary",
    "scored_spec",
    "summarize",
    "summary_json",
]
