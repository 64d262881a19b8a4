"""Synaptic plasticity rules, one function per equation of the paper.

Schmidgall & Hays, "Stable Lifelong Learning: Spiking neurons as a solution to instability
in plastic neural networks" (section Background, Synaptic Plasticity), and Najarro & Risi
(2020) for ABCD. Rule coefficients are per synapse: matrices shaped like the weights.

Shapes: weights and coefficient matrices ``(P, post, pre)``; presynaptic activity ``pre``
``(P, pre)``; postsynaptic activity ``post`` ``(P, post)``. Every function returns the new
weight matrix ``W(t + δτ)`` and leaves its inputs untouched. The paper writes the
co-activation as ``x^(l)ᵀ × x^(l-1)``; with column vectors that is the outer product
``post · preᵀ`` used here.
"""

from __future__ import annotations

import numpy as np

from timegen.baselines.numerics import flush_subnormal, matvec, matvec_t

_ONE, _ZERO = np.float32(1.0), np.float32(0.0)


def _outer(post: np.ndarray, pre: np.ndarray) -> np.ndarray:
    """Co-activation ``post · preᵀ``: ``(P, post)``, ``(P, pre)`` -> ``(P, post, pre)``."""
    return post[:, :, None] * pre[:, None, :]


def static(w: np.ndarray, pre: np.ndarray, post: np.ndarray) -> np.ndarray:
    """No plasticity (the control): ``W(t + δτ) = W(t)``."""
    return w


