"""Process plumbing shared by every executor: the executor kinds, cores, worker set-up.

``serial`` runs in this process, ``process`` in a local pool of worker processes (the
default), ``ray`` as Ray tasks or actors (``pip install "timegen[ray]"``). Used by the core's
job runner (:mod:`timegen.jobs`) and by the ES trainer's executors.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from typing import Any

EXECUTORS: tuple[str, ...] = ("serial", "process", "ray")
"""Where work runs: this process, a local process pool, or Ray."""


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (macOS, Windows)
        return os.cpu_count() or 1


def single_threaded() -> None:
    """Compiled (numba) code called from this thread runs on one thread (numba's setting is
    per thread: a worker's serving thread must set it too)."""
    import numba  # deferred: only processes that run compiled code pay for importing it

    numba.set_num_threads(1)


def die_with_parent() -> None:
    """On Linux, have the kernel stop this worker when its parent dies (no orphans)."""
    if sys.platform.startswith("linux"):
        import ctypes  # Linux only: prctl exists there alone

        with contextlib.suppress(OSError):  # no glibc: no such guarantee
            ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def import_ray() -> Any:
    try:
        import ray  # optional and heavy: only the ray executor needs it
    except ImportError as error:
        raise ImportError(
            'the Ray executor needs Ray; install it with: pip install "timegen[ray]"'
        ) from error
    return ray


__all__ = ["EXECUTORS", "available_cores", "die_with_parent", "import_ray", "single_threaded"]
