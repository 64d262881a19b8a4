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

Applied by :class:`timegen.wrappers.ApplyPerturbation` (on any env) or by the
``perturbation`` keyword of every ``timegen/`` id: ``gym.make(id, horizon=None,
perturbation="pole_mass:scale=5@2H")``. :data:`SUITE` is the registered suite of perturbed
tasks scored by protocol :data:`timegen.protocol.PERTURBATION_VERSION`.
"""

from __future__ import annotations

import inspect
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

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
            raise ValueError(
                f"unknown perturbation kind {self.kind!r}; choose from {sorted(KINDS)}"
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
    ``reset(seed)`` is called on every reset of the environment.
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


def _positive(value: object, name: str, allow_zero: bool = False) -> float:
    number = float(value)  # type: ignore[arg-type]
    if not math.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        raise ValueError(f"{name} must be a {'non-negative' if allow_zero else 'positive'} number")
    return number


# CartPole ----------------------------------------------------------------------


class _CartPoleEffect(Effect):
    """Base of the CartPole effects: they rescale attributes of Gymnasium's ``CartPoleEnv``."""

    _FIELDS = ("length", "masspole", "total_mass", "polemass_length", "force_mag")

    def __init__(self, env: gym.Env, scale: float):
        from gymnasium.envs.classic_control.cartpole import CartPoleEnv

        env = env.unwrapped
        if not isinstance(env, CartPoleEnv):
            raise ValueError(
                f"perturbation {self.kind!r} needs a CartPole; got {type(env).__name__}"
            )
        self.env = env
        self.scale = _positive(scale, "scale")
        self._saved = {name: getattr(env, name) for name in self._FIELDS}

    def restore(self) -> None:
        for name, value in self._saved.items():
            setattr(self.env, name, value)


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


class ForceMagnitude(_CartPoleEffect):
    """CartPole: the push times ``scale``: ``force_mag`` (10 N) becomes ``scale · force_mag``."""

    kind = "force_mag"

    def apply(self) -> None:
        self.env.force_mag = self._saved["force_mag"] * self.scale


# Sensors (any environment with a Box observation) --------------------------------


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
        self.sigma = _positive(sigma, "sigma")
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


# MuJoCo --------------------------------------------------------------------------


def model_arrays(model: Any) -> dict[str, np.ndarray]:
    """Copies of every array field of a ``mujoco.MjModel`` (name -> array)."""
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name, None)
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
    return out


_STAT_FIELDS = ("meaninertia", "meanmass", "meansize", "extent", "center")


class _MujocoEffect(Effect):
    """Base of the MuJoCo effects: they edit the environment's ``MjModel`` in place.

    :meth:`restore` copies back every array field of the model (and ``model.stat``) as it
    was when the effect was built.
    """

    def __init__(self, env: gym.Env):
        env = env.unwrapped
        model = getattr(env, "model", None)
        if model is None or type(model).__name__ != "MjModel":
            raise ValueError(
                f"perturbation {self.kind!r} needs a MuJoCo environment; got {type(env).__name__}"
            )
        self.env = env
        self.model = model
        self._saved = model_arrays(model)
        self._saved_stat = {f: np.copy(getattr(model.stat, f)) for f in _STAT_FIELDS}

    def restore(self) -> None:
        for name, value in self._saved.items():
            getattr(self.model, name)[...] = value
        for name, value in self._saved_stat.items():
            setattr(self.model.stat, name, value)

    def _ids(self, objtype: str, names: str | None, default: Callable[[], list[int]]) -> list[int]:
        if names is None:
            return default()
        lookup = getattr(self.model, objtype)
        try:
            return [lookup(name).id for name in str(names).split("+")]
        except KeyError:
            raise ValueError(f"perturbation {self.kind!r}: no {objtype} named {names!r}") from None


class BodyMass(_MujocoEffect):
    """MuJoCo: mass and rotational inertia of ``body`` (default: every body) times ``scale``.

    ``body_mass[b]`` and ``body_inertia[b]`` are multiplied by ``scale`` (as if the body's
    density changed; its centre of mass is unchanged), then ``mujoco.mj_setConst`` recomputes
    what the compiler derives from masses (``body_subtreemass``, ``*_invweight0``,
    ``dof_M0``, ``actuator_acc0``, camera / light offsets from the subtree centre of mass,
    ``stat``), so the model is the one a compiler would build
    with those masses. Several bodies: names joined by ``+`` (``body=thigh+leg``).
    """

    kind = "body_mass"

    def __init__(self, env: gym.Env, scale: float, body: str | None = None):
        super().__init__(env)
        self.scale = _positive(scale, "scale")
        self.bodies = self._ids("body", body, lambda: list(range(1, self.model.nbody)))

    def apply(self) -> None:
        import mujoco

        model = self.model
        model.body_mass[self.bodies] = self._saved["body_mass"][self.bodies] * self.scale
        model.body_inertia[self.bodies] = self._saved["body_inertia"][self.bodies] * self.scale
        mujoco.mj_setConst(model, mujoco.MjData(model))  # scratch data: the env's is untouched


