"""The task table: everything timegen knows about each registered id, in one place.

A :class:`Task` holds an id's kind, entry points, fitness key, default horizon, scoring
protocol (horizons, episodes, ``max_lifetime``), headline metrics, termination causes (why
the environment can end a lifetime: the ``end`` column of :mod:`timegen.lifetimes`), and for
a task of the perturbation suite its base task and perturbation. Registration with
Gymnasium, the protocol, the suite, the leaderboard and the ``envs`` command all read it.

The core does not list the tasks itself: packages contribute them through the
``timegen.tasks`` entry-point group (each entry an iterable of :class:`Task`), loaded by
:func:`load_plugins` when ``timegen`` is imported. timegen's own tasks come from
this distribution's ``envs`` package; a third-party package adds its ids the same way::

    [project.entry-points."timegen.tasks"]
    mytasks = "mypackage.tasks:TASKS"
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from functools import cache
from importlib.metadata import entry_points
from typing import Any, Literal

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

from timegen import ends
from timegen.horizon import DEFAULT_MAX_LIFETIME
from timegen.protocol import EVAL_SEED, PERTURBATION_VERSION, VERSION, TaskProtocol

TaskKind = Literal["lifespan", "reward"]
PLUGIN_GROUP = "timegen.tasks"

HEADLINE: dict[str, tuple[str, ...]] = {
    "lifespan": ("indefinite_fraction", "km_median_lifespan_ratio"),
    "reward": ("retention_10",),
}
"""Task kind -> headline metrics (:mod:`timegen.metrics`), in ranking order."""

SUITE_HEADLINE: dict[str, tuple[str, ...]] = {
    "lifespan": ("indefinite_fraction", "km_median_post_ratio"),
    "reward": ("recovery", "recovery_time_ratio"),
}
"""The same for the tasks of the perturbation suite."""


@dataclass(frozen=True)
class Task:
    """What timegen knows about one registered id."""

    id: str
    """The registered id, ``timegen/<Name>-v<N>``."""
    kind: TaskKind
    """``lifespan``: ends by failing, scored by steps survived; ``reward``: scored by reward
    accumulated over time."""
    default_horizon: int
    """The training horizon used when ``horizon`` is not given."""
    entry_point: str
    """``module:callable`` building the scalar environment."""
    horizons: tuple[int, ...]
    """Protocol: the training horizons a submission provides checkpoints for."""
    episodes: int
    """Protocol: uncapped lifetimes scored per trained agent (checkpoint)."""
    max_lifetime: int
    """Protocol: the cap of each scored lifetime (a lifetime reaching it is censored)."""
    vector_entry_point: str | None = None
    """``module:callable`` building the vectorised environment, if there is one."""
    fitness_key: str | None = None
    """For reward tasks, the per-step ``info`` key whose sum is the ES fitness and the
    scored reward (None: the reward itself; lifespan tasks use steps survived)."""
    extra: str | None = None
    """The optional dependency group the id needs (``pip install "timegen[extra]"``)."""
    requires: tuple[str, ...] = ()
    """Modules the id imports beyond the base install's core (shown by the ``envs`` command)."""
    summary: str = ""
    """One line for the ``envs`` command."""
    observation_scale: tuple[float, ...] | None = None
    """Per observation component, the size of its useful range, for agents that encode
    observations (spiking inputs); None: take the observation space's finite bounds."""
    perturbation: str | None = None
    """For a perturbation-suite task: the spec string it fixes (None otherwise)."""
    base_id: str | None = None
    """For a perturbation-suite task: the unperturbed id (agents are trained on it)."""
    kwargs: dict[str, object] = field(default_factory=dict, compare=False)
    """Extra keyword arguments of the entry point."""
    end_causes: tuple[str, ...] = ()
    """Why the environment can terminate a lifetime: the ``end`` of a terminated lifetime is
    one of these (e.g. ``pole_angle``, ``cart_position``, ``unhealthy``); empty for a task
    that never terminates (a continuing task). A suite task has its base task's."""
    end_cause: str | None = None
    """``module:callable`` telling which of :attr:`end_causes` terminated a lifetime, called
    with the unwrapped env after the terminating step; needed (only) with two causes or more."""
    replay_entry_point: str | None = None
    """``module:callable`` building the task's trusted action replay
    (:class:`timegen.replay.ActionReplay`, called with ``horizon`` and ``max_lifetime``): an
    isolated agent then steps its own copy of the env and sends only its actions, which this
    replays (None: the env steps in timegen's process, one round trip per action)."""

    def __post_init__(self) -> None:
        clash = sorted(set(self.end_causes) & {*ends.GENERAL, ends.UNKNOWN})
        if clash:
            raise ValueError(
                f"{self.id}: end_causes {list(self.end_causes)} reuse {clash}, which every "
                f"task's ends already mean ({', '.join(ends.GENERAL)}; '' is unknown)"
            )
        if len(self.end_causes) > 1 and self.end_cause is None:
            raise ValueError(
                f"{self.id}: with end_causes {list(self.end_causes)}, end_cause must name the "
                "'module:callable' that tells them apart"
            )

    def terminated_by(self, env: gym.Env) -> str:
        """Which of :attr:`end_causes` ended the lifetime ``env`` has just terminated: its
        only cause, or :attr:`end_cause`'s answer (``""`` for a task with none)."""
        if self.end_cause is None:
            return self.end_causes[0] if self.end_causes else ends.UNKNOWN
        cause = _load(self.end_cause)(env.unwrapped)
        if cause not in self.end_causes:
            raise ValueError(
                f"{self.id}: {self.end_cause} returned {cause!r}, which is not one of the "
                f"task's end_causes {list(self.end_causes)}"
            )
        return cause

    @property
    def trained_on(self) -> str:
        """The id an agent for this task is trained on: ``base_id``, else the id itself."""
        return self.base_id or self.id

    @property
    def is_suite(self) -> bool:
        """True for a task of the perturbation suite."""
        return self.perturbation is not None

    @property
    def headline(self) -> tuple[str, ...]:
        """The metrics that rank this task, in ranking order."""
        return (SUITE_HEADLINE if self.is_suite else HEADLINE)[self.kind]

    @property
    def protocol(self) -> TaskProtocol:
        """How a submission of this task is scored."""
        version = PERTURBATION_VERSION if self.is_suite else VERSION
        return TaskProtocol(
            self.id, self.horizons, self.episodes, self.max_lifetime, EVAL_SEED, version
        )

    def perturbed(self, id: str, perturbation: str, summary: str, episodes: int,
                  max_lifetime: int) -> Task:  # fmt: skip
        """The suite task that scores this task's agents under ``perturbation``.

        It keeps this task's kind, entry point, fitness key and horizons (so the same
        checkpoints are scored); there is no vector entry point, since ``gym.make_vec``'s
        fallback (one scalar env per copy) applies the perturbation correctly, and no
        replay (the perturbation lives in the wrapper stack).
        """
        return replace(
            self,
            id=id,
            perturbation=perturbation,
            base_id=self.id,
            summary=summary,
            episodes=episodes,
            max_lifetime=max_lifetime,
            vector_entry_point=None,
            replay_entry_point=None,
            kwargs={**self.kwargs, "perturbation": perturbation},
        )


