"""The output directory of an ES run: what :func:`~timegen.baselines.training.run_es` writes
after every generation and reads back to resume.

- ``run.json``: what defines the run (problem, hyper-parameters, seed); written once;
- ``es_state.npz``: the whole ES state and the per-generation history, replaced atomically
  and durably (temporary file, fsync, ``os.replace``; :func:`timegen.files.write_atomic`)
  after every generation;
- ``log.csv``: one row per generation: ``generation, mean, max, min, sigma, seconds,
  diverged, tied``: the raw fitness of the generation's candidates (mean, max, min), the σ
  they were sampled with, wall seconds of the generation (ask, evaluate (during which the
  previous generation's files are written) and tell), how many candidate lifetimes ended by
  divergence (the agent's plastic state became non-finite; 0 for a fitness that does not
  report it), and ``tied``: 1 when every candidate scored the same fitness (ES has no
  gradient there), else 0. Appended to after the state (a torn row is rebuilt on resume);
- the ``on_checkpoint`` files (``agent_mean.npz`` and ``agent_best.npz`` for agent runs,
  :func:`~timegen.baselines.agent_training.save_agent_checkpoints`), at most every
  ``extras_interval`` seconds and always with the last generation.

``log.csv`` and the ``on_checkpoint`` files are derived from ``es_state.npz``; resuming
rebuilds them.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from timegen.baselines.es import ESState, EvolvedParams
from timegen.baselines.es import from_arrays as es_from_arrays
from timegen.baselines.es import to_arrays as es_to_arrays
from timegen.files import write_atomic

RUN_FILE = "run.json"
STATE_FILE = "es_state.npz"
LOG_FILE = "log.csv"
LOG_COLUMNS = ("generation", "mean", "max", "min", "sigma", "seconds", "diverged", "tied")
HISTORY = ("mean", "max", "min", "sigma", "seconds", "diverged", "tied")
"""Per-generation history, stored in ``es_state.npz`` as ``history_<key>`` (float64)."""
_COUNTS = ("diverged", "tied")  # history columns written to log.csv as ints

OnCheckpoint = Callable[[Path, EvolvedParams, ESState], None]
"""``on_checkpoint(out, params, state)``: writes extra files derived from the state."""


class RunDirectoryError(ValueError):
    """The output directory holds a run that this one may not continue or overwrite."""


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """``arrays`` serialised with ``np.savez`` (no pickle)."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file (no pickle)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _canonical(obj: Any) -> Any:
    return json.loads(json.dumps(obj, sort_keys=True))


