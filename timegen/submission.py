"""Agent submissions: the TOML file format and its validation.

A submission names one agent on one task and gives its trained checkpoints per training
horizon. Paths are relative to the TOML file. Example (a reference agent)::

    name = "ann-oja-ff"
    authors = ["timegen developers"]
    env_id = "timegen/CartPole-v1"
    description = "Plastic ANN with Oja's rule, feedforward 4-32-32-2"

    [agent]
    kind = "ann-oja"                 # an installed agent kind (timegen.agents)

    [checkpoints]                    # training horizon -> one file per training run
    "100" = ["ckpt/ann-oja-ff-h100-s0.npz", "ckpt/ann-oja-ff-h100-s1.npz"]
    "200" = ["ckpt/ann-oja-ff-h200-s0.npz"]

Third-party code instead gives ``entry_point = "module:callable"`` in ``[agent]`` (and
optionally ``path``, a folder put on ``sys.path``, ``kwargs``, a table passed to the
callable, and ``requirements``, extra pip requirements). The callable is called as
``callable(env_id=..., horizon=..., checkpoint=PATH_OR_NONE, **kwargs)`` in an isolated
subprocess and must return an object with ``reset(seed)`` and ``act(obs)``. For such an
agent an empty checkpoint list (``"100" = []``) means one run without a checkpoint file.
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from timegen.agents import agent_kinds
from timegen.protocol import VERSION
from timegen.tasks import TASKS

NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
TOP_LEVEL = {"name", "authors", "env_id", "description", "protocol", "agent", "checkpoints"}
AGENT_KEYS = {"kind", "topology", "neuron", "entry_point", "path", "kwargs", "requirements"}


def sha256_file(path: Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class SubmissionError(ValueError):
    """A submission file is malformed; ``problems`` lists ``file:line: message`` strings."""

    def __init__(self, problems: list[str]):
        super().__init__("invalid submission:\n" + "\n".join(f"  {p}" for p in problems))
        self.problems = problems


@dataclass(frozen=True)
class Submission:
    """A validated submission."""

    path: Path
    name: str
    authors: tuple[str, ...]
    env_id: str
    description: str
    agent: dict[str, Any]
    checkpoints: dict[int, tuple[Path, ...]]
    """Training horizon -> checkpoint files (absolute), one per training run."""
    protocol: str = VERSION
    files: tuple[Path, ...] = field(default=())
    """Every file the result depends on (the TOML and its checkpoints), for caching."""

    @property
    def is_reference(self) -> bool:
        """True for an installed agent kind (``kind = ...``), False for third-party code."""
        return "kind" in self.agent

    @property
    def horizons(self) -> tuple[int, ...]:
        """Training horizons, ascending."""
        return tuple(sorted(self.checkpoints))

    def code_files(self) -> list[Path]:
        """The ``.py`` files of a third-party agent's ``path`` folder (none for a reference)."""
        folder = self.agent.get("path")
        if not folder or self.is_reference:
            return []
        code = (self.path.parent / folder).resolve()
        return sorted(p for p in code.rglob("*.py") if "__pycache__" not in p.parts)

    def dependencies(self) -> list[Path]:
        """Files a result depends on: the TOML, its checkpoints, a third-party agent's code."""
        return [*self.files, *self.code_files()]


def _line_of(text: str, table: str | None, key: str | None) -> int:
    """1-based line of ``key`` inside ``[table]`` (or of the table header, or line 1)."""
    current: str | None = None
    header_line = None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        header = re.match(r"^\[([^\[\]]+)\]\s*(#.*)?$", stripped)
        if header:
            current = header.group(1).strip()
            if current == table:
                header_line = number
            continue
        if key is not None and current == table:
            match = re.match(r'^"?([^"=]+?)"?\s*=', stripped)
            if match and match.group(1).strip() == key:
                return number
    return header_line or 1


