"""A third-party agent scored isolated, against the same agent scored in-process (issue 16).

Run: ``pytest benchmarks/test_isolation.py -s`` (about two minutes on 2 cores)

The agent is the linear controller of ``tests/scripted/scripted_agents.py`` (a numpy dot
per step; it balances CartPole): 5 lifetimes (the CartPole protocol's episodes) of
``LIFETIME`` steps each, all censored, through :func:`timegen.evaluate.evaluate` on
``timegen/CartPole-v1`` at horizon 100. Every round runs each case once, back to back, so
each ratio compares two cases under the same load (this machine's speed drifts by 2x
within minutes); the report gives medians over the rounds of rates and of per-round ratios.

- ``in-process``: ``Linear`` (one lifetime at a time, the sequential path) and
  ``BatchableLinear`` (the same controller with ``batched(n)``: the batched path);
- ``isolated``: the same two built by their factories in an
  :class:`~timegen.agent_process.AgentProcess` (a round trip per step, or one round trip
  per step of all 5 lifetimes); the baseline of every ratio is in-process ``Linear``;
- ceilings, same rounds: ``two at once``, two separate in-process scorers running
  together, each one's rate over one running alone (what two busy processes get here); the
  isolated batched path with its process replaced by an in-process answer (``no process``:
  what the proxy, its checks of every action and the batched rollout cost by themselves:
  the best the isolated batched path could do); and the channel's bare round trip (an
  agent that returns its observation).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from tests.scripted.scripted_agents import BatchableLinear, Linear
from timegen import channel as wire
from timegen.evaluate import evaluate
from timegen.isolation import AgentProcess, BatchableIsolatedAgent, build

ENV = "timegen/CartPole-v1"
EPISODES = 5
LIFETIME = 10_000
ROUNDS = 7
TARGET = 0.5
SCRIPTED = Path(__file__).parents[1] / "tests" / "scripted"
REPORT: list[str] = []

_SCORER = textwrap.dedent(f"""
    import sys, time
    sys.path.insert(0, {str(SCRIPTED)!r})
    from scripted_agents import Linear
    from timegen.evaluate import evaluate
    evaluate(Linear(), {ENV!r}, 100, episodes=1, max_lifetime=100)
    print("ready", flush=True)
    for line in sys.stdin:
        start = time.perf_counter()
        evaluate(Linear(), {ENV!r}, 100, episodes={EPISODES}, max_lifetime={LIFETIME})
        print({EPISODES * LIFETIME} / (time.perf_counter() - start), flush=True)
