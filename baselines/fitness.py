"""Fitness of ES candidates: lifetimes of plastic agents on a registered env at horizon H.

The ES is OpenAI-ES (Salimans et al. 2017, "Evolution Strategies as a Scalable Alternative
to Reinforcement Learning"); this module is what it maximises. A fitness function is a
picklable callable ``fitness(params (n, M) float64, seed) -> (n,) float64`` with a
``num_params`` attribute, or one returning ``(n, 2)`` rows ``[fitness, number of the
candidate's episodes that ended by divergence]`` (what the trainer logs as ``diverged``);
executors ship it to their workers once.

:class:`AgentFitness` evaluates agents from :data:`timegen.baselines.AGENTS` on a
``timegen/`` id with training horizon ``H``:

- lifespan tasks: the number of steps survived (at most ``H``);
- reward tasks: the sum over the lifetime of ``info[task.fitness_key]`` (for Ant the
  forward-progress reward, not the survival bonus), or of the reward when it is None.

An agent whose network diverges (a non-finite plastic state) has failed on that step: its
lifetime ends there, and it is counted. With several episodes per candidate the fitness is
their mean. :class:`AgentFitness` returns ``(n, 2)``: the fitness and the count of diverged
episodes. Every candidate of a call sees the same episodes: episode ``e`` starts from
``env.reset(seed=s_e)`` with ``s_e`` derived from ``seed`` and ``e`` only (common random
numbers), so a candidate's fitness does not depend on which other candidates share its
batch.

Two paths, equal in their results: the CartPole kernel of ``timegen.baselines`` (compiled,
whole population at once) when the agent and env support it, and the generic Gymnasium path
(scalar envs stepped in lockstep with the batched agent) for every other env.

:class:`Sphere` is a documented test problem for the ES machinery.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from timegen.baselines.agents import CARTPOLE_ID, is_spiking, make_agent
from timegen.baselines.kernels import FasterKernel
from timegen.horizon import check_horizon
from timegen.rollout import run_batched
from timegen.tasks import get_task


def episode_seeds(seed: int, episodes: int) -> list[int]:
    """``s_e`` for episodes ``0 .. episodes-1`` of an evaluation with ``seed``."""
    ss = np.random.SeedSequence(int(seed))
    return [int(s) for s in ss.generate_state(episodes, np.uint32)]


def observation_scale(task: Any, space: Any) -> tuple[float, ...]:
    """Per-component observation scale for spiking inputs (``SNNSettings.obs_scale``).

    The task's ``observation_scale`` where the task table gives one (CartPole); else
    ``max(|low|, |high|)`` of each component whose bounds are finite, and 1 where they are not
    (MuJoCo observations are unbounded).
    """
    if task.observation_scale is not None:
        return tuple(float(x) for x in task.observation_scale)
    low = np.asarray(space.low, np.float64).ravel()
    high = np.asarray(space.high, np.float64).ravel()
    bound = np.maximum(np.abs(low), np.abs(high))
    return tuple(float(b) if np.isfinite(b) and b > 0 else 1.0 for b in bound)


@dataclass(frozen=True)
class Sphere:
    """Test problem: ``f(x) = -Σ_j (x_j - target)²``, maximal (0) at ``x = target · 1``.

    ``delay`` seconds are slept per candidate, to emulate an expensive evaluation when
    testing executors; the seed is ignored (the problem is deterministic).
    """

    num_params: int
    target: float = 1.0
    delay: float = 0.0

    def __call__(self, params: np.ndarray, seed: int) -> np.ndarray:
        """``(n,)`` fitnesses of ``params (n, M)``."""
        if self.delay:
            time.sleep(self.delay * params.shape[0])
        return -np.sum((np.asarray(params, np.float64) - self.target) ** 2, axis=1)


@dataclass
class AgentFitness:
    """Fitness of agents of one architecture on ``env_id`` at training horizon ``horizon``."""

    kind: str
    """Agent kind, a key of :data:`timegen.baselines.AGENTS`."""
    env_id: str
    """A registered ``timegen/`` id."""
    horizon: int
    """Training horizon H: every lifetime is truncated at step H."""
    topology: str = "ff"
    """``ff`` or ``rnn``."""
    neuron: str | None = "lif"
    """``lif`` or ``if`` (SNN agents only)."""
    episodes: int = 1
    """Episodes per candidate; the fitness is their mean."""
    agent_options: dict[str, Any] = field(default_factory=dict)
    """More keyword arguments of :func:`timegen.baselines.make_agent` (``hidden``, settings)."""
    use_kernel: bool = True
    """Use the compiled CartPole kernel when it applies (False forces the generic path)."""

    def __post_init__(self) -> None:
        self.task = get_task(self.env_id)
        self.horizon = check_horizon(self.horizon)
        if self.horizon is None:
            raise ValueError("training needs a finite horizon")
        if int(self.episodes) != self.episodes or self.episodes < 1:
            raise ValueError(f"episodes must be a positive int, got {self.episodes!r}")
        self._cache: dict[str, Any] = {}

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_cache"] = {}
        return state

    # -- construction -------------------------------------------------------------------

    def _make_env(self) -> Any:
        return gym.make(self.env_id, horizon=self.horizon)

    def _envs(self, n: int) -> list[Any]:
        envs = self._cache.setdefault("envs", [])
        while len(envs) < n:
            envs.append(self._make_env())
        return envs[:n]

    @property
    def agent(self) -> Any:
        """The batched agent this fitness runs (built on first use)."""
        if "agent" not in self._cache:
            env = self._envs(1)[0]
            obs_space, act_space = env.observation_space, env.action_space
            discrete = isinstance(act_space, spaces.Discrete)
            action_dim = int(act_space.n) if discrete else int(np.prod(act_space.shape))
            options = dict(self.agent_options)
            if is_spiking(self.kind) and options.get("obs_scale") is None:
                options["obs_scale"] = observation_scale(self.task, obs_space)
            self._cache["agent"] = make_agent(
                self.kind,
                obs_dim=int(np.prod(obs_space.shape)),
                action_dim=action_dim,
                discrete=discrete,
                topology=self.topology,
                neuron=self.neuron,
                **options,
            )
        return self._cache["agent"]

    @property
    def max_fitness(self) -> float | None:
        """The best fitness possible: H on a lifespan task (every lifetime reached the
        horizon), None on a reward task."""
        return float(self.horizon) if self.task.kind == "lifespan" else None

    @property
    def num_params(self) -> int:
        """M, evolved parameters per candidate."""
        return int(self.agent.num_params)

    def init_params(self, rng: np.random.Generator) -> np.ndarray:
        """θ₀: the agent's random initial individual ``(M,)``."""
        return np.asarray(self.agent.init_params(rng), dtype=np.float64)

    def warm_up(self) -> None:
        """Build the agent and envs and run the compiled code once (before timing starts)."""
        self(np.zeros((1, self.num_params)), 0)
        self._cache.pop("kernel", None)  # its first measurement timed the compilation

    # -- evaluation ---------------------------------------------------------------------

    def __call__(self, params: np.ndarray, seed: int) -> np.ndarray:
        """``(n, 2)`` of ``params (n, M)``: column 0 the fitness (mean over episodes of steps
        or reward), column 1 how many of the candidate's episodes ended by divergence."""
        params = np.asarray(params, dtype=np.float64)
        if params.ndim != 2 or params.shape[1] != self.num_params:
            raise ValueError(f"params must be shaped (n, {self.num_params}), got {params.shape}")
        total = np.zeros(params.shape[0])
        diverged = np.zeros(params.shape[0])
        for s in episode_seeds(seed, self.episodes):
            fitness, ended = self.episode(params, s)
            total += fitness
            diverged += ended
        return np.stack([total / self.episodes, diverged], axis=1)

    @property
    def uses_kernel(self) -> bool:
        """Whether lifetimes run in the compiled CartPole kernel (else the generic path)."""
        return self.use_kernel and self.env_id == CARTPOLE_ID and self.agent.fits_cartpole_kernel

    def episode(self, params: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """One lifetime per candidate, all started from ``reset(seed=seed)``: fitnesses
        ``(n,)`` and whether each lifetime ended by divergence ``(n,)`` bool."""
        if self.uses_kernel:
            return self.kernel_episode(params, seed)
        return self.gym_episode(params, seed)

    def kernel_episode(self, params: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """CartPole lifetimes of the whole batch in compiled code: steps survived ``(n,)`` and
        diverged ``(n,)`` bool.

        The kernel family is the one measured faster on this run's recent lifetimes
        (:class:`~timegen.baselines.kernels.choice.FasterKernel`; same numbers either way).
        """
        kernel = self._cache.setdefault("kernel", FasterKernel())
        result = kernel(self.agent, params, self.horizon, seeds=seed)
        return result.lifespan.astype(np.float64), np.asarray(result.diverged, bool)

    def gym_episode(self, params: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """The generic path: ``n`` scalar envs stepped in lockstep with the batched agent by
        the rollout scoring uses too (:func:`timegen.rollout.run_batched`); fitnesses ``(n,)``
        and diverged ``(n,)`` bool (the agent's state became non-finite while its lifetime
        ran; a simulation that blows up ends the lifetime, not counted as divergence)."""
        key = self.task.fitness_key
        lifespan = self.task.kind == "lifespan"

        def gain(reward: float, info: dict[str, Any]) -> float:
            return 1.0 if lifespan else float(reward if key is None else info[key])

        n = params.shape[0]
        self.agent.set_params(params)
        outcomes = run_batched(self.agent, self._envs(n), [seed] * n, gain)
        fitness = np.array([o.total for o in outcomes])
        return fitness, np.array([o.ending == "diverged" for o in outcomes])


__all__ = ["CARTPOLE_ID", "AgentFitness", "Sphere", "episode_seeds", "observation_scale"]
