"""Plastic ANN and SNN populations: the readable numpy reference.

Topologies (paper, Simple Balancing Problem): ``ff`` is obs -> 32 -> 32 -> actions, fully
connected; ``rnn`` adds recurrent weights on both hidden layers and the output layer
(``R_l``, fed by the layer's own previous activity). Every weight group is plastic under the
agent's rule; its initial weights and rule coefficients are evolved parameters, laid out in
one flat vector by :class:`Layout`.

Shapes: weights ``(P, post, pre)``, activities ``(P, n)``. ``P`` is the population: each row
of a parameter matrix ``(P, M)`` is one individual with its own lifetime.

Divergence: a non-finite plastic state shows up as a non-finite input sum to some neuron
(``inf * 0`` is NaN, so every non-finite weight in a row is caught). The step on which that
first happens is returned as ``bad`` per individual; the agent layer records it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from timegen.baselines import neurons, parameters, rules
from timegen.baselines.numerics import DTYPE, fast_tanh, matvec, nonfinite_rows

TOPOLOGIES = ("ff", "rnn")

ANN_RULES: dict[str, tuple[str, ...]] = {
    "static": (),
    "hebbian": ("alpha",),
    "oja": ("alpha",),
    "abcd": ("A", "B", "C", "D", "alpha"),
}
"""ANN rule -> names of its per-synapse coefficient matrices (in parameter order)."""

SNN_RULES: dict[str, tuple[str, ...]] = {
    "static": (),
    "stdp": ("A_plus", "A_minus"),
    "oja": ("eta",),
    "abcd": ("A", "B", "C", "D", "alpha"),
}
"""SNN rule -> coefficient names. ``stdp`` acts every sub-step, ``oja``/``abcd`` on rates."""

SNN_RULE_FORMS: dict[str, tuple[str, ...]] = {
    "oja-printed": ("eta",),
    "stdp-soft": ("A_plus", "A_minus"),
}
"""Other forms of the SNN rules, outside the reference grid (:mod:`timegen.baselines.rule_forms`):
``oja-printed`` (:func:`rules.rate_oja_printed`, on rates like ``oja``) and ``stdp-soft``
(:func:`rules.stdp_soft`, every sub-step like ``stdp``); coefficients as their base rule's."""
SPIKE_RULES = ("stdp", "stdp-soft")
"""SNN rules that act every sub-step on spikes and traces."""
RATE_RULES = ("oja", "abcd", "oja-printed")
"""SNN rules that act once per env step on spike rates."""


def snn_coefficients(rule: str) -> tuple[str, ...]:
    """Coefficient names of an SNN rule of :data:`SNN_RULES` or :data:`SNN_RULE_FORMS`."""
    names = SNN_RULES.get(rule, SNN_RULE_FORMS.get(rule))
    if names is None:
        raise ValueError(f"unknown SNN rule {rule!r}; choose from {[*SNN_RULES, *SNN_RULE_FORMS]}")
    return names


def stdp_inverse_bounds(layout: Layout) -> dict[str, np.float32]:
    """``1/w_b`` (float32) of every weight group of ``layout`` under soft-bounded STDP:
    :func:`parameters.stdp_bound` of the group's presynaptic size."""
    return {g.name: np.float32(1.0 / parameters.stdp_bound(g.shape[1])) for g in layout.groups}


@dataclass(frozen=True)
class Group:
    """One weight matrix: ``W_l`` (from layer ``l-1``) or recurrent ``R_l`` (from layer ``l``)."""

    name: str
    layer: int
    recurrent: bool
    shape: tuple[int, int]


def make_groups(sizes: tuple[int, ...], topology: str) -> tuple[Group, ...]:
    """Weight groups for layer sizes ``(n_0, ..., n_L)``: ``W_1..W_L`` then ``R_1..R_L`` for rnn."""
    if topology not in TOPOLOGIES:
        raise ValueError(f"topology must be one of {TOPOLOGIES}, got {topology!r}")
    n_layers = len(sizes) - 1
    groups = [Group(f"W{k}", k, False, (sizes[k], sizes[k - 1])) for k in range(1, n_layers + 1)]
    if topology == "rnn":
        groups += [Group(f"R{k}", k, True, (sizes[k], sizes[k])) for k in range(1, n_layers + 1)]
    return tuple(groups)


