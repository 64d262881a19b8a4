"""MuJoCo's physics kinds (timegen.envs.mujoco_effects): each changes exactly the documented
fields of the model by the documented amount, at exactly the step it says; one step after T
matches an equivalent unperturbed step or the model MuJoCo compiles with the change."""

from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.envs.mujoco.ant_v5 import AntEnv

from timegen.envs.mujoco_effects import model_arrays

from ..perturbation_checks import (
    CARTPOLE,
    PerturbationChecks,
    T,
    actions_for,
    make,
)


class TestMujocoKinds(PerturbationChecks):
    """Bit-identical up to T, different after, restored by reset."""

    SPECS: ClassVar = {
        "timegen/InvertedPendulum-v5": ["actuator_gain:scale=0.5", "body_mass:scale=2"],
        "timegen/Hopper-v5": ["body_mass:body=torso,scale=1.5", "actuator_gain:scale=2"],
        "timegen/Ant-v5": ["leg_disabled:leg=1", "leg_shortened:leg=2,scale=0.5"],
    }


def test_kinds_that_do_not_fit_the_env_are_refused():
    with pytest.raises(ValueError, match="needs a MuJoCo"):
        make(CARTPOLE, "body_mass:scale=2@3")
    with pytest.raises(ValueError, match="needs the Ant"):
        make("timegen/Hopper-v5", "leg_disabled:leg=1@3")
    with pytest.raises(ValueError, match="no body named"):
        make("timegen/Hopper-v5", "body_mass:body=tail,scale=2@3")


# -------------------------------------------------------------- field by field


def run_to_t(env_id, spec, seed=1):
    """(perturbed env, plain env) both after step T with the same seed and actions."""
    perturbed, plain = make(env_id, f"{spec}@{T}"), make(env_id)
    actions = actions_for(plain, T, seed)
    for env in (perturbed, plain):
        env.reset(seed=seed)
        for action in actions:
            _, _, terminated, *_ = env.step(action)
            assert not terminated
    return perturbed, plain


def changed_fields(perturbed, plain):
    a, b = model_arrays(perturbed.unwrapped.model), model_arrays(plain.unwrapped.model)
    return {name for name in a if not np.array_equal(a[name], b[name], equal_nan=True)}


def state(env):
    data = env.unwrapped.data
    return np.concatenate([data.qpos, data.qvel])


@pytest.mark.parametrize(
    ("env_id", "scale"), [("timegen/InvertedPendulum-v5", 0.5), ("timegen/Hopper-v5", 2.0)]
)
def test_actuator_gain_scales_the_force_of_the_same_action(env_id, scale):
    perturbed, plain = run_to_t(env_id, f"actuator_gain:scale={scale}")
    assert changed_fields(perturbed, plain) == {"actuator_gainprm"}
    gain = perturbed.unwrapped.model.actuator_gainprm
    original = plain.unwrapped.model.actuator_gainprm
    np.testing.assert_array_equal(gain[:, 0], scale * original[:, 0])
    np.testing.assert_array_equal(gain[:, 1:], original[:, 1:])
    # gain · a under the perturbation == 1 · (scale · a) on the unperturbed model
    action = actions_for(plain, 1, seed=9)[0]
    perturbed.unwrapped.step(action)
    plain.unwrapped.step(scale * action.astype(np.float64))
    np.testing.assert_array_equal(state(perturbed), state(plain))


def test_leg_disabled_zeroes_exactly_that_legs_motors():
    perturbed, plain = run_to_t("timegen/Ant-v5", "leg_disabled:leg=1")
    model = perturbed.unwrapped.model
    assert changed_fields(perturbed, plain) == {"actuator_gainprm"}
    joints = [model.joint(model.actuator_trnid[i, 0]).name for i in range(model.nu)]
    leg = [i for i, name in enumerate(joints) if name in ("hip_1", "ankle_1")]
    assert leg == [2, 3]
    expected = plain.unwrapped.model.actuator_gainprm.copy()
    expected[leg, 0] = 0.0
    np.testing.assert_array_equal(model.actuator_gainprm, expected)
    # a disabled leg == the same action with that leg's commands zeroed, unperturbed
    action = np.full(8, 0.7, dtype=np.float32)
    perturbed.unwrapped.step(action)
    silenced = action.copy()
    silenced[leg] = 0.0
    plain.unwrapped.step(silenced)
    np.testing.assert_array_equal(state(perturbed), state(plain))


