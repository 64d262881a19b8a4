"""Plastic agent + CartPole steps per second: the numba kernel against a naive Python loop.

Run: ``pytest benchmarks/test_agents.py --benchmark-enable``

- ``test_naive_loop_ann_oja``: one Gymnasium ``CartPoleEnv`` stepped in Python with one
  textbook numpy Oja 4-32-32-2 ANN (``np.tanh(W @ x)``, ``np.outer``), the loop a user
  would write first; the baseline of every ratio (targets: ``ann-oja`` ff x100,
  ``snn-stdp`` ff 1M agent-steps/s).
- ``test_numpy_reference_batched``: timegen's numpy reference agent batched over 64.
- ``test_kernel[...]``: whole lifetimes of a population in compiled code on all cores, in
  either kernel: ``block`` (:func:`timegen.baselines.cartpole_lifetimes`, individuals
  innermost in vectorised blocks) or ``single``
  (:func:`timegen.baselines.kernels_single.cartpole_lifetimes_single`, one individual per
  thread; sparse for SNNs). Training and evaluation use whichever is faster
  (``fastest_cartpole_lifetimes``: ANNs above 16 individuals ``block``, else ``single``).
  Individuals are the hand-wired balancers of ``timegen.baselines.controllers`` (rule
  coefficients zero: plasticity is computed but changes nothing), so every lifetime lasts
  the horizon and the step count is exact. FLOP rates count the dense work (for the sparse
  SNN kernel: what a dense kernel would have computed).
- ``test_float32_gemm``: the machine's float32 matrix-multiply rate (numpy/BLAS, all cores),
  the peak against which each kernel's FLOP rate is reported.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from timegen.baselines import cartpole_lifetimes, make_agent
from timegen.baselines.controllers import balancing_params
from timegen.baselines.kernels_single import cartpole_lifetimes_single

NAIVE_STEPS = 3_000
NAIVE = "test_naive_loop_ann_oja"
GEMM = "test_float32_gemm"
GEMM_N = 1024


def agents_table(rates: dict[str, tuple[float, dict]]) -> list[str]:
    """The agents table: steps/s, speed-up over the naive loop, FLOP rate vs GEMM."""
    if NAIVE not in rates or GEMM not in rates:
        return []
    naive = rates[NAIVE][0]
    peak = rates[GEMM][0] * rates[GEMM][1]["flops_per_item"]
    lines = [f"float32 GEMM ({GEMM_N}^3, numpy/BLAS): {peak / 1e9:.1f} GFLOP/s"]
    for name, (items, extra) in rates.items():
        if name == GEMM:
            continue
        line = f"{name:36s} {items:12,.0f} agent-steps/s  x{items / naive:7.1f} vs naive"
        if "flops_per_item" in extra:
            flops = items * extra["flops_per_item"]
            line += f"  {flops / 1e9:6.2f} GFLOP/s = {flops / peak:5.1%} of GEMM"
        lines.append(line)
    return lines


@pytest.fixture(scope="module", autouse=True)
def _agents_table(end_of_run_section):
    end_of_run_section("timegen-agents-table", "timegen agents (same run)", agents_table)


class NaiveOjaAgent:
    """A textbook numpy Oja ANN, one individual: the peer of the naive loop."""

    def __init__(self, rng: np.random.Generator, sizes=(4, 32, 32, 2), alpha=0.01):
        self.w = [rng.normal(0, 1 / np.sqrt(a), (b, a)) for a, b in itertools.pairwise(sizes)]
        self.alpha = alpha

    def act(self, obs: np.ndarray) -> int:
        x = obs
        for k, w in enumerate(self.w):
            y = np.tanh(w @ x)
            self.w[k] = (1 - self.alpha) * w + self.alpha * np.outer(y, x - w.T @ y)
            x = y
        return int(np.argmax(x))


def _naive_loop(steps: int) -> None:
    env = CartPoleEnv()
    agent = NaiveOjaAgent(np.random.default_rng(0))
    obs, _ = env.reset(seed=0)
    for _ in range(steps):
        obs, _, terminated, _, _ = env.step(agent.act(obs))
        if terminated:
            obs, _ = env.reset()


@pytest.mark.benchmark(group="agents-cartpole")
def test_naive_loop_ann_oja(benchmark):
    benchmark.extra_info["items"] = NAIVE_STEPS
    benchmark.pedantic(_naive_loop, args=(NAIVE_STEPS,), rounds=3, iterations=1)


@pytest.mark.benchmark(group="agents-cartpole")
def test_numpy_reference_batched(benchmark):
    agent = make_agent("ann-oja", 4, 2, True)
    params = np.tile(balancing_params(agent), (64, 1))
    obs = np.zeros((64, 4), np.float32)

    def run():
        agent.set_params(params)
        for _ in range(100):
            agent.act(obs)

    benchmark.extra_info["items"] = 64 * 100
    benchmark.pedantic(run, rounds=3, iterations=1)


def flops_per_step(agent) -> int:
    """Floating point operations of one agent step (forward + rule), counted per synapse."""
    n_syn = sum(r * c for r, c in (g.shape for g in agent.layout.groups))
    rule = {"static": 0, "hebbian": 4, "oja": 7, "abcd": 9, "stdp": 6}[agent.rule]
    if agent.snn is None:
        return n_syn * (2 + rule)
    k = agent.snn.substeps
    if agent.rule == "stdp":
        return n_syn * (2 + rule) * k
    return n_syn * (2 * k + rule)


KERNELS = {"block": cartpole_lifetimes, "single": cartpole_lifetimes_single}
KERNEL_CASES = [
    (kernel, kind, topology, pop)
    for kernel in KERNELS
    for kind in ("ann-oja", "ann-abcd", "snn-stdp", "snn-oja")
    for topology in ("ff", "rnn")
    for pop in (64, 256)
]


@pytest.mark.benchmark(group="agents-cartpole")
@pytest.mark.parametrize(("kernel", "kind", "topology", "pop"), KERNEL_CASES)
def test_kernel(benchmark, kernel, kind, topology, pop):
    agent = make_agent(kind, 4, 2, True, topology)  # SNNs: LIF, 4 sub-steps (defaults)
    params = np.tile(balancing_params(agent), (pop, 1))
    horizon = 2_000 if agent.snn is None else 1_000
    lifetimes = KERNELS[kernel]
    lifetimes(agent, params[:2], horizon=10)  # compile / load the cache

    def run():
        res = lifetimes(agent, params, horizon=horizon, seeds=list(range(pop)))
        assert (res.lifespan == horizon).all()

    benchmark.extra_info.update(items=pop * horizon, flops_per_item=flops_per_step(agent))
    benchmark.pedantic(run, rounds=3, iterations=1)


@pytest.mark.benchmark(group="agents-cartpole")
def test_float32_gemm(benchmark):
    rng = np.random.default_rng(0)
    a = rng.random((GEMM_N, GEMM_N), dtype=np.float32)
    b = rng.random((GEMM_N, GEMM_N), dtype=np.float32)
    benchmark.extra_info.update(items=1, flops_per_item=2 * GEMM_N**3)
    benchmark.pedantic(np.dot, args=(a, b), rounds=10, iterations=1, warmup_rounds=1)
