"""Checkpoints: evolved parameters plus metadata in one ``.npz`` file, no pickle.

A checkpoint holds two arrays: ``params`` (float64, ``(M,)`` for one individual or
``(P, M)``) and ``metadata``, a JSON string (0-d unicode array) with ``format``
(:data:`FORMAT`), ``parameter_map``, ``kind``, ``obs_dim``, ``action_dim``, ``discrete``,
``topology``, ``neuron``, ``hidden``, ``settings``, ``rate_scale`` (the agent spec),
``env_id``, ``horizon`` (training horizon H, or null), ``timegen_version``,
``params_sha256`` and any ``extra`` the caller adds (e.g. ES generation, fitness). Files
are read with ``allow_pickle=False``; anything truncated, corrupt or mismatched raises
:class:`CheckpointError` naming the file and the problem.

``params`` is the evolved vector θ, which becomes the network's values through the mapping
of :mod:`timegen.baselines.parameters`; ``parameter_map`` records that mapping's version
(:data:`~timegen.baselines.parameters.PARAMETER_MAP`), and a checkpoint written for another
mapping is refused. Format 1 (``timegen-agent-checkpoint/1``) stored θ in the units before
the mapping existed (rates and SNN weights as raw θ entries); there is no exact conversion,
so a format-1 file is refused with an error saying so: retrain it with ``timegen train`` or
use the checkpoints shipped with this version. ``rate_scale`` (the value of a rate per unit of
θ) is written into every checkpoint; one written before it was recorded loads at
:data:`~timegen.baselines.parameters.RATE_SCALE` (10⁻³), the scale it was trained at; an SNN
checkpoint whose ``settings`` lack ``encoding`` loads at ``rate``
(:func:`~timegen.baselines.neurons.stored_settings`), the encoding it was trained at.
"""

from __future__ import annotations

import functools
import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from timegen.agents import AgentLoadError
from timegen.baselines.agents import AGENTS, VARIANTS, AgentSpec, PlasticAgent, make_agent
from timegen.baselines.neurons import stored_settings
from timegen.baselines.parameters import PARAMETER_MAP, RATE_SCALE
from timegen.npz import BoundedNpz, NpzError

FORMAT = "timegen-agent-checkpoint/2"
"""The format written and read; format 2 adds ``parameter_map`` (θ's mapping to values)."""
FORMAT_1 = "timegen-agent-checkpoint/1"
"""The format before the parameter-units change, refused on load (θ in other units)."""
_RETRAIN = (
    "retrain the agent with `timegen train`, or use the checkpoints shipped with this version "
    "of timegen"
)
"""What to do about a checkpoint whose θ this timegen cannot read in its units."""
MAX_METADATA_BYTES = 1 << 20
"""The largest metadata array read (a checkpoint's is about 1 kB)."""
SPEC_FIELDS = ("kind", "obs_dim", "action_dim", "discrete", "topology", "neuron", "hidden")


class CheckpointError(AgentLoadError):
    """A checkpoint file is unreadable, corrupt, or does not match what was expected."""


@functools.cache
def _version() -> str:
    """The installed timegen's version (looked up once per process)."""
    try:
        return version("timegen")
    except PackageNotFoundError:
        return "unknown"


