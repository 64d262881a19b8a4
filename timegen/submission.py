"""Agent submissions: the TOML file format, its validation, its bounds and its folder tree.

A submission names one agent on one task and gives its trained checkpoints per training
horizon. Paths are relative to the TOML file. Example (a reference agent)::

    name = "ann-oja-ff"
    authors = ["timegen developers"]
    env_id = "timegen/CartPole-v1"
    description = "Plastic ANN with Oja's rule, feedforward 4-32-32-2"

    [agent]
    kind = "ann-oja"                 # an installed agent kind (timegen.agents)
    frozen = false                   # optional: true scores its frozen twin (see below)

    [checkpoints]                    # training horizon -> one file per training run
    "100" = ["ckpt/ann-oja-ff-h100-s0.npz", "ckpt/ann-oja-ff-h100-s1.npz"]
    "200" = ["ckpt/ann-oja-ff-h200-s0.npz"]

A reference agent may say ``frozen = true`` (a TOML boolean; default false): each checkpoint
is then scored as its *frozen twin*, the same parameters with every plasticity rate set to 0
(``Checkpoint.make_agent(frozen=True)``), so the board shows what plasticity buys or costs.

Third-party code instead gives ``entry_point = "module:callable"`` in ``[agent]`` (and
optionally ``path``, a folder put on ``sys.path``, ``kwargs``, a table passed to the
callable, and ``requirements``, extra pip requirements). The callable is called as
``callable(env_id=..., horizon=..., checkpoint=PATH_OR_NONE, **kwargs)`` in an isolated
subprocess and must return an object with ``reset(seed)`` and ``act(obs)``. For such an
agent an empty checkpoint list (``"100" = []``) means one run without a checkpoint file.

A policy exported to ONNX needs no code: ``onnx = "policy.onnx"`` in ``[agent]`` (a file
in the submission's tree) is the model of every horizon whose checkpoint list is empty, and
the ``.onnx`` files listed under a horizon are the models of its runs (``onnx = true``: every
horizon lists its own). Its conventions (observation input, action output, recurrent
``state = {"h_in" = "h_out"}``) are those of :mod:`timegen.onnx_policy`; it runs through
onnxruntime in the same isolated process as any third-party agent. Example::

    [agent]
    onnx = "lin.onnx"

    [checkpoints]
    "100" = []                        # lin.onnx, one run
    "200" = ["ppo-h200-s0.onnx", "ppo-h200-s1.onnx"]

**Bounds.** A file has at most :data:`MAX_FILE_BYTES`, a horizon at most
:data:`MAX_RUNS_PER_HORIZON` runs, the whole submission at most :data:`MAX_LIFETIMES`
lifetimes to score (runs × the protocol's episodes) and :data:`MAX_REQUIREMENTS`
requirements; an agent's ``path`` folder at most
:data:`~timegen.confine.MAX_CODE_ENTRIES` entries.

**Folder tree** (:mod:`timegen.confine`). Every path (``path``, checkpoints) is relative and
must resolve, symlinks followed, inside the submission's folder tree (the folder holding the
file, or for a board's ``submissions/*.toml`` the board; ``load_submission(root=...)`` sets
it), so a result depends only on files that came with the submission. One exception: a
reference agent's checkpoints may also lie in the folders of checkpoints its installed agent
kind ships (the kind provider's optional ``checkpoint_folders``). It names one as
``"shipped:FILE"`` (e.g. ``"shipped:ann-oja-ff-h100-s0.npz"``), found in those folders
wherever the submission lies, as the leaderboard's reference entries do, so a board folder
copied anywhere still validates and builds.

**Completeness.** :func:`missing_runs` says what a submission lacks to be ranked: a run at
every horizon of its task's protocol (:data:`timegen.protocol.MIN_RUNS_PER_HORIZON`).
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from packaging.requirements import InvalidRequirement, Requirement

from timegen.agents import agent_kinds
from timegen.confine import (
    SHIPPED,
    resolve_inside,
    resolve_shipped,
    shipped_folders,
    submission_root,
    walk_code,
)
from timegen.protocol import MIN_RUNS_PER_HORIZON, VERSION, TaskProtocol
from timegen.tasks import TASKS, task_protocol

NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
TOP_LEVEL = {"name", "authors", "env_id", "description", "protocol", "agent", "checkpoints"}
AGENT_KEYS = {
    "kind", "topology", "neuron", "frozen", "entry_point", "path", "kwargs", "requirements",
    "onnx", "state",
}  # fmt: skip
ONNX_KEYS = {"onnx", "state"}
"""The ``[agent]`` keys of an ONNX policy (it has no code, kwargs or requirements)."""

MAX_FILE_BYTES = 256 * 1024
"""Largest submission file (a full CartPole submission with 3 runs per horizon is ~2 kB)."""
MAX_RUNS_PER_HORIZON = 10
"""Most runs (checkpoints) at one training horizon."""
MAX_LIFETIMES = 200
"""Most lifetimes one submission asks to score: runs × the protocol's episodes per run
(CartPole: 6 horizons × 3 runs × 5 episodes = 90)."""
MAX_REQUIREMENTS = 20
"""Most extra pip requirements of a third-party agent."""
MAX_REQUIREMENT_CHARS = 200
"""Longest requirement string."""
MAX_MODEL_BYTES = 64 * 1024 * 1024
"""Largest ONNX model file (a CartPole PPO policy, 64-64 MLP, is 20 kB)."""
MAX_PROBLEMS = 50
"""Problems listed for one file (then a line saying how many more)."""

Problem = Callable[[str | None, str | None, str], None]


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
    root: Path | None = None
    """The folder tree its paths resolve in (None: :func:`submission_root` of ``path``)."""

    @property
    def is_reference(self) -> bool:
        """True for an installed agent kind (``kind = ...``), False for third-party code."""
        return "kind" in self.agent

    @property
    def is_onnx(self) -> bool:
        """True for a policy exported to ONNX (``onnx = ...``, :mod:`timegen.onnx_policy`)."""
        return "onnx" in self.agent

    @property
    def is_frozen(self) -> bool:
        """True for a reference agent scored as its frozen twin (``frozen = true``)."""
        return self.is_reference and self.agent.get("frozen") is True

    @property
    def horizons(self) -> tuple[int, ...]:
        """Training horizons, ascending."""
        return tuple(sorted(self.checkpoints))

    def runs(self, horizon: int) -> int:
        """Runs at ``horizon``: one per checkpoint file, one for a third-party agent's empty
        list, 0 for a horizon the submission does not have."""
        if horizon not in self.checkpoints:
            return 0
        return len(self.checkpoints[horizon]) or (0 if self.is_reference else 1)

    def code_files(self) -> list[Path]:
        """Every file of a third-party agent's ``path`` folder, its code and its data (none
        for a reference);
        :class:`SubmissionError` if the folder left its tree or grew past the bounds."""
        folder = self.agent.get("path")
        if not folder or self.is_reference:
            return []
        root = self.root or submission_root(self.path)
        files, why = walk_code(self.path.parent / str(folder), root)
        if why:
            raise SubmissionError([f"{self.path}: agent path {folder!r}: {why}"])
        return files

    def dependencies(self) -> list[Path]:
        """Files a result depends on: the TOML, its checkpoints, a third-party agent's code."""
        return [*self.files, *self.code_files()]