def _check_motors(effect: _MujocoEffect, ids: list[int]) -> None:
    import mujoco

    model = effect.model
    for i in ids:
        fixed = model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED
        no_bias = model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE
        if not (fixed and no_bias):
            raise ValueError(
                f"perturbation {effect.kind!r}: actuator {i} is not a motor (fixed gain, no "
                "bias), so scaling its gain would not scale its force"
            )


class ActuatorGain(_MujocoEffect):
    """MuJoCo: the gain of ``actuator`` (default: every actuator) times ``scale``.

    ``actuator_gainprm[a, 0]`` is multiplied by ``scale``; for a motor (fixed gain, no bias:
    every actuator of Gymnasium's MuJoCo tasks) the force is ``gain · ctrl · gear``, so the
    same action pushes ``scale`` times as hard. Control range, gear and everything else
    are unchanged. Several actuators: names joined by ``+``.
    """

    kind = "actuator_gain"

    def __init__(self, env: gym.Env, scale: float, actuator: str | None = None):
        super().__init__(env)
        self.scale = _positive(scale, "scale", allow_zero=True)
        self.actuators = self._ids("actuator", actuator, lambda: list(range(self.model.nu)))
        _check_motors(self, self.actuators)

    def apply(self) -> None:
        saved = self._saved["actuator_gainprm"][self.actuators, 0]
        self.model.actuator_gainprm[self.actuators, 0] = saved * self.scale


ANT_LEGS = (1, 2, 3, 4)
"""Ant legs, numbered as the joints ``hip_i`` / ``ankle_i``: leg 1 points to (+x, +y),
2 to (-x, +y), 3 to (-x, -y), 4 to (+x, -y); the Ant walks towards +x."""


def _ant_leg(effect: _MujocoEffect, leg: int) -> tuple[int, int]:
    if leg not in ANT_LEGS:
        raise ValueError(f"leg must be one of {ANT_LEGS}; got {leg!r}")
    try:
        return effect.model.joint(f"hip_{leg}").id, effect.model.joint(f"ankle_{leg}").id
    except KeyError:
        raise ValueError(
            f"perturbation {effect.kind!r} needs the Ant (joints hip_{leg}, ankle_{leg})"
        ) from None


class LegDisabled(_MujocoEffect):
    """Ant: leg ``leg`` (1-4, see :data:`ANT_LEGS`) disabled: its two motors produce no torque.

    ``actuator_gainprm[a, 0] = 0`` for the actuators driving ``hip_<leg>`` and
    ``ankle_<leg>``; the leg still collides and its joints keep their damping, armature and
    limits, so it hangs passively. The agent's action for those motors still enters the
    control cost of the reward.
    """

    kind = "leg_disabled"

    def __init__(self, env: gym.Env, leg: int):
        super().__init__(env)
        joints = _ant_leg(self, leg)
        model = self.model
        self.leg = leg
        self.actuators = [i for i in range(model.nu) if model.actuator_trnid[i, 0] in joints]
        _check_motors(self, self.actuators)

    def apply(self) -> None:
        self.model.actuator_gainprm[self.actuators, 0] = 0.0


class LegShortened(_MujocoEffect):
    """Ant: the lower leg (the capsule moved by ``ankle_<leg>``) shortened to ``scale`` of its
    length, its knee end fixed.

    The model becomes exactly the one MuJoCo compiles from the Ant's XML with that capsule's
    ``fromto`` end point scaled by ``scale`` (``mujoco.MjSpec``): every field that compile
    changes is copied in, i.e. the capsule's size, position and bounding volumes, and,
    because the Ant's inertia comes from its geoms' density, the lower leg's mass,
    inertia and centre of mass with the constants derived from them. Nothing else changes.
    """

    kind = "leg_shortened"

    def __init__(self, env: gym.Env, leg: int, scale: float = 0.5):
        super().__init__(env)
        _, ankle = _ant_leg(self, leg)
        self.leg = leg
        self.scale = _positive(scale, "scale")
        if not 0 < self.scale <= 1:
            raise ValueError(f"scale must be in (0, 1] to shorten a leg; got {scale!r}")
        body = self.model.jnt_bodyid[ankle]
        self.geom = int(self.model.body_geomadr[body])
        self.changes = self._compiled_changes(self.model.geom(self.geom).name)

    def _compiled_changes(self, geom: str) -> dict[str, Any]:
        import mujoco

        path = getattr(self.env, "fullpath", None)
        if path is None:
            raise ValueError(f"perturbation {self.kind!r} needs the env's XML file (fullpath)")
        original = mujoco.MjSpec.from_file(path).compile()
        spec = mujoco.MjSpec.from_file(path)
        capsule = spec.geom(geom)
        if capsule.type != mujoco.mjtGeom.mjGEOM_CAPSULE or np.isnan(capsule.fromto[0]):
            raise ValueError(f"perturbation {self.kind!r}: {geom!r} is not a fromto capsule")
        start, end = np.array(capsule.fromto[:3]), np.array(capsule.fromto[3:])
        capsule.fromto = np.concatenate([start, start + self.scale * (end - start)])
        shortened = spec.compile()
        before, after = model_arrays(original), model_arrays(shortened)
        changes: dict[str, Any] = {
            name: after[name]
            for name in before
            if not np.array_equal(before[name], after[name], equal_nan=True)
        }
        mismatched = [n for n in changes if not np.array_equal(self._saved[n], before[n])]
        if mismatched:
            raise ValueError(
                f"perturbation {self.kind!r}: the env's model differs from its XML in "
                f"{mismatched}; cannot shorten the leg exactly"
            )
        stat = {
            f: np.copy(getattr(shortened.stat, f))
            for f in _STAT_FIELDS
            if not np.array_equal(getattr(original.stat, f), getattr(shortened.stat, f))
        }
        return {"arrays": changes, "stat": stat}

    def apply(self) -> None:
        for name, value in self.changes["arrays"].items():
            getattr(self.model, name)[...] = value
        for name, value in self.changes["stat"].items():
            setattr(self.model.stat, name, value)


