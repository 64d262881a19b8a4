"""Mid-life perturbations of MuJoCo physics: ``body_mass``, ``actuator_gain`` (any MuJoCo
env) and the Ant's ``leg_disabled``, ``leg_shortened``.

Each kind edits the env's ``mujoco.MjModel`` in place and restores every array field of it
on reset; the spec grammar, the schedule and the wrapper that applies them are the core's
(:mod:`timegen.perturbations`, :class:`timegen.wrappers.ApplyPerturbation`). Importing
this module registers the kinds (the package's ``__init__`` does); ``mujoco`` itself is
imported only when an effect needs its functions.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from timegen.perturbations import Effect, positive_number, register_effect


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


@register_effect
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
        self.scale = positive_number(scale, "scale")
        self.bodies = self._ids("body", body, lambda: list(range(1, self.model.nbody)))

    def apply(self) -> None:
        import mujoco  # deferred: heavy, loaded only when a MuJoCo effect needs it

        model = self.model
        model.body_mass[self.bodies] = self._saved["body_mass"][self.bodies] * self.scale
        model.body_inertia[self.bodies] = self._saved["body_inertia"][self.bodies] * self.scale
        mujoco.mj_setConst(model, mujoco.MjData(model))  # scratch data: the env's is untouched


def _check_motors(effect: _MujocoEffect, ids: list[int]) -> None:
    import mujoco  # deferred: heavy, loaded only when a MuJoCo effect needs it

    model = effect.model
    for i in ids:
        fixed = model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED
        no_bias = model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE
        if not (fixed and no_bias):
            raise ValueError(
                f"perturbation {effect.kind!r}: actuator {i} is not a motor (fixed gain, no "
                "bias), so scaling its gain would not scale its force"
            )


@register_effect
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
        self.scale = positive_number(scale, "scale", allow_zero=True)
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


@register_effect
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


@register_effect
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
        self.scale = positive_number(scale, "scale")
        if not 0 < self.scale <= 1:
            raise ValueError(f"scale must be in (0, 1] to shorten a leg; got {scale!r}")
        body = self.model.jnt_bodyid[ankle]
        self.geom = int(self.model.body_geomadr[body])
        self.changes = self._compiled_changes(self.model.geom(self.geom).name)

    def _compiled_changes(self, geom: str) -> dict[str, Any]:
        import mujoco  # deferred: heavy, loaded only when a MuJoCo effect needs it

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


__all__ = [
    "ANT_LEGS",
    "ActuatorGain",
    "BodyMass",
    "LegDisabled",
    "LegShortened",
    "model_arrays",
]
