"""Najarro & Risi's (2020) Ant setup as a named option: ``timegen reproduce ant --setup
najarro-risi``.

Schmidgall & Hays train the Ant "with the same parameters and algorithm as" Najarro & Risi,
"Meta-Learning through Hebbian Plasticity in Random Networks" (NeurIPS 2020), whose code is
github.com/enajx/HebbianMetaLearning (commit ec65143; files cited below). What it does, and
what this setup takes from it:

- network (``policies.py:5-21``): obs -> 128 -> 64 -> actions, no biases, tanh on the hidden
  layers; for Bullet envs also on the output (``fitness_functions.py:160-162``), as
  timegen's ANN does on every layer. :data:`HIDDEN`.
- rule ``ABCD_lr`` (default, ``train_hebb.py:19``; ``hebbian_weights_update.py:191-220``):
  per synapse ``Δw = η (A·pre·post + B·pre + C·post + D)``, five coefficients, applied after
  every step with that step's activities, no weight normalisation for Bullet envs
  (``fitness_functions.py:138``). That is timegen's ABCD rule with ``α = η``; but timegen
  maps α to ``10⁻³·max(θ, 0)``, here η is θ itself (signed, unit scale): :class:`RandomInitAbcd`.
- initial weights: not evolved, drawn afresh every lifetime from ``U(-0.1, 0.1)``
  (``--init_weights uni``, ``train_hebb.py:24``; ``fitness_functions.py:29-30,106``):
  :func:`random_initial_weights`.
- coefficients θ₀ ~ N(0, 1) (``--distribution normal``, ``evolution_strategy_hebb.py:163``).
- ES (``evolution_strategy_hebb.py``): population 200, mirrored noise (``:197-205``),
  ``θ += lr/(Nσ) Σ ε_i r_i`` (``:289-293``) with ``r`` the centred ranks divided by their
  std (``:281-287``); lr 0.2 × 0.995 per generation while lr > 0.001, σ 0.1 × 0.999 while
  σ > 0.01 (``:295-300``): :data:`ES`, :func:`lr_schedule`. The "L2 0.01" is a fitness
  penalty, ``f_i − 0.01·mean_j(θ_ij²)``, added before ranking (``:33-40``):
  :class:`PenalisedFitness`.
- fitness: ``AntBulletEnv-v0``'s progress term ``rewards[1]`` summed over the lifetime
  (``fitness_functions.py:174``), the speed towards a far target, i.e. the distance walked
  divided by dt. Ant-v5's ``info["reward_forward"]`` = Δx/dt is the same quantity for the
  +x direction, and is already the Ant's fitness in timegen (:func:`distance_walked` is the
  distance itself, for checking that).
- 300 generations: ``train_hebb.py``'s default (``:26``) and the README's example; the
  paper's Ant training length is not in the code.

Where their code and this setup differ (decided before any result of this setup):

- **Ant-v5 (MuJoCo), not AntBulletEnv-v0** (the paper's footnote says the same). Its
  observation has 105 entries (27 + 78 contact forces) where Bullet's has 28, so layer 1
  has 105·128 synapses; the 40-step zero-action "burn-in" of the Bullet Ant is not done.
- **No early stop**: theirs ends a lifetime after 30 consecutive steps of negative progress
  (once t > 200, ``fitness_functions.py:186-190``); here a lifetime ends at H or when the
  Ant falls, the paper's horizon semantics (the stop only saves compute).
- **Common random numbers**: all candidates of a generation share the episode's seed and
  hence its initial weights (:func:`weight_seed`); theirs draws them per candidate from
  torch's unseeded RNG. Shared draws give the ranking less noise and make runs repeatable.
- **Ties** share their average rank (timegen's :func:`~timegen.baselines.es.centered_ranks`);
  lr stops at exactly 0.001 (theirs at the first value below it, after 1,058 generations).
- **The SNN** (rate-ABCD, ``snn-abcd``) keeps timegen's front end and evolved initial
  weights (its code belongs to the SNN screen); it gets this setup's hidden sizes, ES and
  fitness. Najarro & Risi have no SNN.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from timegen.baselines.agents import VARIANTS, PlasticAgent
from timegen.baselines.es import ESHyperParams
from timegen.baselines.fitness import AgentFitness
from timegen.baselines.parameters import RATE_SCALE, group_name

SETUP = "najarro-risi"
"""The setup's name (``timegen reproduce ant --setup najarro-risi``)."""
KIND = "ann-abcd-nr"
"""The agent kind: ABCD ANN with random initial weights each lifetime and a unit-scale η."""
HIDDEN = (128, 64)
"""Hidden layer sizes (``policies.py:10-12``)."""
INIT_WEIGHT_BOUND = 0.1
"""Initial weights are ``U(-INIT_WEIGHT_BOUND, INIT_WEIGHT_BOUND)`` (``--init_weights uni``)."""
FITNESS_L2 = 0.01
"""Fitness penalty λ: candidate i is ranked by ``f_i − λ·mean_j(θ_ij²)``."""
GENERATIONS = 300
"""Their ``train_hebb.py`` default number of generations."""
ES = ESHyperParams(
    population=200,
    sigma=0.1,
    lr=0.2,
    antithetic=True,
    shaping="standardized_rank",
    optimizer="sgd",
    lr_decay=0.995,
    lr_min=0.001,
    sigma_decay=0.999,
    sigma_min=0.01,
)
"""Their ES: ``θ_{g+1} = θ_g + α_g/(Nσ_g) Σ_i s_i ε_i r_i`` with ``r`` standardised ranks."""
_WEIGHT_STREAM = 7
HORIZONS = (250, 500, 1000)
"""The paper's Ant horizons."""
CPU_PER_AGENT_STEP = {KIND: 0.78e-3, "snn-abcd": 1.64e-3}
"""CPU seconds per agent-step of a population of 200 on Ant-v5 (agent + env, 128-64), the
mean of two runs of ``reproduction/ant/najarro-risi/measure.py`` (``measured*.json``: ANN
0.88 and 0.69 ms, SNN 1.73 and 1.56 ms) on this project's 2-core machine under load
average 6-8 (see the README there)."""


