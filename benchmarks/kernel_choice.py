"""The kernel families on the ES trainer's own populations: latency, throughput, FasterKernel.

For each screen front end, a population of 64 candidates around a trained SNN screen
agent (``runs/<front end>-g300x3-h800-s0/agent_mean.npz``, σ = 0.1: the late generations,
where nearly every lifetime reaches H and most of a run's compute goes) and around θ₀ (the
first generations, lifetimes of 10-100 steps), 3 lifetimes each at H = 800, as
``AgentFitness`` evaluates them. Prints CPU seconds per generation of each family and of
:class:`~timegen.baselines.kernels.FasterKernel` over ``--generations`` calls in a row.

    python benchmarks/kernel_choice.py rate-n16-tau2-g20 population-n4-tau8-g4 --threads 1
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba
import numpy as np

from timegen.baselines.agent_training import TrainConfig, initial_mean
from timegen.baselines.checkpoint import load_checkpoint
from timegen.baselines.kernels import FasterKernel, cartpole_lifetimes, cartpole_lifetimes_single
from timegen.baselines.snn_screen import AGENT, front_end_named

ROOT = Path(__file__).resolve().parents[1]
SCREEN = ROOT / "reproduction" / "snn-screen" / "runs"
HORIZON, POPULATION, EPISODES, SIGMA = 800, 64, 3, 0.1


def populations(name: str) -> dict[str, tuple[object, np.ndarray]]:
    """``{"trained": ..., "initial": ...}``: (agent, candidates) of front end ``name``."""
    fe = front_end_named(name)
    config = TrainConfig(agent=AGENT, env="timegen/CartPole-v1", horizon=HORIZON,
                         encoding=fe.encoding, substeps=fe.substeps, tau_m=fe.tau_m,
                         input_gain=fe.input_gain, episodes=EPISODES)  # fmt: skip
    fitness = config.fitness()
    rng = np.random.default_rng(0)
    noise = SIGMA * rng.standard_normal((POPULATION, fitness.num_params))
    out = {"initial": (fitness.agent, initial_mean(fitness, 0) + noise)}
    trained = SCREEN / f"{name}-g300x3-h{HORIZON}-s0" / "agent_mean.npz"
    if trained.is_file():
        out["trained"] = (fitness.agent, load_checkpoint(trained).params + noise)
    return out


def seconds_per_generation(run, agent, params, generations: int) -> float:
    """CPU seconds of one generation (3 lifetimes per candidate), averaged."""
    start = time.process_time()
    for g in range(generations):
        for e in range(EPISODES):
            run(agent, params, HORIZON, seeds=1000 * g + e)
    return (time.process_time() - start) / generations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("front_ends", nargs="+", help="screen front ends, e.g. rate-n4-tau4-g20")
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    numba.set_num_threads(args.threads)
    for name in args.front_ends:
        for stage, (agent, params) in populations(name).items():
            runs = {"latency": cartpole_lifetimes_single, "throughput": cartpole_lifetimes,
                    "faster": FasterKernel()}  # fmt: skip
            for run in runs.values():
                run(agent, params[:2], 10)  # compile (and FasterKernel's first measurement)
            runs["faster"] = FasterKernel()
            cost = {k: seconds_per_generation(r, agent, params, args.generations)
                    for k, r in runs.items()}  # fmt: skip
            shown = "  ".join(f"{k} {v:.3f}s" for k, v in cost.items())
            best = min(cost["latency"], cost["throughput"])
            chose = runs["faster"]
            print(f"{name:28s} {stage:8s} {shown}  faster/best {cost['faster'] / best:.2f}"
                  f"  (chose {chose.choice}, {len(chose.measurements)} calls measured)",
                  flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
