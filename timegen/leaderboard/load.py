"""A board's submission files: finding, loading and validating them.

Problems (an invalid file, e.g. an unknown task; two submissions with one name) are
returned as ``file:line: message`` strings, never raised, so the rest of a board is still
built.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from timegen.leaderboard.evidence import Manifest
from timegen.scoring import reference_agent
from timegen.submission import Submission, SubmissionError, load_submission


def submission_files(root: Path) -> list[Path]:
    """The submission files of a board, sorted."""
    return sorted((root / "submissions").glob("*.toml"))


def read_leniently(path: Path) -> dict[str, Any] | None:
    """A submission file's TOML table without validation (None if it cannot be read)."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None


def declared_name(path: Path) -> str | None:
    """The ``name`` a submission file declares, read leniently (None if it cannot be read):
    a file that fails validation still owns its results folder."""
    name = (read_leniently(path) or {}).get("name")
    return name if isinstance(name, str) else None


def load_all(paths: Iterable[Path], root: Path | None = None) -> tuple[list[Submission], list[str]]:
    """Load ``paths``; invalid files and every file of a duplicated name become problems.

    ``root`` is the folder tree the submissions' paths must stay inside (a board's folder;
    default: :func:`timegen.submission.load_submission`'s)."""
    loaded, problems = load_each(paths, root)
    return unique_names(loaded), problems + duplicate_problems(loaded)


def load_each(
    paths: Iterable[Path], root: Path | None = None
) -> tuple[list[Submission], list[str]]:
    """Load ``paths`` (each file once, inside ``root``); invalid files become problems."""
    loaded: list[Submission] = []
    problems: list[str] = []
    unique = {Path(p).resolve(): Path(p) for p in reversed(list(paths))}  # each file once
    for path in reversed(unique.values()):
        try:
            loaded.append(load_submission(path, root=root))
        except SubmissionError as exc:
            problems.extend(exc.problems)
    return loaded, problems


def duplicate_problems(submissions: Sequence[Submission]) -> list[str]:
    """A problem per name that more than one of ``submissions`` uses."""
    by_name: dict[str, list[Submission]] = {}
    for sub in submissions:
        by_name.setdefault(sub.name, []).append(sub)
    return [
        f"duplicate name {name!r} in {', '.join(str(s.path) for s in subs)}: names must be "
        "unique; none is ranked"
        for name, subs in by_name.items()
        if len(subs) > 1
    ]


def result_owner(root: Path, subs: Sequence[Submission]) -> Submission | None:
    """Of ``subs`` (sharing one name), the one whose result ``root/results/<name>/`` holds:
    the submission file the board's manifest (written by the build alone) records it was
    scored from (None: no result, or it names none of them)."""
    record = Manifest.load(root / "results").entries.get(subs[0].name, {})
    owners = [s for s in subs if s.path.name == record.get("submission")]
    return owners[0] if len(owners) == 1 else None


def keep_owners(
    submissions: Sequence[Submission], root: Path
) -> tuple[list[Submission], list[str]]:
    """``submissions`` without those that reuse a name another one uses, and a problem for
    each: a name whose result the board holds stays with the submission it was scored from
    (:func:`result_owner`; a newcomer is refused and nothing of the entry is touched), a
    name with no owner is ranked for none of them."""
    by_name: dict[str, list[Submission]] = {}
    for sub in submissions:
        by_name.setdefault(sub.name, []).append(sub)
    kept, problems = [], []
    for name, subs in by_name.items():
        owner = result_owner(root, subs) if len(subs) > 1 else subs[0]
        if owner is None:
            problems += duplicate_problems(subs)
            continue
        kept.append(owner)
        problems += [
            f"{s.path}: name {name!r} is already used by {owner.path}, whose result stays on "
            "the board; choose another name (this file was not scored)"
            for s in subs
            if s is not owner
        ]
    order = {id(s): i for i, s in enumerate(submissions)}
    return sorted(kept, key=lambda s: order[id(s)]), problems


def unique_names(submissions: Sequence[Submission]) -> list[Submission]:
    """``submissions`` without those whose name another one uses too."""
    names = [s.name for s in submissions]
    return [s for s in submissions if names.count(s.name) == 1]


def checkpoint_problems(submission: Submission) -> list[str]:
    """A problem per checkpoint of a reference agent that scoring would refuse: its recorded
    kind, task, training horizon, topology or neuron is not what the submission lists it as
    (:func:`timegen.scoring.reference_agent` loads it, as scoring does), or it cannot be
    read; none for a third-party agent (its checkpoints are its own format)."""
    if not submission.is_reference:
        return []
    problems = []
    for horizon in submission.horizons:
        for file in submission.checkpoints[horizon]:
            try:
                reference_agent(submission, file, horizon)
            except Exception as exc:  # a broken checkpoint is a problem, not a crash
                problems.append(f'{submission.path}: checkpoints "{horizon}": {exc}')
    return problems


def validate(paths: Sequence[Path], root: Path | None = None) -> list[str]:
    """Problems of the submission files ``paths`` (empty when all are valid), each reference
    agent's checkpoints checked as scoring checks them (:func:`checkpoint_problems`).

    With ``root`` (a board's folder), every path must stay inside it, and a name that another
    submission of that board already uses is a problem.
    """
    valid, problems = load_all(paths, root)
    problems += [p for sub in valid for p in checkpoint_problems(sub)]
    if root is not None:
        mine = {Path(p).resolve() for p in paths}
        others, _ = load_each(p for p in submission_files(root) if p.resolve() not in mine)
        taken = {s.name: s.path for s in others}
        for sub in valid:
            if sub.name in taken:
                problems.append(
                    f"{sub.path}: name {sub.name!r} is already used by {taken[sub.name]}"
                )
    return problems


def requirements(paths: Sequence[Path]) -> list[str]:
    """The extra pip requirements of the valid submissions among ``paths``, deduplicated."""
    valid, _ = load_all(paths)
    found = (r for s in valid for r in s.agent.get("requirements", []))
    return list(dict.fromkeys(found))


def names_to_keep(paths: Sequence[Path]) -> set[str] | None:
    """The names whose results a build keeps: every name a submission file declares, valid or
    not (None when some file's name cannot be read: then nothing may be removed)."""
    names = {declared_name(p) for p in paths}
    return None if None in names else names  # type: ignore[return-value]
