"""Reference plastic agents: the ``AGENTS`` registry and the agent interface.

An agent is stateful for one lifetime per individual. ``set_params(params)`` loads a
population ``(P, M)`` (or one individual ``(M,)``), ``reset(seed)`` starts new lifetimes
(plastic state re-initialised from the evolved parameters), ``act(obs)`` returns actions and
applies plasticity. A single individual and a row of a population give identical numbers.

Divergence: when an individual's network meets a non-finite value (a plastic weight became
inf/NaN), ``diverged_at[p]`` is set to that env step (0-based ``act`` count) and from then on
the individual returns the default action (0, or zeros); its state is zeroed so nothing
non-finite spreads. Its lifetime should be recorded as a failure of length ``diverged_at``.

``backend="numpy"`` runs the readable reference (``networks.py``), ``backend="numba"`` the
compiled kernels (``kernels/``, two hidden layers only), bound to it by their tolerance
contract.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np

from timegen.baselines.kernels import KernelPopulation, fastest_cartpole_lifetimes
from timegen.baselines.networks import (
    ANN_RULES,
    SNN_RULES,
    TOPOLOGIES,
    AnnPopulation,
    Layout,
    SnnPopulation,
    make_groups,
    snn_coefficients,
)
from timegen.baselines.neurons import SNNSettings, decode_continuous, decode_discrete
from timegen.baselines.parameters import (
    RATE_SCALE,
    RATES,
    check_rate_scale,
    group_name,
    initial_theta,
)
from timegen.lifetimes import unit_reward_record

CARTPOLE_ID = "timegen/CartPole-v1"
"""The id whose physics the compiled kernels run (``timegen.envs.cartpole``)."""

BACKENDS = ("numpy", "numba")
"""``numpy``: the readable reference; ``numba``: the compiled kernels (same numbers)."""


@dataclass(frozen=True)
class AgentSpec:
    """Everything that defines an agent's architecture (not its parameters)."""

    kind: str
    obs_dim: int
    action_dim: int
    discrete: bool
    topology: str = "ff"
    neuron: str | None = None
    hidden: tuple[int, ...] = (32, 32)
    settings: dict[str, Any] = field(default_factory=dict)
    rate_scale: float = RATE_SCALE
    """Value of a rate per unit of θ (:mod:`timegen.baselines.parameters`)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain dict; ``make_agent(**spec.to_dict())`` rebuilds the agent. ``rate_scale`` is
        left out at the default :data:`RATE_SCALE`, so the run identities written before it
        existed stay exactly as they were."""
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        if self.rate_scale == RATE_SCALE:
            del d["rate_scale"]
        return d


