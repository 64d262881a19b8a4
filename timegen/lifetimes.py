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
``end``                why the lifetime ended: one of the task's termination causes
                       (:attr:`timegen.tasks.Task.end_causes`, e.g. ``pole_angle``,
                       ``cart_position``, ``unhealthy``), or ``max_lifetime`` (censored),
                       ``horizon`` (truncated at H), ``diverged``, ``error``; ``""`` unknown
``total_return``       return over the whole lifetime
``return_within_h``    return over steps 1..H
``return_beyond_h``    return after step H
``checkpoint_steps``   JSON list of steps at which the cumulative return was sampled
``checkpoint_returns`` JSON list of the cumulative return at those steps
=====================  ======================================================================

Tables written before the perturbation columns existed read back with ``""`` and ``-1``,
before ``end`` existed with ``""`` (its vocabulary and rules: :mod:`timegen.ends`).

A *record* is what a recorder measured of one lifetime, under the table's own column names
(:data:`RECORD_COLUMNS`, checkpoints as arrays). Every producer builds its records with
:func:`lifetime_record` (the scalar recorder, the vector envs, :func:`unit_reward_record`),
each saying why its lifetime ended (``end``), and every row comes from one record and the
lifetime's identity through :func:`row_from_record` (:mod:`timegen.evaluate` sets ``end``
to ``diverged`` or ``error`` on the rows of lifetimes it stopped).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from timegen import ends
from timegen.files import atomic_path
from timegen.horizon import is_censored, return_within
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
    "end",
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
    "end": str,
    "total_return": np.float64,
    "return_within_h": np.float64,
    "return_beyond_h": np.float64,
    "checkpoint_steps": str,
    "checkpoint_returns": str,
}
COLUMN_TYPES = _DTYPES
"""The type of each column (what :func:`make_table` casts to and a stored table must hold)."""


DEFAULTS: dict[str, Any] = {"perturbation": "", "perturbed_at": -1, "end": ""}
"""Columns a row may omit (an unperturbed lifetime; a table written before ``end``
existed), with their value then."""

IDENTITY_COLUMNS = ("agent", "env_id", "horizon", "run", "seed", "episode", "max_lifetime")
"""The columns that say which lifetime a row is (given to :func:`row_from_record`)."""

MEASURED_COLUMNS = (
    "lifespan",
    "terminated",
    "censored",
    "total_return",
    "return_within_h",
    "return_beyond_h",
    "checkpoint_steps",
    "checkpoint_returns",
)
"""The columns every record holds (:func:`lifetime_record`)."""

RECORD_DEFAULTS: dict[str, Any] = {
    "diverged": False,
    "diverged_at": -1,
    "error": "",
    "end": "",
    "perturbation": "",
    "perturbed_at": -1,
}
"""The columns a record may hold, with their value when it does not."""

RECORD_COLUMNS = MEASURED_COLUMNS + tuple(RECORD_DEFAULTS)
"""Every column a record may hold: all but the identity."""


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
    frame["end"] = frame["end"].fillna("")
    frame["perturbation"] = frame["perturbation"].fillna("")
    return frame.astype(_DTYPES)


SERIES = ("checkpoint_steps", "checkpoint_returns")
"""The columns that hold a JSON list (one per lifetime) in the table and its CSV."""


def read_table(path: str | Path, decode: bool = False) -> pd.DataFrame:
    """Read a lifetimes table written by :func:`write_table`.

    The :data:`SERIES` columns stay JSON strings (the interchange format the metrics read);
    with ``decode`` they are float arrays instead, for your own analysis.
    """
    text_columns = {"error": str, "perturbation": str, "end": str}
    frame = pd.read_csv(path, dtype=text_columns, keep_default_na=False)
    missing = [c for c in COLUMNS if c not in frame.columns and c not in DEFAULTS]
    if missing:
        raise ValueError(f"{path}: not a lifetimes table, missing column(s) {missing}")
    table = make_table(frame.to_dict("records"))
    return decoded(table) if decode else table


def decoded(table: pd.DataFrame) -> pd.DataFrame:
    """A copy of ``table`` whose :data:`SERIES` columns hold float arrays, not JSON text."""
    out = table.copy()
    for column in SERIES:
        out[column] = [decode_series(text) for text in out[column]]
    return out


