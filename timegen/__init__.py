"""timegen: a Gymnasium benchmark for generalisation to time.

Importing timegen registers the ``timegen/...`` ids with Gymnasium::

    import gymnasium as gym
    import timegen

    train_env = gym.make("timegen/CartPole-v1", horizon=400)   # truncated at step 400
    eval_env = gym.make("timegen/CartPole-v1", horizon=None)   # uncapped, censored at 10M
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from timegen import tasks as _tasks
from timegen.horizon import DEFAULT_MAX_LIFETIME, check_horizon, check_max_lifetime
from timegen.tasks import TASKS, Task, get_task
from timegen.wrappers import LifetimeRecorder, TrainingHorizon, Uncapped, apply_horizon

try:
    __version__ = version("timegen")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

_tasks.load_plugins()  # every installed task table (ours and plugins')

__all__ = [
    "DEFAULT_MAX_LIFETIME",
    "TASKS",
    "LifetimeRecorder",
    "Task",
    "TrainingHorizon",
    "Uncapped",
    "__version__",
    "apply_horizon",
    "check_horizon",
    "check_max_lifetime",
    "get_task",
]
