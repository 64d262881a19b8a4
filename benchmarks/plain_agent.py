"""A plain isolated agent scored over the full CartPole protocol, against the same agent
stepping the env in one process (issue 26, part 5). Start-up included.

Run: ``python benchmarks/plain_agent.py [--rounds 5]`` (also run by
``pytest benchmarks/test_plain_agent.py -s``). About a minute per round on 2 cores.

The agent is ``benchmarks/agents/plain_linear.py`` (``act(obs)`` only; a few thousand steps
per lifetime): 6 horizons x 5 lifetimes of ``timegen/CartPole-v1``, the protocol's seeds and
``max_lifetime``. In every round, back to back:

- ``baseline``: the same agent class stepping Gymnasium's ``CartPoleEnv`` in this process,
  every lifetime of the protocol (reset with the protocol's seeds, until it terminates);
- ``score``: :func:`timegen.scoring.score_submission` with its default executor, timed from
  the call to its return: the agent's process started, its lifetimes replayed, the summary
  (with its bootstrap intervals) computed: everything but importing timegen;
- ``score thread``: the same with ``executor="thread"`` (one agent process per core; what
  ``auto`` picks on more than 2 cores);
- ``cli`` (with ``--cli``): ``timegen score --no-figures`` as a fresh process, against the
  baseline as a fresh process (``python -c``), each with its interpreter start and imports.

Each condition runs ``--rounds`` rounds quiet, then as many *busy*: with one more process
spinning (``python -c "while 1: pass"``, nice 0) the whole time. Ratios are medians of the
per-round ratios (steps/s of a case over steps/s of the baseline in the same round); the
load average is printed before each condition, since other jobs may share the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
AGENTS = HERE / "agents"
ENV_ID = "timegen/CartPole-v1"
SUBMISSION = HERE / "plain-linear.toml"
BASELINE = """
import sys, time
start = time.perf_counter()
sys.path.insert(0, {agents!r})
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from plain_linear import PlainLinear
steps = 0
for horizon in {horizons!r}:
    agent, env = PlainLinear(), CartPoleEnv()
    for seed in {seeds!r}:
        obs, _ = env.reset(seed=seed)
        agent.reset(seed)
        for t in range({max_lifetime}):
            obs, _, terminated, _, _ = env.step(agent.act(obs))
            if terminated:
                break
        steps += t + 1
print(steps, time.perf_counter() - start)
"""


def baseline_script() -> str:
    """The baseline as a program: prints its steps and its seconds (imports included)."""
    from timegen.tasks import task_protocol

    protocol = task_protocol(ENV_ID)
    seeds = [protocol.seed + e for e in range(protocol.episodes)]
    return BASELINE.format(agents=str(AGENTS), horizons=protocol.horizons, seeds=seeds,
                           max_lifetime=protocol.max_lifetime)  # fmt: skip


def baseline(script: str) -> tuple[int, float]:
    """Steps and seconds of the baseline loop in this process (its imports done once)."""
    namespace: dict = {}
    code = script.replace("print(steps", "result = (steps")
    exec(compile(code, "baseline", "exec"), namespace)
    start = time.perf_counter()
    exec(compile(code, "baseline", "exec"), namespace)
    return namespace["steps"], time.perf_counter() - start


def score(path: Path, executor: str | None) -> tuple[int, float]:
    """Steps and seconds of one scoring (``executor`` None: the default)."""
    from timegen.scoring import score_submission
    from timegen.submission import load_submission

    submission = load_submission(path)
    options = {} if executor is None else {"executor": executor}
    start = time.perf_counter()
    result = score_submission(submission, **options)
    elapsed = time.perf_counter() - start
    assert result.error is None, result.error
    return int(result.table["lifespan"].sum()), elapsed


def cli(path: Path, script: str, out: Path) -> tuple[float, float]:
    """Seconds of ``timegen score`` and of the baseline, each as a fresh process."""
    timegen = Path(sys.executable).with_name("timegen")
    start = time.perf_counter()
    subprocess.run([str(timegen), "score", str(path), "--out", str(out), "--no-figures",
                    "--no-progress"], check=True, capture_output=True)  # fmt: skip
    scored = time.perf_counter() - start
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True)
    return scored, time.perf_counter() - start


def measure(rounds: int, with_cli: bool, folder: Path) -> dict[str, list[float]]:
    """Per-round ratios of each case to the baseline (steps/s over steps/s)."""
    script = baseline_script()
    path = SUBMISSION
    ratios: dict[str, list[float]] = {"score auto": [], "score thread": [], "baseline steps/s": []}
    if with_cli:
        ratios["cli"] = []
    score(path, "auto")  # compile and cache once
    for k in range(rounds):
        steps, base = baseline(script)
        scored_steps, seconds = score(path, "auto")
        _, threaded = score(path, "thread")
        assert scored_steps == steps, (scored_steps, steps)
        ratios["baseline steps/s"].append(steps / base)
        ratios["score auto"].append(base / seconds)
        ratios["score thread"].append(base / threaded)
        if with_cli:
            scored_cli, base_cli = cli(path, script, folder / f"out{k}")
            ratios["cli"].append(base_cli / scored_cli)
    return ratios


def spinner() -> subprocess.Popen:
    """One more process that keeps a core busy (nice 0)."""
    return subprocess.Popen([sys.executable, "-c", "while 1: pass"])


def report(condition: str, load: tuple[float, ...], ratios: dict[str, list[float]]) -> list[str]:
    """Lines of the table of one condition."""
    lines = [f"{condition} (load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})"]
    for case, values in ratios.items():
        median = statistics.median(values)
        shown = ", ".join(f"{v:,.0f}" if v > 100 else f"{v:.2f}" for v in values)
        figure = f"{median:,.0f}" if median > 100 else f"x{median:.2f}"
        lines.append(f"  {case:18s} median {figure:>9s}   rounds: {shown}")
    return lines


def run(rounds: int = 5, with_cli: bool = False) -> tuple[list[str], dict]:
    """Measure quiet, then busy; the report's lines and the raw ratios."""
    results: dict[str, dict] = {}
    lines: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        for condition in ("quiet", "busy"):
            load = os.getloadavg()
            spin = spinner() if condition == "busy" else None
            try:
                ratios = measure(rounds, with_cli, Path(tmp))
            finally:
                if spin is not None:
                    spin.kill()
                    spin.wait()
            results[condition] = {"load": load, **ratios}
            lines += report(condition, load, ratios)
    return lines, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--cli", action="store_true", help="also time `timegen score` as a process")
    parser.add_argument("--json", type=Path, help="write the raw ratios here")
    args = parser.parse_args()
    lines, results = run(args.rounds, args.cli)
    print("\n".join(lines))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
