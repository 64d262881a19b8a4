"""One child process that hosts third-party agents, one at a time.

An :class:`AgentProcess` starts its child (``python -P timegen/channel.py``: it imports
neither timegen nor Gymnasium) on the first :meth:`~AgentProcess.build` and keeps it for
every later one (a submission's checkpoints and horizons); a child that died or was killed
is replaced at the next build. Requests and replies go through the shared-memory channel
of :mod:`timegen.channel`. :func:`shared_process` keeps one per key (e.g. per submission)
in this process. The agents' proxies are in :mod:`timegen.isolation`.

The child runs in a sandbox (:mod:`timegen.sandbox`): an allow-listed environment, a fresh
scratch folder as its working directory (removed when it stops), resource limits, every
process it starts ended when it stops, and, where the platform allows, no write access
outside its scratch folder and the folders it is given (``writable``: its logs').
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from timegen import channel as wire
from timegen.channel import Channel, ChannelError, ChannelTimeout, PeerGone
from timegen.sandbox import DEFAULT_LIMITS, Limits, agent_environment, limits_dict
from timegen.text import clean_text

DEFAULT_LOG_LIMIT = 1_000_000
"""Bytes of an agent's output kept in its log; the rest is counted and dropped."""
_CHILD = str(Path(wire.__file__).resolve())


class AgentTimeout(RuntimeError):
    """The agent did not answer in time (it was killed)."""


class AgentCrashed(RuntimeError):
    """The agent raised an exception, or its process died."""


