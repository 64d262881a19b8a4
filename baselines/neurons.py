"""Integrate-and-fire (IF) and leaky integrate-and-fire (LIF) neurons, and the SNN interface.

Paper section Background, Spiking Neurons. Time is measured in sub-steps: each environment
step runs ``substeps`` sub-steps of duration ``dt``. Both membrane equations are integrated
exactly for an input current held constant over a sub-step, so a neuron driven by a constant
current follows the closed-form solution at every sub-step.

Observations become currents through :func:`encode_observation` (two input neurons per
observation component, one for its positive and one for its negative part); spikes become
actions through :func:`decode_discrete` / :func:`decode_continuous`. Shapes: ``(P, n)``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from timegen.baselines.numerics import flush_subnormal

NEURONS = ("lif", "if")


@dataclass(frozen=True)
class SNNSettings:
    """Spiking network settings (all explicit, all with defaults)."""

    neuron: str = "lif"
    """``"lif"`` (leaky integrate-and-fire) or ``"if"`` (perfect integrate-and-fire)."""
    substeps: int = 4
    """Sub-steps per environment step; rates are spike counts divided by this."""
    dt: float = 1.0
    """Duration of one sub-step (the time unit of ``tau_*``)."""
    tau_m: float = 4.0
    """Membrane time constant τ_m."""
    r_m: float = 1.0
    """Membrane resistance R_m (current -> potential)."""
    v_th: float = 1.0
    """Spike threshold V_th: a neuron spikes when V_m > V_th."""
    v_rest: float = 0.0
    """Resting potential: the initial potential, the LIF fixed point, the reset value."""
    input_gain: float = 20.0
    """Current per unit of observation fed to the input neurons."""
    tau_plus: float = 4.0
    """STDP presynaptic trace time constant τ₊."""
    tau_minus: float = 4.0
    """STDP postsynaptic trace time constant τ₋."""

    def __post_init__(self) -> None:
        if self.neuron not in NEURONS:
            raise ValueError(f"neuron must be one of {NEURONS}, got {self.neuron!r}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {self.substeps!r}")
        for name in ("dt", "tau_m", "tau_plus", "tau_minus"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")

    def to_dict(self) -> dict:
        """Plain dict of the settings (for checkpoints)."""
        return asdict(self)

    def membrane_coefficients(self) -> tuple[np.float32, np.float32, np.float32]:
        """``(decay, gain, bias)`` with ``V(t+dt) = decay·V(t) + gain·I + bias`` for this neuron."""
        if self.neuron == "if":
            return np.float32(1.0), np.float32(self.dt * self.r_m / self.tau_m), np.float32(0.0)
        e = np.exp(-self.dt / self.tau_m)
        return np.float32(e), np.float32(self.r_m * (1.0 - e)), np.float32(self.v_rest * (1.0 - e))


def integrate_and_fire(v: np.ndarray, current: np.ndarray, gain: np.float32) -> np.ndarray:
    """IF membrane: ``τ_m dV_m/dt = R_m I(t)``, so ``V(t+dt) = V(t) + (dt R_m/τ_m)·I``."""
    return v + gain * current


def leaky_integrate_and_fire(
    v: np.ndarray, current: np.ndarray, decay: np.float32, gain: np.float32, bias: np.float32
) -> np.ndarray:
    """LIF membrane: ``τ_m dV_m/dt = R_m I(t) − [V_m(t) − v_rest]``, integrated exactly over ``dt``.

    ``V(t+dt) = v_rest + R_m I + (V(t) − v_rest − R_m I) e^{−dt/τ_m}
    = decay·V(t) + gain·I + bias`` with ``decay = e^{−dt/τ_m}``, ``gain = R_m(1 − decay)``,
    ``bias = v_rest(1 − decay)``.
    """
    return decay * v + gain * current + bias


def membrane_step(v: np.ndarray, current: np.ndarray, settings: SNNSettings) -> np.ndarray:
    """One sub-step of the configured neuron's membrane equation (subnormals flushed)."""
    decay, gain, bias = settings.membrane_coefficients()
    if settings.neuron == "if":
        return flush_subnormal(integrate_and_fire(v, current, gain))
    return flush_subnormal(leaky_integrate_and_fire(v, current, decay, gain, bias))


def fire(v: np.ndarray, v_th: float, v_rest: float) -> tuple[np.ndarray, np.ndarray]:
    """Spike where ``V_m > V_th`` and reset those membranes to ``v_rest``: ``(spikes, v)``."""
    spikes = v > np.float32(v_th)
    return spikes.astype(np.float32), np.where(spikes, np.float32(v_rest), v)


def encode_observation(obs: np.ndarray, gain: float) -> np.ndarray:
    """Input currents ``[g·max(o, 0), g·max(−o, 0)]``: ``(P, n_obs)`` -> ``(P, 2 n_obs)``."""
    obs = np.asarray(obs, dtype=np.float32)
    g = np.float32(gain)
    zero = np.float32(0.0)
    return np.concatenate([np.maximum(obs, zero) * g, np.maximum(-obs, zero) * g], axis=-1)


def spike_rate(counts: np.ndarray, substeps: int) -> np.ndarray:
    """Rate ``r = Σ_{i<N} s_i / N``: spike counts over the ``N`` sub-steps of one env step."""
    return counts * np.float32(1.0 / substeps)


def decode_discrete(counts: np.ndarray) -> np.ndarray:
    """Discrete action: the output neuron with most spikes (ties -> lowest index): ``(P,)``."""
    return np.argmax(counts, axis=-1)


def decode_continuous(rates: np.ndarray) -> np.ndarray:
    """Continuous action ``a_k = r_k − r_{k+n}`` in ``[-1, 1]`` from ``2n`` output rates."""
    n = rates.shape[-1] // 2
    return rates[..., :n] - rates[..., n:]