def check_run_directory(out: Path, run: dict[str, Any], resume: bool) -> bool:
    """Check that ``out`` may hold the run described by ``run``; True if there is state to resume.

    A directory without ``run.json`` starts a new run. One holding the same run continues
    it with ``resume`` and is refused without; one holding a different run is always refused.
    """
    run_file = Path(out) / RUN_FILE
    if not run_file.exists():
        return False
    try:
        stored = json.loads(run_file.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise RunDirectoryError(f"{out} holds an unreadable {RUN_FILE}: {error}") from None
    wanted = _canonical(run)
    if stored != wanted:
        diffs = _differences(stored, wanted)
        raise RunDirectoryError(
            f"{out} holds a different run ({'; '.join(diffs[:5])}); "
            "choose another output directory (--out)"
        )
    if not resume:
        done = ""
        state_file = Path(out) / STATE_FILE
        if state_file.exists():
            done = f" ({int(load_npz(state_file)['generation'])} generations done)"
        raise RunDirectoryError(
            f"{out} already holds this run{done}; pass --resume to continue it, "
            "or choose another output directory (--out)"
        )
    return (Path(out) / STATE_FILE).exists()


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for key in sorted(set(a) | set(b)):
            name = f"{prefix}{key}"
            if key not in a or key not in b:
                out.append(f"{name} only in {'the stored run' if key in a else 'this run'}")
            else:
                out.extend(_differences(a[key], b[key], f"{name}."))
        return out
    return [] if a == b else [f"{prefix.rstrip('.')}: stored {a!r}, now {b!r}"]


class History:
    """The per-generation history of a run: one list of floats per :data:`HISTORY` column."""

    def __init__(self, columns: dict[str, list[float]] | None = None):
        self.columns = columns or {k: [] for k in HISTORY}

    @classmethod
    def from_state(cls, arrays: dict[str, np.ndarray], path: Path) -> History:
        """The history stored in the ``es_state.npz`` arrays read from ``path``."""
        lacking = [f"history_{k}" for k in HISTORY if f"history_{k}" not in arrays]
        if lacking:
            raise RunDirectoryError(
                f"{path} was written by an older timegen (it lacks {', '.join(lacking)}) and "
                "cannot be resumed exactly; start the run again in another output directory "
                "(--out)"
            )
        return cls({k: [float(x) for x in arrays[f"history_{k}"]] for k in HISTORY})

    def append(
        self, fitness: np.ndarray, diverged: np.ndarray, sigma: float, seconds: float
    ) -> None:
        """Add the row of a generation: its raw fitnesses ``(N,)``, diverged episodes per
        candidate ``(N,)``, the σ it was sampled with and its wall seconds."""
        row = {
            "mean": fitness.mean(),
            "max": fitness.max(),
            "min": fitness.min(),
            "sigma": sigma,
            "seconds": seconds,
            "diverged": diverged.sum(),
            "tied": fitness.max() == fitness.min(),
        }
        for key in HISTORY:
            self.columns[key].append(float(row[key]))

    def last(self, key: str) -> float:
        """The newest generation's ``key``."""
        return self.columns[key][-1]

    @property
    def ties(self) -> int:
        """Generations whose candidates all scored the same fitness."""
        return int(sum(self.columns["tied"]))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every column as a float64 array (a copy)."""
        return {k: np.asarray(v, np.float64) for k, v in self.columns.items()}


def log_csv(history: dict[str, np.ndarray], start: int = 0, header: bool = True) -> bytes:
    """Rows ``start ..`` of ``log.csv`` (with its header when ``header``)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    if header:
        writer.writerow(LOG_COLUMNS)
    for g in range(start, len(history["mean"])):
        writer.writerow(
            [
                g,
                *(repr(float(history[k][g])) for k in ("mean", "max", "min", "sigma")),
                f"{history['seconds'][g]:.6f}",
                *(int(history[k][g]) for k in _COUNTS),
            ]
        )
    return text.getvalue().encode()


@dataclass(frozen=True)
class Snapshot:
    """The run after a generation: what one checkpoint writes."""

    params: EvolvedParams
    state: ESState
    history: dict[str, np.ndarray]


class RunDirectory:
    """The files of one run in ``path`` (see the module docstring), written from snapshots."""

    def __init__(
        self, path: Path, on_checkpoint: OnCheckpoint | None = None, extras_interval: float = 2.0
    ):
        self.path = Path(path)
        self.on_checkpoint = on_checkpoint
        self.extras_interval = extras_interval
        self._rows_on_disk = -1  # log.csv rows written so far (-1: rewrite it from the state)
        self._last_extras = -np.inf  # when the on_checkpoint files were last written

    def open(
        self, identity: dict[str, Any], resume: bool
    ) -> tuple[EvolvedParams, ESState, History] | None:
        """Check that the directory may hold the run ``identity`` (:func:`check_run_directory`)
        and create it with ``run.json``; the saved run when there is one to resume."""
        found = check_run_directory(self.path, identity, resume)
        self.path.mkdir(parents=True, exist_ok=True)
        if not (self.path / RUN_FILE).exists():
            text = json.dumps(identity, indent=2, sort_keys=True)
            write_atomic(self.path / RUN_FILE, text, durable=True)
        if not found:
            return None
        arrays = load_npz(self.path / STATE_FILE)
        params, state = es_from_arrays(arrays)
        return params, state, History.from_state(arrays, self.path / STATE_FILE)

    def save(self, snapshot: Snapshot, last: bool) -> None:
        """Write ``es_state.npz`` (durably), then the derived files."""
        arrays = es_to_arrays(snapshot.params, snapshot.state)
        arrays.update({f"history_{k}": v for k, v in snapshot.history.items()})
        write_atomic(self.path / STATE_FILE, npz_bytes(arrays), durable=True)
        self.save_derived(snapshot, last)

    def save_derived(self, snapshot: Snapshot, last: bool) -> None:
        """Write the files rebuilt from the state: ``log.csv`` (new rows appended) and the
        ``on_checkpoint`` files (when ``extras_interval`` has passed, or ``last``)."""
        history = snapshot.history
        rows = len(history["mean"])
        if self._rows_on_disk < 0:
            write_atomic(self.path / LOG_FILE, log_csv(history))
        elif rows > self._rows_on_disk:
            with open(self.path / LOG_FILE, "ab") as f:  # a torn row is rebuilt on resume
                f.write(log_csv(history, start=self._rows_on_disk, header=False))
        self._rows_on_disk = rows
        now = time.monotonic()
        if self.on_checkpoint is not None and (
            last or now >= self._last_extras + self.extras_interval
        ):
            self._last_extras = now
            self.on_checkpoint(self.path, snapshot.params, snapshot.state)


__all__ = [
    "HISTORY",
    "LOG_COLUMNS",
    "LOG_FILE",
    "RUN_FILE",
    "STATE_FILE",
    "History",
    "OnCheckpoint",
    "RunDirectory",
    "RunDirectoryError",
    "Snapshot",
    "check_run_directory",
    "load_npz",
    "log_csv",
    "npz_bytes",
]
