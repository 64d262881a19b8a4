"""Parameters in their own units: how the evolved vector θ becomes a network (work in progress)."""

from __future__ import annotations

PARAMETER_MAP = "timegen-units/2"
"""Version of the θ -> value mapping; checkpoints record it (format 2)."""
