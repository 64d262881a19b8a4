"""Mid-life perturbations of CartPole's physics: ``pole_length``, ``pole_mass``, ``force_mag``.

Each kind rescales attributes of Gymnasium's ``CartPoleEnv``, so it applies to that class
and to its subclass :class:`timegen.envs.cartpole.CartPoleEnv` alike; the spec grammar,
the schedule and the wrapper that applies them are the core's
(:mod:`timegen.perturbations`, :class:`timegen.wrappers.ApplyPerturbation`). Importing
this module registers the kinds (the package's ``__init__`` does).
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.classic_control.cartpole import CartPoleEnv as GymCartPoleEnv

from timegen.perturbations import Effect, positive_number, register_effect


class _CartPoleEffect(Effect):
    """Base of the CartPole effects: they rescale attributes of Gymnasium's ``CartPoleEnv``."""

    _FIELDS = ("length", "masspole", "total_mass", "polemass_length", "force_mag")

    def __init__(self, env: gym.Env, scale: float):
        env = env.unwrapped
        if not isinstance(env, GymCartPoleEnv):
            raise ValueError(
                f"perturbation {self.kind!r} needs a CartPole; got {type(env).__name__}"
            )
        self.env = env
        self.scale = positive_number(scale, "scale")
        self._saved = {name: getattr(env, name) for name in self._FIELDS}

    def restore(self) -> None:
        for name, value in self._saved.items():
            setattr(self.env, name, value)


@register_effect
class PoleLength(_CartPoleEffect):
    """CartPole: the pole's length times ``scale``.

    Changes ``length`` (Gymnasium's half pole length, 0.5 m) to ``scale · length`` and
    ``polemass_length = masspole · length`` with it; the pole's mass, the cart, gravity and
    the force are unchanged. (The termination angle is not a length, so it is unchanged.)
    """

    kind = "pole_length"

    def apply(self) -> None:
        env = self.env
        env.length = self._saved["length"] * self.scale
        env.polemass_length = env.masspole * env.length


@register_effect
class PoleMass(_CartPoleEffect):
    """CartPole: the pole's mass times ``scale``.

    Changes ``masspole`` (0.1 kg) to ``scale · masspole``, ``total_mass = masspole +
    masscart`` and ``polemass_length = masspole · length``; lengths and force unchanged.
    """

    kind = "pole_mass"

    def apply(self) -> None:
        env = self.env
        env.masspole = self._saved["masspole"] * self.scale
        env.total_mass = env.masspole + env.masscart
        env.polemass_length = env.masspole * env.length


@register_effect
class ForceMagnitude(_CartPoleEffect):
    """CartPole: the push times ``scale``: ``force_mag`` (10 N) becomes ``scale · force_mag``."""

    kind = "force_mag"

    def apply(self) -> None:
        self.env.force_mag = self._saved["force_mag"] * self.scale


__all__ = ["ForceMagnitude", "PoleLength", "PoleMass"]
