"""One long CartPole lifetime: the latency kernel against the throughput kernel at P = 1.

Run: ``pytest benchmarks/test_kernels_single.py --benchmark-enable``

- ``test_single_10m[snn-stdp]``: a 10,000,000-step uncapped lifetime (``horizon=None``) of
  the hand-wired balancer (``tests/controllers.py``) as ``snn-stdp`` ff (LIF, 4
  sub-steps) in :func:`~timegen.baselines.kernels.cartpole_lifetimes_single`; the
  target is under 60 s (``extra_info["target_s"]``).
- ``test_throughput_p1[kind]`` / ``test_single_p1[kind]``: the same shorter lifetime in the
  throughput kernel (``cartpole_lifetimes``, P = 1) and in the latency kernel; the ratio
  printed by ``benchmarks/conftest.py`` is the speed-up, measured in the same run.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.controllers import balancing_params
from timegen.baselines import cartpole_lifetimes, make_agent
from timegen.baselines.kernels import cartpole_lifetimes_single

LONG = 10_000_000
SHORT = {"snn-stdp": 300_000, "ann-abcd": 500_000, "ann-oja": 500_000}
TARGET = {"snn-stdp": 7.7, "ann-abcd": 4.0, "ann-oja": 4.0}
"""Speed-ups wanted over the throughput kernel at P = 1 (snn-stdp: what 10M steps in 60 s
needs at its ~22k steps/s)."""


def _balancer(kind: str):
    agent = make_agent(kind, 4, 2, True, "ff")  # SNNs: LIF, 4 sub-steps (defaults)
    params = balancing_params(agent)[None]
    cartpole_lifetimes(agent, params, horizon=10)  # compile / load the caches
    cartpole_lifetimes_single(agent, params, horizon=10)
    return agent, params


def _run(fn, agent, params, steps):
    def run():
        res = fn(agent, params, horizon=None, max_lifetime=steps, seeds=0)
        assert res.lifespan[0] == steps and res.truncated[0]

    return run


@pytest.mark.benchmark(group="single-lifetime")
@pytest.mark.parametrize("kind", ["snn-stdp"])
def test_single_10m(benchmark, kind):
    agent, params = _balancer(kind)
    benchmark.extra_info.update(items=LONG, target_s=60.0)
    benchmark.pedantic(_run(cartpole_lifetimes_single, agent, params, LONG), rounds=1)


@pytest.mark.benchmark(group="single-lifetime")
@pytest.mark.parametrize("kind", list(SHORT))
def test_throughput_p1(benchmark, kind):
    agent, params = _balancer(kind)
    benchmark.extra_info["items"] = SHORT[kind]
    benchmark.pedantic(_run(cartpole_lifetimes, agent, params, SHORT[kind]), rounds=1)


@pytest.mark.benchmark(group="single-lifetime")
@pytest.mark.parametrize("kind", list(SHORT))
def test_single_p1(benchmark, kind):
    agent, params = _balancer(kind)
    benchmark.extra_info.update(
        items=SHORT[kind], baseline=f"test_throughput_p1[{kind}]", target=TARGET[kind]
    )
    benchmark.pedantic(_run(cartpole_lifetimes_single, agent, params, SHORT[kind]), rounds=3)


def test_balancer_steps_are_exact():
    """Sanity: the benchmark individuals survive, so the step counts are exact."""
    agent, params = _balancer("snn-stdp")
    assert np.all(cartpole_lifetimes_single(agent, params, 20_000).truncated)