def lr_schedule(generation: int, hyper: ESHyperParams = ES) -> float:
    """α of ``generation`` (0-based): ``max(α₀·decay^g, α_min)``, e.g. 0.2, 0.199, 0.198005."""
    if generation < 0:
        raise ValueError(f"generation must be >= 0, got {generation}")
    lr = hyper.lr
    for _ in range(generation):
        lr = max(lr * hyper.lr_decay, hyper.lr_min)
    return lr


def fitness_penalty(params: np.ndarray, l2: float = FITNESS_L2) -> np.ndarray:
    """``λ·mean_j(θ_ij²)`` of each candidate row of ``params (n, M)``: ``(n,)``."""
    params = np.atleast_2d(np.asarray(params, dtype=np.float64))
    return l2 * np.mean(params * params, axis=1)


def distance_walked(x_positions: Sequence[float]) -> float:
    """Distance walked in +x over a lifetime: ``x_T − x_0`` of the torso positions
    ``x_0 .. x_T``; equals ``dt·Σ_t info["reward_forward"]`` (each term is ``Δx/dt``)."""
    x = np.asarray(x_positions, dtype=np.float64)
    if x.ndim != 1 or x.size < 1:
        raise ValueError(f"x_positions must be a non-empty sequence, got shape {x.shape}")
    return float(x[-1] - x[0])


def weight_seed(seed: int | None) -> np.random.SeedSequence:
    """The seed sequence of a lifetime's initial weights (its env seed; None counts as 0)."""
    return np.random.SeedSequence(int(seed or 0), spawn_key=(_WEIGHT_STREAM,))


