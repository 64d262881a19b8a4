"""Shared fixtures: every agent kind x topology (x neuron for SNNs).

The default run covers every kind with both topologies, and both neurons of each SNN kind
(one per topology, alternating from kind to kind, so each neuron also meets each topology);
the other SNN (topology, neuron) pairs are marked ``slow`` and ``configs`` (``.ci/run`` runs
them with ``pytest -m configs``)."""

import pytest

from timegen.baselines import AGENTS
from timegen.baselines.neurons import NEURONS


def configurations() -> list[tuple[str, str, str | None]]:
    """``(kind, topology, neuron)`` for every agent configuration."""
    out = []
    for kind, cls in AGENTS.items():
        for topology in ("ff", "rnn"):
            for neuron in NEURONS if cls.family == "snn" else (None,):
                out.append((kind, topology, neuron))
    return out


def covered_by_default(kind: str, topology: str, neuron: str | None) -> bool:
    """True for the configurations of the default run (every ANN one; per SNN kind, one
    neuron per topology, the first kind's ff taking ``NEURONS[0]``)."""
    if neuron is None:
        return True
    snn_kinds = [k for k, cls in AGENTS.items() if cls.family == "snn"]
    turn = snn_kinds.index(kind) + ("ff", "rnn").index(topology)
    return neuron == NEURONS[turn % len(NEURONS)]


CONFIGS = configurations()
CONFIG_IDS = [f"{k}-{t}" + (f"-{n}" if n else "") for k, t, n in CONFIGS]
CONFIG_PARAMS = [
    c if covered_by_default(*c) else pytest.param(c, marks=[pytest.mark.slow, pytest.mark.configs])
    for c in CONFIGS
]


@pytest.fixture(params=CONFIG_PARAMS, ids=CONFIG_IDS)
def agent_config(request) -> tuple[str, str, str | None]:
    """One ``(kind, topology, neuron)`` configuration."""
    return request.param
