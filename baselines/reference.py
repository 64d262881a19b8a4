"""The reference agents as a ``timegen.agents`` plugin: how the scorer loads ``kind = ...``.

``pyproject.toml`` registers :data:`REFERENCE` in the ``timegen.agents`` entry-point group,
so a submission naming a kind of :data:`timegen.baselines.agents.AGENTS` (or of its
``VARIANTS``: ``ann-abcd-nr``, ``snn-oja-printed``, ``snn-stdp-soft``) is scored from its
checkpoint files without the core importing this package.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from timegen.baselines.agents import AGENTS, VARIANTS, PlasticAgent
from timegen.baselines.checkpoint import CheckpointError, load_checkpoint


class ReferenceKinds:
    """:class:`timegen.agents.AgentKinds` of the reference plastic agents."""

    kinds = (*AGENTS, *VARIANTS)  # timegen.baselines has registered its variants on import
    checkpoint_folders = (Path(__file__).resolve().parent / "checkpoints",)
    """The checkpoints shipped with timegen: a submission may list them from anywhere
    (:mod:`timegen.confine`)."""

    def load(self, kind: str, checkpoint: Path, env_id: str, horizon: int,
             expect: Mapping[str, Any]) -> PlasticAgent:  # fmt: skip
        """The agent in ``checkpoint``: ``kind`` trained on ``env_id`` at ``horizon``, with
        the ``topology`` / ``neuron`` in ``expect`` (when given)."""
        loaded = load_checkpoint(checkpoint, kind=kind, env_id=env_id)
        for key in ("topology", "neuron"):
            want, have = expect.get(key), getattr(loaded.spec, key)
            if want is not None and have is not None and want != have:
                raise CheckpointError(
                    f"{checkpoint}: checkpoint {key} is {have!r} but the submission says {want!r}"
                )
        if loaded.horizon not in (None, horizon):
            raise CheckpointError(
                f"{checkpoint}: trained at horizon {loaded.horizon} but listed under horizon "
                f"{horizon}"
            )
        return loaded.make_agent()


REFERENCE = ReferenceKinds()

__all__ = ["REFERENCE", "ReferenceKinds"]
