"""Training one reference agent: what to train (:class:`TrainConfig`, the options of
``timegen train``) and :func:`train_agent`, which runs the ES loop of
:mod:`timegen.baselines.training` on the agent's fitness and keeps its checkpoints.

A run's folder holds the ES files (:mod:`timegen.baselines.run_directory`) and the agent's
two checkpoints, ``agent_mean.npz`` (the ES mean θ) and ``agent_best.npz`` (the best
candidate), each a :func:`timegen.baselines.save_checkpoint` file replaced atomically.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from timegen.baselines.agents import AgentSpec, is_spiking
from timegen.baselines.checkpoint import save_checkpoint
from timegen.baselines.es import ESHyperParams, ESState, EvolvedParams
from timegen.baselines.executors import make_executor
from timegen.baselines.fitness import AgentFitness
from timegen.baselines.networks import TOPOLOGIES
from timegen.baselines.neurons import ENCODINGS, NEURONS, SNNSettings, identity_settings
from timegen.baselines.parameters import PARAMETER_MAP, RATE_SCALE, check_rate_scale
from timegen.baselines.run_directory import check_run_directory
from timegen.baselines.training import RECIPE, StopRule, TrainResult, run_es, run_identity
from timegen.files import atomic_path

AGENT_FILES = {"mean": "agent_mean.npz", "best": "agent_best.npz"}
"""The agent checkpoints of a run folder: the ES mean θ and the best candidate."""

_INIT_STREAM = 2

_SNN = SNNSettings()
"""The reference SNN front end (the SNN screen's choice): the defaults of the front-end
fields of :class:`TrainConfig`."""
SNN_FRONT_END = ("encoding", "substeps", "tau_m", "input_gain")
"""The :class:`TrainConfig` fields that are :class:`~timegen.baselines.neurons.SNNSettings`
of an SNN agent (its front end); an ANN takes none but their defaults."""


def initial_mean(fitness: AgentFitness, seed: int) -> np.ndarray:
    """θ₀ of a run with ``seed``: the agent's initial individual from the run's own stream."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_INIT_STREAM,)))
    return fitness.init_params(rng)


@dataclass(frozen=True)
class TrainConfig:
    """One agent training run; the ES defaults to :data:`RECIPE`.

    ``timegen train``'s options are these fields and ``es``'s: each field's docstring (its
    first sentence) is the option's help.
    """

    agent: str
    """Agent kind, a key of :data:`timegen.baselines.AGENTS` or of its variants, e.g. ann-abcd,
    snn-stdp or snn-stdp-soft."""
    env: str = "timegen/CartPole-v1"
    """The ``timegen/`` id to train on (``timegen envs`` lists them)."""
    horizon: int = 200
    """Training horizon H: every lifetime is truncated at step H."""
    topology: str = field(default="ff", metadata={"choices": TOPOLOGIES})
    """Feedforward (``ff``) or recurrent (``rnn``) network."""
    neuron: str = field(default="lif", metadata={"choices": NEURONS})
    """Spiking neuron of SNN agents (ignored for ANNs)."""
    encoding: str = field(default=_SNN.encoding, metadata={"choices": ENCODINGS})
    """SNN observation front end: direct (the scaled observation as current into the first
    hidden layer), rate (two spiking input neurons per component) or population (tuned
    spiking input neurons); SNN agents only."""
    substeps: int = _SNN.substeps
    """SNN sub-steps per environment step (SNN agents only)."""
    tau_m: float = _SNN.tau_m
    """SNN membrane time constant, in sub-steps (SNN agents only)."""
    input_gain: float = _SNN.input_gain
    """SNN current per unit of scaled observation (SNN agents only)."""
    hidden: tuple[int, ...] = (32, 32)
    """Hidden layer sizes."""
    rate_scale: float = RATE_SCALE
    """Value of a plasticity rate per unit of θ (rate = scale·max(θ, 0); θ₀ of a rate is
    U(0, 0.1) at any scale, so the initial rates scale with it); recorded in the checkpoints."""
    generations: int = 100
    """Number of ES generations in total. Not part of the run's identity: a run can be
    extended."""
    seed: int = 0
    """Integer seed of the run. θ₀, all the ES noise and every episode derive from it."""
    episodes: int = 1
    """Episodes per candidate; its fitness is their mean."""
    stop_at: float = 0.0
    """Stop early once the population's mean fitness reaches this fraction of the best
    possible (H, on a lifespan task) in ``patience`` consecutive generations; 0 never stops
    early. Like ``generations``, not part of the run's identity."""
    patience: int = 3
    """Consecutive generations at ``stop_at`` that end the run."""
    extra_generations: int = 0
    """With ``stop_at``: generations to train on after reaching it (a fixed budget after
    reaching H); a run that never reaches it still ends at ``generations``. Not part of the
    run's identity."""
    es: ESHyperParams = RECIPE
    """The ES hyper-parameters (population, σ, α, sampling, shaping, optimizer, decays)."""

    def snn_settings(self) -> dict[str, Any]:
        """The front-end settings an SNN agent gets (:data:`SNN_FRONT_END`); an error naming
        the option when an ANN is given a front end other than the default, or a value is
        out of range."""
        values = {name: getattr(self, name) for name in SNN_FRONT_END}
        if not is_spiking(self.agent):
            changed = [n for n in SNN_FRONT_END if values[n] != getattr(_SNN, n)]
            if changed:
                names = ", ".join("--" + n.replace("_", "-") for n in changed)
                raise ValueError(f"{names} set the SNN front end; {self.agent} is not an SNN")
            return {}
        if not (np.isfinite(self.input_gain) and self.input_gain > 0):
            raise ValueError(f"input_gain must be a finite number > 0, got {self.input_gain!r}")
        SNNSettings(**values)  # checks encoding, substeps, tau_m
        return values

    def fitness(self) -> AgentFitness:
        """The fitness function of this run (agent on env at horizon H)."""
        return AgentFitness(
            kind=self.agent,
            env_id=self.env,
            horizon=self.horizon,
            topology=self.topology,
            neuron=self.neuron,
            episodes=self.episodes,
            agent_options={
                "hidden": tuple(self.hidden),
                "rate_scale": check_rate_scale(self.rate_scale),
                **self.snn_settings(),
            },
        )

    def stop_rule(self, fitness: AgentFitness) -> StopRule | None:
        """The :class:`StopRule` of ``stop_at`` and ``patience`` (None when ``stop_at`` is 0);
        an error on a task without a best possible fitness (reward tasks)."""
        if not self.stop_at:
            if self.extra_generations:
                raise ValueError(
                    "extra_generations counts from reaching stop_at; set stop_at too (or "
                    f"train {self.extra_generations} more generations with --generations)"
                )
            return None
        if not 0 < self.stop_at <= 1:
            raise ValueError(f"stop_at must be in (0, 1], got {self.stop_at!r}")
        if fitness.max_fitness is None:
            raise ValueError(
                f"stop_at needs a task with a best possible fitness; {self.env} is a reward "
                "task (train it for a fixed number of generations)"
            )
        return StopRule(self.stop_at * fitness.max_fitness, self.patience, self.extra_generations)

    def problem(self, fitness: AgentFitness) -> dict[str, Any]:
        """What the run optimises (part of its identity in ``run.json``)."""
        agent = fitness.agent.spec.to_dict()
        agent["settings"] = identity_settings(agent["settings"])
        return {
            "agent": agent,
            "parameter_map": PARAMETER_MAP,
            "env": self.env,
            "horizon": self.horizon,
            "episodes": self.episodes,
            "fitness": fitness.task.kind
            if fitness.task.kind == "lifespan"
            else f"sum of info[{fitness.task.fitness_key!r}]",
        }


def save_agent_checkpoints(
    out: Path,
    spec: AgentSpec,
    params: EvolvedParams,
    state: ESState,
    env_id: str,
    horizon: int,
    extra: dict[str, Any] | None = None,
) -> None:
    """Write ``agent_mean.npz`` (θ) and ``agent_best.npz`` (best candidate) to ``out``.

    Both are :func:`timegen.baselines.save_checkpoint` files, each replaced atomically; their
    ``extra`` holds the ES generation, which parameters they are and the best fitness.
    """
    best = params.best_fitness if np.isfinite(params.best_fitness) else None
    for which, values in (("mean", params.mean), ("best", params.best)):
        info = {"es_generation": state.generation, "es_params": which, "best_fitness": best}
        with atomic_path(Path(out) / AGENT_FILES[which]) as tmp:
            save_checkpoint(tmp, spec, values, env_id, horizon, extra={**(extra or {}), **info})


def train_agent(
    config: TrainConfig,
    out: Path | str,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    progress: bool = False,
    fitness: AgentFitness | None = None,
    checkpoint_interval: float = 0.0,
) -> TrainResult:
    """Train ``config.agent`` on ``config.env`` at horizon H; files in ``out`` (see module doc)."""
    fitness = fitness or config.fitness()
    hyper = config.es
    problem = config.problem(fitness)
    out = Path(out)
    identity = run_identity(hyper, config.seed, fitness.num_params, problem)
    check_run_directory(out, identity, resume)  # before any worker starts

    def init() -> np.ndarray:
        return initial_mean(fitness, config.seed)

    spec = fitness.agent.spec
    extra = {"es_seed": config.seed, "es_population": config.es.population}

    def on_checkpoint(path: Path, params: EvolvedParams, state: ESState) -> None:
        save_agent_checkpoints(path, spec, params, state, config.env, config.horizon, extra)

    with make_executor(executor, fitness, workers=workers, address=address) as ex:
        return run_es(
            fitness,
            hyper,
            init,
            config.seed,
            config.generations,
            out=out,
            executor=ex,
            resume=resume,
            run=problem,
            on_checkpoint=on_checkpoint,
            progress=progress,
            checkpoint_interval=checkpoint_interval,
            stop=config.stop_rule(fitness),
        )


__all__ = [
    "AGENT_FILES",
    "SNN_FRONT_END",
    "TrainConfig",
    "initial_mean",
    "save_agent_checkpoints",
    "train_agent",
]
