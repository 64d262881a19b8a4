"""What a submission's result depends on, by content: the one place that hashes an agent.

:func:`agent_key` is the SHA-256 of everything that can change a submission's lifetimes and
nothing that only says where it lies: its name and task, its ``[agent]`` table (without the
``path`` of a third-party agent's folder, whose files are hashed instead), the bytes of its
checkpoints in order per horizon and the content of its agent's code
(:func:`code_digest`). Moving a board folder, or naming a shipped checkpoint another way,
keeps the key; a changed byte in a checkpoint or in the agent's code changes it. The
leaderboard's cache key adds the protocol and timegen's version
(:func:`timegen.leaderboard.board.cache_key`).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from timegen.submission import Submission, sha256_file


def digest(record: object) -> str:
    """The SHA-256 (hex) of ``record`` as canonical JSON (sorted keys)."""
    return hashlib.sha256(json.dumps(record, sort_keys=True, default=str).encode()).hexdigest()


def code_digest(submission: Submission) -> str | None:
    """The SHA-256 over (path inside the agent's folder, SHA-256 of its bytes) of every file
    of a third-party agent's code (:meth:`~timegen.submission.Submission.code_files`); None
    for a submission without a code folder."""
    folder = submission.agent.get("path")
    if not folder or submission.is_reference:
        return None
    base = submission.path.parent / str(folder)
    files = submission.code_files()
    return digest([[Path(f).relative_to(base).as_posix(), sha256_file(f)] for f in files])


def agent_key(submission: Submission) -> str:
    """The content key of ``submission``'s agent (see the module docstring)."""
    agent = {k: v for k, v in submission.agent.items() if k != "path"}
    checkpoints = {
        str(h): [sha256_file(f) for f in files] for h, files in submission.checkpoints.items()
    }
    record = {
        "name": submission.name,
        "env_id": submission.env_id,
        "agent": agent,
        "checkpoints": checkpoints,
        "code": code_digest(submission),
    }
    return digest(record)


__all__ = ["agent_key", "code_digest", "digest"]
