"""timegen's MuJoCo tasks: Gymnasium's envs under timegen horizons, and the batched Ant."""

import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.mujoco.ant_v5 import AntEnv
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import TimeLimit

import timegen  # noqa: F401 (registers the ids)
from timegen.envs.mujoco import AntVectorEnv
from timegen.lifetimes import row_from_record
from timegen.tasks import get_task

MUJOCO_IDS = [
    "timegen/Ant-v5",
    "timegen/InvertedPendulum-v5",
    "timegen/InvertedDoublePendulum-v5",
    "timegen/Hopper-v5",
]
ANT_STEP_KEYS = {
    "x_position",
    "y_position",
    "distance_from_origin",
    "x_velocity",
    "y_velocity",
    "reward_forward",
    "reward_ctrl",
    "reward_contact",
    "reward_survive",
}


def rollout(env: gym.Env, seed: int, steps: int = 40) -> np.ndarray:
    """Observations and rewards of a seeded random-action rollout."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        trace.append(np.append(obs, [reward, terminated, truncated]))
        if terminated or truncated:
            obs, _ = env.reset()
    return np.concatenate(trace)


@pytest.mark.parametrize("env_id", MUJOCO_IDS)
def test_check_env_and_same_seed_determinism(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
    np.testing.assert_array_equal(rollout(env, seed=3), rollout(gym.make(env_id), seed=3))


@pytest.mark.parametrize("env_id", MUJOCO_IDS)
def test_is_gymnasiums_own_class_without_time_limit(env_id):
    env = gym.make(env_id, horizon=None)
    assert env.unwrapped.__module__.startswith("gymnasium.envs.mujoco.")
    layer = env
    while isinstance(layer, gym.Wrapper):
        assert not isinstance(layer, TimeLimit)
        layer = layer.env


def test_ant_reports_forward_progress_apart_from_the_survival_bonus():
    assert get_task("timegen/Ant-v5").fitness_key == "reward_forward"
    env = gym.make("timegen/Ant-v5", horizon=20)
    env.action_space.seed(0)
    env.reset(seed=0)
    for _ in range(20):
        _, reward, terminated, _, info = env.step(env.action_space.sample())
        assert set(info) >= ANT_STEP_KEYS
        assert info["reward_forward"] == pytest.approx(info["x_velocity"])
        assert info["reward_survive"] == (0.0 if terminated else 1.0)
        parts = ("reward_forward", "reward_survive", "reward_ctrl", "reward_contact")
        assert reward == pytest.approx(sum(info[key] for key in parts))


def test_inverted_pendulum_fails_on_its_own_under_a_bad_controller_when_uncapped():
    env = gym.make("timegen/InvertedPendulum-v5", horizon=None)
    env.reset(seed=0)
    for step in range(1, 1000):  # noqa: B007 (read after the loop)
        _, _, terminated, truncated, info = env.step(np.array([3.0], dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert step < 100
    assert info["timegen"] == info["timegen"] | {
        "lifespan": step,
        "terminated": True,
        "censored": False,
    }


def test_hopper_falls_without_control():
    env = gym.make("timegen/Hopper-v5", horizon=None)
    env.reset(seed=0)
    zero = np.zeros(3, dtype=np.float32)
    for step in range(1, 1000):  # noqa: B007 (read after the loop)
        _, _, terminated, truncated, info = env.step(zero)
        if terminated or truncated:
            break
    assert terminated and not truncated and step < 1000
    assert info["timegen"]["lifespan"] == step and not info["timegen"]["censored"]


# ------------------------------------------------------------------ AntVectorEnv


def gymnasium_ants(horizons, **kwargs) -> SyncVectorEnv:
    """Gymnasium's own Ant-v5, one per horizon (None: no limit), autoreset NEXT_STEP."""

    def make(horizon):
        env = AntEnv(**kwargs)
        return (lambda: env) if horizon is None else (lambda: TimeLimit(env, horizon))

    return SyncVectorEnv([make(h) for h in horizons], autoreset_mode=AutoresetMode.NEXT_STEP)


