"""Score an ONNX submission under its task's protocol with a lower lifetime cap.

    python reproduction/rl/score_capped.py reproduction/rl/submissions/sb3-ppo-mlp.toml \
        --max-lifetime 30000 --out runs/rl-score

The protocol's horizons, episodes and seeds, but each lifetime capped at ``--max-lifetime``
steps instead of the protocol's (10⁶ on CartPole): a batched ONNX policy stepped through the
isolated agent process cost 2-2.5 ms per step of 5 lifetimes on two cores shared with other
work, so a policy that balances throughout costs about 40 minutes per run at 10⁶. A censored
lifetime here says only "lived to the cap"; the board's own scoring (``timegen leaderboard
build``) uses 10⁶.
Results are append-only in ``OUT/runs`` (a rerun resumes).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from timegen.commands.score import format_summary
from timegen.scoring import score_submission, write_results
from timegen.submission import load_submission
from timegen.tasks import task_protocol


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("submission", type=Path)
    parser.add_argument("--max-lifetime", type=int, required=True)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    sub = load_submission(args.submission)
    protocol = replace(task_protocol(sub.env_id), max_lifetime=args.max_lifetime)
    result = score_submission(sub, protocol=protocol, progress=True, out=args.out)
    write_results(result, args.out, figures=False)
    print(format_summary(result.summary))
    print(json.dumps({"max_lifetime": args.max_lifetime, "error": result.error}))


if __name__ == "__main__":
    main()
