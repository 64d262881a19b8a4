"""Mid-life perturbations: each changes exactly what it says, at exactly the step it says.

Every kind is checked against an unperturbed copy run with the same seed and actions: the
trajectories agree bit for bit up to step T, the model differs afterwards in exactly the
documented fields (by the hand-computed amount), and one step of dynamics after T matches
a hand computation or an equivalent unperturbed step.
"""

import json
import math
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pandas as pd
import pytest

import timegen
from timegen import metrics
from timegen.envs import TASKS
from timegen.evaluate import evaluate
from timegen.lifetimes import make_table, read_table, write_table
from timegen.perturbations import KINDS, SUITE, Perturbation, model_arrays
from timegen.protocol import PERTURBATION_VERSION, PROTOCOL, TaskProtocol
from timegen.wrappers import ApplyPerturbation, LifetimeRecorder, checkpoint_steps

from .controllers import BALANCING_GAINS, linear_policy
from .tables import lifetime_row

CARTPOLE = "timegen/CartPole-v1"
T = 5


def make(env_id, perturbation=None, **kw):
    kw = {"horizon": None, "max_lifetime": 10_000, **kw}
    if perturbation is not None:
        kw["perturbation"] = perturbation
    return gym.make(env_id, **kw)


def actions_for(env, count, seed=0):
    """A fixed sequence of valid actions (small, inside every control range)."""
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        return [int(a) for a in np.random.default_rng(seed).integers(0, space.n, count)]
    rng = np.random.default_rng(seed)
    return [(0.3 * rng.uniform(-1, 1, space.shape)).astype(space.dtype) for _ in range(count)]


# ------------------------------------------------------------------- spec strings


@pytest.mark.parametrize(
    "spec",
    [
        "pole_length:scale=2@2H",
        "leg_disabled:leg=1@5000",
        "sensor_noise:seed=3,sigma=0.05@2H",
        "body_mass:body=torso,scale=1.5@0",
        "force_mag:scale=0.5@2.5H",
    ],
)
def test_spec_strings_round_trip(spec):
    parsed = Perturbation.parse(spec)
    assert str(parsed) == spec
    assert Perturbation.parse(str(parsed)) == parsed


def test_step_absolute_or_a_multiple_of_the_horizon():
    assert Perturbation.parse("pole_mass:scale=5@2H").step(300) == 600
    assert Perturbation.parse("pole_mass:scale=5@2.5H").step(100) == 250
    assert Perturbation.parse("pole_mass:scale=5@123").step(None) == 123
    with pytest.raises(ValueError, match="training_horizon"):
        Perturbation.parse("pole_mass:scale=5@2H").step(None)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("pole_lenght:scale=2@2H", "unknown perturbation kind"),
        ("pole_length:scael=2@2H", r"unknown parameter\(s\) \['scael'\]"),
        ("pole_length@2H", r"missing parameter\(s\) \['scale'\]"),
        ("pole_length:scale=2", "must look like"),
        ("pole_length:scale=2@2.5", "absolute step must be an int"),
    ],
)
def test_bad_specs_are_explained(spec, message):
    with pytest.raises(ValueError, match=message):
        Perturbation.parse(spec)


def test_kinds_that_do_not_fit_the_env_are_refused():
    with pytest.raises(ValueError, match="needs a CartPole"):
        make("timegen/Hopper-v5", "pole_length:scale=2@3")
    with pytest.raises(ValueError, match="needs a MuJoCo"):
        make(CARTPOLE, "body_mass:scale=2@3")
    with pytest.raises(ValueError, match="needs the Ant"):
        make("timegen/Hopper-v5", "leg_disabled:leg=1@3")
    with pytest.raises(ValueError, match="no body named"):
        make("timegen/Hopper-v5", "body_mass:body=tail,scale=2@3")


# ------------------------------------------------------------- bit-identity before T


BASES = [
    "timegen/CartPole-v1",
    "timegen/InvertedPendulum-v5",
    "timegen/Hopper-v5",
    "timegen/Ant-v5",
]


def trajectory(env, actions, seed=3):
    obs, _ = env.reset(seed=seed)
    out = [np.asarray(obs, dtype=np.float64)]
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        out.append(np.append(np.asarray(obs, dtype=np.float64), [reward, terminated]))
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("env_id", BASES)
def test_no_perturbation_is_bit_identical_to_the_plain_id(env_id):
    plain, none = make(env_id), make(env_id, perturbation=None)
    actions = actions_for(plain, 40)
    for a, b in zip(trajectory(plain, actions), trajectory(none, actions), strict=True):
        np.testing.assert_array_equal(a, b)
    assert "perturbation" not in plain.spec.kwargs
    assert LifetimeRecorder in {type(w) for w in _stack(none)}
    assert ApplyPerturbation not in {type(w) for w in _stack(none)}


