"""An uncapped evaluation that reaches max_lifetime = 10,000,000 steps, against a naive loop.

Run: ``pytest benchmarks/test_scoring.py --benchmark-enable``

- ``test_naive_loop_snn_stdp``: Gymnasium's ``CartPoleEnv`` stepped in Python with
  timegen's numpy reference ``snn-stdp`` agent (one lifetime), for ``NAIVE_STEPS`` steps;
  its time projected to 10M steps is the baseline.
- ``test_evaluate_10m_steps_snn_stdp``: :func:`timegen.evaluate.evaluate` of one uncapped
  lifetime of a balancing ``snn-stdp`` ff (4 sub-steps; the hand-wired balancer of
  ``tests/controllers.py``, STDP computed every step), censored at 10,000,000.
  Target: under 60 s on 2 cores.
"""

from __future__ import annotations

import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from tests.controllers import balancing_params
from timegen.baselines import make_agent
from timegen.evaluate import evaluate

LIFETIME = 10_000_000
NAIVE_STEPS = 2_000


def _balancer():
    agent = make_agent("snn-stdp", 4, 2, True)
    agent.set_params(balancing_params(agent))
    return agent


def _naive(agent, steps):
    env = CartPoleEnv()
    obs, _ = env.reset(seed=0)
    agent.reset(0)
    for _ in range(steps):
        obs, _, terminated, _, _ = env.step(agent.act(obs))
        assert not terminated


@pytest.mark.benchmark(group="evaluate-10M")
def test_naive_loop_snn_stdp(benchmark):
    agent = _balancer()
    benchmark.extra_info["items"] = NAIVE_STEPS
    benchmark.pedantic(_naive, args=(agent, NAIVE_STEPS), rounds=3, iterations=1)
    projected = benchmark.stats.stats.median * LIFETIME / NAIVE_STEPS
    benchmark.extra_info["projected_seconds_for_10M"] = projected
    print(f"\nnaive loop projected to 10M steps: {projected:,.0f} s")


@pytest.mark.benchmark(group="evaluate-10M")
def test_evaluate_10m_steps_snn_stdp(benchmark):
    agent = _balancer()
    evaluate(agent, "timegen/CartPole-v1", 400, episodes=1, max_lifetime=1000)  # compile
    result = {}

    def run():
        result["table"] = evaluate(agent, "timegen/CartPole-v1", 400, 1, max_lifetime=LIFETIME)

    benchmark.extra_info.update(items=LIFETIME, baseline="test_naive_loop_snn_stdp")
    benchmark.pedantic(run, rounds=1, iterations=1)
    row = result["table"].iloc[0]
    assert row["lifespan"] == LIFETIME and row["censored"]
    print(f"\n10M-step uncapped lifetime: {benchmark.stats.stats.median:.1f} s (target < 60 s)")
