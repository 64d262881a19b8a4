"""Where a result came from: the source commit of the running timegen, for the records a
long run leaves (``report.json`` of ``timegen reproduce``)."""

from __future__ import annotations

import subprocess
from pathlib import Path

SOURCE = Path(__file__).resolve().parent.parent
"""The folder holding the ``timegen`` package (a git checkout when installed editable)."""
CODE = ("timegen", "envs", "baselines", "pyproject.toml")
"""The paths of :data:`SOURCE` that are the installed code (results and docs beside them,
such as a leaderboard being rebuilt, do not make the code modified)."""


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(SOURCE), *args], capture_output=True,
                              text=True, timeout=10, check=True)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip()


def source_commit() -> str:
    """The commit the running code was checked out at, ``+modified`` when a tracked file of
    :data:`CODE` differs from it, or ``unknown`` (an installed wheel, no git)."""
    commit = _git("rev-parse", "HEAD")
    if not commit:
        return "unknown"
    modified = _git("status", "--porcelain", "--untracked-files=no", "--", *CODE)
    return commit + ("+modified" if modified else "")


__all__ = ["source_commit"]
