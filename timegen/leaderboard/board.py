"""Building a board: cache keys, scoring what is stale, keeping what a failure did not
replace, and writing the board's files.

**Cache.** A stored result is reused only when its cache key matches (:func:`cache_key`:
the SHA-256 of the agent's content, :func:`timegen.content.agent_key`: checkpoints, agent
table and every file of a third-party agent's folder; the protocol version
and settings, and timegen's version; by content, so a board folder copied elsewhere keeps
its keys) and its lifetimes verify against the manifest this build writes
(:mod:`.evidence`); its summary is then computed again from them. A result whose scoring
failed is never reused.

**Nothing is lost.** A new result is scored into ``results/.<name>.new/`` (each finished run
kept there at once, so an interrupted build resumes) and swapped in only once completely
written. When a rebuild fails (the scoring raises, an agent misbehaves, or the submission
file became invalid) and a complete earlier result exists, that result stays, on disk and on
the board, marked failed with the reason. ``results/<name>/`` is removed only when no
submission file declares ``name`` any more (valid or not). A new submission that reuses the
name of an entry the board holds is refused and the entry stays as it was
(:func:`~timegen.leaderboard.load.keep_owners`).
"""

from __future__ import annotations

import shutil
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import astuple, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

import timegen
from timegen import scoring
from timegen.content import agent_key, digest
from timegen.files import make_folder, write_atomic
from timegen.protocol import VERSION, TaskProtocol
from timegen.submission import Submission, missing_runs
from timegen.summary import summary_json
from timegen.tasks import TASKS, get_task
from timegen.text import clean_text

from . import page, readme
from .entry import BuildReport, Entry
from .evidence import Evidence, Manifest, Scratch, result_record, summary_of, verified
from .figures import write_plots
from .load import (
    declared_name,
    keep_owners,
    load_each,
    names_to_keep,
    read_leniently,
    submission_files,
)
from .ranking import rank
from .results_csv import write_csv

Log = Callable[[str], None]


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.now(UTC).isoformat(timespec="seconds")


# ------------------------------------------------------------------------ cache


def key_of(agent: str, protocol: TaskProtocol) -> str:
    """The cache key of an agent's content key ``agent`` under ``protocol``."""
    return digest({"agent": agent, "protocol": [VERSION, *map(str, astuple(protocol))],
                   "timegen": timegen.__version__})  # fmt: skip


def cache_key(submission: Submission, protocol: TaskProtocol) -> str:
    """SHA-256 of the agent's content (:func:`timegen.content.agent_key`: checkpoint bytes,
    agent table, code), the protocol (version, settings) and timegen's version; where the
    board folder lies does not enter it."""
    return key_of(agent_key(submission), protocol)


def verified_summary(
    out: Path, submission: Submission, manifest: Manifest
) -> dict[str, Any] | None:
    """The summary of the result in ``out``, computed again from its lifetimes when the
    board's manifest vouches for them (:func:`.evidence.verified`), else None."""
    found = verified(out.parent, out.name, manifest)
    return summary_of(found, submission) if isinstance(found, Evidence) else None


def cached_summary(
    out: Path, submission: Submission, key: str, manifest: Manifest
) -> tuple[dict[str, Any] | None, str]:
    """``(summary, note)``: the stored result in ``out`` when its cache key is ``key`` and its
    lifetimes verify, its summary computed from them (a ``summary.json`` that differs is
    written again, and ``note`` says so); else ``(None, why)`` (``why`` empty when there is
    simply no result of this key)."""
    record = manifest.entries.get(out.name)
    if record is None or record.get("cache_key") != key:
        return None, ""
    found = verified(out.parent, out.name, manifest)
    if not isinstance(found, Evidence):
        return None, f"its stored result is not reused: {found}"
    if record.get("submission") is None:  # a record from before the manifest named its owner
        manifest.record(out.name, {**record, "submission": submission.path.name})
    summary = summary_of(found, submission)
    text = summary_json(summary)
    path = out / "summary.json"
    if not path.is_file() or path.read_text(errors="replace") != text:
        write_atomic(path, text)
        return summary, "summary.json differed from what its lifetimes give; written again"
    return summary, ""


# ---------------------------------------------------------------------- scoring


def scratch_folder(out: Path) -> Path:
    """Where a new result for ``out`` is scored before it is swapped in."""
    return out.with_name(f".{out.name}.new")