class PlasticAgent:
    """Base class of the reference agents; subclasses fix ``family`` and ``rule``."""

    kind: ClassVar[str]
    family: ClassVar[str]
    rule: ClassVar[str]
    action_units: ClassVar[str] = "unit"
    """Box actions are in [-1, 1] per component (:class:`timegen.agents.BatchedAgent`)."""

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        discrete: bool,
        topology: str = "ff",
        neuron: str | None = "lif",
        hidden: Sequence[int] = (32, 32),
        backend: str = "numpy",
        rate_scale: float = RATE_SCALE,
        **settings: Any,
    ):
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if topology not in TOPOLOGIES:
            raise ValueError(f"topology must be one of {TOPOLOGIES}, got {topology!r}")
        self.obs_dim, self.action_dim, self.discrete = int(obs_dim), int(action_dim), bool(discrete)
        self.topology, self.hidden = topology, tuple(int(h) for h in hidden)
        if self.family == "snn":
            self.snn = SNNSettings(neuron=neuron or "lif", **settings)
            self.neuron = self.snn.neuron
            n_in = self.snn.input_size(self.obs_dim)
            n_out = self.action_dim * (1 if self.discrete else 2)
            coefficients = snn_coefficients(self.rule)
        else:
            if settings:
                raise TypeError(f"{self.kind} takes no settings, got {sorted(settings)}")
            self.snn, self.neuron = None, None
            n_in, n_out = self.obs_dim, self.action_dim
            coefficients = ANN_RULES[self.rule]
        self.sizes = (n_in, *self.hidden, n_out)
        self.rate_scale = check_rate_scale(rate_scale)
        groups = make_groups(self.sizes, topology)
        self.layout = Layout(groups, coefficients, self.family, self.rate_scale)
        self.backend = backend
        self.net: AnnPopulation | SnnPopulation | KernelPopulation
        if backend == "numba":
            self.net = KernelPopulation(self.layout, self.rule, self.sizes, self.snn)
        elif self.snn is None:
            self.net = AnnPopulation(self.layout, self.rule, self.sizes)
        else:
            self.net = SnnPopulation(self.layout, self.rule, self.sizes, self.snn)
        self.params: np.ndarray | None = None
        self._single = False

    @property
    def spec(self) -> AgentSpec:
        """The agent's architecture as an :class:`AgentSpec`."""
        return AgentSpec(
            kind=self.kind,
            obs_dim=self.obs_dim,
            action_dim=self.action_dim,
            discrete=self.discrete,
            topology=self.topology,
            neuron=self.neuron,
            hidden=self.hidden,
            settings=self.snn.to_dict() if self.snn else {},
            rate_scale=self.rate_scale,
        )

    @property
    def num_params(self) -> int:
        """Number of evolved parameters M of one individual."""
        return self.layout.size

    def init_params(self, rng: np.random.Generator) -> np.ndarray:
        """A random individual θ₀ ``(M,)`` (float64), drawn per group as
        :func:`timegen.baselines.parameters.initial_theta` says: a nearly static network."""
        return np.concatenate(
            [
                initial_theta(key, shape, self.family, rng).ravel()
                for key, shape in self.layout.entries
            ]
        )

    def init_population(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` random individuals ``(n, M)``."""
        return np.stack([self.init_params(rng) for _ in range(n)])

    def set_params(self, params: np.ndarray) -> None:
        """Load one individual ``(M,)`` (single form) or a population ``(P, M)`` (batched form)."""
        params = np.asarray(params, dtype=np.float64)
        self._single = params.ndim == 1
        params = np.atleast_2d(params)
        if params.ndim != 2 or params.shape[1] != self.num_params:
            raise ValueError(
                f"{self.kind}: params must be shaped ({self.num_params},) or "
                f"(P, {self.num_params}), got {params.shape}"
            )
        self.params = params
        self.reset()

    @property
    def rate_mask(self) -> np.ndarray:
        """Which entries of θ ``(M,)`` are plasticity rates (α, η, A₊, A₋:
        :data:`~timegen.baselines.parameters.RATES`); all False for a static kind."""
        return np.concatenate(
            [
                np.full(r * c, group_name(key) in RATES, dtype=bool)
                for key, (r, c) in self.layout.entries
            ]
        )

    def frozen_params(self, params: np.ndarray) -> np.ndarray:
        """The frozen twin's θ: a copy of ``params`` (``(M,)`` or ``(P, M)``) with every rate
        entry set to 0, so that ``rate = rate_scale·max(0, 0) = 0`` and ``Δw = 0`` under every
        rule (Hebbian, Oja, ABCD and rate-ABCD scale Δw by α or η; STDP's
        ``ΔW = A₊ ⊙ (s_post x_preᵀ) − A₋ ⊙ (y_post s_preᵀ)`` has both amplitudes 0). The
        initial weights and every other coefficient are kept: the same network, static."""
        frozen = np.array(params, dtype=np.float64, copy=True)
        frozen[..., self.rate_mask] = 0.0
        return frozen

    def frozen(self) -> PlasticAgent:
        """The frozen twin: a new agent of the same spec and backend holding this agent's
        parameters with plasticity switched off (:meth:`frozen_params`). A static kind's twin
        equals it."""
        if self.params is None:
            raise RuntimeError(f"{self.kind}: call set_params(params) before frozen()")
        twin = make_agent(**self.spec.to_dict(), backend=self.backend)
        params = self.frozen_params(self.params)
        twin.set_params(params[0] if self._single else params)
        return twin

    @property
    def population(self) -> int:
        """Number of lifetimes ``P`` run at once."""
        return 0 if self.params is None else self.params.shape[0]

    def reset(self, seed: int | Sequence[int] | None = None) -> None:
        """Start new lifetimes; the agents are deterministic, so ``seed`` is only recorded."""
        if self.params is None:
            raise RuntimeError(f"{self.kind}: call set_params(params) before reset()")
        self.seed = seed
        self.net.reset(self.params)
        self.steps = 0
        self.diverged_at = np.full(self.population, -1, dtype=np.int64)

    @property
    def diverged(self) -> np.ndarray | bool:
        """Whether each lifetime has diverged (a bool in the single form)."""
        d = self.diverged_at >= 0
        return bool(d[0]) if self._single else d

    def act(self, obs: np.ndarray) -> np.ndarray | int:
        """Actions for ``obs (P, obs_dim)``: ``(P,)`` ints or ``(P, action_dim)`` in [-1, 1]."""
        if self.params is None:
            raise RuntimeError(f"{self.kind}: call set_params(params) before act()")
        obs = np.asarray(obs, dtype=np.float32).reshape(self.population, self.obs_dim)
        with np.errstate(invalid="ignore", over="ignore"):
            out, bad = self.net.step(obs)
        newly = bad & (self.diverged_at < 0)
        self.diverged_at[newly] = self.steps
        self.steps += 1
        dead = self.diverged_at >= 0
        if newly.any():
            self._zero_state(newly)
        if self.discrete:
            actions = decode_discrete(out) if self.family == "snn" else np.argmax(out, axis=-1)
            actions = np.where(dead, 0, actions).astype(np.int64)
        else:
            if self.snn is not None:
                out = decode_continuous(out, self.snn.substeps)
            actions = out
            actions = np.clip(np.where(dead[:, None], 0.0, actions), -1.0, 1.0).astype(np.float32)
        return (int(actions[0]) if self.discrete else actions[0]) if self._single else actions

    @property
    def fits_cartpole_kernel(self) -> bool:
        """Whether the compiled CartPole kernels can run this network (4 observations, 2
        discrete actions, two hidden layers)."""
        return (
            self.discrete
            and (self.obs_dim, self.action_dim) == (4, 2)
            and len(self.hidden) == 2  # the kernels' network shape
        )

    def _one_individual(self) -> np.ndarray:
        if self.params is None or self.params.shape[0] != 1:
            raise ValueError(
                f"{self.kind}: load one individual with set_params(params) before evaluating"
            )
        return self.params

    def batched(self, n: int) -> PlasticAgent:
        """A copy acting for ``n`` lifetimes at once, each with this agent's one individual
        (:class:`timegen.agents.Batchable`)."""
        copy = make_agent(**self.spec.to_dict(), backend=self.backend)
        copy.set_params(np.repeat(self._one_individual(), n, axis=0))
        return copy

    def run_lifetimes(self, env_id: str, horizon: int, seeds: Sequence[int],
                      max_lifetime: int) -> list[dict[str, Any]] | None:  # fmt: skip
        """Whole uncapped CartPole lifetimes in the compiled kernel, one per seed
        (:class:`timegen.agents.RunsLifetimes`); None for any other env or network shape."""
        if env_id != CARTPOLE_ID or not self.fits_cartpole_kernel:
            return None
        params = np.repeat(self._one_individual(), len(seeds), axis=0)
        out = fastest_cartpole_lifetimes(self, params, None, max_lifetime, list(seeds))
        endings = ["diverged" if d else "terminated" if t else "censored"
                   for t, d in zip(out.terminated, out.diverged, strict=True)]  # fmt: skip
        return [
            unit_reward_record(int(life), horizon, ending, str(cause))
            for life, ending, cause in zip(out.lifespan, endings, out.causes, strict=True)
        ]

    def _zero_state(self, rows: np.ndarray) -> None:
        """Zero every state array of the individuals in ``rows`` (after divergence)."""
        self.net.zero(rows)


def _agent_class(kind: str, family: str, rule: str) -> type[PlasticAgent]:
    doc = f"``{kind}``: {family.upper()} with the ``{rule}`` rule (``timegen.baselines.rules``)."
    return type(
        "".join(p.capitalize() for p in kind.split("-")),
        (PlasticAgent,),
        {"kind": kind, "family": family, "rule": rule, "__doc__": doc},
    )


AGENTS: dict[str, type[PlasticAgent]] = {
    f"{family}-{rule}": _agent_class(f"{family}-{rule}", family, rule)
    for family, names in (("ann", ANN_RULES), ("snn", SNN_RULES))
    for rule in names
}
"""Agent kind -> class: ann-static, ann-hebbian, ann-oja, ann-abcd, snn-static, snn-stdp,
snn-oja, snn-abcd."""

VARIANTS: dict[str, type[PlasticAgent]] = {}
"""Agent kinds outside the reference grid, registered by their own modules (``ann-abcd-nr``:
:mod:`timegen.baselines.najarro_risi`). :func:`make_agent` and checkpoints know them; what
loops over :data:`AGENTS` (the reference kinds) does not see them."""


def agent_class(kind: str) -> type[PlasticAgent]:
    """The class of ``kind``, a key of :data:`AGENTS` or :data:`VARIANTS`."""
    cls = AGENTS.get(kind) or VARIANTS.get(kind)
    if cls is None:
        raise ValueError(f"unknown agent kind {kind!r}; choose from {sorted(AGENTS | VARIANTS)}")
    return cls


def is_spiking(kind: str) -> bool:
    """Whether ``kind`` (of :data:`AGENTS` or :data:`VARIANTS`) is an SNN; False if unknown."""
    cls = AGENTS.get(kind) or VARIANTS.get(kind)
    return cls is not None and cls.family == "snn"


def make_agent(
    kind: str,
    obs_dim: int,
    action_dim: int,
    discrete: bool,
    topology: str = "ff",
    neuron: str | None = "lif",
    hidden: Sequence[int] = (32, 32),
    settings: dict[str, Any] | None = None,
    backend: str = "numpy",
    rate_scale: float = RATE_SCALE,
    **more_settings: Any,
) -> PlasticAgent:
    """Build an agent of ``kind`` (a key of :data:`AGENTS`); ``neuron`` is ignored for ANNs;
    ``rate_scale``: value of a rate per unit of θ (:mod:`timegen.baselines.parameters`)."""
    cls = agent_class(kind)
    s = {**(settings or {}), **more_settings}
    if cls.family == "snn":
        s.pop("neuron", None)
    return cls(obs_dim, action_dim, discrete, topology, neuron, hidden, backend, rate_scale, **s)
