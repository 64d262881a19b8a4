"""The task table: each id's facts in one place; a new task is one entry plus its module."""

import gymnasium as gym
import pandas as pd
import pytest

import timegen  # noqa: F401  (registers the tasks)
from tests.toy_task import TOY, TWO_CAUSES, LivesKTimesH, ToyEnv
from timegen import metrics
from timegen.evaluate import evaluate
from timegen.tasks import HEADLINE, SUITE_HEADLINE, TASKS, Task, get_task, register

SUITE = [t for t in TASKS.values() if t.is_suite]


def test_the_table_holds_the_papers_tasks_and_the_suite():
    assert {"timegen/CartPole-v1", "timegen/Ant-v5"} <= set(TASKS)
    assert get_task("timegen/CartPole-v1").kind == "lifespan"
    assert get_task("timegen/Ant-v5").fitness_key == "reward_forward"
    assert len(SUITE) >= 1


@pytest.mark.parametrize("task", SUITE, ids=[t.id for t in SUITE])
def test_a_suite_task_inherits_its_base(task):
    base = get_task(task.base_id)
    assert not base.is_suite and task.trained_on == base.id
    assert (task.kind, task.horizons, task.entry_point, task.fitness_key) == (
        base.kind,
        base.horizons,
        base.entry_point,
        base.fitness_key,
    )
    assert task.vector_entry_point is None
    assert task.kwargs["perturbation"] == task.perturbation
    assert task.headline == SUITE_HEADLINE[task.kind] and base.headline == HEADLINE[base.kind]
    assert gym.spec(task.id).kwargs["perturbation"] == task.perturbation


def test_get_task_suggests_the_closest_ids():
    with pytest.raises(ValueError, match=r"unknown timegen env id 'timegen/Cartpole-v1'\. "
                       r"Did you mean timegen/CartPole-v1"):  # fmt: skip
        get_task("timegen/Cartpole-v1")
    with pytest.raises(ValueError, match="Registered ids: timegen/CartPole-v1"):
        get_task("nothing-like-it")


def test_a_suite_task_needs_its_base_registered_first():
    orphan = TOY.perturbed("timegen-test/Toy-Orphan-v0", "sensor_bias:index=0,value=1@2H",
                           "an orphan", 1, 50)  # fmt: skip
    with pytest.raises(ValueError, match="base task 'timegen-test/Toy-v0' is not registered"):
        register(orphan)


@pytest.fixture
def toy_task():
    """:data:`TOY` registered as every task is (removed again afterwards)."""
    register(TOY)
    yield TOY
    TASKS.pop(TOY.id)
    gym.registry.pop(TOY.id)


def test_a_registered_toy_task_is_made_and_scored_end_to_end(toy_task):
    """One table entry plus its module: gym.make builds it with timegen's horizon semantics,
    and an agent living 3·H at every horizon scores L/H = 3, A = 3, B = 0."""
    assert get_task(toy_task.id) is toy_task
    env = gym.make(toy_task.id, horizon=4)
    env.reset(seed=0)
    steps = [env.step(1) for _ in range(4)]
    assert [s[3] for s in steps] == [False, False, False, True]  # truncated at H = 4
    assert steps[-1][4]["timegen"]["lifespan"] == 4

    protocol = toy_task.protocol
    agents = {(name, h): LivesKTimesH(h, k) for h in protocol.horizons
              for name, k in (("three", 3), ("forever", None))}  # fmt: skip
    run = {"episodes": protocol.episodes, "seed": protocol.seed,
           "max_lifetime": protocol.max_lifetime}  # fmt: skip
    tables = [evaluate(a, toy_task.id, h, name=name, **run) for (name, h), a in agents.items()]
    table = pd.concat(tables, ignore_index=True)
    assert len(table) == 2 * len(protocol.horizons) * protocol.episodes
    three = table[table["agent"] == "three"]
    assert (three["lifespan"] == 3 * three["horizon"]).all() and three["terminated"].all()
    assert (three["end"] == "action_0").all()  # the toy's only termination cause
    assert (table[table["agent"] == "forever"]["end"] == "max_lifetime").all()
    assert (three["return_within_h"] == three["horizon"]).all()
    assert (three["return_beyond_h"] == 2 * three["horizon"]).all()

    by_horizon = metrics.lifespan_by_horizon(table).set_index(["agent", "horizon"])
    for h in protocol.horizons:
        assert by_horizon.loc[("three", h), "km_median_lifespan_ratio"] == 3.0
        assert by_horizon.loc[("three", h), "indefinite_fraction"] == 0.0
        assert by_horizon.loc[("forever", h), "indefinite_fraction"] == 1.0
        assert by_horizon.loc[("forever", h), "mean_lifespan"] == protocol.max_lifetime
    line = metrics.horizon_regression(table).set_index("agent").loc["three"]
    assert line["A"] == pytest.approx(3.0) and line["B"] == pytest.approx(0.0, abs=1e-9)
    assert line["r2"] == pytest.approx(1.0)


def test_register_is_idempotent_for_gymnasium(toy_task):
    spec = gym.spec(toy_task.id)
    register(toy_task)
    assert gym.spec(toy_task.id) is spec and isinstance(TASKS[toy_task.id], Task)


@pytest.mark.parametrize("task", list(TASKS.values()), ids=list(TASKS))
def test_every_task_says_why_it_can_terminate(task):
    """Lifespan tasks end by failing, so they name a cause; a suite task has its base's."""
    assert task.end_causes or task.kind == "reward"
    if task.is_suite:
        base = get_task(task.base_id)
        assert (task.end_causes, task.end_cause) == (base.end_causes, base.end_cause)


def test_the_papers_tasks_name_their_causes():
    assert get_task("timegen/CartPole-v1").end_causes == ("pole_angle", "cart_position")
    assert get_task("timegen/Ant-v5").end_causes == ("unhealthy",)
    assert get_task("timegen/PointMaze_UMaze-v3").end_causes == ()  # continuing


def test_terminated_by_asks_the_entry_point_and_checks_its_answer():
    env = ToyEnv()
    env.reset()
    env.step(0)
    assert TWO_CAUSES.terminated_by(env) == "early"
    env._steps = 5
    assert TWO_CAUSES.terminated_by(env) == "late"
    assert TOY.terminated_by(env) == "action_0"  # one cause: no entry point needed
    wrong = Task(**{**vars(TWO_CAUSES), "end_causes": ("early", "never")})
    with pytest.raises(ValueError, match=r"returned 'late', which is not one of the task's"):
        wrong.terminated_by(env)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"end_causes": ("early", "late"), "end_cause": None}, "end_cause must name"),
        ({"end_causes": ("horizon",), "end_cause": None}, r"reuse \['horizon'\]"),
        ({"end_causes": ("", "late")}, r"reuse \[''\]"),
    ],
)
def test_a_task_with_unusable_causes_is_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        Task(**{**vars(TWO_CAUSES), **fields})