def swap_in(new: Path, out: Path) -> None:
    """Replace ``out`` by the completely written ``new`` (without its per-run files, and
    without an agent-logs folder the agent wrote nothing to)."""
    shutil.rmtree(new / "runs", ignore_errors=True)
    logs = new / scoring.LOGS_FOLDER
    if logs.is_dir() and not any(logs.iterdir()):
        logs.rmdir()
    old = out.with_name(f".{out.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if out.exists():
        out.rename(old)
    new.rename(out)
    shutil.rmtree(old, ignore_errors=True)


def score_entry(
    submission: Submission,
    protocol: TaskProtocol,
    out: Path,
    figures: bool = True,
    step_timeout: float = 10.0,
    executor: str = "serial",
    workers: int | None = None,
    on_run: Callable[[pd.DataFrame], None] | None = None,
    address: str | None = None,
    manifest: Manifest | None = None,
) -> Entry:
    """Score one submission into ``out`` (its runs on ``executor``, ``on_run`` told of each
    as it completes, see :func:`timegen.scoring.score_submission`); never raises.

    The new result replaces what was in ``out`` only once it is completely written. A
    scoring that raises, or one that records an error while ``out`` holds a complete earlier
    result, leaves that result in place and on the entry (``previous``).
    """
    manifest = manifest or Manifest.load(out.parent)
    agent = agent_key(submission)
    key = key_of(agent, protocol)
    new = scratch_folder(out)
    previous = verified_summary(out, submission, manifest)
    kept = " (the previous result is kept)" if previous else ""
    try:
        result = scoring.score_submission(
            submission, protocol=protocol, step_timeout=step_timeout, out=new,
            executor=executor, workers=workers, address=address, on_run=on_run,
            ledger=Scratch(manifest, submission.name),
        )  # fmt: skip
    except Exception as exc:  # a submission must not bring the board down
        message = clean_text(f"scoring raised {type(exc).__name__}: {exc}") + kept
        return Entry(submission, "failed", previous or {}, message, previous=bool(previous))
    if result.error and previous:  # the runs scored are kept in `new` for the next build
        return Entry(submission, "failed", previous, result.error + kept, previous=True)
    stamp = {"cache_key": None if result.error else key, "scored_at": now()}
    result.summary["leaderboard"] = stamp
    scoring.write_results(result, new, figures=figures)
    swap_in(new, out)
    manifest.record(submission.name, result_record(
        submission, protocol, stamp["cache_key"], agent, out / "lifetimes.csv", stamp["scored_at"]
    ))  # fmt: skip
    status = "failed" if result.error else "scored"
    return Entry(submission, status, result.summary, result.error)


def previous_entry(path: Path, root: Path, problem: str, manifest: Manifest) -> Entry | None:
    """For a submission file that is invalid now, its earlier complete (verified) result as
    a failed entry (None when there is none, or its task is unknown)."""
    data = read_leniently(path) or {}
    name = declared_name(path)
    record = manifest.entries.get(name) if name else None
    if record is None or record.get("env_id") not in TASKS:
        return None
    table = data.get("checkpoints")
    checkpoints = {
        int(h): tuple(Path(f) for f in files if isinstance(f, str))
        for h, files in (table.items() if isinstance(table, dict) else ())
        if str(h).isdigit() and isinstance(files, list)
    }
    agent = data.get("agent")
    authors = data.get("authors")
    sub = Submission(
        path=path.resolve(),
        name=str(name),
        authors=tuple(map(str, authors)) if isinstance(authors, list) else (),
        env_id=record["env_id"],
        description=str(data.get("description", "")),
        agent=dict(agent) if isinstance(agent, dict) else {},
        checkpoints=checkpoints,
    )
    summary = verified_summary(root / "results" / str(name), sub, manifest)
    if summary is None:
        return None
    return Entry(sub, "failed", summary, f"{problem} (the previous result is kept)", previous=True)


def prune_results(root: Path, keep: set[str]) -> None:
    """Remove ``results/<name>/`` folders (and scratch folders) of submissions that are no
    longer on the board. A symbolic link there is not the board's: it is removed itself,
    never followed (its target, wherever it points, is left alone)."""
    for folder in (root / "results").glob("*/"):
        name = folder.name
        stale = (name[1:-4] not in keep if name.startswith(".") and name.endswith((".new", ".old"))
                 else name not in keep and (folder / "summary.json").is_file())  # fmt: skip
        if folder.is_symlink() and (stale or name in keep):
            folder.unlink()
        elif stale:
            shutil.rmtree(folder)


@dataclass
class _Progress:
    """The build's messages and its overall bar (over runs: one per checkpoint)."""

    bar: Any
    log: Log

    def say(self, message: str) -> None:
        with tqdm.external_write_mode(file=sys.stderr):
            self.log(message)


def _runs(submission: Submission) -> int:
    """Runs (checkpoints) a scoring of ``submission`` evaluates."""
    return sum(submission.runs(h) for h in submission.horizons)


def collect(
    root: Path,
    submissions: Sequence[Submission],
    protocols: Mapping[str, TaskProtocol],
    figures: bool,
    step_timeout: float,
    progress: _Progress,
    executor: str = "serial",
    workers: int | None = None,
    address: str | None = None,
) -> list[Entry]:
    """An entry per submission: the cached result when fresh, else a new score (the bar
    moves with each run scored)."""
    entries: dict[str, Entry] = {}
    stale = []
    manifest = Manifest.load(root / "results")
    for sub in submissions:
        key = cache_key(sub, protocols[sub.env_id])
        summary, note = cached_summary(root / "results" / sub.name, sub, key, manifest)
        if note:
            progress.say(f"{sub.name}: {note}")
        if summary is None:
            stale.append(sub)
        else:
            entries[sub.name] = Entry(sub, "cached", summary)
            progress.bar.update(_runs(sub))
    progress.say(
        f"{len(entries)} of {len(submissions)} submissions cached; scoring {len(stale)} "
        f"({sum(map(_runs, stale))} runs)"
    )
    for sub in stale:
        progress.say(f"scoring {sub.name} ({sub.env_id}, {_runs(sub)} runs) ...")
        progress.bar.set_postfix_str(sub.name)
        out = root / "results" / sub.name
        scored = 0

        def one_run(table: pd.DataFrame) -> None:
            nonlocal scored
            scored += 1
            progress.bar.update(1)

        entry = score_entry(sub, protocols[sub.env_id], out, figures, step_timeout, executor,
                            workers, one_run, address, manifest)  # fmt: skip
        progress.bar.update(_runs(sub) - scored)  # the runs a stopped scoring did not reach
        progress.say(f"{entry.status:7} {sub.name}" + (f": {entry.error}" if entry.error else ""))
        entries[sub.name] = entry
    return [entries[s.name] for s in submissions]


def build(
    root: str | Path = "leaderboard",
    protocols: Mapping[str, TaskProtocol] | None = None,
    figures: bool = True,
    step_timeout: float = 10.0,
    log: Log = lambda message: None,
    progress: bool = False,
    executor: str = "serial",
    workers: int | None = None,
    address: str | None = None,
) -> BuildReport:
    """Score what is missing or stale and write the board's files into ``root``.

    ``protocols`` overrides the protocol of some tasks (tests use tiny ones); every other
    task uses its own (:attr:`timegen.tasks.Task.protocol`). Problems are collected in the
    report, never raised. ``log`` receives a line before each phase; ``progress`` shows an
    overall bar over the runs on stderr. ``executor``, ``workers`` and ``address`` run each
    submission's checkpoints (:mod:`timegen.jobs`; the results are the same on any).
    """
    root = Path(root)
    make_folder(root / "results")
    files = submission_files(root)
    log(f"reading {len(files)} submission files in {root / 'submissions'} ...")
    loaded, problems = load_each(files, root)
    submissions, refused = keep_owners(loaded, root)
    problems += refused
    chosen = {
        s.env_id: (protocols or {}).get(s.env_id) or get_task(s.env_id).protocol
        for s in submissions
    }
    total = sum(map(_runs, submissions))
    with tqdm(
        total=total,
        unit="run",
        desc="leaderboard",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    ) as bar:
        entries = collect(root, submissions, chosen, figures, step_timeout, _Progress(bar, log),
                          executor, workers, address)  # fmt: skip
    problems += [f"{e.submission.path}: scoring failed: {e.error}" for e in entries if e.error]
    manifest = Manifest.load(root / "results")
    kept = _previous_entries(root, files, loaded, problems, manifest)
    problems += [
        f"{e.submission.path}: its result scored on {e.summary['leaderboard']['scored_at'][:10]} "
        "is kept on the board until the file is valid again"
        for e in kept
    ]
    entries += kept
    for entry in entries:
        env_id = entry.submission.env_id
        protocol = chosen.setdefault(
            env_id, (protocols or {}).get(env_id) or get_task(env_id).protocol
        )
        entry.missing = tuple(missing_runs(entry.submission, protocol))
    keep = names_to_keep(files)
    if keep is not None:  # a file whose name cannot be read might own any folder
        prune_results(root, keep)
        manifest.keep_only(keep)
    return BuildReport(
        entries, problems, write_board(root, entries, problems, chosen, figures, log)
    )


def _previous_entries(
    root: Path,
    files: Sequence[Path],
    loaded: Sequence[Submission],
    problems: Sequence[str],
    manifest: Manifest,
) -> list[Entry]:
    """Failed entries, with their earlier results, for the files that are invalid now."""
    valid = {s.path for s in loaded}
    out = []
    for path in files:
        if path.resolve() in valid:
            continue
        mine = [p for p in problems if p.startswith(str(path))]
        entry = previous_entry(path, root, "; ".join(mine) or f"{path}: invalid", manifest)
        if entry is not None:
            out.append(entry)
    return out


def write_board(
    root: Path,
    entries: Sequence[Entry],
    problems: Sequence[str],
    protocols: Mapping[str, TaskProtocol],
    figures: bool,
    log: Log,
) -> list[Path]:
    """Write ``results.csv``, the figures, ``README.md`` and ``index.html``."""
    board = rank(entries)
    written = [write_csv(entries, root / "results.csv")]
    if figures:
        log(f"drawing the figures of {len(board)} task{'' if len(board) == 1 else 's'} ...")
        written += write_plots(root, board)
    date = board_date(entries)
    log("writing README.md and index.html ...")
    for name, render in (("README.md", readme.render_markdown), ("index.html", page.render_html)):
        write_atomic(root / name, render(root, board, entries, problems, protocols, date))
        written.append(root / name)
    return written


def board_date(entries: Sequence[Entry]) -> str:
    """The date of the newest result on the board (today when there is none)."""
    stamps = [
        e.summary.get("leaderboard", {}).get("scored_at") or "" for e in entries if e.has_result
    ]
    return (max(stamps, default="") or now())[:10]