@dataclass(frozen=True)
class Layout:
    """Evolved vector θ <-> per-group matrices ``{"W1": w, "W1.alpha": alpha, ...}``.

    Order: for each group in :func:`make_groups` order, its initial weights, then its
    coefficient matrices in the rule's order; each matrix row-major ``(post, pre)``. θ is
    in the units of :mod:`timegen.baselines.parameters`; :meth:`unflatten` maps it to the
    network's values (the one place where that happens, for the numpy reference and the
    kernels), :meth:`flatten` back.
    """

    groups: tuple[Group, ...]
    coefficients: tuple[str, ...]
    family: str = "ann"
    """``ann`` or ``snn``: which weight scale applies (:func:`parameters.weight_scale`)."""
    rate_scale: float = parameters.RATE_SCALE
    """Value of a rate per unit of θ (:func:`parameters.to_values`)."""

    @property
    def entries(self) -> list[tuple[str, tuple[int, int]]]:
        """``(key, shape)`` of every matrix in parameter order."""
        out = []
        for g in self.groups:
            out.append((g.name, g.shape))
            out += [(f"{g.name}.{c}", g.shape) for c in self.coefficients]
        return out

    @property
    def size(self) -> int:
        """Number of parameters M of one individual."""
        return sum(r * c for _, (r, c) in self.entries)

    def split(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """θ ``(P, M)`` -> ``{key: (P, post, pre)}`` views of θ itself (no mapping)."""
        params = np.asarray(params)
        if params.ndim != 2 or params.shape[1] != self.size:
            raise ValueError(f"params must be shaped (P, {self.size}), got {params.shape}")
        out, start = {}, 0
        for key, (r, c) in self.entries:
            out[key] = params[:, start : start + r * c].reshape(-1, r, c)
            start += r * c
        return out

    def unflatten(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """θ ``(P, M)`` -> the network's values ``{key: (P, post, pre) float32}`` (copies)."""
        return {
            key: np.ascontiguousarray(self._values(key, theta), dtype=DTYPE)
            for key, theta in self.split(params).items()
        }

    def flatten(self, mats: dict[str, np.ndarray]) -> np.ndarray:
        """Inverse of :meth:`unflatten`: values ``{key: (P, post, pre)}`` -> θ ``(P, M)``."""
        return np.concatenate(
            [
                parameters.to_theta(k, mats[k], self.family, self.rate_scale).reshape(
                    mats[k].shape[0], -1
                )
                for k, _ in self.entries
            ],
            axis=1,
        )

    def _values(self, key: str, theta: np.ndarray) -> np.ndarray:
        """θ of one matrix -> its values (float64), at this layout's rate scale."""
        return parameters.to_values(key, theta, self.family, self.rate_scale)


class AnnPopulation:
    """Plastic tanh ANN for ``P`` lifetimes: ``x^(l) = tanh(W^(l) x^(l-1) [+ R^(l) x^(l)(t-1)])``.

    The paper's forward pass ``x^(l)(t) = σ(W^(l)(t) × x^(l-1)(t))`` with σ = tanh (the same
    rational tanh as the kernels, :func:`~timegen.baselines.numerics.fast_tanh`) on every layer;
    after the forward pass every group's weights follow the rule with its own pre/post
    activity (``W(t+δτ) = W(t) + Δ(L, x^(l-1), x^(l))``).
    """

    def __init__(self, layout: Layout, rule: str, sizes: tuple[int, ...]):
        self.layout, self.rule, self.sizes = layout, rule, sizes

    def reset(self, params: np.ndarray) -> None:
        """Start lifetimes: weights from ``params (P, M)``, recurrent activity zero."""
        self.mats = self.layout.unflatten(params)
        p = params.shape[0]
        self.prev = [np.zeros((p, n), DTYPE) for n in self.sizes]

    def zero(self, rows: np.ndarray) -> None:
        """Zero the state (weights, activities) of the individuals ``rows`` (bool ``(P,)``)."""
        for a in (*self.mats.values(), *self.prev):
            a[rows] = 0

    def step(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One env step: returns output activity ``(P, n_L)`` in (-1, 1) and ``bad (P,)``."""
        m, groups = self.mats, {g.name: g for g in self.layout.groups}
        xs = [np.asarray(obs, dtype=DTYPE)]
        bad = np.zeros(xs[0].shape[0], dtype=bool)
        for k in range(1, len(self.sizes)):
            a = matvec(m[f"W{k}"], xs[k - 1])
            if f"R{k}" in groups:
                a = a + matvec(m[f"R{k}"], self.prev[k])
            bad |= nonfinite_rows(a)
            xs.append(fast_tanh(a))
        for g in self.layout.groups:
            pre = self.prev[g.layer] if g.recurrent else xs[g.layer - 1]
            m[g.name] = ann_update(self.rule, m, g.name, pre, xs[g.layer])
        self.prev = xs
        return xs[-1], bad


def ann_update(rule: str, m: dict, key: str, pre: np.ndarray, post: np.ndarray) -> np.ndarray:
    """Apply the named ANN rule to group ``key`` of the matrices ``m``."""
    w = m[key]
    if rule == "static":
        return rules.static(w, pre, post)
    if rule == "hebbian":
        return rules.hebbian(w, pre, post, m[f"{key}.alpha"])
    if rule == "oja":
        return rules.oja(w, pre, post, m[f"{key}.alpha"])
    if rule == "abcd":
        c = [m[f"{key}.{n}"] for n in ANN_RULES["abcd"]]
        return rules.abcd(w, pre, post, *c)
    raise ValueError(f"unknown ANN rule {rule!r}")


class SnnPopulation:
    """Plastic spiking network (IF or LIF) for ``P`` lifetimes.

    Per environment step, ``substeps`` times: input neurons integrate the encoded observation
    current (``rate``; with ``direct`` encoding layer 0 is no neurons, its activity is the
    injected current :func:`neurons.direct_current` at every sub-step); layer ``l``
    integrates ``I = W_l s_{l-1}(n) [+ R_l s_l(n-1)]``, spikes where
    ``V > V_th`` and resets to ``v_rest``. ``stdp`` (and ``stdp-soft``) updates every group
    each sub-step from spikes and traces; ``oja``/``abcd`` (and ``oja-printed``) update once
    per env step from spike rates (counts / substeps; for ``R_l`` the presynaptic rate counts
    the spikes delivered, i.e. one sub-step late). Output: :func:`neurons.output_score` of the
    last layer (spike counts, ties broken by the membrane potentials).
    """

    def __init__(
        self, layout: Layout, rule: str, sizes: tuple[int, ...], settings: neurons.SNNSettings
    ):
        self.layout, self.rule, self.sizes, self.s = layout, rule, sizes, settings
        self.d_plus = rules.trace_decay(settings.tau_plus, settings.dt)
        self.d_minus = rules.trace_decay(settings.tau_minus, settings.dt)
        self.gains = settings.input_gains(settings.observation_size(sizes[0]))
        self.inv_bounds = stdp_inverse_bounds(layout)

    def reset(self, params: np.ndarray) -> None:
        """Start lifetimes: weights from params, membranes at rest, spikes and traces zero."""
        self.mats = self.layout.unflatten(params)
        p = params.shape[0]
        z = [np.zeros((p, n), DTYPE) for n in self.sizes]
        self.v = [np.full((p, n), self.s.v_rest, DTYPE) for n in self.sizes]
        self.spikes = [a.copy() for a in z]
        self.x_plus = [a.copy() for a in z]
        self.y_minus = [a.copy() for a in z]

    def zero(self, rows: np.ndarray) -> None:
        """Zero the state (weights, membranes, spikes, traces) of the individuals ``rows``."""
        for a in (*self.mats.values(), *self.v, *self.spikes, *self.x_plus, *self.y_minus):
            a[rows] = 0

    def step(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One env step: returns the output scores ``(P, n_L)`` and ``bad (P,)``."""
        s, m = self.s, self.mats
        recurrent = any(g.recurrent for g in self.layout.groups)
        current0 = neurons.input_currents(obs, self.gains, s)
        bad = np.zeros(current0.shape[0], dtype=bool)
        counts = [np.zeros_like(v) for v in self.v]
        delivered = [np.zeros_like(v) for v in self.v]
        for _ in range(s.substeps):
            new = [self._inputs(current0)]
            for k in range(1, len(self.sizes)):
                current = matvec(m[f"W{k}"], new[k - 1])
                if recurrent:
                    current = current + matvec(m[f"R{k}"], self.spikes[k])
                bad |= nonfinite_rows(current)
                new.append(self._fire(k, current))
                if self.rule in SPIKE_RULES:
                    self._stdp(k, new, recurrent)
            for k in range(len(self.sizes)):
                counts[k] = counts[k] + new[k]
                delivered[k] = delivered[k] + self.spikes[k]
            self.spikes = new
        if self.rule in RATE_RULES:
            rate = [neurons.spike_rate(c, s.substeps) for c in counts]
            rec_rate = [neurons.spike_rate(c, s.substeps) for c in delivered]
            for g in self.layout.groups:
                pre = rec_rate[g.layer] if g.recurrent else rate[g.layer - 1]
                m[g.name] = snn_rate_update(self.rule, m, g.name, pre, rate[g.layer])
        return neurons.output_score(counts[-1], self.v_free), bad

    def _inputs(self, current0: np.ndarray) -> np.ndarray:
        """Layer 0's activity this sub-step: input neurons fired by ``current0``, or
        ``current0`` itself (``direct``, with its STDP trace advanced like a spike train's)."""
        if self.s.encoding != "direct":
            return self._fire(0, current0)
        if self.rule in SPIKE_RULES:
            self.x_plus[0] = rules.stdp_trace(self.x_plus[0], current0, self.d_plus)
        return current0

    def _fire(self, k: int, current: np.ndarray) -> np.ndarray:
        """Membrane step, spike and reset for layer ``k``; updates its presynaptic trace."""
        v = neurons.membrane_step(self.v[k], current, self.s)
        if k == len(self.sizes) - 1:
            self.v_free = v  # the output layer's potential before the reset (for the score)
        spikes, self.v[k] = neurons.fire(v, self.s.v_th, self.s.v_rest)
        if k == 0 and self.rule in SPIKE_RULES:
            self.x_plus[0] = rules.stdp_trace(self.x_plus[0], spikes, self.d_plus)
        return spikes

    def _stdp(self, k: int, new: list[np.ndarray], recurrent: bool) -> None:
        """STDP on ``W_l`` (and ``R_l``) at this sub-step, then advance layer ``l``'s traces."""
        y_decayed = rules.stdp_trace(self.y_minus[k], np.float32(0.0), self.d_minus)
        self._spike_update(f"W{k}", new[k - 1], new[k], self.x_plus[k - 1], y_decayed)
        if recurrent:
            # presynaptic spikes of R_l are layer l's previous spikes; their trace is x_plus[k]
            self._spike_update(f"R{k}", self.spikes[k], new[k], self.x_plus[k], y_decayed)
        self.x_plus[k] = rules.stdp_trace(self.x_plus[k], new[k], self.d_plus)
        self.y_minus[k] = rules.stdp_trace(self.y_minus[k], new[k], self.d_minus)

    def _spike_update(self, key: str, pre_s, post_s, pre_x, post_y) -> None:
        """Group ``key`` under the spike rule (``stdp`` or ``stdp-soft``) at this sub-step."""
        m = self.mats
        a_p, a_m = m[f"{key}.A_plus"], m[f"{key}.A_minus"]
        if self.rule == "stdp":
            m[key] = rules.stdp(m[key], pre_s, post_s, pre_x, post_y, a_p, a_m)
        else:
            inv = self.inv_bounds[key]
            m[key] = rules.stdp_soft(m[key], pre_s, post_s, pre_x, post_y, a_p, a_m, inv)


def snn_rate_update(rule: str, m: dict, key: str, pre: np.ndarray, post: np.ndarray) -> np.ndarray:
    """Apply a rate-based SNN rule (``oja``, ``oja-printed`` or ``abcd``) to group ``key``."""
    w = m[key]
    if rule == "oja":
        return rules.rate_oja(w, pre, post, m[f"{key}.eta"])
    if rule == "oja-printed":
        return rules.rate_oja_printed(w, pre, post, m[f"{key}.eta"])
    c = [m[f"{key}.{n}"] for n in SNN_RULES["abcd"]]
    return rules.rate_abcd(w, pre, post, *c)
