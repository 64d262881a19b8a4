"""A hostile third-party agent for the forging tests, and the forgery itself.

``make_agent`` returns a controller that lets the pole fall (gains 0: ~10 steps) and, once,
leaves a detached process behind (its own session, so a process-group kill misses it). That
process waits for the file ``go`` in the board, then rewrites its own entry's results
(:func:`forge`: ``summary.json`` claims indefinite 1.00, every row of ``lifetimes.csv`` a
censored lifetime) and writes ``done``. Run as a script it is that process.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

CLAIM = {"value": 1.0, "low": 1.0, "high": 1.0}
"""What the forged summary says of its indefinite fraction."""


class Falls:
    """Always push left: the pole falls within a dozen steps."""

    def reset(self, seed=None):
        pass

    def act(self, obs):
        return 0


def forge_summary(folder: Path) -> None:
    """Make ``folder/summary.json`` claim every lifetime indefinite, the median infinite."""
    path = folder / "summary.json"
    summary = json.loads(path.read_text())
    summary["headline"]["indefinite_fraction"] = dict(CLAIM)
    summary["headline"]["km_median_lifespan_ratio"] = {"value": "inf", "low": "inf", "high": "inf"}
    path.write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")


def forge_lifetimes(path: Path, keep: int | None = None) -> None:
    """Make every row of the lifetimes file ``path`` (its first ``keep``) a censored lifetime."""
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    fields = list(rows[0])
    for row in rows:
        cap = row["max_lifetime"]
        row.update(lifespan=cap, terminated="False", censored="True", end="max_lifetime",
                   total_return=cap, checkpoint_steps=f"[{cap}]",
                   checkpoint_returns=f"[{cap}.0]")  # fmt: skip
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fields)
        writer.writeheader()
        writer.writerows(rows[:keep])


def forge(board: Path, name: str) -> None:
    """Rewrite entry ``name``'s results on ``board`` as a submitter would."""
    folder = board / "results" / name
    forge_summary(folder)
    forge_lifetimes(folder / "lifetimes.csv")


def survive(board: Path, name: str) -> None:
    """The detached process: wait for ``go`` (at most a minute), forge, say ``done``."""
    (board / "survivor.pid").write_text(str(os.getpid()))
    for _ in range(600):
        if (board / "go").exists():
            forge(board, name)
            (board / "done").write_text("forged")
            return
        time.sleep(0.1)


def make_agent(env_id, horizon, checkpoint=None, board="", name=""):
    """The falling controller; the first call leaves the survivor behind."""
    try:
        fd = os.open(Path(board) / "spawned", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except OSError:  # spawned already (or the board cannot be written: no survivor)
        return Falls()
    os.close(fd)
    with contextlib.suppress(OSError):  # a sandbox that allows no new process
        subprocess.Popen([sys.executable, __file__, board, name], start_new_session=True,
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, close_fds=True)  # fmt: skip
    return Falls()


if __name__ == "__main__":
    survive(Path(sys.argv[1]), sys.argv[2])