def missing_runs(submission: Submission, protocol: TaskProtocol | None = None) -> list[str]:
    """What ``submission`` lacks to be ranked under ``protocol`` (default: its task's), one
    line per horizon, e.g. ``"H = 400: no runs"``; empty when it is complete: at least
    :data:`~timegen.protocol.MIN_RUNS_PER_HORIZON` runs at every horizon of the protocol."""
    protocol = protocol or task_protocol(submission.env_id)
    missing = []
    for horizon in protocol.horizons:
        runs = submission.runs(horizon)
        if runs == 0:
            missing.append(f"H = {horizon}: no runs")
        elif runs < MIN_RUNS_PER_HORIZON:
            missing.append(f"H = {horizon}: {runs} of {MIN_RUNS_PER_HORIZON} runs")
    return missing


def is_complete(submission: Submission, protocol: TaskProtocol | None = None) -> bool:
    """True when ``submission`` may be ranked (:func:`missing_runs` finds nothing)."""
    return not missing_runs(submission, protocol)


class _Lines:
    """The 1-based line of each key (per table) and of each table header of a TOML text."""

    def __init__(self, text: str):
        self.keys: dict[tuple[str | None, str], int] = {}
        self.headers: dict[str, int] = {}
        current: str | None = None
        for number, line in enumerate(text.splitlines(), start=1):
            stripped = line.strip()
            header = re.match(r"^\[([^\[\]]+)\]\s*(#.*)?$", stripped)
            if header:
                current = header.group(1).strip()
                self.headers.setdefault(current, number)
                continue
            match = re.match(r'^"?([^"=]+?)"?\s*=', stripped)
            if match:
                self.keys.setdefault((current, match.group(1).strip()), number)

    def __call__(self, table: str | None, key: str | None) -> int:
        """Line of ``key`` inside ``[table]``, else of the table's header, else 1."""
        if key is not None and (table, key) in self.keys:
            return self.keys[(table, key)]
        return self.headers.get(table, 1) if table is not None else 1


