"""Writing files so that a reader never sees half of one: the one atomic-write helper.

Every result timegen keeps (lifetimes tables, summaries, checkpoints, logs of a run, the
leaderboard's files) is written through :func:`write_atomic` or :func:`atomic_path`: the
bytes go to a temporary file beside the target, are optionally fsynced, and replace the
target with ``os.replace`` (atomic on POSIX and Windows). A crash leaves the old file or the
new one, never a torn one.

A write that the filesystem refuses (a read-only folder, a full disk, no permission) raises
:class:`OutputError`, which names the path and what to do; the target is left as it was,
and so is every file written before. :func:`make_folder` does the same for a folder.
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path


class OutputError(OSError):
    """timegen could not write one of its output files or folders (the message names it)."""


_ADVICE = {
    errno.ENOSPC: "the disk is full: free some space and run the command again",
    errno.EDQUOT: "the disk quota is used up: free some space and run the command again",
    errno.EROFS: "the filesystem is read-only: give an output folder that can be written",
    errno.EACCES: "permission denied: give an output folder you may write",
    errno.EPERM: "permission denied: give an output folder you may write",
}


def output_error(path: str | Path, exc: OSError) -> OutputError:
    """An :class:`OutputError` for ``exc`` raised while writing ``path``."""
    advice = _ADVICE.get(exc.errno or 0, "check the folder and run the command again")
    reason = exc.strerror or type(exc).__name__
    error = OutputError(exc.errno or 0, f"cannot write {path}: {reason} ({advice}; the files "
                        "written before are kept)")  # fmt: skip
    error.filename = str(path)
    return error


def make_folder(path: str | Path) -> Path:
    """Create the folder ``path`` (and its parents) if needed; :class:`OutputError` if not."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(path, exc) from None
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path, durable: bool = False) -> Iterator[Path]:
    """A temporary path to write ``path``'s new content to; it replaces ``path`` on exit.

    With ``durable`` the file is fsynced before the rename (it then also survives a crash of
    the machine, not only of the process). On an exception the temporary file is removed and
    ``path`` is left as it was; an ``OSError`` (a full disk, a read-only folder) becomes an
    :class:`OutputError` naming ``path``.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        yield tmp
        if durable:
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except OutputError:
        raise
    except OSError as exc:
        raise output_error(path, exc) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


def write_atomic(path: str | Path, data: str | bytes, durable: bool = False) -> None:
    """Replace ``path``'s content with ``data`` (text is UTF-8) atomically."""
    payload = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_path(path, durable) as tmp:
        tmp.write_bytes(payload)


__all__ = ["OutputError", "atomic_path", "make_folder", "output_error", "write_atomic"]
