"""FasterKernel: the faster family on the run's own lifetimes, the same numbers either way."""

import numpy as np
import pytest

from tests.controllers import balancing_params
from timegen.baselines import make_agent
from timegen.baselines.kernels import (
    CartPoleLifetimes,
    FasterKernel,
    KernelMismatch,
    cartpole_lifetimes,
    cartpole_lifetimes_single,
)
from timegen.baselines.kernels.choice import MAX_INTERVAL


class FakeClock:
    """A clock that each fake kernel advances by its own cost."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _fakes(clock: FakeClock, cost: dict[str, float], calls: list[str], lifespan=(5, 7)):
    def make(name):
        def run(agent, params, horizon, seeds=0):
            calls.append(name)
            clock.now += cost[name]
            n = len(lifespan)
            flags = np.zeros(n, bool)
            return CartPoleLifetimes(np.array(lifespan), flags, flags, flags, np.zeros((4, n)))

        return run

    return {name: make(name) for name in cost}


def test_the_faster_family_is_kept_and_measured_again_ever_less_often():
    clock, calls = FakeClock(), []
    kernel = FasterKernel(_fakes(clock, {"latency": 3.0, "throughput": 1.0}, calls), clock)
    for _ in range(1 + 1 + 2 + 4 + 8):
        kernel("agent", None, 10)
    assert kernel.choice == "throughput"
    assert len(kernel.measurements) == 4  # after 1, then 2, 4, 8 calls of the faster alone
    assert calls.count("latency") == 4
    assert kernel.measurements[0] == {"latency": 3.0, "throughput": 1.0}


def test_a_change_of_the_faster_family_is_followed_at_once():
    clock, calls = FakeClock(), []
    cost = {"latency": 3.0, "throughput": 1.0}
    kernel = FasterKernel(_fakes(clock, cost, calls), clock)
    for _ in range(20):
        kernel("agent", None, 10)
    cost["latency"], cost["throughput"] = 1.0, 3.0  # lifetimes lengthened, say
    for _ in range(64):
        kernel("agent", None, 10)
    assert kernel.choice == "latency"
    assert kernel.interval < MAX_INTERVAL


def test_families_that_disagree_are_a_bug_named_by_field():
    clock, calls = FakeClock(), []
    fakes = _fakes(clock, {"latency": 1.0}, calls, lifespan=(5, 7))
    fakes.update(_fakes(clock, {"throughput": 1.0}, calls, lifespan=(5, 8)))
    with pytest.raises(KernelMismatch, match="lifespan"):
        FasterKernel(fakes, clock)("agent", None, 10)


@pytest.mark.parametrize("kind", ["ann-oja", "snn-stdp"])
def test_the_real_families_give_the_numbers_of_each(kind):
    agent = make_agent(kind, 4, 2, True, "ff", hidden=(8, 8))
    rng = np.random.default_rng(0)
    params = balancing_params(agent) + 0.3 * rng.standard_normal((24, agent.num_params))
    kernel = FasterKernel()
    for seed in range(3):  # measured, then by the choice alone, then measured again
        got = kernel(agent, params, 300, seeds=seed).lifespan
        want = cartpole_lifetimes(agent, params, 300, seeds=seed).lifespan
        np.testing.assert_array_equal(got, want)
        single = cartpole_lifetimes_single(agent, params, 300, seeds=seed)
        np.testing.assert_array_equal(got, single.lifespan)
    assert len(kernel.measurements) == 2


def test_a_family_barely_faster_does_not_replace_the_current_one():
    clock, calls = FakeClock(), []
    cost = {"latency": 1.0, "throughput": 2.0}
    kernel = FasterKernel(_fakes(clock, cost, calls), clock)
    kernel("agent", None, 10)
    cost["throughput"] = 0.95  # 5 % faster: within the margin
    for _ in range(1 + 2):
        kernel("agent", None, 10)
    assert kernel.choice == "latency"
    assert len(kernel.measurements) == 2
    assert kernel.interval == 2  # doubled: the measurement kept the choice
