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
  (:func:`timegen.baselines.kernels.cartpole_lifetimes_single`, one individual per
  thread; sparse for SNNs). Training and evaluation use whichever is faster
  (``fastest_cartpole_lifetimes``: ANNs above 16 individuals ``block``, else ``single``).
  Individuals are the hand-wired balancers of ``tests/controllers.py`` (rule
  coefficients zero: plasticity is computed but changes nothing), so every lifetime lasts
  the horizon and the step count is exact. FLOP rates count the dense work (for the sparse
  SNN kernel: what a dense kernel would have computed).
- ``test_targets_interleaved``: the two targets measured with each kernel round next to a
  naive-loop round (median of the per-round ratios), robust to the machine's speed drifting
  between benchmarks; run it with ``-s`` to see its report.
- ``test_float32_gemm``: the machine's float32 matrix-multiply rate (numpy/BLAS, all cores),
  the peak against which each kernel's FLOP rate is reported.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.controllers import balancing_params
from tests.naive import naive_loop
from timegen.baselines import cartpole_lifetimes, make_agent
from timegen.baselines.kernels import cartpole_lifetimes_single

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


@pytest.mark.benchmark(group="agents-cartpole")
def test_naive_loop_ann_oja(benchmark):
    benchmark.extra_info["items"] = NAIVE_STEPS
    benchmark.pedantic(naive_loop, args=(NAIVE_STEPS,), rounds=3, iterations=1)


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


def kernel_case(kernel: str, kind: str, topology: str, pop: int):
    """``(run, agent_steps, agent)``: one round of whole lifetimes of ``pop`` hand-wired
    balancers (every lifetime lasts the horizon), compiled and warmed up."""
    agent = make_agent(kind, 4, 2, True, topology)  # SNNs: LIF, 4 sub-steps (defaults)
    params = np.tile(balancing_params(agent), (pop, 1))
    horizon = 2_000 if agent.snn is None else 1_000
    lifetimes = KERNELS[kernel]
    lifetimes(agent, params[:2], horizon=10)  # compile / load the cache

    def run():
        res = lifetimes(agent, params, horizon=horizon, seeds=list(range(pop)))
        assert (res.lifespan == horizon).all()

    return run, pop * horizon, agent


@pytest.mark.benchmark(group="agents-cartpole")
@pytest.mark.parametrize(("kernel", "kind", "topology", "pop"), KERNEL_CASES)
def test_kernel(benchmark, kernel, kind, topology, pop):
    run, steps, agent = kernel_case(kernel, kind, topology, pop)
    benchmark.extra_info.update(items=steps, flops_per_item=flops_per_step(agent))
    benchmark.pedantic(run, rounds=3, iterations=1)


TARGETS = {  # (kernel, kind, topology, pop): (x naive loop, agent-steps/s), None: no target
    ("block", "ann-oja", "ff", 64): (100, None),
    ("block", "ann-oja", "ff", 256): (100, None),
    ("single", "snn-stdp", "ff", 64): (None, 1e6),
    ("single", "snn-stdp", "ff", 256): (None, 1e6),
}


def test_targets_interleaved(rounds: int = 9):
    """The two targets of the reference agents, each kernel round next to a naive-loop round.

    ``test_kernel`` and ``test_naive_loop_ann_oja`` time their rounds seconds to minutes
    apart, and this machine's speed drifts by up to 2x in that time, which lands on one side
    of the ratio only. Here every round runs the naive loop and then each headline kernel
    (the kernel ``fastest_cartpole_lifetimes`` picks for it), so each ratio compares the two
    under the same load. Reports the median over ``rounds`` of each round's ratio and rate.
    """
    cases = {key: kernel_case(*key)[:2] for key in TARGETS}
    naive_loop(300)  # warm up
    naive, rates = [], {key: [] for key in cases}
    for _ in range(rounds):
        start = time.perf_counter()
        naive_loop(NAIVE_STEPS)
        naive.append(NAIVE_STEPS / (time.perf_counter() - start))
        for key, (run, steps) in cases.items():
            start = time.perf_counter()
            run()
            rates[key].append(steps / (time.perf_counter() - start))
    naive_rates = np.array(naive)
    print(f"\nnaive loop: median {np.median(naive_rates):,.0f} agent-steps/s over {rounds} rounds")
    for key, values in rates.items():
        values = np.array(values)
        ratios = values / naive_rates
        line = (
            f"{'-'.join(map(str, key)):26s} median {np.median(values):12,.0f} agent-steps/s, "
            f"x{np.median(ratios):6.1f} naive (rounds: x{ratios.min():.0f} to x{ratios.max():.0f})"
        )
        speedup, rate = TARGETS[key]
        if speedup is not None:
            line += f"  target x{speedup}: " + ("OK" if np.median(ratios) >= speedup else "BELOW")
        if rate is not None:
            line += f"  target {rate:,.0f}/s: " + ("OK" if np.median(values) >= rate else "BELOW")
        print(line)


@pytest.mark.benchmark(group="agents-cartpole")
def test_float32_gemm(benchmark):
    rng = np.random.default_rng(0)
    a = rng.random((GEMM_N, GEMM_N), dtype=np.float32)
    b = rng.random((GEMM_N, GEMM_N), dtype=np.float32)
    benchmark.extra_info.update(items=1, flops_per_item=2 * GEMM_N**3)
    benchmark.pedantic(np.dot, args=(a, b), rounds=10, iterations=1, warmup_rounds=1)


def test_kernel_ratios():
    """Each kind's ratio to the naive loop, one thread, CPU time (the regression guard's
    measure, ``tests/baselines/test_kernel_speed.py``); run with ``-s`` to see them."""
    from tests.baselines.test_kernel_speed import RECORDED
    from tests.kernel_speed import CASES, ratios

    measured = ratios(CASES, rounds=5)
    print("\nkernel / naive loop, one thread, CPU time (recorded in the guard):")
    for name, value in measured.items():
        print(f"  {name:30s} x{value:6.1f}   (recorded x{RECORDED[name]})")