""")


@pytest.fixture(scope="module", autouse=True)
def _report(end_of_run_section):
    end_of_run_section("timegen-isolation", "timegen isolation (same run)", lambda _: REPORT)


def _rate(agent) -> float:
    start = time.perf_counter()
    table = evaluate(agent, ENV, 100, episodes=EPISODES, max_lifetime=LIFETIME, name="linear")
    elapsed = time.perf_counter() - start
    assert (table["lifespan"] == LIFETIME).all() and table["censored"].all()
    return EPISODES * LIFETIME / elapsed


def _round_trip_seconds(process: AgentProcess, trips: int = 20_000) -> float:
    agent = build(process, "scripted_agents:mirror", name="mirror")
    agent.reset(0)
    obs = np.zeros(4, np.float32)
    start = time.perf_counter()
    for _ in range(trips):
        agent.act(obs)
    return (time.perf_counter() - start) / trips


class _Answering:
    """Stands in for an agent process: answers a batch's requests here, at once, with the
    linear controller (what is left of the isolated path without a process: the proxy, its
    checks and the batched rollout)."""

    builds = 0
    gains = BatchableLinear().gains

    def call(self, kind, payload, what, timeout, deadline=None, name="?"):
        if kind == wire.ACT_BATCH:
            return wire.OK, (payload.copy() @ self.gains > 0).astype(np.int64)
        return wire.OK, None


class _Scorers:
    """Two in-process scorers in their own processes, run alone or together on demand."""

    def __init__(self) -> None:
        self.procs = [
            subprocess.Popen(
                [sys.executable, "-c", _SCORER],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
            for _ in range(2)
        ]
        for proc in self.procs:
            assert proc.stdout.readline().strip() == "ready"

    def run(self, count: int) -> list[float]:
        for proc in self.procs[:count]:
            proc.stdin.write("go\n")
            proc.stdin.flush()
        return [float(proc.stdout.readline()) for proc in self.procs[:count]]

    def close(self) -> None:
        for proc in self.procs:
            proc.stdin.close()
            proc.wait(timeout=30)


def test_isolation_interleaved(rounds: int = ROUNDS):
    """Rates of every case, round by round; the ratios BENCHMARKS.md records."""
    space = gym.make(ENV).action_space
    kwargs = {"env_id": ENV, "horizon": 100}
    scorers = _Scorers()
    rates: dict[str, list[float]] = {
        k: [] for k in ("seq", "bat", "no_process", "iso", "iso_bat", "alone", "together")
    }
    trips: list[float] = []
    with AgentProcess([SCRIPTED]) as process:
        _rate(Linear())  # warm up both paths
        for _ in range(rounds):
            rates["seq"].append(_rate(Linear()))
            rates["bat"].append(_rate(BatchableLinear()))
            answering = BatchableIsolatedAgent(_Answering(), action_space=space, name="linear")
            rates["no_process"].append(_rate(answering))
            agent = build(process, "scripted_agents:balancer", kwargs, name="linear")
            rates["iso"].append(_rate(agent))
            agent = build(
                process,
                "scripted_agents:batchable_balancer",
                kwargs,
                name="linear",
                action_space=space,
            )
            rates["iso_bat"].append(_rate(agent))
            trips.append(_round_trip_seconds(process))
            rates["alone"].append(scorers.run(1)[0])
            rates["together"].append(statistics.mean(scorers.run(2)))
    scorers.close()
    REPORT[:] = _report_lines(rates, trips, rounds)
    print("\n" + "\n".join(REPORT))


def _report_lines(rates: dict[str, list[float]], trips: list[float], rounds: int) -> list[str]:
    seq = np.array(rates["seq"])

    def ratio(key: str, base: np.ndarray = seq) -> float:
        return float(np.median(np.array(rates[key]) / base))

    two = ratio("together", np.array(rates["alone"]))
    iso_bat = ratio("iso_bat")
    verdict = "OK" if iso_bat >= TARGET else "BELOW"
    lines = [f"{EPISODES} lifetimes x {LIFETIME:,} steps, median of {rounds} rounds"]
    for key, label in [
        ("seq", "in-process Linear (baseline)"),
        ("bat", "in-process BatchableLinear"),
        ("no_process", "isolated batched, no process (proxy+rollout)"),
        ("iso", "isolated Linear (a round trip per step)"),
        ("iso_bat", "isolated BatchableLinear (one per 5 steps)"),
    ]:
        lines.append(f"{label:44s} {np.median(rates[key]):9,.0f} steps/s  x{ratio(key):.2f}")
    lines += [
        f"isolated batched vs in-process: x{iso_bat:.3f} (target x{TARGET}: {verdict}); vs "
        f"in-process batched: x{ratio('iso_bat', np.array(rates['bat'])):.2f}",
        f"ceiling, two in-process scorers at once: each x{two:.2f} of one alone "
        f"({np.median(rates['alone']):,.0f} steps/s alone)",
        f"ceiling, the isolated batched path without its process: x{ratio('no_process'):.2f}; "
        f"isolated batched reaches {ratio('iso_bat', np.array(rates['no_process'])):.0%} of it",
        f"the channel's bare round trip (4 float32 out, 4 back): {np.median(trips) * 1e6:.1f} us",
    ]
    return lines
