"""Agent settings the tests share."""

CARTPOLE_OBS_SCALE = (2.4, 2.0, 0.21, 2.0)
"""The spiking input scale training gives SNNs on CartPole (the task table's)."""


def cartpole_options(kind: str) -> dict:
    """``make_agent`` settings an SNN of ``kind`` gets on CartPole (per-component input gains)."""
    return {"obs_scale": CARTPOLE_OBS_SCALE} if kind.startswith("snn-") else {}
