"""The benchmark protocol: each task's scoring numbers, read from the task table."""

import dataclasses

import pytest

import timegen  # noqa: F401  (registers the tasks)
from timegen.protocol import (
    EVAL_SEED,
    MIN_RUNS_PER_HORIZON,
    PERTURBATION_VERSION,
    VERSION,
    TaskProtocol,
)
from timegen.tasks import TASKS, get_task, task_protocol
from timegen.windows import RETENTION_KS

IDS = sorted(TASKS)


def test_protocol_defaults_and_versions():
    protocol = TaskProtocol("x", (1, 2), 3, 40)
    assert (protocol.seed, protocol.version) == (EVAL_SEED, VERSION)
    assert VERSION != PERTURBATION_VERSION and MIN_RUNS_PER_HORIZON >= 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        protocol.episodes = 4


@pytest.mark.parametrize("env_id", IDS)
def test_every_task_has_its_own_protocol(env_id):
    task = get_task(env_id)
    protocol = task_protocol(env_id)
    assert protocol == task.protocol
    assert (protocol.env_id, protocol.horizons, protocol.episodes, protocol.max_lifetime) == (
        task.id,
        task.horizons,
        task.episodes,
        task.max_lifetime,
    )
    assert protocol.version == (PERTURBATION_VERSION if task.is_suite else VERSION)
    assert protocol.seed == EVAL_SEED
    assert list(protocol.horizons) == sorted(set(protocol.horizons)) and protocol.horizons[0] >= 1
    assert protocol.episodes >= 1 and protocol.max_lifetime > max(protocol.horizons)


@pytest.mark.parametrize(
    "env_id", [i for i in IDS if TASKS[i].kind == "reward" and not TASKS[i].is_suite]
)
def test_reward_tasks_run_long_enough_for_every_retention(env_id):
    """Retention R(k) needs C(k·H): every lifetime must be allowed to reach 10·H_max (suite
    tasks are scored by recovery after 2·H instead)."""
    protocol = task_protocol(env_id)
    assert protocol.max_lifetime >= max(RETENTION_KS) * max(protocol.horizons)


def test_task_protocol_of_an_unknown_id_names_the_closest():
    with pytest.raises(ValueError, match="Did you mean timegen/CartPole-v1"):
        task_protocol("timegen/CartPole-v2")
