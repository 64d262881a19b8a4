"""Mid-life perturbations: change the world at a given step of a lifetime.

Stability beyond the training horizon is half of lifelong learning; the other half is
adapting when the world changes late in life (Najarro & Risi 2020, "Meta-learning through
Hebbian plasticity in random networks", disable a quadruped's leg mid-locomotion; never
past the training horizon). A :class:`Perturbation` names *what* changes (a kind from
:data:`KINDS` with its parameters) and *when*: after step ``T`` of the lifetime, where
``T`` is absolute or a multiple of the training horizon H.

**Spec strings** are the one serialised form (in ``gym.make`` kwargs, ``env.spec`` and the
lifetimes table)::

    KIND[:NAME=VALUE,...]@STEP        STEP: an int (absolute) or a multiple of H, e.g. 2H

    pole_length:scale=2@2H            the pole twice as long from step 2·H on
    leg_disabled:leg=1@5000           Ant leg 1 limp after step 5000
    sensor_noise:seed=3,sigma=0.05@2H

**When, exactly.** "At step T" means the change happens right after the environment's T-th
step: the observation returned by step T already passes through changed sensors, and step
T + 1 is the first transition under changed physics. ``T = 0`` changes the world at reset.
Every reset restores the unperturbed model first, so each lifetime starts unchanged.

**Kinds.** Each kind is an :class:`Effect` subclass, added to :data:`KINDS` by
:func:`register_effect`; its keyword arguments are the spec's parameters. This module
defines the sensor kinds, which fit any env with a Box observation (``sensor_noise``,
``sensor_bias``). Physics kinds live next to the environments they edit and register
themselves when their package is imported: timegen's own (``pole_length``, ``pole_mass``,
``force_mag`` for CartPole; ``body_mass``, ``actuator_gain``, ``leg_disabled``,
``leg_shortened`` for MuJoCo) are known once ``import timegen`` has run, since it loads
the task plugins that define them.

Applied by :class:`timegen.wrappers.ApplyPerturbation` (on any env) or by the
``perturbation`` keyword of every ``timegen/`` id: ``gym.make(id, horizon=None,
perturbation="pole_mass:scale=5@2H")``. The registered suite of perturbed tasks
(``Task.perturbed`` entries of the task table) is scored by protocol
:data:`timegen.protocol.PERTURBATION_VERSION`.
"""

from __future__ import annotations

import difflib
import inspect
import math
import re
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np

ParamValue = int | float | str


# ------------------------------------------------------------------ the schedule


_SPEC = re.compile(r"^(?P<kind>[a-z_]+)(?::(?P<params>[^@]*))?@(?P<at>[0-9.eE+-]+)(?P<h>H?)$")


def _parse_value(text: str) -> ParamValue:
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return text