def assert_same_arrays(ours, theirs, t):
    """Equal values and dtypes: a tuple of arrays, then an info dict (its extra keys are
    timegen's)."""
    *arrays, info = ours
    *ref_arrays, ref_info = theirs
    for k, (mine, ref) in enumerate(zip(arrays, ref_arrays, strict=True)):
        assert mine.dtype == ref.dtype, (t, k)
        np.testing.assert_array_equal(mine, ref, err_msg=f"element {k} at step {t}")
    assert set(ref_info) <= set(info)
    for key, ref in ref_info.items():
        assert info[key].dtype == ref.dtype, (t, key)
        np.testing.assert_array_equal(info[key], ref, err_msg=f"info[{key!r}] at step {t}")


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_vector_ant_is_bit_identical_to_gymnasium_ant_including_autoresets(dtype):
    horizons = [60, None, 45, 80]
    kwargs = {"healthy_z_range": (0.3, 1.0)}  # a stricter health check, so some Ants fall
    ours = gym.make_vec("timegen/Ant-v5", num_envs=4, horizon=horizons, **kwargs)
    theirs = gymnasium_ants(horizons, **kwargs)
    assert_same_arrays(ours.reset(seed=11), theirs.reset(seed=11), "reset")
    rng = np.random.default_rng(0)
    seen = {"terminated": 0, "truncated": 0, "contact": 0}
    for t in range(200):
        actions = rng.uniform(-1, 1, (4, 8)).astype(dtype)
        step = ours.step(actions)
        assert_same_arrays(step, theirs.step(actions), t)
        seen["terminated"] += step[2].sum()
        seen["truncated"] += step[3].sum()
        seen["contact"] += (step[0][:, 27:] != 0).any(axis=1).sum()  # cfrc_ext part
    assert min(seen.values()) > 0  # both kinds of autoreset ran, and contact forces


def test_vector_env_i_is_a_scalar_gymnasium_ant_seeded_seed_plus_i():
    seed, n = 40, 3
    vec = AntVectorEnv(num_envs=n, horizon=None)
    obs, _ = vec.reset(seed=seed)
    scalars = [AntEnv() for _ in range(n)]
    for i, env in enumerate(scalars):
        np.testing.assert_array_equal(env.reset(seed=seed + i)[0], obs[i])
    rng = np.random.default_rng(1)
    for _ in range(25):
        actions = rng.uniform(-1, 1, (n, 8))
        obs, reward, *_ = vec.step(actions)
        for i, env in enumerate(scalars):
            ref_obs, ref_reward, *_ = env.step(actions[i])
            np.testing.assert_array_equal(obs[i], ref_obs)
            assert reward[i] == ref_reward


def test_vector_ant_declares_autoreset_and_records_its_spec():
    vec = gym.make_vec("timegen/Ant-v5", num_envs=2, horizon=None, max_lifetime=99)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert isinstance(vec, AntVectorEnv)
    assert vec.spec.kwargs["horizon"] is None and vec.spec.kwargs["max_lifetime"] == 99
    assert vec.observation_space.shape == (2, 105) and vec.action_space.shape == (2, 8)


def test_vector_ant_uncapped_is_censored_at_max_lifetime_and_horizons_are_per_env():
    vec = AntVectorEnv(num_envs=2, horizon=[None, 4], max_lifetime=10)
    vec.reset(seed=0)
    zero = np.zeros((2, 8))
    ended = {}
    for step in range(1, 12):
        _, _, terminated, truncated, info = vec.step(zero)
        assert not terminated.any()  # a motionless Ant stays healthy
        for i in np.flatnonzero(info.get("_timegen", [])):
            ended.setdefault(i, (step, info["timegen"][i]["lifespan"], truncated[i]))
            assert info["timegen"][i]["censored"]
    assert ended == {1: (4, 4, True), 0: (10, 10, True)}


