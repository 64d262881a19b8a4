"""Run agents for whole uncapped lifetimes and return the lifetimes table.

:func:`evaluate` takes the fastest path an agent offers (its capabilities,
:mod:`timegen.agents`); all paths give the same rows:

- an agent that runs whole lifetimes itself (:class:`~timegen.agents.RunsLifetimes`, e.g.
  a reference agent's compiled CartPole kernel, or an isolated agent whose streamed actions
  timegen replays, :mod:`timegen.replay`), when it can run the env unperturbed; its
  records may end with an error record (an isolated agent that failed), then
  :class:`AgentError` is raised;
- a :class:`~timegen.agents.Batchable` agent: one scalar env per episode, the agent batched
  over the episodes and stepped by the rollout training uses (:mod:`timegen.rollout`); a
  lifetime its batch reports as failed (:class:`~timegen.agents.ReportsFailures`, e.g. an
  isolated third-party agent) is an error row, and :class:`AgentError` is raised at the end;
- any other object with ``reset(seed)`` and ``act(obs)`` (a *Gymnasium-style agent*): a
  plain loop, one episode after another, every action validated.

With a ``perturbation`` (or on a perturbation-suite id) only the env-stepping paths run: the
perturbation lives in the Gymnasium wrapper stack.

Episode ``e`` of an evaluation with seed ``s`` resets its environment with seed ``s + e``.
Every row says why its lifetime ended (``end``, :mod:`timegen.ends`): the recorder's end
(a termination cause of the task, or ``max_lifetime``), ``diverged`` or ``error``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from timegen import ends
from timegen.agents import Agent, Batchable, ReportsFailures, RunsLifetimes
from timegen.horizon import DEFAULT_MAX_LIFETIME, check_horizon, check_max_lifetime
from timegen.lifetimes import make_table, row_from_record
from timegen.perturbations import Perturbation, as_perturbation
from timegen.rollout import Outcome, run_batched
from timegen.tasks import get_task
from timegen.text import clean_text


class AgentError(RuntimeError):
    """An agent misbehaved (raised, hung, or returned an invalid action).

    ``table`` holds the lifetimes measured before it, and the failing one up to the step.
    """

    def __init__(self, message: str, table: pd.DataFrame):
        super().__init__(message)
        self.table = table


def check_action(action: Any, space: gym.Space) -> str | None:
    """Why ``action`` is not a valid action of ``space`` (None if it is)."""
    if isinstance(space, gym.spaces.Discrete):
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action.item()
        if isinstance(action, bool) or not isinstance(action, int | np.integer):
            return f"expected an int in [0, {space.n}), got {action!r}"
        if not space.contains(int(action)):
            return f"expected an int in [0, {space.n}), got {action!r}"
        return None
    array = np.asarray(action)
    if array.shape != space.shape:
        return f"expected shape {space.shape}, got shape {array.shape}"
    if not np.issubdtype(array.dtype, np.number):
        return f"expected numbers, got dtype {array.dtype}"
    if not np.all(np.isfinite(array)):
        return f"action is not finite: {array!r}"
    if isinstance(space, gym.spaces.Box) and not space.contains(array.astype(space.dtype)):
        return f"action outside the action space [{space.low.min()}, {space.high.max()}]"
    return None


def _identity(name: str, env_id: str, horizon: int, run: int, seed: int, episode: int,
              max_lifetime: int) -> dict[str, Any]:  # fmt: skip
    return {
        "agent": name,
        "env_id": env_id,
        "horizon": horizon,
        "run": run,
        "seed": seed + episode,
        "episode": episode,
        "max_lifetime": max_lifetime,
    }


def _make_env(
    env_id: str, horizon: int, max_lifetime: int, perturbation: Perturbation | None = None
) -> gym.Env:
    extra = {} if perturbation is None else {"perturbation": str(perturbation)}
    return gym.make(
        get_task(env_id).id,
        horizon=None,
        max_lifetime=max_lifetime,
        training_horizon=horizon,
        **extra,
    )


def evaluate(
    agent: Any,
    env_id: str,
    horizon: int,
    episodes: int = 10,
    seed: int = 0,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    *,
    name: str | None = None,
    run: int = 0,
    progress: bool = False,
    perturbation: str | Perturbation | None = None,
) -> pd.DataFrame:
    """Evaluate ``agent``, trained at ``horizon``, for ``episodes`` uncapped lifetimes.

    Returns the lifetimes table (:mod:`timegen.lifetimes`). Raises :class:`AgentError` when
    a Gymnasium-style agent raises or returns an invalid action, or a batched one reports a
    failed lifetime; its ``table`` keeps what was measured. ``perturbation`` (a spec
    string, :mod:`timegen.perturbations`) changes the world mid-life, a step given as a
    multiple of H resolving against ``horizon``; it replaces the perturbation a suite id
    fixes.
    """
    horizon = check_horizon(horizon)
    if horizon is None:
        raise ValueError("evaluate needs the training horizon the agent was trained at (an int)")
    max_lifetime = check_max_lifetime(max_lifetime)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive int, got {episodes!r}")
    task = get_task(env_id)
    checked = as_perturbation(perturbation)
    perturbed = checked is not None or task.perturbation is not None
    name = name or getattr(agent, "kind", type(agent).__name__)
    ids = [_identity(name, env_id, horizon, run, seed, e, max_lifetime) for e in range(episodes)]
    if isinstance(agent, RunsLifetimes) and not perturbed:
        records = agent.run_lifetimes(env_id, horizon, [i["seed"] for i in ids], max_lifetime)
        if records is not None:
            return _recorded(records, ids)
    if isinstance(agent, Batchable):
        return _batched(agent, env_id, ids, horizon, max_lifetime, progress, checked)
    return _sequential(agent, env_id, ids, horizon, max_lifetime, progress, checked)


def _recorded(records: list[dict[str, Any]], ids: list[dict[str, Any]]) -> pd.DataFrame:
    """The table of the records ``run_lifetimes`` gave: one per lifetime, or fewer ending
    with an error record (:class:`AgentError` then, with the table)."""
    table = make_table(row_from_record(r, **i) for r, i in zip(records, ids, strict=False))
    errors = [e for e in table["error"] if e] if len(table) else []
    if len(records) > len(ids) or (len(records) < len(ids) and not errors):
        raise ValueError(f"run_lifetimes gave {len(records)} records for {len(ids)} lifetimes")
    if errors:
        raise AgentError(errors[0], table)
    return table


def _diverged_row(env: gym.Env, step: int, identity: dict[str, Any]) -> dict[str, Any]:
    record = env.get_wrapper_attr("current_record")()
    row = row_from_record(record, **identity)
    row.update(terminated=False, censored=False, diverged=True, diverged_at=step,
               end=ends.DIVERGED)  # fmt: skip
    return row


def _batched(agent: Batchable, env_id: str, ids: list[dict[str, Any]], horizon: int,
             max_lifetime: int, progress: bool,
             perturbation: Perturbation | None = None) -> pd.DataFrame:  # fmt: skip
    """Scalar envs, one per episode, stepped by the rollout training uses too
    (:func:`timegen.rollout.run_batched`: the same action mapping); the agent acts for all."""
    batch = agent.batched(len(ids))
    envs = [_make_env(env_id, horizon, max_lifetime, perturbation) for _ in ids]
    bar = _progress_bar(progress, max_lifetime, env_id)
    try:
        outcomes = run_batched(batch, envs, [i["seed"] for i in ids],
                               on_step=None if bar is None else lambda: bar.update(1))  # fmt: skip
        failures = batch.failures if isinstance(batch, ReportsFailures) else [None] * len(ids)
        rows = [
            _batched_row(o, env, identity, failure)
            for o, env, identity, failure in zip(outcomes, envs, ids, failures, strict=True)
        ]
    finally:
        for env in envs:
            env.close()
        if bar is not None:
            bar.close()
    table = make_table(rows)
    errors = [row["error"] for row in rows if row.get("error")]
    if errors:
        raise AgentError(errors[0], table)
    return table


def _batched_row(outcome: Outcome, env: gym.Env, identity: dict[str, Any],
                 failure: str | None) -> dict[str, Any]:  # fmt: skip
    if outcome.ending == "diverged" and failure is not None:
        where = f"agent {identity['agent']!r}, episode {identity['episode']}, step {outcome.steps}"
        return _error_row(env, identity, f"{where}: {failure}")
    if outcome.ending in ("terminated", "truncated"):
        return row_from_record(outcome.info["timegen"], **identity)
    return _diverged_row(env, outcome.steps, identity)


def _progress_bar(progress: bool, total: int, label: str) -> Any:
    if not progress:
        return None
    return tqdm(total=total, desc=label, unit="step", leave=False)


def _sequential(agent: Agent, env_id: str, ids: list[dict[str, Any]], horizon: int,
                max_lifetime: int, progress: bool,
                perturbation: Perturbation | None = None) -> pd.DataFrame:  # fmt: skip
    """One lifetime after another for a Gymnasium-style agent, validating every action."""
    rows: list[dict[str, Any]] = []
    env = _make_env(env_id, horizon, max_lifetime, perturbation)
    name = ids[0]["agent"]
    try:
        for identity in ids:
            rows.append(run_lifetime(agent, env, identity, name, progress))
            if rows[-1]["error"]:
                raise AgentError(rows[-1]["error"], make_table(rows))
    finally:
        env.close()
    return make_table(rows)


def run_lifetime(agent: Agent, env: gym.Env, identity: dict[str, Any], name: str,
                 progress: bool = False, act: Callable[[Any], Any] | None = None,
                 ) -> dict[str, Any]:  # fmt: skip
    """One lifetime of ``agent`` on ``env`` (a ``timegen/`` env); a row of the table.

    A failure of the agent (an exception, or an invalid action) ends the lifetime: the row
    is kept with what was measured and ``error`` says what happened, naming the agent, the
    episode and the step.
    """
    act = act or agent.act
    episode = identity["episode"]
    obs, _ = env.reset(seed=identity["seed"])
    bar = _progress_bar(progress, identity["max_lifetime"], f"{name} episode {episode}")
    step = 0
    try:
        agent.reset(identity["seed"])
        while True:
            action = act(obs)
            problem = check_action(action, env.action_space)
            if problem is not None:
                return _error_row(
                    env,
                    identity,
                    f"agent {name!r}, episode {episode}, step {step}: invalid action: {problem}",
                )
            obs, _, terminated, truncated, info = env.step(action)
            step += 1
            if bar is not None and step % 1000 == 0:
                bar.update(1000)
            if terminated or truncated:
                return row_from_record(info["timegen"], **identity)
    except Exception as exc:  # the agent's failure is recorded in the row, not raised here
        return _error_row(
            env,
            identity,
            f"agent {name!r}, episode {episode}, step {step}: raised {type(exc).__name__}: {exc}",
        )
    finally:
        if bar is not None:
            bar.close()


def _error_row(env: gym.Env, identity: dict[str, Any], message: str) -> dict[str, Any]:
    record = env.get_wrapper_attr("current_record")()
    row = row_from_record(record, **identity)
    row.update(terminated=False, censored=False, error=clean_text(message), end=ends.ERROR)
    return row