def _format_value(value: ParamValue) -> str:
    return repr(value) if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Perturbation:
    """A change of the world (``kind`` with ``params``) after step ``at`` or ``at_horizon``·H.

    Exactly one of ``at`` (an absolute step, >= 0) and ``at_horizon`` (a multiple of the
    training horizon, >= 0) is given. ``str(p)`` is the canonical spec string and
    :meth:`parse` reads it back.
    """

    kind: str
    params: tuple[tuple[str, ParamValue], ...] = ()
    """``(name, value)`` pairs, sorted by name, passed to the kind's effect."""
    at: int | None = None
    at_horizon: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            close = difflib.get_close_matches(self.kind, list(KINDS), n=1)
            raise ValueError(
                f"unknown perturbation kind {self.kind!r}"
                + (f" (did you mean {close[0]!r}?)" if close else "")
                + f"; registered kinds: {', '.join(sorted(KINDS)) or 'none'} (a package adds"
                " its own with timegen.perturbations.register_effect)"
            )
        if (self.at is None) == (self.at_horizon is None):
            raise ValueError("give exactly one of at (a step) or at_horizon (a multiple of H)")
        if self.at is not None and (isinstance(self.at, bool) or int(self.at) != self.at):
            raise ValueError(f"at must be an int step; got {self.at!r}")
        when = self.at if self.at is not None else self.at_horizon
        if not (isinstance(when, int | float) and math.isfinite(when) and when >= 0):
            raise ValueError(f"the perturbation step must be >= 0; got {when!r}")
        object.__setattr__(self, "params", tuple(sorted(dict(self.params).items())))
        _check_params(self.kind, dict(self.params))

    @classmethod
    def parse(cls, spec: str) -> Perturbation:
        """Read a spec string ``KIND[:NAME=VALUE,...]@STEP`` (STEP: int, or a multiple of H)."""
        match = _SPEC.match(spec.replace(" ", ""))
        if match is None:
            raise ValueError(
                f"perturbation {spec!r} must look like KIND[:NAME=VALUE,...]@STEP, e.g. "
                "'pole_length:scale=2@2H' or 'leg_disabled:leg=1@5000'"
            )
        params = []
        for item in filter(None, (match["params"] or "").split(",")):
            name, sep, value = item.partition("=")
            if not sep or not name:
                raise ValueError(f"perturbation {spec!r}: parameter {item!r} must be NAME=VALUE")
            params.append((name, _parse_value(value)))
        at = _parse_value(match["at"])
        if match["h"]:
            return cls(match["kind"], tuple(params), at_horizon=float(at))
        if not isinstance(at, int):
            raise ValueError(f"perturbation {spec!r}: an absolute step must be an int")
        return cls(match["kind"], tuple(params), at=at)

    def __str__(self) -> str:
        params = ",".join(f"{k}={_format_value(v)}" for k, v in self.params)
        if self.at is not None:
            when = str(self.at)
        else:
            h = float(self.at_horizon)  # type: ignore[arg-type]
            when = f"{int(h) if h.is_integer() else h!r}H"
        return f"{self.kind}{':' + params if params else ''}@{when}"

    def step(self, horizon: int | None) -> int:
        """The absolute step T: ``at``, or ``round(at_horizon · horizon)``."""
        if self.at is not None:
            return int(self.at)
        if horizon is None:
            raise ValueError(
                f"perturbation {self} is scheduled at a multiple of the training horizon: "
                "pass training_horizon= (or an int horizon=) to resolve it"
            )
        return round(self.at_horizon * horizon)  # type: ignore[operator]

    def effect(self, env: gym.Env) -> Effect:
        """The kind's :class:`Effect` bound to ``env`` (checked to apply to it).

        Physics kinds edit ``env.unwrapped``; sensor kinds read ``env.observation_space``.
        """
        return KINDS[self.kind](env, **dict(self.params))


def as_perturbation(value: str | Perturbation | None) -> Perturbation | None:
    """A :class:`Perturbation` from a spec string, a Perturbation, or None."""
    if value is None or isinstance(value, Perturbation):
        return value
    if isinstance(value, str):
        return Perturbation.parse(value)
    raise TypeError(
        f"perturbation must be a spec string such as 'pole_length:scale=2@2H', a "
        f"Perturbation or None; got {value!r}"
    )


def _check_params(kind: str, params: dict[str, ParamValue]) -> None:
    signature = inspect.signature(KINDS[kind].__init__)
    allowed = [p for p in signature.parameters if p not in ("self", "env")]
    required = [
        p.name
        for p in signature.parameters.values()
        if p.name in allowed and p.default is inspect.Parameter.empty
    ]
    unknown = sorted(set(params) - set(allowed))
    missing = [p for p in required if p not in params]
    if unknown or missing:
        raise ValueError(
            f"perturbation {kind!r}: "
            + "; ".join(
                ([f"unknown parameter(s) {unknown}"] if unknown else [])
                + ([f"missing parameter(s) {missing}"] if missing else [])
            )
            + f" (parameters: {', '.join(allowed)})"
        )


# ---------------------------------------------------------------------- effects


class Effect:
    """What one perturbation kind does to one (unwrapped) environment.

    ``apply`` changes the model, ``restore`` puts back what it was when the effect was
    built, ``observation`` transforms observations once the perturbation is active and
    ``reset(seed)`` is called on every reset of the environment. ``__init__(env, **params)``
    takes the spec's parameters (checked against its signature) and refuses an env it does
    not fit with a ValueError saying what it needs.
    """

    kind: ClassVar[str]
    changes_observation: ClassVar[bool] = False

    def apply(self) -> None:
        """Change the model (nothing for sensor perturbations)."""

    def restore(self) -> None:
        """Undo :meth:`apply`."""

    def observation(self, obs: Any) -> Any:
        """The observation the agent sees while the perturbation is active."""
        return obs

    def reset(self, seed: int | None) -> None:
        """Called on every reset, with the reset's seed."""


