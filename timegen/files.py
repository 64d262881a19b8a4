"""Writing files so that a reader never sees half of one: the one atomic-write helper.

Every result timegen keeps (lifetimes tables, summaries, checkpoints, logs of a run, the
leaderboard's files) is written through :func:`write_atomic` or :func:`atomic_path`: the
bytes go to a temporary file beside the target, are optionally fsynced, and replace the
target with ``os.replace`` (atomic on POSIX and Windows). A crash leaves the old file or the
new one, never a torn one.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | Path, durable: bool = False) -> Iterator[Path]:
    """A temporary path to write ``path``'s new content to; it replaces ``path`` on exit.

    With ``durable`` the file is fsynced before the rename (it then also survives a crash of
    the machine, not only of the process). On an exception the temporary file is removed and
    ``path`` is left as it was.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        yield tmp
        if durable:
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_atomic(path: str | Path, data: str | bytes, durable: bool = False) -> None:
    """Replace ``path``'s content with ``data`` (text is UTF-8) atomically."""
    payload = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_path(path, durable) as tmp:
        tmp.write_bytes(payload)


__all__ = ["atomic_path", "write_atomic"]
