"""The reference agents learn CartPole with the default ES recipe (P = 64).

Budgets and the full table are in BENCHMARKS.md ("Learning table"). The fast tests run one
ANN and one SNN kind at H = 200, one seed; the whole table (every kind × ff/rnn × seeds
0-2 at H = 200, and four kinds at H = 800) is behind ``-m slow``.
"""

from __future__ import annotations

import pytest

from timegen.baselines import AGENTS
from timegen.baselines.agent_training import TrainConfig
from timegen.baselines.learning import first_generation

FAST_BUDGET = {"ann-oja": 60, "snn-stdp": 100}
"""Generations allowed to reach mean fitness 195 at H = 200, seed 0 (measured: 16 and 45)."""


def _first(kind: str, topology: str, seed: int, horizon: int, target: float, budget: int):
    config = TrainConfig(agent=kind, horizon=horizon, topology=topology, seed=seed,
                         generations=budget)  # fmt: skip
    return first_generation(config, target)


@pytest.mark.parametrize("kind", list(FAST_BUDGET))
def test_learns_cartpole_at_h200(kind):
    result = _first(kind, "ff", 0, 200, 195.0, FAST_BUDGET[kind])
    assert result.first is not None, (
        f"{kind} ff seed 0: mean fitness never reached 195 in {FAST_BUDGET[kind]} generations "
        f"(best mean {max(result.means):.1f})"
    )


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(AGENTS))
@pytest.mark.parametrize("topology", ["ff", "rnn"])
def test_learning_table_h200(kind, topology):
    """Every ANN cell within 100 generations; every SNN configuration in 2 of 3 seeds."""
    reached = [_first(kind, topology, s, 200, 195.0, 100).first for s in (0, 1, 2)]
    print(f"{kind} {topology}: first generations {reached}")
    need = 3 if kind.startswith("ann-") else 2
    assert sum(r is not None for r in reached) >= need, reached


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["ann-oja", "ann-abcd", "snn-stdp", "snn-oja"])
def test_learning_table_h800(kind):
    """Mean fitness >= 0.95·H at H = 800 within 300 generations in at least 2 of 3 seeds."""
    reached = [_first(kind, "ff", s, 800, 760.0, 300).first for s in (0, 1, 2)]
    print(f"{kind} ff H=800: first generations {reached}")
    assert sum(r is not None for r in reached) >= 2, reached
