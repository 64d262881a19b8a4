"""Run third-party agent code in a subprocess with wall-clock limits.

:class:`IsolatedAgent` looks like a Gymnasium-style agent (``reset(seed)``, ``act(obs)``)
but the real agent lives in a child process, built there by its factory
(``module:callable``). Every call waits at most ``step_timeout`` seconds for an answer and
a lifetime may last at most ``lifetime_timeout`` seconds; past either, the child is killed
and :class:`AgentTimeout` is raised. An exception inside the agent comes back as
:class:`AgentCrashed` with the child's traceback. Only observations, actions and plain
error text cross the pipe; timegen never unpickles a submission's files.

The child's standard output and error never reach timegen's: they go to ``log`` (a file,
at most ``log_limit`` bytes, then a line saying the rest was dropped) or are discarded.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import sys
import threading
import time
import traceback
from multiprocessing.connection import Connection
from typing import Any

DEFAULT_STEP_TIMEOUT = 10.0
DEFAULT_LIFETIME_TIMEOUT = 3600.0
DEFAULT_LOG_LIMIT = 1_000_000
"""Bytes of an agent's output kept in its log; the rest is counted and dropped."""


class AgentTimeout(RuntimeError):
    """The agent did not answer in time (it was killed)."""


class AgentCrashed(RuntimeError):
    """The agent raised an exception, or its process died."""


def load_entry_point(entry_point: str) -> Any:
    """Import ``module:callable`` and return the callable; a clear error if it is malformed."""
    module_name, sep, attr = entry_point.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"entry point must look like 'module:callable', got {entry_point!r}")
    module = importlib.import_module(module_name)
    try:
        target = module
        for part in attr.split("."):
            target = getattr(target, part)
    except AttributeError:
        raise ValueError(f"{module_name!r} has no attribute {attr!r}") from None
    if not callable(target):
        raise ValueError(f"{entry_point!r} is not callable")
    return target


def _capture_output(log: str | None, limit: int) -> None:
    """Child process: send file descriptors 1 and 2 into a pipe drained by a thread that
    keeps the first ``limit`` bytes in ``log`` (None: keeps nothing)."""
    read, write = os.pipe()
    os.dup2(write, 1)
    os.dup2(write, 2)
    os.close(write)
    # the streams live as long as the process (no context manager can hold them)
    sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
    sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115

    def drain() -> None:
        kept, sink = 0, None
        while chunk := os.read(read, 1 << 16):
            if log is None or kept >= limit:
                continue
            if sink is None:  # the log exists only if the agent printed something
                sink = open(log, "ab")  # noqa: SIM115 (open while the thread lives)
            part = chunk[: limit - kept]
            sink.write(part)
            kept += len(part)
            if kept >= limit:
                sink.write(f"\n[timegen: output beyond {limit} bytes dropped]\n".encode())
            sink.flush()

    threading.Thread(target=drain, daemon=True).start()


def _serve(conn: Connection, entry_point: str, kwargs: dict[str, Any], paths: list[str],
           log: str | None = None, log_limit: int = DEFAULT_LOG_LIMIT) -> None:  # fmt: skip
    """Child process: build the agent, then answer ``reset`` / ``act`` requests."""
    _capture_output(log, log_limit)
    sys.path[:0] = paths
    try:
        agent = load_entry_point(entry_point)(**kwargs)
        conn.send(("ok", None))
    except BaseException:  # reported to the parent
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            command, payload = conn.recv()
        except EOFError:
            return
        try:
            if command == "reset":
                conn.send(("ok", agent.reset(payload)))
            elif command == "act":
                conn.send(("ok", agent.act(payload)))
            else:
                return
        except BaseException:  # reported to the parent
            conn.send(("error", traceback.format_exc()))


class IsolatedAgent:
    """A Gymnasium-style agent whose code runs in a child process with time limits."""

    def __init__(
        self,
        entry_point: str,
        kwargs: dict[str, Any] | None = None,
        name: str | None = None,
        step_timeout: float = DEFAULT_STEP_TIMEOUT,
        lifetime_timeout: float = DEFAULT_LIFETIME_TIMEOUT,
        start_timeout: float = 120.0,
        paths: list[str] | None = None,
        log: str | os.PathLike[str] | None = None,
        log_limit: int = DEFAULT_LOG_LIMIT,
    ):
        self.entry_point = entry_point
        self.name = name or entry_point
        self.step_timeout = step_timeout
        self.lifetime_timeout = lifetime_timeout
        context = multiprocessing.get_context("spawn")
        self._conn, child = context.Pipe()
        self._process = context.Process(
            target=_serve,
            args=(
                child,
                entry_point,
                dict(kwargs or {}),
                list(paths or []),
                None if log is None else os.fspath(log),
                int(log_limit),
            ),
            daemon=True,
        )
        self._process.start()
        child.close()
        self._lifetime_start = time.monotonic()
        self._call("start", start_timeout)

    def _call(self, what: str, timeout: float, message: tuple[str, Any] | None = None) -> Any:
        if self._conn.closed:
            raise AgentCrashed(f"agent {self.name!r} was stopped earlier; it cannot {what}")
        if not self._process.is_alive() and not self._conn.poll():
            raise AgentCrashed(
                f"agent {self.name!r}: its process is not running (exit code "
                f"{self._process.exitcode})"
            )
        if message is not None:
            self._conn.send(message)
        if not self._conn.poll(timeout):
            self.close()
            raise AgentTimeout(
                f"agent {self.name!r} did not answer {what} within {timeout:g} s; it was stopped"
            )
        try:
            status, value = self._conn.recv()
        except EOFError:
            self.close()
            raise AgentCrashed(
                f"agent {self.name!r}: its process died during {what} "
                f"(exit code {self._process.exitcode})"
            ) from None
        if status == "error":
            last = value.strip().splitlines()[-1] if value.strip() else "unknown error"
            raise AgentCrashed(f"{last} (in agent {self.name!r} during {what})\n{value}")
        return value

    def reset(self, seed: int | None = None) -> None:
        """Start a lifetime; restarts the lifetime clock."""
        self._lifetime_start = time.monotonic()
        self._call("reset", self.step_timeout, ("reset", seed))

    def act(self, obs: Any) -> Any:
        """The child agent's action for ``obs``, within the step and lifetime limits."""
        left = self.lifetime_timeout - (time.monotonic() - self._lifetime_start)
        if left <= 0:
            self.close()
            raise AgentTimeout(
                f"agent {self.name!r} exceeded the lifetime limit of "
                f"{self.lifetime_timeout:g} s; it was stopped"
            )
        return self._call("act", min(self.step_timeout, left), ("act", obs))

    def close(self) -> None:
        """Stop the child process."""
        if self._process.is_alive():
            self._process.kill()
        self._process.join(timeout=5)
        if not self._conn.closed:
            self._conn.close()

    def __enter__(self) -> IsolatedAgent:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