def load_submission(path: str | Path) -> Submission:
    """Read and validate a submission; :class:`SubmissionError` lists every problem found."""
    path = Path(path)
    if not path.is_file():
        raise SubmissionError([f"{path}: file not found"])
    text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SubmissionError([f"{path}: not valid TOML: {exc}"]) from None
    problems: list[str] = []

    def problem(table: str | None, key: str | None, message: str) -> None:
        problems.append(f"{path}:{_line_of(text, table, key)}: {message}")

    for key in sorted(set(data) - TOP_LEVEL):
        problem(None, key, f"unknown field {key!r}; allowed: {', '.join(sorted(TOP_LEVEL))}")
    for key in ("name", "authors", "env_id", "agent", "checkpoints"):
        if key not in data:
            problem(None, None, f"missing required field {key!r}")

    name = data.get("name", "")
    if "name" in data and (not isinstance(name, str) or not NAME_PATTERN.match(name)):
        problem(None, "name", "name must be 1-64 letters, digits, '.', '_' or '-'")
    authors = data.get("authors", [])
    if "authors" in data and (
        not isinstance(authors, list)
        or not authors
        or not all(isinstance(a, str) and a for a in authors)
    ):
        problem(None, "authors", "authors must be a non-empty list of names")
    env_id = data.get("env_id", "")
    if "env_id" in data and env_id not in TASKS:
        problem(None, "env_id", f"unknown env id {env_id!r}; choose from {', '.join(TASKS)}")
    protocol = data.get("protocol", VERSION)
    if protocol != VERSION:
        problem(
            None, "protocol", f"protocol must be {VERSION!r} (the current one), got {protocol!r}"
        )

    agent = data.get("agent", {})
    if "agent" in data:
        _check_agent(agent, path, problem)
    checkpoints = _check_checkpoints(data.get("checkpoints"), path, env_id, agent, problem)
    if problems:
        raise SubmissionError(problems)
    files = (path.resolve(), *(f for runs in checkpoints.values() for f in runs))
    return Submission(
        path=path.resolve(),
        name=name,
        authors=tuple(authors),
        env_id=env_id,
        description=str(data.get("description", "")),
        agent=dict(agent),
        checkpoints=checkpoints,
        protocol=protocol,
        files=files,
    )


def _check_agent(agent: Any, path: Path, problem: Any) -> None:
    if not isinstance(agent, dict):
        problem(None, "agent", "agent must be a table: [agent]")
        return
    for key in sorted(set(agent) - AGENT_KEYS):
        problem("agent", key, f"unknown field {key!r}; allowed: {', '.join(sorted(AGENT_KEYS))}")
    has_kind, has_entry = "kind" in agent, "entry_point" in agent
    if has_kind == has_entry:
        problem("agent", None, "give exactly one of kind (a reference agent) or entry_point")
    if has_kind and agent["kind"] not in agent_kinds():
        problem(
            "agent", "kind", f"unknown kind {agent['kind']!r}; choose from {sorted(agent_kinds())}"
        )
    if has_entry:
        entry = agent["entry_point"]
        if not isinstance(entry, str) or not re.match(r"^[\w.]+:[\w.]+$", entry):
            problem("agent", "entry_point", "entry_point must look like 'module:callable'")
    if "path" in agent and not (path.parent / str(agent["path"])).is_dir():
        problem("agent", "path", f"folder not found: {agent['path']!r}")
    if "kwargs" in agent and not isinstance(agent["kwargs"], dict):
        problem("agent", "kwargs", "kwargs must be a table")
    if "requirements" in agent and not (
        isinstance(agent["requirements"], list)
        and all(isinstance(r, str) for r in agent["requirements"])
    ):
        problem("agent", "requirements", "requirements must be a list of pip requirement strings")
    if agent.get("topology", "ff") not in ("ff", "rnn"):
        problem("agent", "topology", "topology must be 'ff' or 'rnn'")
    if agent.get("neuron", "lif") not in ("lif", "if"):
        problem("agent", "neuron", "neuron must be 'lif' or 'if'")


def _check_checkpoints(
    table: Any, path: Path, env_id: str, agent: Any, problem: Any
) -> dict[int, tuple[Path, ...]]:
    out: dict[int, tuple[Path, ...]] = {}
    if table is None:
        return out
    if not isinstance(table, dict) or not table:
        problem(None, "checkpoints", "checkpoints must be a table: horizon -> list of files")
        return out
    allowed = TASKS[env_id].horizons if env_id in TASKS else ()
    reference = isinstance(agent, dict) and "kind" in agent
    for key, files in table.items():
        if not key.isdigit() or int(key) < 1:
            problem("checkpoints", key, f"horizon {key!r} must be a positive integer")
            continue
        horizon = int(key)
        if allowed and horizon not in allowed:
            problem(
                "checkpoints",
                key,
                f"horizon {horizon} is not in protocol {VERSION} for {env_id} "
                f"(horizons: {', '.join(map(str, allowed))})",
            )
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            problem("checkpoints", key, "checkpoints must be a list of file paths")
            continue
        if reference and not files:
            problem("checkpoints", key, "a reference agent needs at least one checkpoint file")
        resolved = []
        for name in files:
            file = (path.parent / name).resolve()
            if not file.is_file():
                problem("checkpoints", key, f"checkpoint not found: {name!r}")
            resolved.append(file)
        out[horizon] = tuple(resolved)
    return out
