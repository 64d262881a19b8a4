"""A submission's folder tree: where the paths of a submission may lead.

Every path of a submission (``path``, checkpoints) is relative to its file and must
resolve, symlinks followed, inside the submission's folder tree (:func:`submission_root`),
so that a result depends only on files that came with the submission, and that nothing
(its cache key, its scoring) reads or walks the rest of the filesystem. A reference
agent's checkpoints may also lie in the folders of checkpoints its installed agent kind
ships (:func:`shipped_folders`), named ``shipped:FILE`` wherever the submission lies
(:func:`resolve_shipped`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from timegen.agents import agent_kinds

BOARD_FOLDER = "submissions"
"""A leaderboard keeps its submission files in ``ROOT/submissions/``."""
SHIPPED = "shipped:"
"""A checkpoint named ``shipped:FILE`` is ``FILE`` in the folders its agent kind ships."""
MAX_CODE_ENTRIES = 10_000
"""Most files and folders in a third-party agent's ``path`` folder (walked for its files)."""


def submission_root(path: str | Path) -> Path:
    """The folder tree a submission's paths must stay in (resolved): the folder holding the
    file, or the board around it for a file in a board's ``submissions/`` folder."""
    folder = Path(path).resolve().parent
    return folder.parent if folder.name == BOARD_FOLDER else folder


def resolve_inside(name: str, base: Path, roots: Sequence[Path]) -> tuple[Path | None, str]:
    """``(path, "")``: ``name`` resolved against ``base`` (symlinks followed), when it lies
    inside one of ``roots`` (the first is the submission's tree); else ``(None, why)``.

    An absolute ``name`` is refused even inside the tree (a submission must move with it).
    """
    if Path(name).is_absolute():
        return None, f"absolute path {name!r}: give it relative to the submission file"
    try:
        resolved = (base / name).resolve()
    except (OSError, RuntimeError, ValueError) as exc:
        return None, f"path {name!r} cannot be resolved: {exc}"
    if not any(resolved.is_relative_to(root) for root in roots):
        return None, (
            f"path {name!r} leads outside the submission's folder tree {roots[0]} "
            f"(to {resolved}); every path must stay inside it"
        )
    return resolved, ""


def shipped_folders(kind: Any) -> list[Path]:
    """Folders of checkpoints the installed provider of agent ``kind`` ships (its optional
    ``checkpoint_folders``), resolved; none for an unknown kind."""
    provider = agent_kinds().get(kind) if isinstance(kind, str) else None
    return [Path(f).resolve() for f in getattr(provider, "checkpoint_folders", ())]


def resolve_shipped(name: str, kind: Any) -> tuple[Path | None, str]:
    """``(path, "")``: the checkpoint ``name`` = ``shipped:FILE`` names, ``FILE`` in a folder
    of checkpoints that agent ``kind``'s installed provider ships (:func:`shipped_folders`),
    found wherever the submission lies; else ``(None, why)``."""
    file = name.removeprefix(SHIPPED)
    if not file or file in (".", "..") or Path(file).name != file:
        return None, (f"{name!r}: give a file name after {SHIPPED!r} (no folder), e.g. "
                      f"'{SHIPPED}ann-oja-ff-h100-s0.npz'")  # fmt: skip
    folders = shipped_folders(kind)
    for folder in folders:
        path, _ = resolve_inside(file, folder, [folder])
        if path is not None and path.is_file():
            return path, ""
    where = ", ".join(map(str, folders)) or "no folder"
    return None, f"{name!r}: agent kind {kind!r} ships no checkpoint {file!r} (in {where})"


def walk_code(folder: Path, root: Path) -> tuple[list[Path], str]:
    """``(files, "")``: every file under ``folder`` (symlinks followed, ``__pycache__``
    skipped), sorted: its code and the data it reads (``gains.json``), so that a result's
    keys change when any of them does; or ``([], why)``: an entry resolves outside ``root``,
    or there are more than :data:`MAX_CODE_ENTRIES` entries (the walk stops there)."""
    found: list[Path] = []
    seen: set[Path] = set()
    stack, entries = [Path(folder)], 0
    while stack:
        current = stack.pop()
        real = current.resolve()
        if not real.is_relative_to(root):
            return [], f"{current} resolves to {real}, outside the submission's folder {root}"
        if real in seen:  # a symlink back to a folder already walked
            continue
        seen.add(real)
        try:
            with os.scandir(current) as listing:
                for entry in listing:
                    entries += 1
                    if entries > MAX_CODE_ENTRIES:
                        return [], (
                            f"more than {MAX_CODE_ENTRIES:,} files and folders to walk for the "
                            "agent's code; point path at the folder that holds it"
                        )
                    item = Path(entry.path)
                    if entry.is_dir():
                        if entry.name != "__pycache__":
                            stack.append(item)
                    else:
                        target = item.resolve()
                        if not target.is_relative_to(root):
                            return [], (
                                f"{item} resolves to {target}, outside the submission's "
                                f"folder {root}"
                            )
                        if target.is_file():
                            found.append(item)
        except OSError as exc:
            return [], f"cannot read {current}: {exc.strerror or exc}"
    return sorted(found), ""


__all__ = [
    "BOARD_FOLDER",
    "MAX_CODE_ENTRIES",
    "SHIPPED",
    "resolve_inside",
    "resolve_shipped",
    "shipped_folders",
    "submission_root",
    "walk_code",
]
