"""Steps per second of the CartPole kernels on a hand-wired balancer, one line of JSON.

Run it with two installs (e.g. an old commit in its own venv and this checkout) in
alternation to compare code versions on the same machine in one session:

    for i in 1 2 3; do old/bin/python benchmarks/kernel_steps.py old; \\
        .venv/bin/python benchmarks/kernel_steps.py new; done

Per kind: (latency kernel, one 10⁶-step lifetime; throughput kernel, P = 64 × 20,000 steps)
in millions of steps per second, after a compiling call.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' fixtures
from tests.controllers import balancing_params
from timegen.baselines import make_agent
from timegen.baselines.kernels import cartpole_lifetimes, cartpole_lifetimes_single


def steps_per_second(kind: str) -> tuple[float, float]:
    """(latency, throughput) M steps/s of ``kind`` ff with default settings."""
    agent = make_agent(kind, 4, 2, True)
    one = balancing_params(agent)
    population = np.stack([one] * 64)
    cartpole_lifetimes_single(agent, one, None, max_lifetime=1000)  # compile
    cartpole_lifetimes(agent, population, None, max_lifetime=1000)
    start = time.perf_counter()
    single = cartpole_lifetimes_single(agent, one, None, max_lifetime=1_000_000)
    latency = single.lifespan.sum() / (time.perf_counter() - start) / 1e6
    start = time.perf_counter()
    many = cartpole_lifetimes(agent, population, None, max_lifetime=20_000)
    throughput = many.lifespan.sum() / (time.perf_counter() - start) / 1e6
    return round(float(latency), 3), round(float(throughput), 3)


if __name__ == "__main__":
    label = sys.argv[1] if len(sys.argv) > 1 else "this"
    print(label, json.dumps({k: steps_per_second(k) for k in ("snn-stdp", "snn-oja", "ann-oja")}))
