"""Agent settings the tests share."""

CARTPOLE_OBS_SCALE = (2.4, 2.0, 0.21, 2.0)
"""The spiking input scale training gives SNNs on CartPole (the task table's)."""


PRE_SCREEN = {"encoding": "rate", "tau_m": 4.0, "input_gain": 20.0}
"""The SNN front end before the screen (``snn_screen.TODAY``; 4 sub-steps as now): the tests
computed by hand for two-neuron rate coding, and the hand-wired rate and population
balancers, were written at it."""


def pre_screen(kind: str) -> dict:
    """``make_agent`` settings of :data:`PRE_SCREEN` for an SNN of ``kind``; none for an ANN."""
    return dict(PRE_SCREEN) if kind.startswith("snn-") else {}


def cartpole_options(kind: str) -> dict:
    """``make_agent`` settings an SNN of ``kind`` gets on CartPole (per-component input gains)."""
    return {"obs_scale": CARTPOLE_OBS_SCALE} if kind.startswith("snn-") else {}