KINDS: dict[str, type[Effect]] = {}
"""Perturbation kind -> its :class:`Effect` (the names used in spec strings), filled by
:func:`register_effect`."""

_KIND = re.compile(r"[a-z_]+")  # what the spec grammar (_SPEC) reads as a kind
EffectType = TypeVar("EffectType", bound=type[Effect])


def register_effect(cls: EffectType) -> EffectType:
    """Class decorator: make ``cls`` the :class:`Effect` of spec kind ``cls.kind``.

    The kind must be a new name of lowercase letters and underscores; registering the same
    class again (a reloaded module) is allowed, another class under a taken name is not.
    """
    if not (isinstance(cls, type) and issubclass(cls, Effect)):
        raise TypeError(f"register_effect takes an Effect subclass; got {cls!r}")
    kind = getattr(cls, "kind", None)
    if not isinstance(kind, str) or not _KIND.fullmatch(kind):
        raise ValueError(
            f"{cls.__qualname__}.kind must be lowercase letters and underscores "
            f"(e.g. 'pole_length'); got {kind!r}"
        )
    known = KINDS.get(kind)
    if known is not None and _qualified(known) != _qualified(cls):
        raise ValueError(
            f"perturbation kind {kind!r} is already registered by {_qualified(known)}; "
            f"choose another name for {_qualified(cls)}"
        )
    KINDS[kind] = cls
    return cls


def _qualified(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def positive_number(value: object, name: str, allow_zero: bool = False) -> float:
    """``value`` as a float, refused unless finite and > 0 (>= 0 with ``allow_zero``)."""
    number = float(value)  # type: ignore[arg-type]
    if not math.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        raise ValueError(f"{name} must be a {'non-negative' if allow_zero else 'positive'} number")
    return number


# -------------------------------------------- sensors (any Box observation)


class _SensorEffect(Effect):
    changes_observation = True

    def __init__(self, env: gym.Env, index: int | None = None):
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box):
            raise ValueError(f"perturbation {self.kind!r} needs a Box observation; got {space}")
        if index is not None and (not isinstance(index, int) or not 0 <= index < space.shape[-1]):
            raise ValueError(f"index must be an int in [0, {space.shape[-1]}); got {index!r}")
        self.shape = space.shape
        self.dtype = space.dtype
        self.index = index

    def _mask(self) -> np.ndarray:
        mask = np.zeros(self.shape, dtype=bool)
        if self.index is None:
            mask[...] = True
        else:
            mask[..., self.index] = True
        return mask


@register_effect
class SensorNoise(_SensorEffect):
    """Any Box observation: Gaussian sensor noise, ``obs + sigma · N(0, 1)``.

    One independent draw per observation component (only component ``index`` when given),
    from the effect's own generator: reset with seed s seeds it with
    ``numpy.random.default_rng([seed, s])`` (a reset without a seed continues it), so a
    seeded lifetime is reproducible. The model and the true state are unchanged; the sum
    is cast back to the observation's dtype.
    """

    kind = "sensor_noise"

    def __init__(self, env: gym.Env, sigma: float, seed: int = 0, index: int | None = None):
        super().__init__(env, index)
        self.sigma = positive_number(sigma, "sigma")
        if not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be a non-negative int; got {seed!r}")
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng([self.seed, int(seed)])

    def observation(self, obs: Any) -> Any:
        noise = self.sigma * self.rng.standard_normal(self.shape) * self._mask()
        return (np.asarray(obs) + noise).astype(self.dtype)


@register_effect
class SensorBias(_SensorEffect):
    """Any Box observation: a constant sensor offset, ``obs + value`` (on component ``index``
    only, when given). The model and the true state are unchanged."""

    kind = "sensor_bias"

    def __init__(self, env: gym.Env, value: float, index: int | None = None):
        super().__init__(env, index)
        self.value = float(value)
        if not math.isfinite(self.value):
            raise ValueError("value must be finite")

    def observation(self, obs: Any) -> Any:
        return (np.asarray(obs) + self.value * self._mask()).astype(self.dtype)


__all__ = [
    "KINDS",
    "Effect",
    "ParamValue",
    "Perturbation",
    "SensorBias",
    "SensorNoise",
    "as_perturbation",
    "positive_number",
    "register_effect",
]
