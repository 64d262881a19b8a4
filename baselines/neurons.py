"""Integrate-and-fire (IF) and leaky integrate-and-fire (LIF) neurons, and the SNN interface.

Paper section Background, Spiking Neurons. Time is measured in sub-steps: each environment
step runs ``substeps`` sub-steps of duration ``dt``. Both membrane equations are integrated
exactly for an input current held constant over a sub-step, so a neuron driven by a constant
current follows the closed-form solution at every sub-step.

Observations enter the network through a front end, the settings' ``encoding``
(:data:`ENCODINGS`; the paper specifies none, these are timegen's choices). The defaults
of :class:`SNNSettings` are the reference SNN: the front end that the pre-registered SNN
screen's gate chose, ``direct-n4-tau2-g1.667`` (``reproduction/snn-screen/gate.json``;
:mod:`timegen.baselines.snn_screen`). ``rate`` (what a settings dict without the field
means, :data:`LEGACY_ENCODING`): :func:`encode_observation`, two
input neurons per observation component, one for its positive and one for its negative
part, each component first divided by its scale (``obs_scale``) so that a small but decisive
value (a nearly balanced pole, |θ| ≈ 0.02 rad) still drives its neuron above threshold.
``direct``: :func:`direct_current`, no input neurons; the scaled observation is the first
hidden layer's presynaptic activity, a current through ``W_1``. ``population``:
:func:`population_current`, :data:`POPULATION_NEURONS` spiking input neurons per component
with triangular tuning curves over the scaled range. Spikes become
actions through :func:`output_score` and :func:`decode_discrete` / :func:`decode_continuous`:
spike counts, with ties (two silent outputs included) broken by the membrane potentials,
never by index. Shapes: ``(P, n)``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from timegen.baselines.numerics import flush_subnormal

NEURONS = ("lif", "if")

ENCODINGS = ("rate", "direct", "population")
"""Observation front ends: ``rate`` (two spiking input neurons per component,
:func:`encode_observation`), ``direct`` (current injection, :func:`direct_current`) and
``population`` (tuned spiking input neurons, :func:`population_current`)."""
POPULATION_NEURONS = 6
"""Input neurons per observation component under ``population`` encoding (K). Even, so that
no centre sits at 0 and a small value's sign shows in its two nearest neurons' currents."""
LEGACY_ENCODING = "rate"
"""The encoding of every checkpoint and run written before the field existed, and so what a
stored settings dict without it means (:func:`stored_settings`); run identities leave it out
at this encoding (:func:`identity_settings`), so those of earlier runs stay exactly as
before."""


@dataclass(frozen=True)
class SNNSettings:
    """Spiking network settings (all explicit, all with defaults)."""

    neuron: str = "lif"
    """``"lif"`` (leaky integrate-and-fire) or ``"if"`` (perfect integrate-and-fire)."""
    substeps: int = 4
    """Sub-steps per environment step; rates are spike counts divided by this."""
    dt: float = 1.0
    """Duration of one sub-step (the time unit of ``tau_*``)."""
    tau_m: float = 2.0
    """Membrane time constant τ_m (the screen's choice; the front end before it had 4)."""
    r_m: float = 1.0
    """Membrane resistance R_m (current -> potential)."""
    v_th: float = 1.0
    """Spike threshold V_th: a neuron spikes when V_m > V_th."""
    v_rest: float = 0.0
    """Resting potential: the initial potential, the LIF fixed point, the reset value."""
    input_gain: float = 5.0 / 3.0
    """Current per unit of scaled observation ``o_k / obs_scale_k`` fed to the first layer:
    under ``rate`` encoding an input neuron at rest spikes, within the N sub-steps of a
    step or over several steps, where ``|o_k| / obs_scale_k`` exceeds about
    ``V_th / (R_m·input_gain)``; the default 5/3 is the screen's choice for ``direct``
    encoding (the screen's docstring says why its gains match; the front end before it had
    ``rate`` at 20)."""
    obs_scale: tuple[float, ...] | None = None
    """Per observation component, the size of its useful range (CartPole: the termination
    thresholds 2.4 and 0.21 for position and angle, 2.0 for the velocities); None: 1 for
    every component. Training fills it in from the env (``timegen.baselines.fitness``)."""
    tau_plus: float = 4.0
    """STDP presynaptic trace time constant τ₊."""
    tau_minus: float = 4.0
    """STDP postsynaptic trace time constant τ₋."""
    encoding: str = "direct"
    """Observation front end, one of :data:`ENCODINGS` (``rate``: two spiking input neurons
    per component; ``direct``: the scaled observation as current through ``W_1``;
    ``population``: :data:`POPULATION_NEURONS` tuned spiking input neurons per component)."""

    def __post_init__(self) -> None:
        if self.neuron not in NEURONS:
            raise ValueError(f"neuron must be one of {NEURONS}, got {self.neuron!r}")
        if self.encoding not in ENCODINGS:
            raise ValueError(f"encoding must be one of {ENCODINGS}, got {self.encoding!r}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {self.substeps!r}")
        for name in ("dt", "tau_m", "tau_plus", "tau_minus"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.obs_scale is not None:
            scale = tuple(float(x) for x in self.obs_scale)
            if not scale or not all(np.isfinite(x) and x > 0 for x in scale):
                raise ValueError(
                    f"obs_scale must be positive finite numbers, one per observation "
                    f"component, got {self.obs_scale!r}"
                )
            object.__setattr__(self, "obs_scale", scale)  # a JSON list becomes a tuple

    def to_dict(self) -> dict:
        """Plain dict of every setting (for checkpoints); ``SNNSettings(**d)`` rebuilds it."""
        d = asdict(self)
        d["obs_scale"] = None if self.obs_scale is None else list(self.obs_scale)
        return d

    @property
    def inputs_per_component(self) -> int:
        """Layer-0 units per observation component: 2 (``rate``), 1 (``direct``: the
        component itself) or :data:`POPULATION_NEURONS` (``population``)."""
        return {"rate": 2, "direct": 1}.get(self.encoding, POPULATION_NEURONS)

    def input_size(self, n_obs: int) -> int:
        """Width of layer 0 for ``n_obs`` observation components."""
        return self.inputs_per_component * n_obs

    def observation_size(self, n_inputs: int) -> int:
        """Inverse of :meth:`input_size`: observation components of a layer 0 that wide."""
        return n_inputs // self.inputs_per_component

    def input_gains(self, n_obs: int) -> np.ndarray:
        """Current per unit of each raw observation component, ``input_gain / obs_scale_k``:
        ``(n_obs,)`` float32."""
        scale = np.ones(n_obs) if self.obs_scale is None else np.asarray(self.obs_scale)
        if scale.shape != (n_obs,):
            raise ValueError(f"obs_scale has {scale.size} components, the observation has {n_obs}")
        return (self.input_gain / scale).astype(np.float32)

    def membrane_coefficients(self) -> tuple[np.float32, np.float32, np.float32]:
        """``(decay, gain, bias)`` with ``V(t+dt) = decay·V(t) + gain·I + bias`` for this neuron."""
        if self.neuron == "if":
            return np.float32(1.0), np.float32(self.dt * self.r_m / self.tau_m), np.float32(0.0)
        e = np.exp(-self.dt / self.tau_m)
        return np.float32(e), np.float32(self.r_m * (1.0 - e)), np.float32(self.v_rest * (1.0 - e))


def stored_settings(settings: dict) -> dict:
    """An SNN's settings as read from a checkpoint or run file, made explicit: a stored dict
    without ``encoding`` was written at :data:`LEGACY_ENCODING` (before the field existed,
    or while it was left out there). An ANN's empty dict stays empty."""
    if not settings or "encoding" in settings:
        return dict(settings)
    return {**settings, "encoding": LEGACY_ENCODING}


def identity_settings(settings: dict) -> dict:
    """``settings`` as a run identity holds them: without ``encoding`` at
    :data:`LEGACY_ENCODING`, as every run at that encoding was identified before the reference
    front end changed, so those runs still resume."""
    if settings.get("encoding") != LEGACY_ENCODING:
        return dict(settings)
    return {k: v for k, v in settings.items() if k != "encoding"}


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


def encode_observation(obs: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """Input currents ``[g_k·max(o_k, 0), g_k·max(−o_k, 0)]``: ``(P, n_obs)`` -> ``(P, 2 n_obs)``.

    The ``rate`` front end (two-neuron rate coding): input neuron ``k`` integrates
    ``g_k·max(o_k, 0)``, neuron ``n_obs + k`` integrates ``g_k·max(−o_k, 0)``, each with the
    configured membrane equation, spiking and resetting like any neuron. The paper gives no
    encoding; this one is timegen's.

    ``gains``: ``(n_obs,)`` float32 from :meth:`SNNSettings.input_gains` (``input_gain /
    obs_scale_k``).
    """
    obs = np.asarray(obs, dtype=np.float32)
    g = np.asarray(gains, dtype=np.float32)
    zero = np.float32(0.0)
    return np.concatenate([np.maximum(obs, zero) * g, np.maximum(-obs, zero) * g], axis=-1)


def direct_current(obs: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """Direct current injection: layer-0 activity ``a_k = g_k·o_k``: ``(P, n_obs)`` -> same.

    ``g_k = input_gain / obs_scale_k`` (:meth:`SNNSettings.input_gains`), so ``a_k`` is the
    scaled observation ``o_k / obs_scale_k`` times ``input_gain``, signed. There is no input
    spiking layer: at every sub-step the first hidden layer integrates ``I = W_1 a`` (the
    same ``a`` each sub-step of an env step). The paper gives no encoding; this one is
    timegen's. Where a rule reads presynaptic activity, ``a`` stands in for the spikes:
    rate rules see the rate ``Σ_{i<N} a / N`` (= ``a`` up to rounding), STDP the
    "spike" ``a`` and its trace ``x₊``.
    """
    return np.asarray(obs, dtype=np.float32) * np.asarray(gains, dtype=np.float32)


def population_constants(input_gain: float) -> tuple[np.float32, np.float32, np.ndarray]:
    """``(G, 1/w, G·c)`` of :func:`population_current`: float32 ``G``, ``1/w = (K − 1)/2``
    and the K centres ``G·c_j`` ``(K,)``."""
    k = POPULATION_NEURONS
    centres = -1.0 + 2.0 * np.arange(k) / (k - 1)
    g = np.float32(input_gain)
    return g, np.float32((k - 1) / 2.0), (float(input_gain) * centres).astype(np.float32)


def population_current(obs: np.ndarray, gains: np.ndarray, input_gain: float) -> np.ndarray:
    """Population coding: K tuned input neurons per component: ``(P, n_obs)`` -> ``(P, K n_obs)``.

    ``I_{k,j} = G·max(0, 1 − |z_k − c_j| / w)`` for component ``k`` and neuron ``j < K``
    (index ``k·K + j``), with ``z_k = clip(o_k / obs_scale_k, −1, 1)`` the scaled
    observation, ``G`` = ``input_gain``, centres ``c_j = −1 + 2j/(K − 1)`` evenly over the
    scaled range and width ``w = 2/(K − 1)`` (neighbouring curves cross at half height;
    K = :data:`POPULATION_NEURONS`). Computed as ``max(0, G − |u_k − G·c_j|·(1/w))`` with
    ``u_k = clip(g_k o_k, −G, G)`` (``g_k = G/obs_scale_k``), the same float32 operations
    as the kernels. The input neurons then integrate, spike and reset like any neuron. The
    paper gives no encoding; this one is timegen's. Triangular rather than Gaussian tuning
    curves: the same overlap, and exact float32 arithmetic in numpy and the compiled kernels
    (an ``exp`` may differ in its last bit between the two).
    """
    g, inv_w, centres = population_constants(input_gain)
    u = np.clip(direct_current(obs, gains), -g, g)
    current = np.maximum(np.float32(0.0), g - np.abs(u[..., None] - centres) * inv_w)
    return current.reshape(*u.shape[:-1], -1)


def input_currents(obs: np.ndarray, gains: np.ndarray, settings: SNNSettings) -> np.ndarray:
    """Layer 0's input for one env step under ``settings.encoding`` (:data:`ENCODINGS`): the
    input neurons' currents (``rate``, :func:`encode_observation`; ``population``,
    :func:`population_current`) or the injected activity (``direct``,
    :func:`direct_current`)."""
    if settings.encoding == "direct":
        return direct_current(obs, gains)
    if settings.encoding == "population":
        return population_current(obs, gains, settings.input_gain)
    return encode_observation(obs, gains)


def spike_rate(counts: np.ndarray, substeps: int) -> np.ndarray:
    """Rate ``r = Σ_{i<N} s_i / N``: spike counts over the ``N`` sub-steps of one env step."""
    return counts * np.float32(1.0 / substeps)


TIE_WEIGHT = np.float32(0.5)
"""Weight of the membrane term in :func:`output_score`: the term stays within (−½, ½), so
it only breaks ties between spike counts."""


def output_score(counts: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Output neuron score ``s_k = n_k + ½·V_k / (1 + |V_k|)``.

    ``n_k``: spikes of output neuron k in this env step; ``V_k``: its membrane potential at
    the last sub-step *before* the reset (for a neuron that just fired, the potential that
    crossed the threshold). The membrane term lies in (−½, ½), so a neuron with more spikes
    always scores higher, and among equal counts the one driven harder wins: two silent
    outputs by which is closer to firing, two saturated ones (firing every sub-step) by
    which crossed the threshold further. Float32, the same operations in the numpy
    reference and both kernels.
    """
    one = np.float32(1.0)
    return counts + TIE_WEIGHT * (v / (one + np.abs(v)))


def decode_discrete(score: np.ndarray) -> np.ndarray:
    """Discrete action: the output neuron with the highest :func:`output_score`: ``(P,)``."""
    return np.argmax(score, axis=-1)


def decode_continuous(score: np.ndarray, substeps: int) -> np.ndarray:
    """Continuous action ``a_k = (s_k − s_{k+n}) / (N + 1)`` in (−1, 1) from ``2n`` scores.

    ``s`` is :func:`output_score`, ``N`` the sub-steps per env step: spike-count differences
    in units of the most spikes a neuron can fire, refined by the membrane potentials.
    """
    n = score.shape[-1] // 2
    return (score[..., :n] - score[..., n:]) * np.float32(1.0 / (substeps + 1))
