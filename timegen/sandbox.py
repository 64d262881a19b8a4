"""The sandbox an isolated agent's process runs in: defence in depth with what the OS offers.

timegen starts the agent's process (:class:`timegen.agent_process.AgentProcess`) with

- **an allow-listed environment** (:func:`agent_environment`): locale, ``PATH``, thread
  counts; nothing else of the scorer's (no tokens, no keys), and ``HOME`` and ``TMPDIR`` in
- **a fresh working directory** (its *scratch* folder, made for it and removed after it);
- **resource limits** (:class:`Limits`, set with ``setrlimit`` in the agent's process):
  address space, CPU time, file size, processes;
- **no survivors**: the process timegen starts is a small *supervisor* that forks the agent's
  process and, when that ends or timegen stops it, ends every process the agent started,
  detached ones included (a double fork and ``setsid`` escape a process-group kill but not
  this). Where the kernel lets it (root, or unprivileged user namespaces) the agent's process
  is PID 1 of a new PID namespace: when it ends, the kernel ends every process in it. Where
  not, the supervisor is a child subreaper (``prctl(PR_SET_CHILD_SUBREAPER)``): orphans of
  the agent's tree become its children, and it kills them all until none is left;
- **no write access outside its scratch folder** (and the folders it is given, its log's)
  where a mount namespace can be made: the whole mount tree is remounted read-only
  (``mount_setattr``, Linux >= 5.12) and those folders bound back writable; the PID
  namespace gets a ``/proc`` of its own, so the scorer's processes (and their environments)
  are not even visible.

**Fallback.** Each layer is tried and skipped when the platform refuses it; what took
effect is the process's :attr:`~timegen.agent_process.AgentProcess.sandbox` report (e.g.
``{"pid_namespace": false, "read_only": false, "reaper": "subreaper", ...}`` in a container
without user namespaces; ``why`` says what was refused). Without a mount namespace the agent
can write wherever its user can (run the scorer as an unprivileged user there); without a
PID namespace a process that kills the supervisor first can outlive it. The process limit
(``RLIMIT_NPROC``) counts all processes of the user and does not bind root.

This module imports only the standard library: the agent's process (``channel.py``, run as a
script) loads it by its path before it imports anything else.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import dataclasses
import os
import resource
import signal
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

GiB = 1 << 30


@dataclass(frozen=True)
class Limits:
    """Resource limits of an agent's process (``setrlimit``; None: no limit), each a hard
    limit of every process it starts too."""

    address_space: int | None = 16 * GiB
    """Bytes of virtual memory (``RLIMIT_AS``): NumPy, numba and PyTorch agents map a few GiB."""
    cpu_seconds: int | None = 24 * 3600
    """Seconds of CPU time per process (``RLIMIT_CPU``), far above a full protocol's need:
    the step and lifetime time limits bound the wall time; this ends a detached spinner."""
    file_size: int | None = 4 * GiB
    """Bytes of the largest file it may write (``RLIMIT_FSIZE``)."""
    processes: int | None = 256
    """Processes and threads it may start beyond those its user runs (``RLIMIT_NPROC``)."""


DEFAULT_LIMITS = Limits()

ALLOWED_VARIABLES = (
    "PATH", "LD_LIBRARY_PATH", "LANG", "LANGUAGE", "TZ", "SYSTEMROOT", "OMP_NUM_THREADS",
    "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS", "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)  # fmt: skip
"""The scorer's environment variables an agent's process sees (and every ``LC_*``): where
programs and native libraries are, the locale, thread counts; nothing that carries a
credential."""


def agent_environment(scratch: str, environ: Mapping[str, str] = os.environ) -> dict[str, str]:
    """The environment of an agent's process: :data:`ALLOWED_VARIABLES` and ``LC_*`` of
    ``environ``, with ``HOME``, ``TMPDIR``, ``TMP`` and ``TEMP`` set to ``scratch``."""
    kept = {k: v for k, v in environ.items() if k in ALLOWED_VARIABLES or k.startswith("LC_")}
    return {**kept, **dict.fromkeys(("HOME", "TMPDIR", "TMP", "TEMP"), scratch)}


# ------------------------------------------------------------ in the agent's process

_CLONE_NEWNS, _CLONE_NEWPID, _CLONE_NEWUSER = 0x00020000, 0x20000000, 0x10000000
_MS_BIND, _MS_REC, _MS_PRIVATE = 0x1000, 0x4000, 1 << 18
_MOUNT_ATTR_RDONLY, _AT_RECURSIVE, _AT_FDCWD = 0x1, 0x8000, -100
_SYS_MOUNT_SETATTR = 442  # the same number on every Linux architecture (since 5.12)
_PR_SET_PDEATHSIG, _PR_SET_CHILD_SUBREAPER = 1, 36


class _MountAttr(ctypes.Structure):
    _fields_ = [(name, ctypes.c_uint64) for name in ("set", "clear", "propagation", "userns")]


def _libc() -> Any:
    return ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)


def _check(result: int, what: str) -> None:
    if result != 0:
        code = ctypes.get_errno()
        raise OSError(code, f"{what}: {os.strerror(code)}")


def _prctl(libc: Any, option: int, value: int) -> None:
    _check(libc.prctl(option, value, 0, 0, 0), f"prctl({option})")


def _new_namespaces(libc: Any) -> str:
    """Enter new mount and PID namespaces (the PID one holds this process's next child);
    ``"root"`` or ``"user"`` (through a user namespace mapping this user to itself)."""
    if os.geteuid() == 0 and libc.unshare(_CLONE_NEWNS | _CLONE_NEWPID) == 0:
        return "root"
    uid, gid = os.geteuid(), os.getegid()
    _check(libc.unshare(_CLONE_NEWUSER | _CLONE_NEWNS | _CLONE_NEWPID), "unshare")
    for name, text in (("setgroups", "deny"), ("uid_map", f"{uid} {uid} 1"),
                       ("gid_map", f"{gid} {gid} 1")):  # fmt: skip
        with open(f"/proc/self/{name}", "w") as f:
            f.write(text)
    return "user"


def _mount_setattr(libc: Any, path: str, set_: int, clear: int, recursive: bool) -> None:
    attr = _MountAttr(set_, clear, 0, 0)
    flags = _AT_RECURSIVE if recursive else 0
    result = libc.syscall(_SYS_MOUNT_SETATTR, _AT_FDCWD, path.encode(), flags,
                          ctypes.byref(attr), ctypes.sizeof(attr))  # fmt: skip
    _check(result, f"mount_setattr({path})")


def _read_only_except(libc: Any, writable: Iterable[str]) -> None:
    """Make every mount read-only in this (new) mount namespace, except ``writable``."""
    _check(libc.mount(b"none", b"/", None, _MS_REC | _MS_PRIVATE, None), "mount --make-rprivate")
    folders = [os.path.realpath(f) for f in writable if os.path.isdir(f)]
    for folder in folders:
        _check(libc.mount(folder.encode(), folder.encode(), None, _MS_BIND, None), "bind")
    _mount_setattr(libc, "/", _MOUNT_ATTR_RDONLY, 0, recursive=True)
    for folder in folders:
        _mount_setattr(libc, folder, 0, _MOUNT_ATTR_RDONLY, recursive=False)


def _descendants(root: int) -> list[int]:
    """Every process below ``root`` (read from ``/proc``)."""
    children: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            with contextlib.suppress(OSError, ValueError, IndexError):
                with open(f"/proc/{name}/stat", "rb") as f:
                    fields = f.read().rsplit(b")", 1)[1].split()
                children.setdefault(int(fields[1]), []).append(int(name))
    found, stack = [], [root]
    while stack:
        for pid in children.get(stack.pop(), ()):
            found.append(pid)
            stack.append(pid)
    return found


def _reap_all() -> None:
    with contextlib.suppress(ChildProcessError):
        while os.waitpid(-1, os.WNOHANG)[0]:
            pass


def end_descendants(rounds: int = 1000) -> None:
    """Kill every process below this one and reap them, until none is left (a subreaper
    inherits the orphans of the processes it kills: the next round finds them)."""
    me = os.getpid()
    for _ in range(rounds):
        pids = _descendants(me)
        if not pids:
            break
        for pid in pids:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        _reap_all()
    _reap_all()


def _supervise(agent: int) -> None:
    """The supervisor's life: reap children until the agent's process ends (or SIGTERM),
    then end every descendant and exit with the agent's exit code."""

    def stop(*_: object) -> None:
        with contextlib.suppress(OSError):
            os.kill(agent, signal.SIGKILL)
        end_descendants()
        os._exit(128 + signal.SIGTERM)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    code = 1
    while True:
        try:
            pid, status = os.waitpid(-1, 0)
        except ChildProcessError:
            break
        if pid == agent:
            code = os.waitstatus_to_exitcode(status)
            break
    end_descendants()
    os._exit(code if code >= 0 else 128 - code)


def _set_limits(limits: Mapping[str, Any], own_user_namespace: bool) -> list[str]:
    """``setrlimit`` each of :class:`Limits` (hard and soft); what could not be set."""
    refused = []
    count = 0 if own_user_namespace or os.getuid() == 0 else _user_processes()  # root: exempt
    for key, name in (("address_space", "RLIMIT_AS"), ("cpu_seconds", "RLIMIT_CPU"),
                      ("file_size", "RLIMIT_FSIZE"), ("processes", "RLIMIT_NPROC")):  # fmt: skip
        value = limits.get(key)
        if value is None or not hasattr(resource, name):
            continue
        value = int(value) + (count if key == "processes" else 0)
        which = getattr(resource, name)
        _, hard = resource.getrlimit(which)
        value = value if hard == resource.RLIM_INFINITY else min(value, hard)
        try:
            resource.setrlimit(which, (value, value))
        except (OSError, ValueError) as exc:
            refused.append(f"{name}: {exc}")
    return refused


def _user_processes() -> int:
    """Processes of this user now (``RLIMIT_NPROC`` counts them all)."""
    uid = os.getuid()
    count = 0
    for name in os.listdir("/proc"):
        with contextlib.suppress(OSError):
            count += name.isdigit() and os.stat(f"/proc/{name}").st_uid == uid
    return count


def enter(config: Mapping[str, Any], keep_fds: Iterable[int]) -> dict[str, Any]:
    """Called first in the process timegen started: set up the sandbox, fork, and return in
    the agent's process (the parent stays the supervisor and never returns) with the report
    of what took effect. ``keep_fds`` are the channel's: the supervisor closes its copies.

    ``config``: ``parent`` (timegen's pid), ``scratch`` (the working directory), ``writable``
    (folders bound back writable), ``limits`` (:class:`Limits` as a dict), ``namespaces``
    (default true; false: the fallback alone, a subreaper and no read-only mounts).
    """
    report: dict[str, Any] = {"pid_namespace": False, "read_only": False, "reaper": "subreaper",
                              "refused": []}  # fmt: skip
    linux = sys.platform.startswith("linux")
    libc = _libc() if linux else None
    if libc is not None:
        with contextlib.suppress(OSError):
            _prctl(libc, _PR_SET_PDEATHSIG, signal.SIGTERM)  # timegen died: clean up
    if os.getppid() != config["parent"]:
        os._exit(0)
    namespaces = ""
    if libc is not None and config.get("namespaces", True):
        try:
            namespaces = _new_namespaces(libc)
            report.update(pid_namespace=True, reaper="pid-namespace")
            _read_only_except(libc, [config["scratch"], *config.get("writable", ())])
            report["read_only"] = True
        except OSError as exc:
            report["refused"].append(str(exc))
    if libc is not None and not namespaces:
        try:
            _prctl(libc, _PR_SET_CHILD_SUBREAPER, 1)
        except OSError as exc:
            report.update(reaper="none")
            report["refused"].append(str(exc))
    supervisor = os.getpid()
    agent = os.fork()
    if agent:
        for fd in keep_fds:
            os.close(fd)
        _supervise(agent)
    if libc is not None:
        with contextlib.suppress(OSError):
            _prctl(libc, _PR_SET_PDEATHSIG, signal.SIGKILL)
        if report["read_only"]:  # (a private mount tree: nothing propagates to the host's)
            with contextlib.suppress(OSError):  # a /proc of this PID namespace alone
                _check(libc.mount(b"proc", b"/proc", b"proc", 0, None), "mount /proc")
    if os.getppid() not in (supervisor, 0):  # 0: the supervisor is outside this namespace
        os._exit(0)
    os.chdir(config["scratch"])
    report["refused"] += _set_limits(config.get("limits", {}), namespaces == "user")
    return report


def limits_dict(limits: Limits) -> dict[str, Any]:
    """``limits`` as the plain dict the agent's process reads."""
    return dataclasses.asdict(limits)


__all__ = [
    "ALLOWED_VARIABLES",
    "DEFAULT_LIMITS",
    "Limits",
    "agent_environment",
    "end_descendants",
    "enter",
    "limits_dict",
]