@cache
def _load(entry_point: str) -> Any:
    """The callable named by a ``module:callable`` string (imported once)."""
    return load_env_creator(entry_point)


TASKS: dict[str, Task] = {}
"""Every registered task by id, filled by :func:`register` (from the plugins)."""


def register(task: Task) -> None:
    """Add ``task`` to :data:`TASKS` and register its id with Gymnasium (idempotent)."""
    if task.base_id is not None and task.base_id not in TASKS:
        raise ValueError(f"{task.id}: its base task {task.base_id!r} is not registered yet")
    TASKS[task.id] = task
    if task.id in gym.registry:
        return
    gym.register(
        id=task.id,
        entry_point=task.entry_point,
        vector_entry_point=task.vector_entry_point,
        max_episode_steps=None,  # the horizon is timegen's wrappers' job, not a TimeLimit
        kwargs={
            "horizon": task.default_horizon,
            "max_lifetime": DEFAULT_MAX_LIFETIME,
            **task.kwargs,
        },
    )


def register_all(tasks: Iterable[Task]) -> None:
    """:func:`register` each task, in order (a suite task after its base)."""
    for task in tasks:
        register(task)


def load_plugins() -> None:
    """Register the tasks of every installed ``timegen.tasks`` entry point."""
    for plugin in entry_points(group=PLUGIN_GROUP):
        register_all(plugin.load())


def get_task(env_id: str) -> Task:
    """Return the :class:`Task` of a registered id; the error suggests the closest ids."""
    try:
        return TASKS[env_id]
    except KeyError:
        close = difflib.get_close_matches(env_id, list(TASKS), n=3, cutoff=0.4)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise ValueError(
            f"unknown timegen env id {env_id!r}.{hint} Registered ids: {', '.join(TASKS)}"
        ) from None


def task_protocol(env_id: str) -> TaskProtocol:
    """The protocol of a registered task; a clear error for an unknown id."""
    return get_task(env_id).protocol


__all__ = [
    "HEADLINE",
    "SUITE_HEADLINE",
    "TASKS",
    "Task",
    "TaskKind",
    "get_task",
    "load_plugins",
    "register",
    "register_all",
    "task_protocol",
]