def test_vector_ant_records_what_the_scalar_id_records():
    """Env i of the vector Ant, seeded s + i, gives the scalar id's lifetimes-table row."""
    kwargs = {"horizon": None, "max_lifetime": 20, "training_horizon": 8}
    vec = AntVectorEnv(num_envs=2, **kwargs)
    vec.reset(seed=5)
    scalar = gym.make("timegen/Ant-v5", **kwargs)
    scalar.reset(seed=6)
    actions = np.random.default_rng(2).uniform(-1, 1, (20, 2, 8))
    for action in actions:
        _, _, _, vec_truncated, info = vec.step(action)
        _, _, _, truncated, record = scalar.step(action[1])
    assert truncated and vec_truncated.all() and record["timegen"]["lifespan"] == 20
    identity = {"agent": "random", "env_id": "timegen/Ant-v5", "horizon": 8, "run": 0,
                "seed": 6, "episode": 0, "max_lifetime": 20}  # fmt: skip
    ours = row_from_record(info["timegen"][1], **identity)
    assert ours == row_from_record(record["timegen"], **identity)
    assert ours["censored"] and ours["return_within_h"] != ours["total_return"]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2, "horizon": [5]}, "horizon"),
        ({"num_envs": 2, "horizon": 0}, "horizon"),
        ({"num_envs": 1, "max_lifetime": -1}, "max_lifetime"),
        ({"num_envs": 1, "render_mode": "rgb_array"}, "render"),
    ],
)
def test_vector_ant_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AntVectorEnv(**kwargs)


def test_vector_ant_rejects_actions_of_the_wrong_shape():
    vec = AntVectorEnv(num_envs=2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 8)))


def test_vector_ant_without_mujoco_batch_names_the_version_needed(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco.batch", None)  # as on mujoco < 4
    with pytest.raises(ImportError, match="mujoco >= 4"):
        AntVectorEnv(num_envs=1)


# ---------------------------------------------------------------- why a lifetime ended

UNHEALTHY_QPOS = {
    "timegen/InvertedPendulum-v5": {1: 0.5},  # pole at 0.5 rad, beyond 0.2
    "timegen/InvertedDoublePendulum-v5": {1: 1.5},  # first pole nearly flat: tip below 1 m
    "timegen/Hopper-v5": {2: 1.0},  # torso angle 1 rad, beyond 0.2
    "timegen/Ant-v5": {2: 1.5},  # torso 1.5 m high, above 1.0
}
"""A constructed state per MuJoCo task that Gymnasium v5 calls unhealthy one step later."""


@pytest.mark.parametrize("env_id", MUJOCO_IDS)
def test_a_constructed_unhealthy_state_ends_as_unhealthy(env_id):
    env = gym.make(env_id, horizon=None, max_lifetime=100)
    zero = np.zeros(env.action_space.shape, env.action_space.dtype)
    env.reset(seed=0)
    _, _, terminated, _, _ = env.step(zero)
    assert not terminated  # from its reset state the task is healthy
    env.reset(seed=0)
    base = env.unwrapped
    qpos = base.data.qpos.copy()
    for index, value in UNHEALTHY_QPOS[env_id].items():
        qpos[index] = value
    base.set_state(qpos, base.data.qvel.copy())
    _, _, terminated, _, info = env.step(zero)
    assert terminated and info["timegen"]["end"] == "unhealthy"
    assert get_task(env_id).end_causes == ("unhealthy",)


def test_vector_ant_ends_an_unhealthy_lifetime_as_the_scalar_id_does():
    """A healthy range below the torso's starting height (0.75 m): unhealthy at step 1."""
    kwargs = {"horizon": None, "max_lifetime": 100, "healthy_z_range": (0.2, 0.5)}
    vec = AntVectorEnv(num_envs=2, **kwargs)
    scalar = gym.make("timegen/Ant-v5", **kwargs)
    vec.reset(seed=3)
    scalar.reset(seed=4)
    action = np.zeros((2, 8))
    _, _, vec_terminated, _, info = vec.step(action)
    _, _, terminated, _, record = scalar.step(action[1])
    assert terminated and vec_terminated.all()
    assert info["timegen"][1]["end"] == record["timegen"]["end"] == "unhealthy"
    assert info["timegen"][1]["lifespan"] == record["timegen"]["lifespan"] == 1


def test_vector_ant_truncations_end_at_the_horizon_or_the_cap():
    vec = AntVectorEnv(num_envs=2, horizon=[None, 4], max_lifetime=6)
    vec.reset(seed=0)
    ended = {}
    for _ in range(6):
        _, _, _, truncated, info = vec.step(np.zeros((2, 8)))
        for i in np.flatnonzero(truncated):
            ended.setdefault(int(i), info["timegen"][i]["end"])
    assert ended == {1: "horizon", 0: "max_lifetime"}