class AgentProcess:
    """A child process that hosts third-party agents, one at a time.

    ``paths`` go in front of the child's ``sys.path`` (the agent's folder); the rest of it
    is timegen's. ``writable``: folders the child may write besides its scratch folder (where
    the sandbox makes the rest read-only); ``limits``: its resource limits; ``namespaces``
    False: the sandbox's fallback alone (no PID or mount namespace). ``starts`` counts
    the processes started (one unless one died or hung), ``builds`` the agents built;
    ``sandbox`` is what the sandbox of the running child put in place
    (:func:`timegen.sandbox.enter`'s report) and ``scratch`` its working directory.
    """

    def __init__(self, paths: Sequence[str | os.PathLike[str]] = (), start_timeout: float = 120.0,
                 capacity: int = wire.DEFAULT_CAPACITY, strict: bool = not wire.SPIN,
                 writable: Sequence[str | os.PathLike[str]] = (),
                 limits: Limits = DEFAULT_LIMITS, namespaces: bool = True) -> None:  # fmt: skip
        self.paths = [os.fspath(p) for p in paths]
        self.writable = [os.fspath(p) for p in writable]
        self.limits = limits
        self.namespaces = namespaces
        self.sandbox: dict[str, Any] = {}
        self.scratch: str | None = None
        self.start_timeout = start_timeout
        self.capacity = capacity
        self.strict = strict
        self.starts = 0
        self.builds = 0
        self._proc: subprocess.Popen[bytes] | None = None
        self._channel: Channel | None = None
        self._finalizer: weakref.finalize | None = None

    @property
    def pid(self) -> int | None:
        """The child's process id (None when none is running)."""
        return None if self._proc is None else self._proc.pid

    @property
    def channel(self) -> Channel:
        """The channel to the running child (:class:`AgentCrashed` when none runs)."""
        if self._channel is None or not self.alive():
            raise AgentCrashed("the agent's process is not running")
        return self._channel

    def alive(self) -> bool:
        """Whether the child is running."""
        return self._proc is not None and self._proc.poll() is None

    def _start(self, name: str) -> None:
        size = wire.channel_size(self.capacity)
        memory = wire.shared_memory(size)
        from_parent, to_child = os.pipe()  # (read end, write end)
        from_child, to_parent = os.pipe()
        parent_life_r, parent_life_w = os.pipe()  # end of file for the child: timegen died
        child_life_r, child_life_w = os.pipe()  # ... for timegen: the child died
        os.set_blocking(to_child, False)
        os.set_blocking(to_parent, False)
        passed = (memory, from_parent, to_parent, parent_life_r, child_life_w)
        scratch = self.scratch = tempfile.mkdtemp(prefix="timegen-agent-")
        sandbox = {"scratch": scratch, "writable": self.writable,
                   "limits": limits_dict(self.limits), "namespaces": self.namespaces}  # fmt: skip
        config = {"parent": os.getpid(), "memory": memory, "size": size,
                  "wake_in": from_parent, "wake_out": to_parent, "peer_life": parent_life_r,
                  "own_life": child_life_w, "paths": self.paths, "sys_path": sys.path,
                  "strict": self.strict, "sandbox": sandbox}  # fmt: skip
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-P", _CHILD, json.dumps(config)],
                pass_fds=passed,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,  # read only if it dies while starting
                cwd=scratch,
                env=agent_environment(scratch),
            )
            self._channel = Channel(memory, size, 0, from_child, to_child, child_life_r,
                                    self.strict)  # fmt: skip
        finally:
            for fd in passed:
                os.close(fd)
        fds = [from_child, to_child, child_life_r, parent_life_w]
        self._finalizer = weakref.finalize(self, _stop, self._proc, self._channel, fds, scratch)
        self.starts += 1
        _, report = self.call(0, None, "start", self.start_timeout, name=name)  # its HELLO
        self.sandbox = json.loads(bytes(report or b"{}"))
        if self._proc.stderr is not None:
            self._proc.stderr.close()

    def build(self, entry_point: str, kwargs: dict[str, Any] | None = None, *, name: str,
              log: str | os.PathLike[str] | None = None,
              log_limit: int = DEFAULT_LOG_LIMIT) -> bool:  # fmt: skip
        """Call ``entry_point(**kwargs)`` in the child (starting one if none is running); its
        agent replaces the previous one, its output goes to ``log`` (at most ``log_limit``
        bytes; None: nowhere; a running child that may not write the log's folder is
        started again). Returns whether the agent offers ``batched(n)``. Raises
        :class:`AgentCrashed` when the factory raises, :class:`AgentTimeout` when starting
        or building takes longer than ``start_timeout``."""
        log = None if log is None else os.path.abspath(log)
        folder = None if log is None else os.path.dirname(log)
        if folder is not None and folder not in self.writable:  # the sandbox lets it write there
            self.writable.append(folder)
            if self.sandbox.get("read_only"):
                self.close()  # started again below, with the folder writable
        if not self.alive():
            self.close()
            self._start(name)
        spec = {"entry_point": entry_point, "kwargs": dict(kwargs or {}), "log": log,
                "log_limit": int(log_limit)}  # fmt: skip
        self.builds += 1
        _, reply = self.call(wire.BUILD, pickle.dumps(spec), "build", self.start_timeout, name=name)
        return json.loads(bytes(reply or b"{}")).get("batchable") is True

    def call(self, kind: int, payload: Any, what: str, timeout: float,
             deadline: float | None = None, name: str = "?") -> tuple[int, Any]:  # fmt: skip
        """Send a request (``kind`` 0: none, only wait) and return the reply ``(kind,
        payload)``. Past ``deadline`` (default: ``timeout`` seconds from now) the child is
        killed (:class:`AgentTimeout`); an error in the child, a malformed reply or the
        child's death is :class:`AgentCrashed`."""
        channel = self._channel
        if channel is None or self._proc is None or self._proc.returncode is not None:
            raise AgentCrashed(f"agent {name!r}: its process is not running")
        deadline = time.monotonic() + timeout if deadline is None else deadline
        try:
            if kind:
                channel.send(kind, payload)
            reply, value = channel.receive(deadline)
        except ChannelTimeout:
            self.kill()
            raise AgentTimeout(
                f"agent {name!r} did not answer {what} within {timeout:g} s; it was stopped"
            ) from None
        except PeerGone:
            code, said = self._reap()
            raise AgentCrashed(
                f"agent {name!r}: its process died during {what} (exit code {code}){said}"
            ) from None
        except ChannelError as exc:
            self.kill()
            raise AgentCrashed(f"agent {name!r}: {exc} (during {what}); it was stopped") from None
        if reply == wire.ERROR:  # the agent's own text: cleaned and capped (timegen.text)
            raw = bytes(value).decode("utf-8", "replace")
            cleaned = clean_text(raw, len(raw)).strip()  # (a "\r" would split a line)
            last = clean_text(cleaned.splitlines()[-1], 300) if cleaned else "unknown error"
            text = clean_text(cleaned, 1200, "tail")
            raise AgentCrashed(f"{last} (in agent {name!r} during {what})\n{text}")
        return reply, value

    def _reap(self) -> tuple[int | None, str]:
        """The exit code of a child that died, and the last line it wrote while starting."""
        proc, said = self._proc, ""
        if proc is not None and proc.stderr is not None and not proc.stderr.closed:
            text = proc.stderr.read(4000).decode("utf-8", "replace").strip()
            said = f": {text.splitlines()[-1]}" if text else ""
        code = None if proc is None else proc.wait(timeout=5)
        self.close()
        return code, said

    def kill(self) -> None:
        """Stop the child at once (with every process it started) and free the channel."""
        if self._proc is not None:
            _terminate(self._proc)
        self.close()

    def close(self) -> None:
        """Stop the child (told to quit, killed if it does not) and free the channel."""
        if self._finalizer is not None:
            self._finalizer()
        self._proc, self._channel, self._finalizer = None, None, None

    def __enter__(self) -> AgentProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _terminate(proc: subprocess.Popen[bytes], grace: float = 2.0) -> None:
    """End the child's supervisor: SIGTERM (it ends every process of the agent's, then
    itself), SIGKILL if it has not after ``grace`` seconds."""
    if proc.poll() is not None:
        return
    try:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=5)


def _stop(proc: subprocess.Popen[bytes], channel: Channel, fds: list[int], scratch: str) -> None:
    if proc.poll() is None:
        try:
            channel.send(wire.QUIT)
            proc.wait(timeout=2)
        except (subprocess.TimeoutExpired, OSError, ChannelError):
            _terminate(proc)
    if proc.stderr is not None:
        proc.stderr.close()
    channel.close()
    for fd in fds:
        os.close(fd)
    shutil.rmtree(scratch, ignore_errors=True)


_SHARED: dict[tuple[str, ...], AgentProcess] = {}


def shared_process(key: tuple[str, ...], paths: Sequence[str] = (),
                   writable: Sequence[str] = ()) -> AgentProcess:  # fmt: skip
    """This process's :class:`AgentProcess` for ``key`` (e.g. one per submission), created on
    first use; :func:`close_shared_processes` stops them all (so does this process's exit)."""
    if key not in _SHARED:
        _SHARED[key] = AgentProcess(paths, writable=writable)
    return _SHARED[key]


def close_shared_processes() -> None:
    """Stop every process :func:`shared_process` gave."""
    while _SHARED:
        _SHARED.popitem()[1].close()


__all__ = [
    "DEFAULT_LOG_LIMIT",
    "AgentCrashed",
    "AgentProcess",
    "AgentTimeout",
    "close_shared_processes",
    "shared_process",
]
