"""What a pull request may not change: a board's ``results/``, which only the build writes.

``timegen leaderboard validate --base REV`` (CI passes the pull request's base commit) lists
every file under ``ROOT/results/`` that differs from ``REV`` in the working tree, added
files not yet committed included (:func:`results_changes`). A submitter changes
``submissions/`` and ``agents/``; the board's build scores them and writes the results.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

_CHANGES = {"A": "added", "D": "deleted", "M": "changed", "T": "changed"}
"""``git diff --name-status`` letters, in words (anything else: ``changed``)."""
RULE = "only `timegen leaderboard build` writes results/; a pull request changes submissions/"
"""Why a change under results/ is refused."""


def _git(folder: Path, *args: str) -> str:
    """The output of ``git -C folder ARGS``; :class:`RuntimeError` with git's message."""
    try:
        done = subprocess.run(["git", "-C", str(folder), *args], capture_output=True,
                              text=True, check=False)  # fmt: skip
    except OSError as exc:
        raise RuntimeError(f"git cannot be run: {exc}") from None
    if done.returncode:
        raise RuntimeError(done.stderr.strip() or f"git {' '.join(args)} failed")
    return done.stdout


def results_changes(root: Path, base: str) -> list[str]:
    """A problem per file under ``root/results/`` that differs from git revision ``base``
    (changed, added or deleted, committed or not); one problem when git cannot tell."""
    root = Path(root).resolve()
    try:
        top = Path(_git(root, "rev-parse", "--show-toplevel").strip())
        results = (root / "results").relative_to(top).as_posix()
        _git(top, "rev-parse", "--verify", "--quiet", f"{base}^{{commit}}")
        diff = _git(top, "diff", "--name-status", "--no-renames", base, "--", results)
        new = _git(top, "ls-files", "--others", "--exclude-standard", "--", results)
    except (RuntimeError, ValueError) as exc:
        return [f"{root / 'results'}: cannot compare with git revision {base!r}: {exc}"]
    changes = [line.split("\t", 1) for line in diff.splitlines() if "\t" in line]
    changes += [["A", path] for path in new.splitlines() if path]
    return [
        f"{path}: {_CHANGES.get(status[:1], 'changed')} since {base}; {RULE}"
        for status, path in sorted(changes, key=lambda change: change[1])
    ]


__all__ = ["RULE", "results_changes"]