def random_initial_weights(
    shapes: Sequence[tuple[int, int]], seed: int | None, bound: float = INIT_WEIGHT_BOUND
) -> list[np.ndarray]:
    """One lifetime's initial weights: a ``U(-bound, bound)`` matrix per shape, drawn from
    :func:`weight_seed` (same seed, same weights; another seed, other weights)."""
    rng = np.random.default_rng(weight_seed(seed))
    return [rng.uniform(-bound, bound, shape) for shape in shapes]


def _per_row(seed: int | Sequence[int] | None, rows: int) -> list[int | None]:
    """The seed of each of ``rows`` lifetimes (one seed for all, or one each)."""
    if seed is None or isinstance(seed, int | np.integer):
        return [seed] * rows
    seeds = list(seed)
    if len(seeds) != rows:
        raise ValueError(f"reset got {len(seeds)} seeds for {rows} lifetimes; give one or {rows}")
    return seeds


class RandomInitAbcd(PlasticAgent):
    """``ann-abcd-nr``: Najarro & Risi's Hebbian network, on timegen's ABCD ANN.

    θ holds the rule coefficients only, per weight group ``A, B, C, D, η`` in timegen's
    layout order, all at unit scale (η signed: ``α = θ_η``, not ``10⁻³·max(θ, 0)``):
    ``W(t+1) = W(t) + η ⊙ (A ⊙ post preᵀ + B ⊙ post + C ⊙ pre + D)``. Every lifetime starts
    from fresh weights ``U(-0.1, 0.1)`` drawn from its env seed (:func:`random_initial_weights`).
    θ₀ ~ N(0, 1). The frozen twin sets η = 0: the random network, static. numpy backend only.
    """

    kind = KIND
    family = "ann"
    rule = "abcd"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.backend != "numpy":
            raise ValueError(f"{KIND} runs on the numpy backend only, got {self.backend!r}")
        if self.rate_scale != RATE_SCALE:
            raise ValueError(f"{KIND}'s η is θ itself (unit scale); it takes no rate_scale, "
                             f"got {self.rate_scale!r}")  # fmt: skip
        self._slots: list[tuple[str, slice]] = []
        start = 0
        for key, (r, c) in self.layout.entries:
            if group_name(key) != "W":
                self._slots.append((key, slice(start, start + r * c)))
            start += r * c

    @property
    def num_params(self) -> int:
        """M: the rule coefficients (5 per synapse), no weights."""
        return sum(s.stop - s.start for _, s in self._slots)

    @property
    def rate_mask(self) -> np.ndarray:
        """Which entries of θ are η (the plasticity rates)."""
        return np.concatenate(
            [np.full(s.stop - s.start, key.endswith(".alpha")) for key, s in self._slots]
        )

    def init_params(self, rng: np.random.Generator) -> np.ndarray:
        """θ₀ ~ N(0, 1) ``(M,)`` (``--distribution normal``)."""
        return rng.standard_normal(self.num_params)

    def reset(self, seed: int | Sequence[int] | None = None) -> None:
        """Start lifetimes: coefficients from θ, weights drawn afresh from each seed."""
        if self.params is None:
            raise RuntimeError(f"{self.kind}: call set_params(params) before reset()")
        self.seed = seed
        full = np.zeros((self.population, self.layout.size))
        offset = 0
        for _, s in self._slots:
            width = s.stop - s.start
            full[:, s] = self.params[:, offset : offset + width]
            offset += width
        self.net.reset(full)
        self._load_unit_rates()
        self._load_weights(_per_row(seed, self.population))
        self.steps = 0
        self.diverged_at = np.full(self.population, -1, dtype=np.int64)

    def _load_unit_rates(self) -> None:
        """η at unit scale and signed (the layout's map would give ``10⁻³·max(θ, 0)``)."""
        offset = 0
        for key, s in self._slots:
            width = s.stop - s.start
            if key.endswith(".alpha"):
                mat = self.net.mats[key]
                mat[...] = self.params[:, offset : offset + width].reshape(mat.shape)
            offset += width

    def _load_weights(self, seeds: list[int | None]) -> None:
        """Each row's initial weights from its seed (rows with one seed share one draw)."""
        groups = self.layout.groups
        drawn: dict[int | None, list[np.ndarray]] = {}
        for row, seed in enumerate(seeds):
            if seed not in drawn:
                drawn[seed] = random_initial_weights([g.shape for g in groups], seed)
            for g, w in zip(groups, drawn[seed], strict=True):
                self.net.mats[g.name][row] = w