KINDS: dict[str, type[Effect]] = {
    cls.kind: cls
    for cls in (
        PoleLength,
        PoleMass,
        ForceMagnitude,
        SensorNoise,
        SensorBias,
        BodyMass,
        ActuatorGain,
        LegDisabled,
        LegShortened,
    )
}
"""Perturbation kind -> its :class:`Effect` (the names used in spec strings)."""


# ------------------------------------------------------------------------ suite


@dataclass(frozen=True)
class SuiteTask:
    """One task of the perturbation suite: a registered id = base id + fixed perturbation."""

    id: str
    base_id: str
    perturbation: str
    summary: str


SUITE: dict[str, SuiteTask] = {
    t.id: t
    for t in (
        SuiteTask(
            "timegen/CartPole-LongPole-v1",
            "timegen/CartPole-v1",
            "pole_length:scale=2@2H",
            "CartPole; the pole doubles in length at 2·H",
        ),
        SuiteTask(
            "timegen/CartPole-HeavyPole-v1",
            "timegen/CartPole-v1",
            "pole_mass:scale=5@2H",
            "CartPole; the pole becomes 5x heavier at 2·H",
        ),
        SuiteTask(
            "timegen/CartPole-WeakPush-v1",
            "timegen/CartPole-v1",
            "force_mag:scale=0.5@2H",
            "CartPole; the push force halves at 2·H",
        ),
        SuiteTask(
            "timegen/CartPole-SensorNoise-v1",
            "timegen/CartPole-v1",
            "sensor_noise:seed=0,sigma=0.05@2H",
            "CartPole; Gaussian sensor noise (sigma 0.05) from 2·H",
        ),
        SuiteTask(
            "timegen/CartPole-SensorBias-v1",
            "timegen/CartPole-v1",
            "sensor_bias:index=2,value=0.05@2H",
            "CartPole; the pole-angle sensor reads 0.05 rad too high from 2·H",
        ),
        SuiteTask(
            "timegen/Ant-LegDisabled-v5",
            "timegen/Ant-v5",
            "leg_disabled:leg=1@2H",
            "Ant; front-left leg (1) disabled at 2·H",
        ),
        SuiteTask(
            "timegen/Ant-LegShortened-v5",
            "timegen/Ant-v5",
            "leg_shortened:leg=1,scale=0.5@2H",
            "Ant; front-left lower leg (1) halved at 2·H",
        ),
        SuiteTask(
            "timegen/InvertedPendulum-WeakMotor-v5",
            "timegen/InvertedPendulum-v5",
            "actuator_gain:scale=0.5@2H",
            "InvertedPendulum; motor gain halves at 2·H",
        ),
        SuiteTask(
            "timegen/InvertedDoublePendulum-WeakMotor-v5",
            "timegen/InvertedDoublePendulum-v5",
            "actuator_gain:scale=0.5@2H",
            "InvertedDoublePendulum; motor gain halves at 2·H",
        ),
        SuiteTask(
            "timegen/Hopper-HeavyTorso-v5",
            "timegen/Hopper-v5",
            "body_mass:body=torso,scale=1.5@2H",
            "Hopper; torso mass and inertia x1.5 at 2·H",
        ),
    )
}
"""The perturbation suite: every perturbation applied at 2·H, beyond the training horizon."""


__all__ = [
    "ANT_LEGS",
    "KINDS",
    "SUITE",
    "ActuatorGain",
    "BodyMass",
    "Effect",
    "ForceMagnitude",
    "LegDisabled",
    "LegShortened",
    "Perturbation",
    "PoleLength",
    "PoleMass",
    "SensorBias",
    "SensorNoise",
    "SuiteTask",
    "as_perturbation",
    "model_arrays",
]
