"""Write the board's Stable-Baselines3 entries from the trained runs.

    python reproduction/rl/write_submissions.py

For each algorithm with runs in ``reproduction/rl/agents/rl/`` (``ALGO-hH-sS.onnx`` and its
``.json`` record, by ``reproduction/rl/train_cartpole.sh``) it writes
``reproduction/rl/submissions/sb3-ALGO.toml``: ``[agent] onnx = true`` (recurrent PPO with its
state names) and, per horizon, the runs that finished, the budget read from the records.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent  # submissions/ and agents/rl/ beside this script
RUNS = ROOT / "agents" / "rl"
NAMES = {"ppo": "sb3-ppo-mlp", "recurrent-ppo": "sb3-recurrent-ppo-lstm"}
POLICIES = {"ppo": "MlpPolicy, 64-64 tanh", "recurrent-ppo": "MlpLstmPolicy, LSTM 64 units"}
STEM = re.compile(r"^(?P<algo>[a-z-]+)-h(?P<h>\d+)-s(?P<s>\d+)$")


def runs() -> dict[str, dict[int, list[tuple[int, dict]]]]:
    """algo -> horizon -> [(seed, record)] of every finished run (its ONNX file exists)."""
    found: dict[str, dict[int, list[tuple[int, dict]]]] = defaultdict(lambda: defaultdict(list))
    for onnx in sorted(RUNS.glob("*.onnx")):
        match = STEM.match(onnx.stem)
        if match and match["algo"] in NAMES:
            record = json.loads(onnx.with_suffix(".json").read_text())
            found[match["algo"]][int(match["h"])].append((int(match["s"]), record))
    return found


def submission(algo: str, by_horizon: dict[int, list[tuple[int, dict]]]) -> str:
    """The TOML of one algorithm's entry."""
    records = [r for runs in by_horizon.values() for _, r in runs]
    budgets = sorted({r["config"]["timesteps"] for r in records})
    seeds = sorted({s for runs in by_horizon.values() for s, _ in runs})
    versions = records[0]["versions"]
    description = (
        f"Stable-Baselines3 {versions['stable_baselines3']} "
        f"{'RecurrentPPO (sb3-contrib)' if algo == 'recurrent-ppo' else 'PPO'} "
        f"({POLICIES[algo]}), budget {' / '.join(f'{b:,}' for b in budgets)} environment "
        "steps per run (the RL Baselines3 Zoo's CartPole-v1 budget and hyperparameters), "
        f"trained at each H by `timegen train-rl` with seeds {', '.join(map(str, seeds))} "
        "(reproduction/rl/train_cartpole.sh); its deterministic policy exported to ONNX and "
        "checked against SB3's actions."
    )
    state = '\nstate = { h_in = "h_out", c_in = "c_out" }' if algo == "recurrent-ppo" else ""
    lines = [
        f'name = "{NAMES[algo]}"',
        'authors = ["timegen developers"]',
        'env_id = "timegen/CartPole-v1"',
        f'description = "{description}"',
        "",
        f"[agent]\nonnx = true{state}",
        "",
        "[checkpoints]",
    ]
    for horizon in sorted(by_horizon):
        files = ", ".join(f'"../agents/rl/{algo}-h{horizon}-s{s}.onnx"'
                          for s, _ in sorted(by_horizon[horizon], key=lambda x: x[0]))  # fmt: skip
        lines.append(f'"{horizon}" = [{files}]')
    return "\n".join(lines) + "\n"


def main() -> None:
    for algo, by_horizon in runs().items():
        path = ROOT / "submissions" / f"{NAMES[algo]}.toml"
        path.write_text(submission(algo, by_horizon))
        print(f"{path}: {sum(map(len, by_horizon.values()))} runs at {len(by_horizon)} horizons")


if __name__ == "__main__":
    main()