def hebbian(w: np.ndarray, pre: np.ndarray, post: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Linear Hebbian rule: ``W(t+δτ) = (1 − α) ⊙ W(t) + α ⊙ (x^(l)(t) x^(l-1)(t)ᵀ)``.

    Computed as the equal ``W + α ⊙ (x^(l) x^(l-1)ᵀ − W)`` (one operation fewer per synapse).
    Under the ``(1 − α)`` decay a silent synapse shrinks geometrically; subnormal results are
    flushed to zero (as for traces and membranes).
    """
    return flush_subnormal(w + alpha * (_outer(post, pre) - w))


def oja(w: np.ndarray, pre: np.ndarray, post: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Oja's rule: ``W(t+δτ) = (1 − α) ⊙ W(t) + α ⊙ (x^(l) (x^(l-1) − W(t)ᵀ x^(l))ᵀ)``.

    The paper writes ``α ⊙ (x^(l-1) − W x^(l))ᵀ × x^(l)``, whose shapes do not line up for
    non-square ``W``; we use the standard subspace form of Oja's rule, where the
    reconstruction ``Wᵀ x^(l)`` of the presynaptic activity is subtracted from it, and keep
    the paper's ``(1 − α)`` decay. Computed as the equal ``W + α ⊙ (x^(l) vᵀ − W)`` with
    ``v = x^(l-1) − Wᵀ x^(l)``; subnormal results are flushed to zero, as in :func:`hebbian`.
    """
    v = pre - matvec_t(w, post)
    return flush_subnormal(w + alpha * (post[:, :, None] * v[:, None, :] - w))


def abcd(
    w: np.ndarray,
    pre: np.ndarray,
    post: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    alpha: np.ndarray,
) -> np.ndarray:
    """ABCD rule: ``W(t+δτ) = W(t) + α ⊙ (A ⊙ x^(l) x^(l-1)ᵀ + B ⊙ x^(l) 1ᵀ + C ⊙ 1 x^(l-1)ᵀ + D)``.

    ``A`` weighs the correlation term, ``B`` the postsynaptic and ``C`` the presynaptic
    activity, ``D`` is a bias and ``α`` the per-synapse learning rate (five matrices).
    """
    delta = a * _outer(post, pre) + b * post[:, :, None] + c * pre[:, None, :] + d
    return w + alpha * delta


def stdp_window(
    dt: np.ndarray, a_plus: float, a_minus: float, tau_plus: float, tau_minus: float
) -> np.ndarray:
    """STDP window: ``P(x) = A₊ exp(−x/τ₊)`` for ``x ≥ 0``, ``−A₋ exp(x/τ₋)`` for ``x < 0``.

    ``x = t_post − t_pre``. The pairwise rule ``ΔW = Σ_pre Σ_post P(t_post − t_pre)`` is what
    :func:`stdp` computes online with traces.
    """
    dt = np.asarray(dt, dtype=np.float64)
    return np.where(
        dt >= 0, a_plus * np.exp(-np.abs(dt) / tau_plus), -a_minus * np.exp(-np.abs(dt) / tau_minus)
    )


def trace_decay(tau: float, dt: float) -> np.float32:
    """Per-step factor of ``τ dx/dt = −x``: ``x(t + dt) = exp(−dt/τ) x(t)``."""
    return np.float32(np.exp(-dt / tau))


def stdp_trace(trace: np.ndarray, spikes: np.ndarray, decay: np.float32) -> np.ndarray:
    """Synaptic trace: ``τ dx/dt = −x + a Σ δ(t − t^spike)``, integrated exactly over one step.

    ``x(t + dt) = exp(−dt/τ) x(t) + s(t + dt)`` with jump ``a = 1`` per spike; subnormal values
    are flushed to zero. Used with ``τ₊`` for presynaptic traces, ``τ₋`` for postsynaptic ones.
    """
    return flush_subnormal(decay * trace + spikes)


def stdp(
    w: np.ndarray,
    pre_spikes: np.ndarray,
    post_spikes: np.ndarray,
    pre_trace: np.ndarray,
    post_trace: np.ndarray,
    a_plus: np.ndarray,
    a_minus: np.ndarray,
) -> np.ndarray:
    """Online STDP: ``ΔW = A₊ ⊙ (s_post x_preᵀ) − A₋ ⊙ (y_post s_preᵀ)``.

    The paper's trace form ``ΔW_j = A₊ x(t) Σ δ(t − t_post) − A₋ y(t) Σ δ(t − t_pre_j)``:
    at a postsynaptic spike the synapse grows by ``A₊`` times the presynaptic trace ``x``
    (which already includes a presynaptic spike of this step, so simultaneous spikes count as
    ``x ≥ 0``), at a presynaptic spike it shrinks by ``A₋`` times the postsynaptic trace
    ``y`` (decayed to this step, without this step's postsynaptic spike). Summed over a
    spike train this equals the pairwise rule of :func:`stdp_window` exactly.
    ``A₊`` and ``A₋`` are per-synapse matrices.
    """
    return w + a_plus * _outer(post_spikes, pre_trace) - a_minus * _outer(post_trace, pre_spikes)


def stdp_soft(
    w: np.ndarray,
    pre_spikes: np.ndarray,
    post_spikes: np.ndarray,
    pre_trace: np.ndarray,
    post_trace: np.ndarray,
    a_plus: np.ndarray,
    a_minus: np.ndarray,
    inv_bound: np.float32,
) -> np.ndarray:
    """Soft-bounded STDP: ``ΔW = A₊(W) ⊙ (s_post x_preᵀ) − A₋(W) ⊙ (y_post s_preᵀ)``.

    The paper's weight-dependent trace form ``ΔW_j = A₊(W_j) x(t) Σ δ(t − t_post) −
    A₋(W_j) y(t) Σ δ(t − t_pre_j)`` with the multiplicative soft bounds of van Rossum et al.
    (2000) / Gütig et al. (2003, μ = 1), ``A₊(W) = A₊ ⊙ (w_max − W)``, ``A₋(W) = A₋ ⊙ (W −
    w_min)``, on weights measured in units of the bound ``w_b`` (``w_max = w_b = −w_min``,
    ``inv_bound = 1/w_b``, :func:`timegen.baselines.parameters.stdp_bound`):
    ``A₊(W) = A₊ ⊙ [1 − W/w_b]₊``, ``A₋(W) = A₋ ⊙ [1 + W/w_b]₊``. At ``W = 0`` both
    factors are 1, so the rule starts as :func:`stdp`; potentiation fades towards ``w_max``,
    depression towards ``w_min``. The ``[·]₊ = max(·, 0)`` keeps the signs the paper fixes
    (potentiation never lowers a weight, depression never raises one) for a weight outside
    ``[w_min, w_max]``, which depression (above) or potentiation (below) then draws back.
    Spikes, traces and their timing are those of :func:`stdp`.

    Computed per weight as ``u = W·(1/w_b)``, ``(W + (A₊·max(1 − u, 0))·(s_post x_pre)) −
    (A₋·max(1 + u, 0))·(y_post s_pre)``, both factors from ``W(t)``.
    """
    u = w * inv_bound
    a_up = a_plus * np.maximum(_ONE - u, _ZERO)
    a_down = a_minus * np.maximum(_ONE + u, _ZERO)
    return (w + a_up * _outer(post_spikes, pre_trace)) - a_down * _outer(post_trace, pre_spikes)


def rate_oja(
    w: np.ndarray, pre_rate: np.ndarray, post_rate: np.ndarray, eta: np.ndarray
) -> np.ndarray:
    """Rate-based Oja for spiking networks (paper's SNN-Oja equation).

    ``W(t+Δτ) = (1 − η) W(t) + η (r^(l) (r^(l-1) − W(t)ᵀ r^(l))ᵀ)`` with rates
    ``r = Σ_{i<N} x_i / N``: the spikes of each neuron averaged over the ``N`` sub-steps of
    one environment step. Same subspace form as :func:`oja` (the paper's shapes again do not
    line up), applied once per environment step.
    """
    return oja(w, pre_rate, post_rate, eta)


def rate_oja_printed(
    w: np.ndarray, pre_rate: np.ndarray, post_rate: np.ndarray, eta: np.ndarray
) -> np.ndarray:
    """The paper's SNN-Oja equation as printed (Eq. SNNOJA):

    ``W^(l)(t+Δτ) = (1 − η^(l)) W^(l)(t) + η^(l) (x̄^(l) − W^(l)(t) x̄^(l-1))ᵀ × x̄^(l-1)``,
    ``x̄ = Σ_{i<N} x_i / N``.

    How the printed symbols map onto the code: ``W^(l)`` is ``w (P, post, pre)``, so
    ``x̄^(l)`` is ``post_rate (P, post)`` and ``x̄^(l-1)`` is ``pre_rate (P, pre)``;
    ``W x̄^(l-1)`` is then a postsynaptic vector and the residual ``e = x̄^(l) − W x̄^(l-1)``
    lines up with ``x̄^(l)``. The paper's ``aᵀ × b`` of a postsynaptic ``a`` and a
    presynaptic ``b`` is the outer product ``a bᵀ`` (module docstring), so
    ``ΔW_ij = η_ij (e_i x̄^(l-1)_j − W_ij)``: the residual of the postsynaptic rate
    *predicted from* the presynaptic rates, times the presynaptic rate (a delta rule with
    decay). :func:`rate_oja` instead subtracts the reconstruction ``Wᵀ x̄^(l)`` of the
    presynaptic rates (subspace Oja); the printed form needs no reading to line up.

    ``N``: the paper leaves the window open ("spiking activity averaged across several
    timesteps"). Chosen before any result: ``N`` = the sub-steps of one environment step
    and ``Δτ`` = one environment step, i.e. the window of :func:`rate_oja` (the printed
    ``Σ_{i=0}^{N}`` is read as the ``N`` sub-steps ``i = 0 … N−1``). It is the window the
    spiking network itself defines (the sub-steps that turn one observation into one
    action), adds no free setting, and leaves the rule's form as the only difference from
    ``snn-oja``. Computed as ``flush(W + η ⊙ (e x̄^(l-1)ᵀ − W))``, ``W x̄`` summed over the
    presynaptic index in increasing order (:func:`~timegen.baselines.numerics.matvec`).
    """
    e = post_rate - matvec(w, pre_rate)
    return flush_subnormal(w + eta * (_outer(e, pre_rate) - w))


def rate_abcd(
    w: np.ndarray,
    pre_rate: np.ndarray,
    post_rate: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    alpha: np.ndarray,
) -> np.ndarray:
    """Rate-based ABCD for spiking networks: :func:`abcd` on spike rates ``r = Σ_{i<N} x_i / N``.

    As in the paper's quadruped section, the pre- and postsynaptic activity are the spike
    counts averaged over the sub-steps of one environment step; applied once per env step.
    """
    return abcd(w, pre_rate, post_rate, a, b, c, d, alpha)
