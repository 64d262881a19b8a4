"""The one definition of timegen's horizon semantics.

- ``horizon=H`` (int >= 1): the *training horizon*. The episode is truncated
  (``truncated=True``, ``terminated=False``) at exactly step ``H``.
- ``horizon=None``: *uncapped*. No truncation until ``max_lifetime`` steps; an episode
  that reaches ``max_lifetime`` is truncated and marked *censored*: its lifespan is at
  least ``max_lifetime``, not equal to it.
- Termination comes only from the environment itself.

Every place that truncates, censors or splits a return calls the functions here:
:func:`step_limit` / :func:`step_limits` (when), :func:`is_truncated` (whether now),
:func:`is_censored` and :func:`return_within` (what the ending means for the record). The
compiled vector envs and the agents' kernels run :func:`is_truncated` through ``numba.njit``.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

DEFAULT_MAX_LIFETIME = 10_000_000
"""Safety cap on an uncapped lifetime, in environment steps."""


def _check_positive_int(value: object, name: str, allowed: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be {allowed}; got {value!r} of type {type(value).__name__}")
    if value < 1:
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    return int(value)


def check_horizon(horizon: object) -> int | None:
    """Return ``horizon`` as an int >= 1, or None (uncapped); raise a clear error otherwise."""
    if horizon is None:
        return None
    return _check_positive_int(
        horizon, "horizon", "a positive int (the training horizon, >= 1) or None (uncapped)"
    )


def check_max_lifetime(max_lifetime: object) -> int:
    """Return ``max_lifetime`` as an int >= 1; raise a clear error otherwise."""
    return _check_positive_int(
        max_lifetime,
        "max_lifetime",
        f"a positive int (the safety cap on an uncapped lifetime, default {DEFAULT_MAX_LIFETIME})",
    )


def step_limit(horizon: int | None, max_lifetime: int) -> int:
    """Steps after which an episode is truncated: ``horizon``, or ``max_lifetime`` if uncapped."""
    return max_lifetime if horizon is None else horizon


def step_limits(horizons: Sequence[int | None], max_lifetime: int) -> np.ndarray:
    """:func:`step_limit` of each environment of a vector env, int64."""
    return np.array([step_limit(h, max_lifetime) for h in horizons], dtype=np.int64)


def is_truncated(steps: Any, limit: Any) -> Any:
    """Whether an episode that has taken ``steps`` steps is truncated: ``steps >= limit``.

    Ints or numpy arrays; plain Python that ``numba.njit`` compiles unchanged.
    """
    return steps >= limit


def is_censored(terminated: Any, truncated: Any) -> Any:
    """Whether a lifetime that ended so is *censored* (its true lifespan is at least the
    steps taken): truncated and not terminated. Bools or bool arrays."""
    if isinstance(terminated, np.ndarray) or isinstance(truncated, np.ndarray):
        return np.logical_and(truncated, np.logical_not(terminated))
    return bool(truncated) and not terminated


NO_HORIZON = -1
"""The horizon of a lifetime whose return is not split (no training horizon) where an int
is needed (the counters of :mod:`timegen.recording`)."""


def return_within(lifespan: int, total: float, at_horizon: float, horizon: int | None) -> float:
    """Return over steps ``1..min(lifespan, H)``: the whole return ``total`` of a lifetime
    shorter than H, the return ``at_horizon`` summed up to step H otherwise; the whole
    return when there is no H (None or :data:`NO_HORIZON`)."""
    if horizon is None or horizon == NO_HORIZON or lifespan < horizon:
        return total
    return at_horizon


HorizonArg = int | None | Sequence[int | None]
"""One horizon for every environment of a vector env, or one per environment."""


def per_env_horizons(horizon: HorizonArg, num_envs: int) -> list[int | None]:
    """One checked horizon per environment from one value or a sequence of ``num_envs``."""
    if horizon is None or (isinstance(horizon, numbers.Integral) and not isinstance(horizon, bool)):
        return [check_horizon(horizon)] * num_envs
    if isinstance(horizon, Sequence) and not isinstance(horizon, str | bytes):
        if len(horizon) != num_envs:
            raise ValueError(
                f"horizon must be one value or one per environment ({num_envs}); "
                f"got {len(horizon)} values"
            )
        return [check_horizon(h) for h in horizon]
    return [check_horizon(horizon)]  # raises the standard error
