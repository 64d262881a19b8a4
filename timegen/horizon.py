"""The one definition of timegen's horizon semantics.

- ``horizon=H`` (int >= 1): the *training horizon*. The episode is truncated
  (``truncated=True``, ``terminated=False``) at exactly step ``H``.
- ``horizon=None``: *uncapped*. No truncation until ``max_lifetime`` steps; an episode
  that reaches ``max_lifetime`` is truncated and marked *censored*: its lifespan is at
  least ``max_lifetime``, not equal to it.
- Termination comes only from the environment itself.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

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