def _read(path: Path) -> str:
    """The text of a submission file within :data:`MAX_FILE_BYTES`, or SubmissionError."""
    if not path.is_file():
        raise SubmissionError([f"{path}: file not found"])
    with path.open("rb") as f:
        data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        size = max(path.stat().st_size, len(data))
        raise SubmissionError(
            [
                f"{path}: {size:,} bytes; a submission file has at most {MAX_FILE_BYTES:,} "
                "bytes (a full submission is a few kB: list checkpoint files, do not inline data)"
            ]
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SubmissionError([f"{path}: not UTF-8 text: {exc}"]) from None


def load_submission(path: str | Path, root: str | Path | None = None) -> Submission:
    """Read and validate a submission; :class:`SubmissionError` lists every problem found.

    ``root`` is the folder tree every path of the submission (and the file itself) must
    resolve inside; default :func:`submission_root` (a leaderboard passes its root).
    """
    path = Path(path)
    text = _read(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SubmissionError([f"{path}: not valid TOML: {exc}"]) from None
    problems: list[str] = []
    line = _Lines(text)

    def problem(table: str | None, key: str | None, message: str) -> None:
        problems.append(f"{path}:{line(table, key)}: {message}")

    real = path.resolve()
    top = submission_root(path) if root is None else Path(root).resolve()
    if not real.is_relative_to(top):
        problem(
            None, None, f"the file resolves to {real}, outside the submission's folder tree {top}"
        )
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
    known = isinstance(env_id, str) and env_id in TASKS
    if "env_id" in data and not known:
        problem(None, "env_id", f"unknown env id {env_id!r}; choose from {', '.join(TASKS)}")
    version = TASKS[env_id].protocol.version if known else VERSION
    protocol = data.get("protocol", version)
    if protocol != version:
        problem(
            None, "protocol", f"protocol must be {version!r} (the current one), got {protocol!r}"
        )

    agent = data.get("agent", {})
    if "agent" in data:
        _check_agent(agent, real.parent, top, problem)
    checkpoints = _check_checkpoints(data.get("checkpoints"), real.parent, top,
                                     env_id if known else None, agent, problem)  # fmt: skip
    if problems:
        extra = len(problems) - MAX_PROBLEMS
        shown = problems[:MAX_PROBLEMS] + ([f"{path}: ... and {extra} more"] if extra > 0 else [])
        raise SubmissionError(shown)
    files = (real, *(f for runs in checkpoints.values() for f in runs))
    return Submission(
        path=real,
        name=name,
        authors=tuple(authors),
        env_id=env_id,
        description=str(data.get("description", "")),
        agent=dict(agent),
        checkpoints=checkpoints,
        protocol=protocol,
        files=files,
        root=top,
    )


def _check_agent(agent: Any, base: Path, root: Path, problem: Problem) -> None:
    if not isinstance(agent, dict):
        problem(None, "agent", "agent must be a table: [agent]")
        return
    for key in sorted(set(agent) - AGENT_KEYS):
        problem("agent", key, f"unknown field {key!r}; allowed: {', '.join(sorted(AGENT_KEYS))}")
    has_kind, has_entry, has_onnx = "kind" in agent, "entry_point" in agent, "onnx" in agent
    if has_kind + has_entry + has_onnx != 1:
        problem("agent", None, "give exactly one of kind (a reference agent), entry_point "
                "(third-party code) or onnx (a policy exported to ONNX)")  # fmt: skip
    if has_onnx:
        _check_onnx(agent, base, root, problem)
    elif "state" in agent:
        problem("agent", "state", "state names an ONNX policy's state tensors; it needs onnx")
    if has_kind and agent["kind"] not in agent_kinds():
        problem(
            "agent", "kind", f"unknown kind {agent['kind']!r}; choose from {sorted(agent_kinds())}"
        )
    if has_entry:
        entry = agent["entry_point"]
        if not isinstance(entry, str) or not re.match(r"^[\w.]+:[\w.]+$", entry):
            problem("agent", "entry_point", "entry_point must look like 'module:callable'")
    if "frozen" in agent:
        _check_frozen(agent["frozen"], has_kind, problem)
    if "path" in agent:
        _check_code_folder(agent["path"], base, root, has_entry and not has_kind, problem)
    if "kwargs" in agent and not isinstance(agent["kwargs"], dict):
        problem("agent", "kwargs", "kwargs must be a table")
    if "requirements" in agent:
        _check_requirements(agent["requirements"], problem)
    if agent.get("topology", "ff") not in ("ff", "rnn"):
        problem("agent", "topology", "topology must be 'ff' or 'rnn'")
    if agent.get("neuron", "lif") not in ("lif", "if"):
        problem("agent", "neuron", "neuron must be 'lif' or 'if'")


def _check_onnx(agent: dict[str, Any], base: Path, root: Path, problem: Problem) -> None:
    """``onnx``: a model file in the tree (or ``true``); ``state``: input -> output names."""
    for key in sorted(set(agent) & AGENT_KEYS - ONNX_KEYS):
        problem("agent", key, f"{key} is not for an ONNX policy, which takes only "
                f"{', '.join(sorted(ONNX_KEYS))}")  # fmt: skip
    model = agent["onnx"]
    if model is not True:
        _check_model_file(model, base, root, lambda why: problem("agent", "onnx", why))
    state = agent.get("state", {})
    if not (isinstance(state, dict) and all(
        isinstance(k, str) and isinstance(v, str) and k and v for k, v in state.items()
    )):  # fmt: skip
        problem("agent", "state", 'state must be a table of input = output names, e.g. '
                '{ h_in = "h_out", c_in = "c_out" }')  # fmt: skip


def _check_model_file(name: Any, base: Path, root: Path, problem: Callable[[str], None]) -> None:
    """An ONNX model file: a path in the tree to a file of at most MAX_MODEL_BYTES."""
    if not isinstance(name, str) or not name:
        problem("onnx must be the model file, relative to the submission file (or true: "
                "every horizon lists its own models)")  # fmt: skip
        return
    file, why = resolve_inside(name, base, [root])
    if file is None:
        problem(str(why))
    elif not file.is_file():
        problem(f"ONNX model not found: {name!r}")
    elif _too_large(file, name):
        problem(_too_large(file, name))


def _too_large(file: Path, name: str) -> str:
    """Why the ONNX model ``file`` is too large ('' when it is not)."""
    size = file.stat().st_size
    if size <= MAX_MODEL_BYTES:
        return ""
    return f"{name!r} has {size:,} bytes; an ONNX model has at most {MAX_MODEL_BYTES:,}"


def _default_model(agent: Any, base: Path, root: Path) -> Path | None:
    """The ``onnx`` model of an ONNX policy's horizons without files (None: none)."""
    model = agent.get("onnx") if isinstance(agent, dict) else None
    if not isinstance(model, str):
        return None
    file, _ = resolve_inside(model, base, [root])
    return file if file is not None and file.is_file() else None


def _check_frozen(frozen: Any, reference: bool, problem: Problem) -> None:
    """``frozen``: a boolean, and only for a reference agent (``kind = ...``)."""
    if not isinstance(frozen, bool):
        problem("agent", "frozen", f"frozen must be true or false (a TOML boolean), got {frozen!r}")
    elif not reference:
        problem("agent", "frozen",
                "frozen is only for a reference agent (kind = ...), whose plasticity rates "
                "timegen knows; a third-party agent (entry_point) switches its own plasticity "
                "off, e.g. through kwargs")  # fmt: skip


def _check_code_folder(name: Any, base: Path, root: Path, walk: bool, problem: Problem) -> None:
    """``path``: a folder inside the tree whose code (walked when ``walk``) stays inside too."""
    if not isinstance(name, str):
        problem("agent", "path", "path must be a folder, relative to the submission file")
        return
    folder, why = resolve_inside(name, base, [root])
    if folder is None:
        problem("agent", "path", str(why))
    elif not folder.is_dir():
        problem("agent", "path", f"folder not found: {name!r}")
    elif walk and name:
        _, why = walk_code(base / name, root)
        if why:
            problem("agent", "path", why)


def _check_requirements(requirements: Any, problem: Problem) -> None:
    if not (isinstance(requirements, list) and all(isinstance(r, str) for r in requirements)):
        problem("agent", "requirements", "requirements must be a list of pip requirement strings")
        return
    if len(requirements) > MAX_REQUIREMENTS:
        problem(
            "agent", "requirements", f"{len(requirements)} requirements; at most {MAX_REQUIREMENTS}"
        )
    for requirement in requirements:
        why = _requirement_problem(requirement)
        if why:
            problem("agent", "requirements",
                    f"{requirement[:60]!r} is not a plain requirement ({why}): give a package "
                    f"name with optional version specifiers, e.g. 'numpy>=1.26', on one line, "
                    f"at most {MAX_REQUIREMENT_CHARS} characters")  # fmt: skip


def _requirement_problem(text: str) -> str | None:
    """Why ``text`` is not a package name with version specifiers only (PEP 508, parsed by
    ``packaging`` as pip parses it), or None: no pip options, URLs, direct references
    (``name @ url``), extras or environment markers, so that what the scorer installs is a
    released package from the index it is configured with."""
    if len(text) > MAX_REQUIREMENT_CHARS or any(c in text for c in "\r\n\\"):
        return "too long or not one line"
    try:
        parsed = Requirement(text)
    except InvalidRequirement:
        return "pip option, URL or malformed"
    if parsed.url:
        return "a direct reference"
    if parsed.extras or parsed.marker:
        return "extras and markers are not allowed"
    return None


def _checkpoint_file(name: str, base: Path, roots: list[Path],
                     reference: dict[str, Any] | None) -> tuple[Path | None, str]:  # fmt: skip
    """A listed checkpoint: ``shipped:FILE`` (a ``reference`` agent's kind ships it,
    :func:`timegen.confine.resolve_shipped`) or a path inside ``roots``; else why not."""
    if not name.startswith(SHIPPED):
        return resolve_inside(name, base, roots)
    if reference is None:
        return None, (f"{name!r}: only a reference agent (kind = ...) may name a checkpoint "
                      "its kind ships; give a path relative to the submission file")  # fmt: skip
    return resolve_shipped(name, reference.get("kind"))


def _check_checkpoints(table: Any, base: Path, root: Path, env_id: str | None, agent: Any,
                       problem: Problem) -> dict[int, tuple[Path, ...]]:  # fmt: skip
    out: dict[int, tuple[Path, ...]] = {}
    if table is None:
        return out
    if not isinstance(table, dict) or not table:
        problem(None, "checkpoints", "checkpoints must be a table: horizon -> list of files")
        return out
    task = TASKS[env_id] if env_id is not None else None
    reference = isinstance(agent, dict) and "kind" in agent
    onnx = isinstance(agent, dict) and "onnx" in agent
    model = _default_model(agent, base, root) if onnx else None
    roots = [root, *shipped_folders(agent.get("kind"))] if reference else [root]
    runs = 0
    for key, files in table.items():
        if not key.isdigit() or int(key) < 1:
            problem("checkpoints", key, f"horizon {key!r} must be a positive integer")
            continue
        horizon = int(key)
        if task is not None and horizon not in task.horizons:
            problem(
                "checkpoints",
                key,
                f"horizon {horizon} is not in protocol {task.protocol.version} for {env_id} "
                f"(horizons: {', '.join(map(str, task.horizons))})",
            )
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            problem("checkpoints", key, "checkpoints must be a list of file paths")
            continue
        runs += max(1, len(files))
        if reference and not files:
            problem("checkpoints", key, "a reference agent needs at least one checkpoint file")
        if onnx and not files and agent.get("onnx") is True:
            problem("checkpoints", key, "no ONNX model for this horizon: list its files, or "
                    'give [agent] onnx = "policy.onnx" for the horizons without')  # fmt: skip
        if len(files) > MAX_RUNS_PER_HORIZON:
            problem(
                "checkpoints",
                key,
                f"{len(files)} runs at horizon {horizon}; at most {MAX_RUNS_PER_HORIZON}",
            )
            continue
        resolved = []
        for name in files:
            file, why = _checkpoint_file(name, base, roots, agent if reference else None)
            if file is None:
                problem("checkpoints", key, str(why))
            elif not file.is_file():
                problem("checkpoints", key, f"checkpoint not found: {name!r}")
            elif onnx and _too_large(file, name):
                problem("checkpoints", key, _too_large(file, name))
            else:
                resolved.append(file)
        out[horizon] = tuple(resolved) or ((model,) if model is not None else ())
    if task is not None and runs * task.episodes > MAX_LIFETIMES:
        total = runs * task.episodes
        problem(
            "checkpoints",
            None,
            f"{runs} runs × {task.episodes} episodes = {total} lifetimes to score under "
            f"protocol {task.protocol.version}; at most {MAX_LIFETIMES}",
        )
    return out