def _stack(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


SPECS = {
    "timegen/CartPole-v1": [
        "pole_length:scale=2",
        "pole_mass:scale=5",
        "force_mag:scale=0.5",
        "sensor_noise:sigma=0.05",
        "sensor_bias:value=0.1",
    ],
    "timegen/InvertedPendulum-v5": ["actuator_gain:scale=0.5", "body_mass:scale=2"],
    "timegen/Hopper-v5": ["body_mass:body=torso,scale=1.5", "actuator_gain:scale=2"],
    "timegen/Ant-v5": ["leg_disabled:leg=1", "leg_shortened:leg=2,scale=0.5"],
}
CASES = [(env_id, spec) for env_id, specs in SPECS.items() for spec in specs]


@pytest.mark.parametrize(("env_id", "spec"), CASES, ids=[f"{e}-{s}" for e, s in CASES])
def test_identical_up_to_t_and_different_after(env_id, spec):
    plain, perturbed = make(env_id), make(env_id, f"{spec}@{T}")
    actions = actions_for(plain, T + 3)
    a, b = trajectory(plain, actions), trajectory(perturbed, actions)
    physics = not spec.startswith("sensor")
    for step in range(min(len(a), len(b))):
        # with sensors the observation of step T already changes; with physics step T + 1
        if step < T or (step == T and physics):
            np.testing.assert_array_equal(a[step], b[step], err_msg=f"step {step}")
    last = T + 1 if physics else T
    assert not np.array_equal(a[last], b[last]), f"no change at step {last}"


@pytest.mark.parametrize(("env_id", "spec"), CASES, ids=[f"{e}-{s}" for e, s in CASES])
def test_reset_restores_the_unperturbed_world(env_id, spec):
    env = make(env_id, f"{spec}@{T}")
    base = env.unwrapped
    before = model_arrays(base.model) if hasattr(base, "model") else dict(vars(base))
    env.reset(seed=0)
    for action in actions_for(env, T):
        env.step(action)
    assert find(env).active
    env.reset(seed=0)
    assert not find(env).active
    after = model_arrays(base.model) if hasattr(base, "model") else dict(vars(base))
    for name, value in before.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(after[name], value, err_msg=name)
        elif isinstance(value, float):
            assert after[name] == value, name


def test_at_zero_perturbs_from_reset():
    env = make(CARTPOLE, "pole_length:scale=3@0")
    _, info = env.reset(seed=0)
    assert info["perturbed"] and env.unwrapped.length == 1.5


def find(env):
    return next(w for w in _stack(env) if isinstance(w, ApplyPerturbation))


def test_each_lifetime_starts_unperturbed():
    env = make(CARTPOLE, f"pole_length:scale=2@{T}")
    env.reset(seed=0)
    for _ in range(T):
        env.step(0)
    assert env.unwrapped.length == 1.0
    env.reset(seed=1)
    assert env.unwrapped.length == 0.5 and env.unwrapped.polemass_length == 0.05


def test_perturbed_info_flag_on_step_t_only():
    env = make(CARTPOLE, "force_mag:scale=0.5@3")
    env.reset(seed=0)
    flags = [("perturbed" in env.step(i % 2)[4]) for i in range(6)]
    assert flags == [False, False, True, False, False, False]


# ------------------------------------------------------------------- CartPole by hand


def cartpole_step(state, action, *, masspole=0.1, length=0.5, force_mag=10.0):
    """Gymnasium's CartPole Euler step, written out with the given constants."""
    gravity, masscart, tau = 9.8, 1.0, 0.02
    total_mass = masspole + masscart
    polemass_length = masspole * length
    x, x_dot, theta, theta_dot = state
    force = force_mag if action == 1 else -force_mag
    costheta, sintheta = math.cos(theta), math.sin(theta)
    temp = (force + polemass_length * theta_dot**2 * sintheta) / total_mass
    thetaacc = (gravity * sintheta - costheta * temp) / (
        length * (4.0 / 3.0 - masspole * costheta**2 / total_mass)
    )
    xacc = temp - polemass_length * thetaacc * costheta / total_mass
    return np.array(
        [x + tau * x_dot, x_dot + tau * xacc, theta + tau * theta_dot, theta_dot + tau * thetaacc]
    )


@pytest.mark.parametrize(
    ("spec", "constants", "fields"),
    [
        (
            "pole_length:scale=2",
            {"length": 1.0},
            {"length": 1.0, "polemass_length": 0.1, "masspole": 0.1, "total_mass": 1.1},
        ),
        (
            "pole_mass:scale=5",
            {"masspole": 0.5},
            {"masspole": 0.5, "total_mass": 1.5, "polemass_length": 0.25, "length": 0.5},
        ),
        ("force_mag:scale=0.5", {"force_mag": 5.0}, {"force_mag": 5.0, "length": 0.5}),
    ],
)
def test_cartpole_physics_change_by_hand(spec, constants, fields):
    env = make(CARTPOLE, f"{spec}@{T}")
    env.reset(seed=2)
    base = env.unwrapped
    untouched = {k: getattr(base, k) for k in ("gravity", "masscart", "tau", "force_mag")}
    for step in range(T):
        env.step(step % 2)
        if step < T - 1:
            assert (base.length, base.masspole, base.force_mag) == (0.5, 0.1, 10.0)
    for name, value in fields.items():
        assert getattr(base, name) == pytest.approx(value, rel=1e-15), name
    for name, value in untouched.items():
        if name not in constants:
            assert getattr(base, name) == value
    state = np.array(base.state, dtype=np.float64)
    obs, *_ = env.step(1)
    expected = cartpole_step(state, 1, **constants)
    np.testing.assert_allclose(np.array(base.state, dtype=np.float64), expected, rtol=1e-12)
    np.testing.assert_array_equal(obs, expected.astype(np.float32))
    unperturbed = cartpole_step(state, 1)
    assert np.abs(expected - unperturbed).max() > 1e-4


def test_sensor_noise_is_seeded_gaussian_on_top_of_the_true_state():
    env = make(CARTPOLE, f"sensor_noise:seed=7,sigma=0.1@{T}")
    plain = make(CARTPOLE)
    for run in range(2):  # the same seed gives the same noise again
        env.reset(seed=11)
        plain.reset(seed=11)
        rng = np.random.default_rng([7, 11])
        for step in range(1, T + 4):
            obs, *_ = env.step(step % 2)
            true, *_ = plain.step(step % 2)
            np.testing.assert_array_equal(np.asarray(env.unwrapped.state), plain.unwrapped.state)
            if step < T:
                np.testing.assert_array_equal(obs, true)
            else:
                noise = 0.1 * rng.standard_normal(4)
                np.testing.assert_array_equal(obs, (true + noise).astype(np.float32), str(run))


def test_sensor_bias_shifts_one_component():
    env = make(CARTPOLE, f"sensor_bias:index=2,value=0.05@{T}")
    plain = make(CARTPOLE)
    env.reset(seed=4)
    plain.reset(seed=4)
    for step in range(1, T + 3):
        obs, *_ = env.step(step % 2)
        true, *_ = plain.step(step % 2)
        shift = np.array([0, 0, 0.05 if step >= T else 0, 0])
        np.testing.assert_array_equal(obs, (true + shift).astype(np.float32))


# ---------------------------------------------------------------------- MuJoCo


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
    from gymnasium.envs.mujoco.ant_v5 import AntEnv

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


# --------------------------------------------------------------- lifetime records


def test_record_names_the_perturbation_and_samples_densely_around_it():
    horizon, at = 50, 100
    env = make(CARTPOLE, "pole_mass:scale=2@2H", training_horizon=horizon, max_lifetime=400)
    obs, _ = env.reset(seed=0)
    while True:
        obs, _, terminated, truncated, info = env.step(linear_policy(BALANCING_GAINS, obs))
        if terminated or truncated:
            break
    record = info["timegen"]
    assert record["perturbation"] == "pole_mass:scale=2@2H"
    assert record["perturbed_at"] == at
    steps = set(record["checkpoints"]["step"].tolist())
    assert {at - horizon, at + horizon} | {at + 5 * j for j in range(-10, 60)} <= steps
    plain = checkpoint_steps(10**6, horizon)
    assert set(plain.tolist()) < set(checkpoint_steps(10**6, horizon, perturbed_at=at).tolist())


def test_perturbation_columns_in_the_table_and_back_compatible_csv(tmp_path):
    class Balancer:
        def reset(self, seed=None):
            pass

        def act(self, obs):
            return linear_policy(BALANCING_GAINS, obs)

    table = evaluate(Balancer(), CARTPOLE, 100, episodes=2, max_lifetime=1000,
                     perturbation="pole_length:scale=2@2H")  # fmt: skip
    assert table["perturbation"].tolist() == ["pole_length:scale=2@2H"] * 2
    assert table["perturbed_at"].tolist() == [200, 200]
    write_table(table, tmp_path / "t.csv")
    pd.testing.assert_frame_equal(read_table(tmp_path / "t.csv"), table)
    old = table.drop(columns=["perturbation", "perturbed_at"])
    old.to_csv(tmp_path / "old.csv", index=False)
    back = read_table(tmp_path / "old.csv")
    assert back["perturbation"].tolist() == ["", ""] and back["perturbed_at"].tolist() == [-1, -1]


def test_fallback_path_matches_the_kernel_when_the_change_is_nil():
    """A reference agent goes through the Gymnasium path when perturbed; force x 1 from
    step 0 changes nothing, so the lifetimes equal the compiled kernel's."""
    from timegen.baselines import make_agent

    agent = make_agent("ann-hebbian", 4, 2, True, hidden=(8, 8))
    agent.set_params(agent.init_params(np.random.default_rng(3))[None])
    kernel = evaluate(agent, CARTPOLE, 100, episodes=4, max_lifetime=2000)
    gym_path = evaluate(agent, CARTPOLE, 100, episodes=4, max_lifetime=2000,
                        perturbation="force_mag:scale=1@0")  # fmt: skip
    for column in ("lifespan", "terminated", "censored", "total_return"):
        assert kernel[column].tolist() == gym_path[column].tolist(), column


# -------------------------------------------------------------------- metrics


def prow(lifespan=1000, horizon=100, at=200, censored=False, steps=None, returns=None):
    return lifetime_row(
        horizon=horizon,
        lifespan=lifespan,
        censored=censored,
        steps=steps,
        returns=returns,
        max_lifetime=10_000,
        perturbation="" if at < 0 else "pole_mass:scale=2@2H",
        perturbed_at=at,
    )


def test_post_perturbation_ratio_by_hand():
    table = make_table([prow(500), prow(150), prow(10_000, censored=True), prow(300, at=-1)])
    ratio = metrics.post_perturbation_ratio(table)
    assert ratio[:3].tolist() == [3.0, 0.0, 98.0] and math.isnan(ratio[3])
    assert metrics.reached_perturbation(table).tolist() == [True, False, True, False]
    summary = metrics.post_perturbation_by_horizon(table).iloc[0]
    assert summary["n"] == 3 and summary["perturbed_at"] == 200
    assert summary["reached_fraction"] == pytest.approx(2 / 3)
    # KM of (3, failed), (0, failed), (98, censored): S(0) = 2/3, S(3) = 1/3 -> median 3
    assert summary["km_median_post_ratio"] == 3.0
    assert summary["indefinite_fraction"] == pytest.approx(1 / 3)


def test_recovery_and_time_to_recover_by_hand():
    # rate 1 until T = 200, 0.5 on [200, 400], then 1 again
    steps, returns = [100, 200, 400, 1000], [100.0, 200.0, 300.0, 900.0]
    row = prow(1000, steps=steps, returns=returns)
    assert metrics.pre_perturbation_rate(row) == pytest.approx(1.0)
    assert metrics.recovery(row) == pytest.approx(0.5)  # (C(300) - C(200)) / 100
    assert metrics.recovery_time(row) == 200.0  # first 10-step block at rate >= 0.8
    never = prow(1000, steps=[200, 1000], returns=[200.0, 600.0])
    assert metrics.recovery(never) == pytest.approx(0.5)
    assert metrics.recovery_time(never) == math.inf
    unharmed = prow(1000, steps=[1000], returns=[1000.0])
    assert metrics.recovery(unharmed) == pytest.approx(1.0)
    assert metrics.recovery_time(unharmed) == 0.0
    died = prow(150, steps=[150], returns=[150.0])
    assert math.isnan(metrics.recovery(died)) and math.isnan(metrics.recovery_time(died))
    dies_after = prow(250, steps=[200, 250], returns=[200.0, 250.0])
    assert metrics.recovery(dies_after) == pytest.approx(0.5)  # nothing earned after death
    summary = metrics.recovery_by_horizon(make_table([row, never, unharmed, died])).iloc[0]
    assert summary["recovery"] == pytest.approx((0.5 + 0.5 + 1.0) / 3)
    assert summary["recovery_time"] == 200.0  # median of (200, inf, 0)
    assert summary["recovery_time_ratio"] == 2.0
    assert summary["recovered_fraction"] == pytest.approx(2 / 3)
    assert summary["reached_fraction"] == pytest.approx(3 / 4)


# ---------------------------------------------------------------------- the suite


def test_every_suite_task_is_registered_with_its_own_protocol():
    assert SUITE and all(task.id in TASKS for task in SUITE.values())
    for task in SUITE.values():
        spec = gym.spec(task.id)
        assert spec.kwargs["perturbation"] == task.perturbation
        assert Perturbation.parse(task.perturbation).at_horizon == 2
        assert TASKS[task.id].base_id == task.base_id
        assert TASKS[task.id].kind == TASKS[task.base_id].kind
        protocol = PROTOCOL[task.id]
        assert protocol.version == PERTURBATION_VERSION
        assert protocol.horizons == PROTOCOL[task.base_id].horizons
    kinds = {Perturbation.parse(t.perturbation).kind for t in SUITE.values()}
    assert kinds == set(KINDS)


@pytest.mark.parametrize("env_id", list(SUITE))
def test_suite_ids_perturb_at_twice_the_training_horizon(env_id):
    env = gym.make(env_id, horizon=None, training_horizon=2, max_lifetime=50)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape) if env.action_space.shape else 0
    for step in range(1, 5):
        *_, info = env.step(zero)
        assert ("perturbed" in info) == (step == 4)
    assert find(env).active


