"""Parameters in their own units: how the evolved vector θ becomes a network.

The principle: ES perturbs every entry of θ by ``σ ε`` (σ ≈ 0.1) and its optimiser moves
θ by about ``lr·√G`` over G generations, the same in every entry. So θ is dimensionless, of
order 1, and each parameter group maps it into its own units with a scale chosen so that
those moves are harmless there: a 0.1 step in θ is a 0.1 step of an ANN weight, a 10 %
change of an SNN weight, and a 10⁻⁴ step of a learning rate (so that a perturbed rate moves
a weight by at most about 2 % over a 200-step lifetime). Rates are non-negative by
construction and the signs the paper fixes (STDP: potentiation ``+A₊``, depression
``−A₋``) hold for any θ.

=====================  ==============================  ===========================
group                  value                           initial θ₀
=====================  ==============================  ===========================
ANN weights W, R       ``θ``                           ``N(0, 1/n_pre)``
SNN weights W, R       ``(6/√n_pre)·θ``                ``N(0, 1)``
rates α, η, A₊, A₋     ``rate_scale·max(θ, 0)``        ``U(0, 0.1)`` (rates ≤ 10⁻⁴)
ABCD's A, B, C, D      ``θ``                           ``U(−0.1, 0.1)``
=====================  ==============================  ===========================

``n_pre`` is the number of presynaptic neurons of the weight matrix; ``rate_scale`` is an
agent's recorded setting (:data:`RATE_SCALE`, 10⁻³, unless it says otherwise: the paper
leaves the plasticity scale open). θ₀ of a rate is ``U(0, 0.1)`` at any scale, so the
initial rates scale with it: ``rate_scale·U(0, 0.1)``. The initial rates are
small, so a fresh agent is nearly static and stays finite: its plasticity grows only where
evolution finds it useful. The mapping is applied in one place, :func:`to_values`, which
``networks.Layout.unflatten`` calls for the numpy reference and both compiled kernels alike;
:func:`to_theta` is its inverse (exact for non-negative rates). Checkpoints store θ and
:data:`PARAMETER_MAP`, the version of this mapping.
"""

from __future__ import annotations

import numpy as np

PARAMETER_MAP = "timegen-units/2"
"""Version of the θ -> value mapping; checkpoints record it (format 2)."""

RATE_SCALE = 0.001
"""Value of a rate per unit of θ by default: ``rate = RATE_SCALE·max(θ, 0)``; an agent's
``rate_scale`` may say otherwise (every checkpoint without one was written at this scale).

Measured at H = 200 with the default ES recipe (``benchmarks/learning_table.py``, 3 seeds):
against 0.01 it took ann-hebbian rnn from 0/3 to 3/3 seeds within 100 generations and
snn-oja rnn from 2/3 to 3/3, and left the other kinds as they were. With σ = 0.1 a
perturbed rate is at most ~10⁻⁴ larger, a harmless change; Adam's ~lr per generation still
lets evolution raise a rate to ~2·10⁻³ within 100 generations where plasticity helps. At
``max(θ, 0)`` evolution can also switch a synapse's plasticity off.
"""
SNN_WEIGHT_SCALE = 6.0
"""SNN weights are ``(SNN_WEIGHT_SCALE/√n_pre)·θ``: at θ ~ N(0, 1) the layers spike at the
default neuron settings."""
STDP_BOUND_THETA = 4.0
"""Soft-bounded STDP (``snn-stdp-soft``, :func:`timegen.baselines.rules.stdp_soft`) bounds a
weight to ``±w_b`` with ``w_b = STDP_BOUND_THETA·(SNN_WEIGHT_SCALE/√n_pre)``: the value
of θ = ±4 in the SNN weight units. Chosen before any result, from θ₀ alone: θ₀ ~ N(0, 1)
puts all but 6·10⁻⁵ of the initial weights inside the bounds, so a fresh network starts
where the rule is defined, and the bound scales with the weights as n_pre does."""
RATES = ("alpha", "eta", "A_plus", "A_minus")
"""Coefficient names that are rates (learning rates, STDP amplitudes)."""
INITIAL_RATE_THETA = 0.1
"""θ₀ of a rate is ``U(0, INITIAL_RATE_THETA)`` at every rate scale: rates start in
``rate_scale·U(0, 0.1)`` (``U(0, 10⁻⁴)`` at the default :data:`RATE_SCALE`)."""
INITIAL_ABCD_THETA = 0.1
"""θ₀ of ABCD's A, B, C, D is ``U(−INITIAL_ABCD_THETA, INITIAL_ABCD_THETA)``."""


def group_name(key: str) -> str:
    """The parameter group of a layout key: ``"W1"`` -> ``"W"``, ``"R2.alpha"`` -> ``"alpha"``."""
    return key.split(".")[-1] if "." in key else "W"


def weight_scale(family: str, n_pre: int) -> float:
    """Value of a weight per unit of θ: 1 (ANN) or ``6/√n_pre`` (SNN)."""
    return SNN_WEIGHT_SCALE / np.sqrt(n_pre) if family == "snn" else 1.0


def stdp_bound(n_pre: int) -> float:
    """Soft-bounded STDP's bound ``w_b = 4·6/√n_pre`` (:data:`STDP_BOUND_THETA`) of an SNN
    weight matrix with ``n_pre`` presynaptic neurons: weights are drawn towards
    ``[−w_b, w_b]``."""
    return STDP_BOUND_THETA * weight_scale("snn", n_pre)


def check_rate_scale(rate_scale: float) -> float:
    """``rate_scale`` as a float, or an error naming it when it is not finite and > 0."""
    value = float(rate_scale)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"rate_scale must be a finite number > 0, got {rate_scale!r}")
    return value


def to_values(
    key: str, theta: np.ndarray, family: str, rate_scale: float = RATE_SCALE
) -> np.ndarray:
    """θ of one matrix ``(P, post, pre)`` -> its values in the group's units (float64);
    a rate is ``rate_scale·max(θ, 0)``."""
    name = group_name(key)
    theta = np.asarray(theta, dtype=np.float64)
    if name == "W":
        return weight_scale(family, theta.shape[-1]) * theta
    if name in RATES:
        return rate_scale * np.maximum(theta, 0.0)
    return theta  # ABCD's A, B, C, D: unit scale


def to_theta(
    key: str, values: np.ndarray, family: str, rate_scale: float = RATE_SCALE
) -> np.ndarray:
    """Inverse of :func:`to_values`; rates must be ``>= 0`` (a negative rate has no θ)."""
    name = group_name(key)
    values = np.asarray(values, dtype=np.float64)
    if name == "W":
        return values / weight_scale(family, values.shape[-1])
    if name in RATES:
        if (values < 0).any():
            raise ValueError(f"{key}: rates are non-negative by construction, got {values.min()}")
        return values / rate_scale
    return values


def initial_theta(
    key: str, shape: tuple[int, int], family: str, rng: np.random.Generator
) -> np.ndarray:
    """θ₀ of one matrix ``(post, pre)``, drawn from ``rng`` (see the module table)."""
    name = group_name(key)
    if name == "W":
        sd = 1.0 if family == "snn" else 1.0 / np.sqrt(shape[1])
        return rng.normal(0.0, sd, shape)
    if name in RATES:
        return rng.uniform(0.0, INITIAL_RATE_THETA, shape)
    return rng.uniform(-INITIAL_ABCD_THETA, INITIAL_ABCD_THETA, shape)