def write_table(frame: pd.DataFrame, path: str | Path) -> None:
    """Write a lifetimes table as CSV, atomically (temporary file, then rename)."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


def lifetime_record(
    lifespan: int,
    terminated: bool,
    truncated: bool,
    total: float,
    at_horizon: float,
    horizon: int | None,
    steps: np.ndarray,
    returns: np.ndarray,
    taken: int,
    end: str = ends.UNKNOWN,
) -> dict[str, Any]:
    """The record of one lifetime that ended after ``lifespan`` steps, ``terminated`` or
    ``truncated`` (:data:`MEASURED_COLUMNS` and ``end``, why: :mod:`timegen.ends`), from what
    its recorder counted.

    ``total``: its return; ``at_horizon``: the return summed up to step H; ``horizon``: H
    (None or :data:`~timegen.horizon.NO_HORIZON`: not split); ``steps`` and ``returns``: its
    first ``taken`` samples ``C(t)`` and room for one more, arrays the record keeps (its
    ``checkpoint_steps`` and ``checkpoint_returns``). The last step is sampled too
    (``C(L)``, the total).
    """
    if taken == 0 or steps[taken - 1] != lifespan:
        steps[taken], returns[taken] = lifespan, total
        taken += 1
    within = return_within(lifespan, total, at_horizon, horizon)
    return {
        "lifespan": lifespan,
        "terminated": terminated,
        "censored": is_censored(terminated, truncated),
        "total_return": total,
        "return_within_h": within,
        "return_beyond_h": total - within,
        "checkpoint_steps": steps[:taken],
        "checkpoint_returns": returns[:taken],
        "end": end,
    }


_UNIT_ENDS = {"terminated": ends.UNKNOWN, "censored": ends.MAX_LIFETIME, "diverged": ends.DIVERGED}
"""The ``end`` of each ending of :func:`unit_reward_record` (a terminated one: its cause)."""


def unit_reward_record(lifespan: int, horizon: int, ending: str, cause: str = "") -> dict[str, Any]:
    """The record of a lifetime whose reward is 1 per step (so ``C(t) = t``), from its
    lifespan alone; ``ending`` is ``terminated`` (by ``cause``, one of the task's
    :attr:`~timegen.tasks.Task.end_causes`), ``censored`` (at ``max_lifetime``: an uncapped
    lifetime) or ``diverged``, and the record's ``end`` says so (:mod:`timegen.ends`).

    What an agent that runs whole lifetimes itself (:class:`timegen.agents.RunsLifetimes`)
    returns on such a task: the recorder's record (samples at
    :func:`~timegen.windows.checkpoint_steps`) without stepping an env.
    """
    if ending not in _UNIT_ENDS:
        raise ValueError(f"ending must be 'terminated', 'censored' or 'diverged'; got {ending!r}")
    if (ending == "terminated") != bool(cause):
        raise ValueError(
            "a terminated lifetime needs its cause (one of the task's end_causes), and only a "
            f"terminated one has one; got ending {ending!r} with cause {cause!r}"
        )
    steps = np.append(checkpoint_steps(lifespan, horizon), 0)  # room for the last step
    record = lifetime_record(
        int(lifespan),
        terminated=ending == "terminated",
        truncated=ending == "censored",
        total=float(lifespan),
        at_horizon=float(min(lifespan, horizon)),
        horizon=horizon,
        steps=steps,
        returns=steps.astype(np.float64),
        taken=steps.size - 1,
        end=cause or _UNIT_ENDS[ending],
    )
    if ending == "diverged":
        record.update(diverged=True, diverged_at=int(lifespan))
    return record


def row_from_record(record: Mapping[str, Any], **identity: Any) -> dict[str, Any]:
    """The table row of one lifetime: its ``record`` (the :data:`RECORD_COLUMNS` it holds;
    other keys, such as the recorder's ``reward_key``, are not columns) and its
    ``identity`` (every one of :data:`IDENTITY_COLUMNS`).

    A record that names its training ``horizon`` must agree with the identity's.
    """
    unknown = sorted(set(identity) - set(IDENTITY_COLUMNS))
    missing = [c for c in IDENTITY_COLUMNS if c not in identity]
    if unknown or missing:
        raise TypeError(
            f"row_from_record needs the identity columns {list(IDENTITY_COLUMNS)}; "
            f"missing {missing}, not identity columns {unknown}"
        )
    lacking = [c for c in MEASURED_COLUMNS if c not in record]
    if lacking:
        raise ValueError(f"a lifetime record needs {list(MEASURED_COLUMNS)}; it lacks {lacking}")
    recorded = record.get("horizon")
    if recorded is not None and recorded != identity["horizon"]:
        raise ValueError(
            f"the record splits its return at horizon {recorded}, but the row says the agent "
            f"was trained at horizon {identity['horizon']}"
        )
    values = {**RECORD_DEFAULTS, **{c: record[c] for c in RECORD_COLUMNS if c in record}}
    return {
        **identity,
        "lifespan": int(values["lifespan"]),
        "terminated": bool(values["terminated"]),
        "censored": bool(values["censored"]),
        "diverged": bool(values["diverged"]),
        "diverged_at": int(values["diverged_at"]),
        "error": str(values["error"]),
        "end": str(values["end"] or ""),
        "perturbation": str(values["perturbation"] or ""),
        "perturbed_at": int(values["perturbed_at"]),
        "total_return": float(values["total_return"]),
        "return_within_h": float(values["return_within_h"]),
        "return_beyond_h": float(values["return_beyond_h"]),
        "checkpoint_steps": encode_series(np.asarray(values["checkpoint_steps"]).tolist()),
        "checkpoint_returns": encode_series(np.asarray(values["checkpoint_returns"]).tolist()),
    }