def _sha256(params: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(params, dtype=np.float64).tobytes()).hexdigest()


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint: parameters, agent spec and training metadata."""

    path: Path
    params: np.ndarray
    spec: AgentSpec
    env_id: str
    horizon: int | None
    timegen_version: str
    extra: dict[str, Any] = field(default_factory=dict)

    def make_agent(self, backend: str = "numpy", frozen: bool = False) -> PlasticAgent:
        """The agent, with this checkpoint's parameters loaded; ``frozen``: its frozen twin
        (plasticity rates 0, everything else the same: :meth:`PlasticAgent.frozen_params`)."""
        agent = make_agent(**self.spec.to_dict(), backend=backend)
        agent.set_params(agent.frozen_params(self.params) if frozen else self.params)
        return agent


def save_checkpoint(
    path: str | Path,
    agent: PlasticAgent | AgentSpec,
    params: np.ndarray,
    env_id: str,
    horizon: int | None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``params`` of ``agent`` (or its spec), trained on ``env_id`` at ``horizon``."""
    path = Path(path)
    spec = agent if isinstance(agent, AgentSpec) else agent.spec
    params = np.asarray(params, dtype=np.float64)
    m = make_agent(**spec.to_dict()).num_params
    if params.ndim not in (1, 2) or params.shape[-1] != m:
        raise CheckpointError(f"{path}: params shaped {params.shape}, {spec.kind} needs ({m},)")
    meta = {
        "format": FORMAT,
        "parameter_map": PARAMETER_MAP,
        **spec.to_dict(),
        "rate_scale": spec.rate_scale,
        "env_id": str(env_id),
        "horizon": None if horizon is None else int(horizon),
        "timegen_version": _version(),
        "params_sha256": _sha256(params),
        "extra": extra or {},
    }
    try:
        text = json.dumps(meta, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: metadata is not plain JSON: {e}") from e
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:  # a file object: numpy must not append ".npz"
        np.savez(f, params=params, metadata=np.array(text))
    return path


def load_checkpoint(path: str | Path, **expect: Any) -> Checkpoint:
    """Read a checkpoint; ``expect`` (e.g. ``kind="snn-stdp"``, ``env_id=...``) must match.

    Sizes are checked before anything is decompressed (:class:`timegen.npz.BoundedNpz`): the
    metadata is at most :data:`MAX_METADATA_BYTES`, and ``params`` must be declared float64
    shaped ``(M,)`` or ``(P, M)`` for the agent the metadata describes (a zip bomb is refused
    from its headers)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        with BoundedNpz(path) as data:
            missing = {"params", "metadata"} - set(data.headers)
            if missing:
                raise CheckpointError(f"{path}: missing array(s) {sorted(missing)}")
            meta, spec, m = _metadata(path, data.read("metadata", MAX_METADATA_BYTES))
            shape, dtype = data.headers["params"]
            if dtype != np.float64 or len(shape) not in (1, 2) or shape[-1] != m:
                raise CheckpointError(
                    f"{path}: params are {dtype} {shape}, {spec.kind} needs float64 ({m},)"
                )
            params = data.read("params")
    except CheckpointError:
        raise
    except (NpzError, zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as e:
        msg = f"{path}: not a readable .npz checkpoint (truncated or corrupt?): {e}"
        raise CheckpointError(msg) from e
    return _checked(path, params, meta, spec, m, expect)


def _metadata(path: Path, text: np.ndarray) -> tuple[dict[str, Any], AgentSpec, int]:
    """A checkpoint's metadata, the agent spec it records and that agent's parameter count;
    :class:`CheckpointError` when it is not this format's."""
    try:
        meta = json.loads(str(text))
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path}: metadata is not valid JSON: {e}") from e
    if isinstance(meta, dict) and meta.get("format") == FORMAT_1:
        raise CheckpointError(
            f"{path}: format {FORMAT_1!r} predates the parameter-units change (its θ maps to "
            f"network values in other units than parameter map {PARAMETER_MAP!r}, and there "
            f"is no exact conversion); {_RETRAIN}"
        )
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"{path}: format is {found!r}, expected {FORMAT!r}")
    if meta.get("parameter_map") != PARAMETER_MAP:
        raise CheckpointError(
            f"{path}: parameter map is {meta.get('parameter_map')!r}, this timegen maps θ "
            f"with {PARAMETER_MAP!r} (θ would mean other network values; there is no exact "
            f"conversion); {_RETRAIN}"
        )
    lacking = [k for k in (*SPEC_FIELDS, "env_id", "horizon", "params_sha256") if k not in meta]
    if lacking:
        raise CheckpointError(f"{path}: metadata lacks {lacking}")
    if meta["kind"] not in AGENTS and meta["kind"] not in VARIANTS:
        raise CheckpointError(f"{path}: unknown agent kind {meta['kind']!r}")
    spec = AgentSpec(
        **{k: meta[k] for k in SPEC_FIELDS if k != "hidden"},
        hidden=tuple(meta["hidden"]),
        settings=stored_settings(meta.get("settings", {})),
        rate_scale=meta.get("rate_scale", RATE_SCALE),  # not recorded: trained at the default
    )
    try:
        m = make_agent(**spec.to_dict()).num_params
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: metadata does not describe a valid agent: {e}") from e
    return meta, spec, m


def _checked(path: Path, params: np.ndarray, meta: dict[str, Any], spec: AgentSpec, m: int,
             expect: dict[str, Any]) -> Checkpoint:  # fmt: skip
    """The checkpoint, once ``params`` match the spec (``m`` parameters) and their checksum,
    and ``expect`` matches the metadata."""
    if params.dtype != np.float64 or params.ndim not in (1, 2) or params.shape[-1] != m:
        raise CheckpointError(
            f"{path}: params are {params.dtype} {params.shape}, {spec.kind} needs float64 ({m},)"
        )
    if _sha256(params) != meta["params_sha256"]:
        raise CheckpointError(f"{path}: params do not match their checksum (corrupt file)")
    found = {**meta, "spec": spec}
    for key, want in expect.items():
        have = found.get(key, meta.get("extra", {}).get(key))
        if have != want:
            raise CheckpointError(f"{path}: {key} is {have!r}, expected {want!r}")
    return Checkpoint(
        path=path,
        params=params,
        spec=spec,
        env_id=meta["env_id"],
        horizon=meta["horizon"],
        timegen_version=meta.get("timegen_version", "unknown"),
        extra=meta.get("extra", {}),
    )
