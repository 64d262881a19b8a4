"""The lifetimes table: timegen's single interchange format.

One row per evaluated lifetime (episode). Everything downstream (metrics, plots, the
leaderboard) reads only this table. Columns:

=====================  ======================================================================
``agent``              name of the agent (submission name or reference kind)
``env_id``             registered id, e.g. ``timegen/CartPole-v1``
``horizon``            training horizon H the agent was trained at (int)
``run``                which trained agent at that horizon (training seed / checkpoint index)
``seed``               environment seed of the episode
``episode``            episode index within the (agent, horizon, run) evaluation
``max_lifetime``       the cap of the uncapped evaluation
``perturbation``       spec string of the mid-life perturbation (empty if none), e.g.
                       ``pole_length:scale=2@2H`` (:mod:`timegen.perturbations`)
``perturbed_at``       the step T after which the perturbation is applied (-1 if none); it
                       changed the lifetime only if ``lifespan > perturbed_at``
``lifespan``           steps lived
``terminated``         the environment ended the lifetime (a failure)
``censored``           the lifetime reached ``max_lifetime``: true lifespan >= ``lifespan``
``diverged``           the agent's state became non-finite (a failure at ``diverged_at``)
``diverged_at``        step of divergence (-1 if none)
``error``              empty, or why the lifetime was stopped (agent raised, hung, bad action)
``total_return``       return over the whole lifetime
``return_within_h``    return over steps 1..H
``return_beyond_h``    return after step H
``checkpoint_steps``   JSON list of steps at which the cumulative return was sampled
``checkpoint_returns`` JSON list of the cumulative return at those steps
=====================  ======================================================================

Tables written before the perturbation columns existed read back with ``""`` and ``-1``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from timegen.files import atomic_path
from timegen.windows import checkpoint_steps

COLUMNS: tuple[str, ...] = (
    "agent",
    "env_id",
    "horizon",
    "run",
    "seed",
    "episode",
    "max_lifetime",
    "perturbation",
    "perturbed_at",
    "lifespan",
    "terminated",
    "censored",
    "diverged",
    "diverged_at",
    "error",
    "total_return",
    "return_within_h",
    "return_beyond_h",
    "checkpoint_steps",
    "checkpoint_returns",
)

_DTYPES: dict[str, Any] = {
    "agent": str,
    "env_id": str,
    "horizon": np.int64,
    "run": np.int64,
    "seed": np.int64,
    "episode": np.int64,
    "max_lifetime": np.int64,
    "perturbation": str,
    "perturbed_at": np.int64,
    "lifespan": np.int64,
    "terminated": bool,
    "censored": bool,
    "diverged": bool,
    "diverged_at": np.int64,
    "error": str,
    "total_return": np.float64,
    "return_within_h": np.float64,
    "return_beyond_h": np.float64,
    "checkpoint_steps": str,
    "checkpoint_returns": str,
}


DEFAULTS: dict[str, Any] = {"perturbation": "", "perturbed_at": -1}
"""Columns a row may omit (an unperturbed lifetime), with their value then."""


def encode_series(values: Iterable[float]) -> str:
    """A list of numbers as the compact JSON string stored in the table."""
    return json.dumps([v.item() if isinstance(v, np.generic) else v for v in values])


def decode_series(text: str) -> np.ndarray:
    """The JSON list stored in a checkpoint column as a float array."""
    return np.asarray(json.loads(text), dtype=np.float64)


def make_table(rows: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """Build a lifetimes table from row dicts, checking every column is present."""
    frame = pd.DataFrame(list(rows))
    if frame.empty:
        return pd.DataFrame({c: pd.Series(dtype=_DTYPES[c]) for c in COLUMNS})
    for column, default in DEFAULTS.items():
        if column not in frame.columns:
            frame[column] = default
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"lifetimes table rows lack column(s) {missing}")
    frame = frame[list(COLUMNS)]
    frame["error"] = frame["error"].fillna("")
    frame["perturbation"] = frame["perturbation"].fillna("")
    return frame.astype(_DTYPES)


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a lifetimes table written by :func:`write_table`."""
    frame = pd.read_csv(path, dtype={"error": str, "perturbation": str}, keep_default_na=False)
    missing = [c for c in COLUMNS if c not in frame.columns and c not in DEFAULTS]
    if missing:
        raise ValueError(f"{path}: not a lifetimes table, missing column(s) {missing}")
    return make_table(frame.to_dict("records"))


def write_table(frame: pd.DataFrame, path: str | Path) -> None:
    """Write a lifetimes table as CSV, atomically (temporary file, then rename)."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


def unit_reward_record(lifespan: int, horizon: int, ending: str) -> dict[str, Any]:
    """The record of a lifetime whose reward is 1 per step (so ``C(t) = t``), from its
    lifespan alone; ``ending`` is ``terminated``, ``censored`` or ``diverged``.

    What an agent that runs whole lifetimes itself (:class:`timegen.agents.RunsLifetimes`)
    returns on such a task, in the recorder's format (:mod:`timegen.wrappers`).
    """
    steps = checkpoint_steps(lifespan, horizon)
    if steps.size == 0 or steps[-1] != lifespan:
        steps = np.append(steps, lifespan)
    within = min(lifespan, horizon)
    record: dict[str, Any] = {
        "lifespan": int(lifespan),
        "terminated": ending == "terminated",
        "censored": ending == "censored",
        "total_return": float(lifespan),
        "return_within_horizon": float(within),
        "return_beyond_horizon": float(lifespan - within),
        "checkpoints": {"step": steps.astype(np.int64), "cumulative_return": steps.astype(float)},
    }
    if ending == "diverged":
        record.update(diverged=True, diverged_at=int(lifespan))
    return record


def row_from_record(record: Mapping[str, Any], **identity: Any) -> dict[str, Any]:
    """A table row from a :class:`~timegen.wrappers.LifetimeRecorder` record."""
    checkpoints = record["checkpoints"]
    return {
        "diverged": bool(record.get("diverged", False)),
        "diverged_at": int(record.get("diverged_at", -1)),
        "error": "",
        "perturbation": str(record.get("perturbation") or ""),
        "perturbed_at": int(record.get("perturbed_at", -1)),
        **identity,
        "lifespan": int(record["lifespan"]),
        "terminated": bool(record["terminated"]),
        "censored": bool(record["censored"]),
        "total_return": float(record["total_return"]),
        "return_within_h": float(record["return_within_horizon"]),
        "return_beyond_h": float(record["return_beyond_horizon"]),
        "checkpoint_steps": encode_series(np.asarray(checkpoints["step"]).tolist()),
        "checkpoint_returns": encode_series(np.asarray(checkpoints["cumulative_return"]).tolist()),
    }
