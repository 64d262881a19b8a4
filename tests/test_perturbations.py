"""The spec grammar, the registry of kinds, the wrapper's schedule and the sensor kinds.

Physics kinds are tested next to the envs they edit (tests/envs/test_cartpole_effects.py,
tests/envs/test_mujoco_effects.py) with the same checks (tests/perturbation_checks.py): an
unperturbed copy run with the same seed and actions agrees bit for bit up to step T, and
the world differs afterwards by exactly the documented change.
"""

import json
import math
import re
import shutil
from typing import ClassVar

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

import timegen
from tests.test_leaderboard import EXAMPLE_AGENTS, balancer, save_reference, write_submission
from timegen import metrics
from timegen.baselines import make_agent
from timegen.envs import SUITE
from timegen.evaluate import evaluate
from timegen.leaderboard import build, read_results
from timegen.lifetimes import make_table, read_table, write_table
from timegen.perturbations import KINDS, Effect, Perturbation, register_effect
from timegen.protocol import PERTURBATION_VERSION, TaskProtocol
from timegen.scoring import score_submission
from timegen.submission import load_submission
from timegen.tasks import TASKS, get_task
from timegen.wrappers import ApplyPerturbation, LifetimeRecorder, checkpoint_steps

from .controllers import BALANCING_GAINS, linear_policy
from .perturbation_checks import (
    CARTPOLE,
    PerturbationChecks,
    T,
    actions_for,
    find,
    make,
    stack,
    trajectory,
)
from .tables import lifetime_row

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


def test_an_unknown_kind_names_the_closest_and_every_registered_kind():
    with pytest.raises(ValueError) as error:
        Perturbation.parse("pole_lenght:scale=2@2H")
    message = str(error.value)
    assert "did you mean 'pole_length'?" in message
    assert "registered kinds: " + ", ".join(sorted(KINDS)) in message
    assert "register_effect" in message


# ---------------------------------------------------------------- the registry

EVERY_KIND = {
    "sensor_noise": "timegen.perturbations",
    "sensor_bias": "timegen.perturbations",
    "pole_length": "timegen.envs.cartpole_effects",
    "pole_mass": "timegen.envs.cartpole_effects",
    "force_mag": "timegen.envs.cartpole_effects",
    "body_mass": "timegen.envs.mujoco_effects",
    "actuator_gain": "timegen.envs.mujoco_effects",
    "leg_disabled": "timegen.envs.mujoco_effects",
    "leg_shortened": "timegen.envs.mujoco_effects",
}


def test_import_timegen_registers_every_kind_where_it_is_defined():
    assert {kind: cls.__module__ for kind, cls in KINDS.items()} == EVERY_KIND
    assert all(cls.kind == kind and issubclass(cls, Effect) for kind, cls in KINDS.items())


@pytest.fixture
def kinds():
    """:data:`KINDS`, restored after the test (so toy kinds do not leak)."""
    saved = dict(KINDS)
    yield KINDS
    KINDS.clear()
    KINDS.update(saved)


class Gravity(Effect):
    """A toy physics kind defined outside timegen: CartPole's gravity times ``scale``."""

    kind = "toy_gravity"

    def __init__(self, env, scale: float, tilt: float = 0.0):
        self.env = env.unwrapped
        self.scale = scale
        self.saved = self.env.gravity

    def apply(self):
        self.env.gravity = self.saved * self.scale

    def restore(self):
        self.env.gravity = self.saved


def test_a_registered_kind_parses_checks_its_parameters_and_applies(kinds):
    assert register_effect(Gravity) is Gravity
    assert kinds["toy_gravity"] is Gravity
    assert str(Perturbation.parse("toy_gravity:scale=2@3")) == "toy_gravity:scale=2@3"
    with pytest.raises(
        ValueError, match=r"missing parameter\(s\) \['scale'\] \(parameters: scale, tilt\)"
    ):
        Perturbation.parse("toy_gravity@3")
    env = make(CARTPOLE, "toy_gravity:scale=2@3")
    env.reset(seed=0)
    gravity = []
    for _ in range(4):
        env.step(0)
        gravity.append(env.unwrapped.gravity)
    assert gravity == [9.8, 9.8, 19.6, 19.6]
    env.reset(seed=0)
    assert env.unwrapped.gravity == 9.8


