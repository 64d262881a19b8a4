"""Keeps numba's on-disk cache of the kernels consistent with the kernels' source.

numba keys each cached kernel by the modification stamp of the file that defines it, not
of the files it calls or inlines: after an edit to ``block_rules.py``, ``block_ann.py``'s
cached kernels would still run the old ``_matvec``. Before any kernel is compiled, the
package therefore compares a hash of all its sources with the one its cache was built
from, and drops the cache when they differ.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "kernels-source.sha256"
"""File in the cache folder holding the hash of the sources the cache was built from."""


def source_hash(folder: Path) -> str:
    """sha256 over the names and contents of the package's ``*.py`` files, in name order."""
    digest = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def drop_stale_cache(folder: Path) -> bool:
    """Delete ``folder/__pycache__``'s numba cache files (``*.nbi``, ``*.nbc``) unless they
    were built from today's sources; True when something was dropped. A cache elsewhere
    (``NUMBA_CACHE_DIR``) or a folder that cannot be written is left alone."""
    cache = folder / "__pycache__"
    if os.environ.get("NUMBA_CACHE_DIR") or not os.access(folder, os.W_OK):
        return False
    want = source_hash(folder)
    stamp = cache / STAMP
    if stamp.is_file() and stamp.read_text() == want:
        return False
    cache.mkdir(exist_ok=True)
    stale = [*cache.glob("*.nbi"), *cache.glob("*.nbc")]
    for path in stale:
        path.unlink(missing_ok=True)
    partial = cache / f"{STAMP}.{os.getpid()}"
    partial.write_text(want)
    partial.replace(stamp)
    return bool(stale)
