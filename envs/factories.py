"""Entry points of the scalar ``timegen/`` ids that need no optional dependency."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from timegen.envs import CARTPOLE
from timegen.envs.cartpole import CartPoleEnv
from timegen.horizon import DEFAULT_MAX_LIFETIME
from timegen.perturbations import Perturbation
from timegen.wrappers import apply_horizon


def make_cartpole(
    horizon: int | None = 500,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    perturbation: str | Perturbation | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``timegen/CartPole-v1``: :class:`CartPoleEnv` under timegen's horizon wrappers.

    ``perturbation`` (a spec string, see :mod:`timegen.perturbations`; CartPole kinds:
    ``pole_length``, ``pole_mass``, ``force_mag``, ``sensor_noise``, ``sensor_bias``)
    changes the world after its step; the perturbation suite's CartPole ids set it.
    """
    return apply_horizon(
        CartPoleEnv(**kwargs),
        horizon,
        max_lifetime,
        training_horizon,
        perturbation=perturbation,
        task=CARTPOLE.id,
    )