def test_score_a_suite_submission_trained_on_the_base_task(tmp_path):
    from tests.test_leaderboard import balancer, save_reference, write_submission
    from timegen.scoring import score_submission
    from timegen.submission import load_submission

    suite_id = "timegen/CartPole-HeavyPole-v1"
    tiny = TaskProtocol(suite_id, (100,), 2, 600, seed=5, version=PERTURBATION_VERSION)
    subs = tmp_path / "submissions"
    subs.mkdir()
    (subs / "ckpt").mkdir()
    save_reference(subs / "ckpt", "ann-oja", 100, seed=1)  # saved as trained on CartPole-v1
    write_submission(subs, "ref", 'kind = "ann-oja"', '"100" = ["ckpt/ann-oja-h100.npz"]',
                     env_id=suite_id)  # fmt: skip
    result = score_submission(load_submission(subs / "ref.toml"), protocol=tiny)
    assert result.error is None
    assert result.summary["protocol"] == PERTURBATION_VERSION
    assert result.summary["perturbation"]["spec"] == ["pole_mass:scale=5@2H"]
    assert set(result.summary["headline"]) == {"indefinite_fraction", "km_median_post_ratio"}
    assert result.table["perturbed_at"].tolist() == [200, 200]
    import shutil

    from tests.test_leaderboard import EXAMPLE_AGENTS

    shutil.copytree(EXAMPLE_AGENTS, tmp_path / "agents")
    balancer(subs, "balancer", env_id=suite_id)
    plain = TaskProtocol(CARTPOLE, (100,), 2, 600, seed=5)
    write_submission(subs, "plain", 'kind = "ann-oja"', '"100" = ["ckpt/ann-oja-h100.npz"]')
    from timegen.leaderboard import build, read_results

    report = build(tmp_path, protocols={suite_id: tiny, CARTPOLE: plain}, figures=False)
    assert report.ok, report.problems
    readme = (tmp_path / "README.md").read_text()
    suite_at = readme.index(f"Perturbation suite (protocol {PERTURBATION_VERSION})")
    assert readme.index(f"## {CARTPOLE} (lifespan task)") < suite_at
    assert readme.index(f"### {suite_id} (lifespan task)") > suite_at
    assert "KM median (L−T)/H" in readme
    results = read_results(tmp_path / "results.csv")
    suite_rows = results[results["task"] == suite_id]
    assert suite_rows["submission"].tolist() == ["balancer", "ref"]  # balancer survives all
    assert suite_rows["protocol"].tolist() == [PERTURBATION_VERSION] * 2
    assert suite_rows["indefinite_fraction"].tolist()[0] == 1.0
    summary = json.loads((tmp_path / "results" / "balancer" / "summary.json").read_text())
    assert summary["headline"]["km_median_post_ratio"]["value"] == "inf"  # written as such
    html = (tmp_path / "index.html").read_text()
    assert 'id="perturbation-suite"' in html
    assert timegen.__version__