def test_leg_shortened_is_the_model_compiled_with_the_shorter_leg(tmp_path):
    perturbed, plain = run_to_t("timegen/Ant-v5", "leg_shortened:leg=1,scale=0.5")
    model, original = perturbed.unwrapped.model, plain.unwrapped.model
    geom = model.geom("left_ankle_geom").id
    # the capsule from the knee (0, 0, 0) to (0.4, 0.4, 0) now ends at (0.2, 0.2, 0)
    np.testing.assert_allclose(model.geom_size[geom], original.geom_size[geom] * [1, 0.5, 1])
    np.testing.assert_allclose(model.geom_pos[geom], [0.1, 0.1, 0.0])
    changed = changed_fields(perturbed, plain)
    assert {"geom_size", "geom_pos", "geom_rbound", "body_mass"} <= changed
    body = model.geom_bodyid[geom]
    differs = np.flatnonzero(model.body_mass != original.body_mass)
    assert differs.tolist() == [body]
    assert model.body_mass[body] < original.body_mass[body]
    # ... exactly the model MuJoCo compiles from an XML with that leg
    xml = Path(plain.unwrapped.fullpath).read_text()
    old = 'fromto="0.0 0.0 0.0 0.4 0.4 0.0" name="left_ankle_geom"'
    assert old in xml
    short = tmp_path / "ant_short.xml"
    short.write_text(xml.replace(old, old.replace("0.4 0.4", "0.2 0.2")))
    reference = AntEnv(xml_file=str(short))
    want = model_arrays(reference.model)
    for name, value in model_arrays(model).items():
        np.testing.assert_array_equal(value, want[name], err_msg=name)
    # and one step of dynamics from the same state agrees with it
    mujoco.mj_copyData(reference.data, reference.model, perturbed.unwrapped.data)
    action = np.full(8, 0.5, dtype=np.float32)
    perturbed.unwrapped.step(action)
    reference.step(action)
    np.testing.assert_array_equal(
        state(perturbed), np.concatenate([reference.data.qpos, reference.data.qvel])
    )


def test_body_mass_scales_mass_and_inertia_and_rederives_the_constants():
    perturbed, plain = run_to_t("timegen/Hopper-v5", "body_mass:body=torso,scale=1.5")
    model, original = perturbed.unwrapped.model, plain.unwrapped.model
    torso = model.body("torso").id
    expected_mass = original.body_mass.copy()
    expected_mass[torso] *= 1.5
    np.testing.assert_array_equal(model.body_mass, expected_mass)
    expected_inertia = original.body_inertia.copy()
    expected_inertia[torso] *= 1.5
    np.testing.assert_array_equal(model.body_inertia, expected_inertia)
    # subtree masses by hand: each body's mass plus its descendants'
    subtree = model.body_mass.copy()
    for b in range(model.nbody - 1, 0, -1):
        subtree[model.body_parentid[b]] += subtree[b]
    np.testing.assert_allclose(model.body_subtreemass, subtree, rtol=1e-12)
    derived = {
        "body_mass",
        "body_inertia",
        "body_subtreemass",
        "body_invweight0",
        "dof_invweight0",
        "dof_M0",
        "actuator_acc0",
        "tendon_invweight0",
        "cam_poscom0",  # camera and light offsets from the subtree centre of mass
        "light_poscom0",
    }
    changed = changed_fields(perturbed, plain)
    assert {"body_mass", "body_inertia", "body_subtreemass"} <= changed <= derived
    # the same constants a compiler derives for those masses (torso density x 1.5)
    spec = mujoco.MjSpec.from_file(plain.unwrapped.fullpath)
    for geom in spec.geoms:
        if geom.name == "torso_geom":
            geom.density *= 1.5
    compiled = spec.compile()
    for name in derived:
        np.testing.assert_allclose(
            getattr(model, name), getattr(compiled, name), rtol=1e-9, err_msg=name
        )
    action = actions_for(plain, 1, seed=5)[0]
    perturbed.unwrapped.step(action)
    plain.unwrapped.step(action)
    assert not np.array_equal(state(perturbed), state(plain))


def test_vector_ant_refuses_perturbations():
    with pytest.raises(ValueError, match="does not apply perturbations"):
        gym.make_vec("timegen/Ant-v5", num_envs=2, perturbation="leg_disabled:leg=1@10")