def test_register_effect_refuses_bad_and_taken_names(kinds):
    before = dict(kinds)

    class Taken(Gravity):
        kind = "pole_length"

    class Shouty(Gravity):
        kind = "Toy-Gravity"

    class Nameless(Effect):
        pass

    owner = "'pole_length' is already registered by timegen.envs.cartpole_effects.PoleLength"
    with pytest.raises(ValueError, match=re.escape(owner)):
        register_effect(Taken)
    with pytest.raises(ValueError, match="lowercase letters and underscores"):
        register_effect(Shouty)
    with pytest.raises(ValueError, match="got None"):
        register_effect(Nameless)
    with pytest.raises(TypeError, match="Effect subclass"):
        register_effect(dict)
    register_effect(KINDS["pole_length"])  # the same class again (a reloaded module): fine
    assert kinds == before


# ------------------------------------------------------------- bit-identity before T


BASES = [
    "timegen/CartPole-v1",
    "timegen/InvertedPendulum-v5",
    "timegen/Hopper-v5",
    "timegen/Ant-v5",
]


@pytest.mark.parametrize("env_id", BASES)
def test_no_perturbation_is_bit_identical_to_the_plain_id(env_id):
    plain, none = make(env_id), make(env_id, perturbation=None)
    actions = actions_for(plain, 40)
    for a, b in zip(trajectory(plain, actions), trajectory(none, actions), strict=True):
        np.testing.assert_array_equal(a, b)
    assert "perturbation" not in plain.spec.kwargs
    assert LifetimeRecorder in {type(w) for w in stack(none)}
    assert ApplyPerturbation not in {type(w) for w in stack(none)}


class TestSensorKinds(PerturbationChecks):
    """Bit-identical up to T, different after, restored by reset."""

    SPECS: ClassVar = {"timegen/CartPole-v1": ["sensor_noise:sigma=0.05", "sensor_bias:value=0.1"]}


# ------------------------------------------------------------------- the schedule


def test_at_zero_perturbs_from_reset():
    env = make(CARTPOLE, "pole_length:scale=3@0")
    _, info = env.reset(seed=0)
    assert info["perturbed"] and env.unwrapped.length == 1.5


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


# ---------------------------------------------------------------------- sensors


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
    steps = set(record["checkpoint_steps"].tolist())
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
    assert SUITE and all(task.id in TASKS for task in SUITE)
    for task in SUITE:
        spec = gym.spec(task.id)
        assert spec.kwargs["perturbation"] == task.perturbation
        assert Perturbation.parse(task.perturbation).at_horizon == 2
        assert TASKS[task.id].base_id == task.base_id
        assert TASKS[task.id].kind == TASKS[task.base_id].kind
        protocol = get_task(task.id).protocol
        assert protocol.version == PERTURBATION_VERSION
        assert protocol.horizons == get_task(task.base_id).protocol.horizons
    kinds = {Perturbation.parse(t.perturbation).kind for t in SUITE}
    assert kinds == set(KINDS)


@pytest.mark.parametrize("env_id", [task.id for task in SUITE])
def test_suite_ids_perturb_at_twice_the_training_horizon(env_id):
    env = gym.make(env_id, horizon=None, training_horizon=2, max_lifetime=50)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape) if env.action_space.shape else 0
    for step in range(1, 5):
        *_, info = env.step(zero)
        assert ("perturbed" in info) == (step == 4)
    assert find(env).active


def test_score_a_suite_submission_trained_on_the_base_task(tmp_path):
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
    shutil.copytree(EXAMPLE_AGENTS, tmp_path / "agents")
    balancer(subs, "balancer", env_id=suite_id)
    plain = TaskProtocol(CARTPOLE, (100,), 2, 600, seed=5)
    write_submission(subs, "plain", 'kind = "ann-oja"', '"100" = ["ckpt/ann-oja-h100.npz"]')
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
