"""Shared fixtures: every agent kind x topology (x neuron for SNNs)."""

import pytest

from timegen.baselines import AGENTS


def configurations() -> list[tuple[str, str, str | None]]:
    """``(kind, topology, neuron)`` for every agent configuration."""
    out = []
    for kind, cls in AGENTS.items():
        for topology in ("ff", "rnn"):
            for neuron in ("lif", "if") if cls.family == "snn" else (None,):
                out.append((kind, topology, neuron))
    return out


CONFIGS = configurations()
CONFIG_IDS = [f"{k}-{t}" + (f"-{n}" if n else "") for k, t, n in CONFIGS]


@pytest.fixture(params=CONFIGS, ids=CONFIG_IDS)
def agent_config(request) -> tuple[str, str, str | None]:
    """One ``(kind, topology, neuron)`` configuration."""
    return request.param