VARIANTS[KIND] = RandomInitAbcd


def cell_core_hours(kind: str, horizon: int, generations: int = GENERATIONS,
                    population: int = ES.population) -> float:  # fmt: skip
    """CPU hours of training one cell when every lifetime lives to H: ``G·N·H·c_kind``
    (an upper bound: early candidates fall sooner; evaluation is a small extra)."""
    return generations * population * horizon * CPU_PER_AGENT_STEP[kind] / 3600


def budget_core_hours(generations: int = GENERATIONS) -> float:
    """CPU hours of the whole setup: both agents at the paper's three horizons."""
    return sum(cell_core_hours(k, h, generations) for k in CPU_PER_AGENT_STEP for h in HORIZONS)


def budget_note(generations: int = GENERATIONS) -> str:
    """Claim 3's budget estimate, said beside an *inconclusive (under-trained)* verdict."""
    total = budget_core_hours(generations)
    longest = max(cell_core_hours(k, max(HORIZONS), generations) for k in CPU_PER_AGENT_STEP)
    ms = {k: 1000 * c for k, c in CPU_PER_AGENT_STEP.items()}
    return (
        f"not trained at Najarro & Risi's budget ({generations} generations of "
        f"{ES.population} at H = {', '.join(map(str, HORIZONS))}, "
        f"`timegen reproduce ant --setup {SETUP}`): about {total:,.0f} core-hours with "
        f"lifetimes to H at the measured {ms[KIND]:.2f} ms (ANN) and {ms['snn-abcd']:.2f} ms "
        f"(SNN) of CPU per agent-step, {total / 2:,.0f} h of both cores here, which does not "
        f"fit; on a Ray cluster with a core per cell (`--executor ray --address`), about "
        f"{longest:,.0f} h for the longest cell"
    )


@dataclass
class PenalisedFitness(AgentFitness):
    """:class:`~timegen.baselines.fitness.AgentFitness` less Najarro & Risi's penalty:
    ``f_i − l2·mean_j(θ_ij²)`` (:func:`fitness_penalty`), what ES ranks."""

    l2: float = FITNESS_L2
    """The penalty λ."""

    def __call__(self, params: np.ndarray, seed: int) -> np.ndarray:
        """``(n, 2)``: the penalised fitness and the count of diverged episodes."""
        out = super().__call__(params, seed)
        out[:, 0] -= fitness_penalty(params, self.l2)
        return out


def penalised_fitness(config, l2: float) -> PenalisedFitness | None:
    """The fitness of a :class:`~timegen.baselines.agent_training.TrainConfig` with the
    penalty ``l2``; None when ``l2`` is 0 (the run's own fitness applies)."""
    if not l2:
        return None
    base = config.fitness()
    return PenalisedFitness(
        kind=base.kind,
        env_id=base.env_id,
        horizon=base.horizon,
        topology=base.topology,
        neuron=base.neuron,
        episodes=base.episodes,
        agent_options=base.agent_options,
        l2=l2,
    )


__all__ = [
    "CPU_PER_AGENT_STEP",
    "ES",
    "FITNESS_L2",
    "GENERATIONS",
    "HIDDEN",
    "HORIZONS",
    "INIT_WEIGHT_BOUND",
    "KIND",
    "SETUP",
    "PenalisedFitness",
    "RandomInitAbcd",
    "budget_core_hours",
    "budget_note",
    "cell_core_hours",
    "distance_walked",
    "fitness_penalty",
    "lr_schedule",
    "penalised_fitness",
    "random_initial_weights",
    "weight_seed",
]
