"""The leaderboard: submissions in, ranked tables, plots and a static web page out.

:func:`build` reads ``ROOT/submissions/*.toml`` (the format of :mod:`timegen.submission`),
scores every submission whose result is missing or stale, and writes into ``ROOT``:

- ``results/<name>/``: ``lifetimes.csv`` and ``summary.json`` (the raw material) and the
  submission's own figures; ``summary.json`` carries a ``leaderboard`` record with the
  cache key, the SHA-256 of every file the result depends on and the scoring time;
- ``results.csv``: one row per submission × task with the headline metrics and 95% CIs;
- ``README.md``: per task a table ranked by the task's headline metric, with CIs, the
  protocol and the date of the newest result;
- ``plots/*.png``: lifespan vs training horizon per agent, Kaplan–Meier survival of the
  lifespan ratio per agent, reward over time (reward tasks);
- ``index.html``: the same tables, sortable by clicking a column header, and the plots,
  linked relatively; it needs no network.

**Ranking.** Lifespan tasks: by indefinite fraction (share of lifetimes censored at
``max_lifetime``), ties broken by the Kaplan–Meier median lifespan ratio ``L/H`` (an
infinite median beats any finite one). Reward tasks: by mean retention at ``10·H``.
Entries with equal headline values share a rank (1, 1, 3).

**Perturbation suite** (protocol ``perturb-v1``, :data:`timegen.perturbations.SUITE`): its
tasks form their own section, after the paper's tasks. Lifespan tasks: by indefinite
fraction, then the Kaplan–Meier median of the lifespan after the perturbation ``(L - T)/H``;
reward tasks: by mean recovery (reward rate after / before the perturbation), then the
median time to recover to 80% over H (lower is better).

**Cache.** A stored result is reused only when its cache key matches: the SHA-256 over the
submission file, its checkpoints, the ``.py`` files of a third-party agent's ``path``
folder, the protocol version and settings, and timegen's version. A result whose scoring
failed is never reused.

**Problems** (an invalid file, e.g. an unknown task; two submissions with one name; a
scoring that fails) are collected in :attr:`BuildReport.problems`, listed under "Not
ranked", and the rest of the board is still built. A build never deletes a result it did
not replace: a new result is swapped in only once completely written, a scoring that raises
keeps the previous one, and ``results/<name>/`` is removed only when no submission file
declares ``name`` any more (valid or not).
"""

from __future__ import annotations

import hashlib
import html
import json
import math
import os
import shutil
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import astuple, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from timegen.envs import get_task
from timegen.protocol import PERTURBATION_VERSION, VERSION, TaskProtocol, task_protocol
from timegen.submission import Submission, SubmissionError, load_submission, sha256_file

HEADLINE: dict[str, tuple[str, ...]] = {
    "lifespan": ("indefinite_fraction", "km_median_lifespan_ratio"),
    "reward": ("retention_10",),
}
"""Task kind -> headline metrics of ``summary["headline"]``, in ranking order."""

SUITE_HEADLINE: dict[str, tuple[str, ...]] = {
    "lifespan": ("indefinite_fraction", "km_median_post_ratio"),
    "reward": ("recovery", "recovery_time_ratio"),
}
"""The same for the tasks of the perturbation suite."""

LABELS: dict[str, str] = {
    "indefinite_fraction": "Indefinite fraction",
    "km_median_lifespan_ratio": "KM median L/H",
    "retention_10": "Retention at 10·H",
    "km_median_post_ratio": "KM median (L−T)/H",
    "recovery": "Recovery",
    "recovery_time_ratio": "Time to recover / H",
}

INFINITE_WHEN_MISSING = {"km_median_lifespan_ratio", "km_median_post_ratio", "recovery_time_ratio"}
"""Metrics whose JSON ``null`` means +infinity (JSON has no inf; scoring writes None)."""

LOWER_IS_BETTER = {"recovery_time_ratio"}
"""Headline metrics ranked ascending (all others: higher is better)."""

CSV_COLUMNS: tuple[str, ...] = (
    "task",
    "kind",
    "rank",
    "submission",
    "authors",
    "agent",
    "horizons",
    "lifetimes",
    "status",
    *(f"{m}{s}" for m in LABELS for s in ("", "_low", "_high")),
    "protocol",
    "timegen_version",
    "scored_at",
    "error",
)


@dataclass
class Entry:
    """One submission on the board and what became of it."""

    submission: Submission
    status: str = "pending"
    """``cached`` (result reused), ``scored`` (scored now) or ``failed``."""
    summary: dict[str, Any] = field(default_factory=dict)
    error: str | None = None

    @property
    def name(self) -> str:
        """The submission's name."""
        return self.submission.name

    @property
    def ranked(self) -> bool:
        """True when the entry has a complete result."""
        return self.status in ("cached", "scored")


@dataclass
class BuildReport:
    """What :func:`build` did: the entries, the problems found, the files written."""

    entries: list[Entry]
    problems: list[str]
    written: list[Path] = field(default_factory=list)

    def names(self, status: str) -> list[str]:
        """Names of the entries with ``status``."""
        return [e.name for e in self.entries if e.status == status]

    @property
    def ok(self) -> bool:
        """True when no problem was found."""
        return not self.problems


# ------------------------------------------------------------------ submissions


def submission_files(root: Path) -> list[Path]:
    """The submission files of a board, sorted."""
    return sorted((root / "submissions").glob("*.toml"))


def declared_name(path: Path) -> str | None:
    """The ``name`` a submission file declares, read leniently (None if it cannot be read):
    a file that fails validation still owns its results folder."""
    try:
        name = tomllib.loads(path.read_text(encoding="utf-8")).get("name")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    return name if isinstance(name, str) else None


def load_all(paths: Iterable[Path]) -> tuple[list[Submission], list[str]]:
    """Load ``paths``; invalid files and every file of a duplicated name become problems."""
    loaded: list[Submission] = []
    problems: list[str] = []
    unique = {Path(p).resolve(): Path(p) for p in reversed(list(paths))}  # each file once
    for path in reversed(unique.values()):
        try:
            loaded.append(load_submission(path))
        except SubmissionError as exc:
            problems.extend(exc.problems)
    by_name: dict[str, list[Submission]] = {}
    for sub in loaded:
        by_name.setdefault(sub.name, []).append(sub)
    for name, subs in by_name.items():
        if len(subs) > 1:
            files = ", ".join(str(s.path) for s in subs)
            problems.append(
                f"duplicate name {name!r} in {files}: names must be unique; none is ranked"
            )
    return [s for s in loaded if len(by_name[s.name]) == 1], problems


def validate(paths: Sequence[Path], root: Path | None = None) -> list[str]:
    """Problems of the submission files ``paths`` (empty when all are valid).

    With ``root``, a name that another submission of that board already uses is a problem.
    """
    valid, problems = load_all(paths)
    if root is not None:
        mine = {Path(p).resolve() for p in paths}
        others, _ = load_all(p for p in submission_files(root) if p.resolve() not in mine)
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


# ------------------------------------------------------------------------ cache


def file_digests(submission: Submission) -> dict[str, str]:
    """Path (relative to the TOML's folder) -> SHA-256 of every dependency."""
    base = submission.path.parent
    return {
        Path(os.path.relpath(f, base)).as_posix(): sha256_file(f) for f in submission.dependencies()
    }


def cache_key(submission: Submission, protocol: TaskProtocol) -> str:
    """SHA-256 of the dependencies' digests, the protocol (version, settings), timegen's version."""
    from timegen import __version__

    record = {
        "files": file_digests(submission),
        "protocol": [VERSION, *map(str, astuple(protocol))],
        "timegen": __version__,
    }
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()


def cached_summary(out: Path, key: str) -> dict[str, Any] | None:
    """The stored summary in ``out`` when its cache key is ``key`` (else None)."""
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    stored = summary.get("leaderboard", {}).get("cache_key")
    if stored != key or not (out / "lifetimes.csv").is_file():
        return None
    return summary


# ---------------------------------------------------------------------- scoring


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def score_entry(
    submission: Submission,
    protocol: TaskProtocol,
    out: Path,
    figures: bool = True,
    step_timeout: float = 10.0,
) -> Entry:
    """Score one submission into ``out``; never raises.

    The new result replaces what was in ``out`` only once it is completely written (into a
    sibling folder, then swapped in); a scoring that raises leaves the previous result.
    """
    from timegen.scoring import score_submission, write_results

    key = cache_key(submission, protocol)
    try:
        result = score_submission(submission, protocol=protocol, step_timeout=step_timeout)
    except Exception as exc:  # a submission must not bring the board down
        kept = " (the previous result is kept)" if out.is_dir() else ""
        message = f"scoring raised {type(exc).__name__}: {exc}{kept}"
        return Entry(submission, "failed", error=message)
    result.summary["leaderboard"] = {
        "cache_key": None if result.error else key,
        "files": file_digests(submission),
        "scored_at": _now(),
    }
    new, old = out.with_name(f".{out.name}.new"), out.with_name(f".{out.name}.old")
    shutil.rmtree(new, ignore_errors=True)
    write_results(result, new, figures=figures)
    shutil.rmtree(old, ignore_errors=True)
    if out.exists():
        out.rename(old)
    new.rename(out)
    shutil.rmtree(old, ignore_errors=True)
    status = "failed" if result.error else "scored"
    return Entry(submission, status, result.summary, result.error)


# ---------------------------------------------------------------------- ranking


def metric(summary: Mapping[str, Any], name: str) -> tuple[float, float, float]:
    """``(value, low, high)`` of a headline metric; NaN when absent or undefined.

    summary.json writes an infinite value as ``"inf"``. Results written before that used
    ``null`` for an infinite KM median, so for those metrics ``null`` still reads as
    infinite (a ``null`` bound too, with at least two lifetimes: a CI is only undefined
    below two lifetimes).
    """
    estimate = summary.get("headline", {}).get(name)
    if not estimate:
        return (math.nan, math.nan, math.nan)
    infinite = name in INFINITE_WHEN_MISSING
    enough = summary.get("lifetimes", 0) >= 2

    def number(value: Any, is_bound: bool) -> float:
        if value is not None:
            return float(value)  # numbers, and "inf" / "-inf"
        if infinite and (not is_bound or enough):
            return math.inf
        return math.nan

    return (
        number(estimate.get("value"), False),
        number(estimate.get("low"), True),
        number(estimate.get("high"), True),
    )


def is_suite(task: str) -> bool:
    """True for a task of the perturbation suite."""
    return get_task(task).perturbation is not None


def headline_metrics(task: str) -> tuple[str, ...]:
    """The headline metrics of ``task``, in ranking order."""
    kind = get_task(task).kind
    return (SUITE_HEADLINE if is_suite(task) else HEADLINE)[kind]


def rank_key(entry: Entry) -> tuple[float, ...]:
    """Sort key (ascending = better) from the task's headline metrics; missing sorts last."""
    key = []
    for name in headline_metrics(entry.submission.env_id):
        value = metric(entry.summary, name)[0]
        better_first = value if name in LOWER_IS_BETTER else -value
        key.append(math.inf if math.isnan(value) else better_first)
    return tuple(key)


def rank(entries: Iterable[Entry]) -> dict[str, list[tuple[int, Entry]]]:
    """Task -> ``(rank, entry)`` best first, for the ranked entries; ties share a rank."""
    tasks: dict[str, list[Entry]] = {}
    for entry in entries:
        if entry.ranked:
            tasks.setdefault(entry.submission.env_id, []).append(entry)
    board = {}
    for task in sorted(tasks, key=lambda t: (is_suite(t), t)):
        ordered = sorted(tasks[task], key=lambda e: (rank_key(e), e.name))
        rows: list[tuple[int, Entry]] = []
        for i, entry in enumerate(ordered):
            tied = rows and rank_key(rows[-1][1]) == rank_key(entry)
            rows.append((rows[-1][0] if tied else i + 1, entry))
        board[task] = rows
    return board


# ----------------------------------------------------------------- results.csv


def _agent_label(submission: Submission) -> str:
    agent = submission.agent
    return agent["kind"] if submission.is_reference else agent["entry_point"]


def result_row(entry: Entry, position: int | None) -> dict[str, Any]:
    """The ``results.csv`` row of an entry."""
    sub, summary = entry.submission, entry.summary
    row: dict[str, Any] = {
        "task": sub.env_id,
        "kind": get_task(sub.env_id).kind,
        "rank": position,
        "submission": sub.name,
        "authors": "; ".join(sub.authors),
        "agent": _agent_label(sub),
        "horizons": " ".join(map(str, sub.horizons)),
        "lifetimes": summary.get("lifetimes"),
        "status": "ok" if entry.ranked else "failed",
        "protocol": summary.get("protocol", VERSION),
        "timegen_version": summary.get("timegen_version"),
        "scored_at": summary.get("leaderboard", {}).get("scored_at"),
        "error": entry.error or "",
    }
    for name in LABELS:
        if name in summary.get("headline", {}):
            value, low, high = metric(summary, name)
            row.update({name: value, f"{name}_low": low, f"{name}_high": high})
    return row


def results_frame(entries: Sequence[Entry]) -> pd.DataFrame:
    """One row per submission × task: ranked entries by task and rank, then the failed ones."""
    board = rank(entries)
    rows = [result_row(e, r) for task in board for r, e in board[task]]
    rows += [result_row(e, None) for e in entries if not e.ranked]
    frame = pd.DataFrame(rows, columns=list(CSV_COLUMNS))
    frame["rank"] = frame["rank"].astype("Int64")
    frame["lifetimes"] = frame["lifetimes"].astype("Int64")
    return frame


def write_csv(entries: Sequence[Entry], path: Path) -> Path:
    """Write ``results.csv`` (infinite values as ``inf``, unknown as empty)."""
    results_frame(entries).to_csv(path, index=False, na_rep="", float_format="%.6g")
    return path


def read_results(path: Path) -> pd.DataFrame:
    """Read a ``results.csv`` back (``inf`` parses as infinity)."""
    return pd.read_csv(path, dtype={"rank": "Int64", "lifetimes": "Int64"}, keep_default_na=True)


# ------------------------------------------------------------------------ plots


def slug(env_id: str) -> str:
    """A file-name form of an env id: ``timegen/CartPole-v1`` -> ``CartPole-v1``."""
    return env_id.split("/")[-1]


def plot_ratio_survival(table: pd.DataFrame, ax: Any) -> None:
    """Kaplan–Meier survival of the lifespan ratio L/H, one curve per agent (all horizons)."""
    import numpy as np

    from timegen import metrics

    for agent, rows in table.groupby("agent", sort=True):
        ratio = metrics.lifespan_ratio(rows).to_numpy(float)
        times, survival = metrics.kaplan_meier(ratio, rows["censored"].to_numpy(bool))
        t = np.concatenate([[min(ratio.min(), 1.0) * 0.9], times, [ratio.max()]])
        s = np.concatenate([[1.0], survival, survival[-1:] if survival.size else [1.0]])
        ax.step(t, s, where="post", label=str(agent))
    ax.axhline(0.5, color="grey", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("lifespan ratio L/H (uncapped lifespan / training horizon)")
    ax.set_ylabel("share of lifetimes still alive")
    ax.set_title("Kaplan–Meier survival of L/H (dotted: median)")
    ax.legend(fontsize=7)


def task_plots(task: str, kind: str, table: pd.DataFrame, out: Path) -> list[Path]:
    """The figures of one task's ranked submissions, written into ``out``."""
    from timegen import plots

    plt = plots._pyplot()
    out.mkdir(parents=True, exist_ok=True)
    name = slug(task)
    if kind == "reward":
        fig, ax = plt.subplots(figsize=(7, 4.5))
        plots.plot_reward_over_time(table, ax, f"{task}: reward over time")
        return [plots.save(fig, out / f"{name}_reward_over_time.png")]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    plots.plot_lifespan_vs_horizon(table, ax, f"{task}: lifespan vs training horizon")
    written = [plots.save(fig, out / f"{name}_lifespan_vs_horizon.png")]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    plot_ratio_survival(table, ax)
    written.append(plots.save(fig, out / f"{name}_survival.png"))
    return written


def write_plots(root: Path, board: Mapping[str, list[tuple[int, Entry]]]) -> list[Path]:
    """Every task's figures under ``root/plots`` (stale PNGs there are removed)."""
    from timegen.lifetimes import read_table

    written: list[Path] = []
    for task, rows in board.items():
        tables = [read_table(root / "results" / e.name / "lifetimes.csv") for _, e in rows]
        table = pd.concat(tables, ignore_index=True)
        if not table.empty:
            written += task_plots(task, get_task(task).kind, table, root / "plots")
    for old in (root / "plots").glob("*.png"):
        if old not in written:
            old.unlink()
    return written


# ----------------------------------------------------------------- text tables


def fmt(value: float, spec: str) -> str:
    """A number for a table: ``∞`` for infinity, ``–`` when unknown."""
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "-∞"
    return format(value, spec)


def fmt_estimate(summary: Mapping[str, Any], name: str) -> str:
    """``value [low, high]`` of a headline metric."""
    spec = ".3g" if name in ("km_median_lifespan_ratio", "km_median_post_ratio") else ".2f"
    value, low, high = metric(summary, name)
    if math.isnan(low) and math.isnan(high):
        return fmt(value, spec)
    return f"{fmt(value, spec)} [{fmt(low, spec)}, {fmt(high, spec)}]"


@dataclass(frozen=True)
class Column:
    """A table column: header, cell text and sort value of an entry."""

    header: str
    text: Callable[[int, Entry], str]
    sort: Callable[[int, Entry], float | str]
    numeric: bool = True


def columns(task: str) -> list[Column]:
    """The columns of ``task``'s table."""

    def estimate(name: str) -> Column:
        return Column(
            f"{LABELS[name]} [95% CI]",
            lambda r, e: fmt_estimate(e.summary, name),
            lambda r, e: metric(e.summary, name)[0],
        )

    return [
        Column("Rank", lambda r, e: str(r), lambda r, e: r),
        Column("Submission", lambda r, e: e.name, lambda r, e: e.name.lower(), False),
        Column(
            "Authors",
            lambda r, e: ", ".join(e.submission.authors),
            lambda r, e: ", ".join(e.submission.authors).lower(),
            False,
        ),
        Column(
            "Agent",
            lambda r, e: _agent_label(e.submission),
            lambda r, e: _agent_label(e.submission).lower(),
            False,
        ),
        *(estimate(name) for name in headline_metrics(task)),
        Column(
            "Lifetimes",
            lambda r, e: str(e.summary.get("lifetimes", "")),
            lambda r, e: e.summary.get("lifetimes", math.nan),
        ),
    ]


def ranking_rule(task: str) -> str:
    """How ``task`` is ranked, in words."""
    kind = get_task(task).kind
    if is_suite(task):
        from timegen.perturbations import Perturbation

        perturbation = Perturbation.parse(get_task(task).perturbation or "")
        when = perturbation.at if perturbation.at is not None else f"{perturbation.at_horizon:g}·H"
        change = f"Perturbation `{perturbation}`: the world changes after step T = {when}."
        if kind == "lifespan":
            return (
                f"{change} Ranked by indefinite fraction, then by the Kaplan–Meier median "
                "lifespan after the perturbation (L − T)/H (0 for a lifetime that died "
                "before T)."
            )
        return (
            f"{change} Ranked by mean recovery (reward per step in [T, T+H] over [T−H, T]), "
            "then by the median time to regain 80% of the pre-perturbation rate, over H "
            "(∞: more than half never did within 10·H)."
        )
    if kind == "lifespan":
        return (
            "Ranked by indefinite fraction (share of lifetimes that reached max_lifetime), "
            "then by the Kaplan–Meier median lifespan ratio L/H (∞: more than half the "
            "lifetimes outlived every observed failure)."
        )
    return "Ranked by mean retention at 10·H (reward per step in [H, 10·H] over [0, H])."


def protocol_line(protocol: TaskProtocol) -> str:
    """The protocol settings of a task, in words."""
    return (
        f"Protocol {protocol.version}: training horizons {', '.join(map(str, protocol.horizons))}; "
        f"{protocol.episodes} uncapped lifetimes per checkpoint; max_lifetime "
        f"{protocol.max_lifetime:,} steps; 95% bootstrap confidence intervals."
    )


def board_date(entries: Iterable[Entry]) -> str:
    """The date of the newest ranked result (today when there is none)."""
    stamps = [e.summary.get("leaderboard", {}).get("scored_at") or "" for e in entries if e.ranked]
    return (max(stamps, default="") or _now())[:10]


def task_figures(root: Path, task: str) -> list[Path]:
    """The figures of ``task`` under ``root/plots``, relative to ``root``."""
    return sorted(p.relative_to(root) for p in (root / "plots").glob(f"{slug(task)}_*.png"))


# ---------------------------------------------------------------------- README

SUITE_TITLE = f"Perturbation suite (protocol {PERTURBATION_VERSION}): an extension beyond the paper"
SUITE_INTRO = (
    "Agents trained on the unperturbed task at horizon H live uncapped while the world "
    "changes after step T = 2·H (limb damage, altered physics, noisy or biased sensors; "
    "`timegen/perturbations.py` documents each change). The paper measures an unchanging "
    "world only; these tables are timegen's extension, scored under their own protocol."
)


_MARKDOWN_SPECIAL = "\\`*_{}[]()!|~"
"""Characters a Markdown renderer could read as markup (emphasis, code, links, images,
table cells, strikethrough): each gets a backslash."""
_HTML_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}


def _md_cell(text: str) -> str:
    """``text`` as literal Markdown on one line: no tag, link, image, code span or extra
    table cell survives (every string a submission supplies passes through here)."""
    out = []
    for ch in text.replace("\r", " ").replace("\n", " "):
        if ch in _HTML_ENTITIES:
            out.append(_HTML_ENTITIES[ch])
        elif ch in _MARKDOWN_SPECIAL:
            out.append("\\" + ch)
        else:
            out.append(ch)
    return "".join(out)


HOW_TO_SUBMIT = (
    "## How to submit",
    "",
    "Add one TOML file to `submissions/` (the format is documented in "
    "`timegen/submission.py`; `submissions/example-linear-controller.toml` with its agent "
    "in `agents/` is a third-party template), check it with "
    "`timegen leaderboard validate submissions/NAME.toml --root .` and open a pull request. "
    "CI scores the new entry under the protocol (no secrets, read-only token) and uploads "
    "a preview of the board; after the merge the board is rebuilt and committed.",
)


def render_markdown(
    root: Path,
    board: Mapping[str, list[tuple[int, Entry]]],
    problems: Sequence[str],
    protocols: Mapping[str, TaskProtocol],
    date: str,
) -> str:
    """The board's ``README.md``."""
    from timegen import __version__

    lines = [
        "# timegen leaderboard",
        "",
        "Generated by `timegen leaderboard build`; do not edit by hand (add a file to "
        "`submissions/` instead). Every entry is scored by the same versioned protocol "
        "from the raw lifetimes in `results/<name>/`.",
        "",
        f"Protocol **{VERSION}** · timegen {__version__} · results as of **{date}** · "
        "[web page](index.html) (sortable) · [results.csv](results.csv)",
    ]
    if not board:
        lines += ["", "No ranked submissions yet."]
    in_suite = False
    for task, rows in board.items():
        kind = get_task(task).kind
        cols = columns(task)
        if is_suite(task) and not in_suite:
            in_suite = True
            lines += ["", f"## {SUITE_TITLE}", "", SUITE_INTRO]
        level = "###" if in_suite else "##"
        lines += [
            "",
            f"{level} {task} ({kind} task)",
            "",
            ranking_rule(task) + " " + protocol_line(protocols[task]),
            "",
        ]
        lines.append("| " + " | ".join(c.header for c in cols) + " |")
        lines.append("|" + "|".join(" ---: " if c.numeric else " --- " for c in cols) + "|")
        for r, entry in rows:
            cells = (c.text(r, entry) if c.numeric else _md_cell(c.text(r, entry)) for c in cols)
            lines.append("| " + " | ".join(cells) + " |")  # numbers are timegen's own text
        lines.append("")
        lines += [f"![{p.stem}]({p.as_posix()})" for p in task_figures(root, task)]
    if problems:
        lines += ["", "## Not ranked", ""]
        lines += [f"- {_md_cell(_relative(p, root))}" for p in problems]
    return "\n".join([*lines, "", *HOW_TO_SUBMIT]) + "\n"


def _relative(problem: str, root: Path) -> str:
    """A problem message with the board's absolute path shortened."""
    return problem.replace(str(root.resolve()) + os.sep, "")


# ------------------------------------------------------------------- index.html

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 75em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: .3em .6em; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f0f0f0; cursor: pointer; user-select: none; white-space: nowrap; }
th[aria-sort=ascending]::after { content: " \\25B2"; }
th[aria-sort=descending]::after { content: " \\25BC"; }
figure { display: inline-block; margin: .5em; }
figure img { max-width: 36em; border: 1px solid #ddd; }
.problems li { font-family: monospace; }
"""

_JS = """
function sortBy(th) {
  const table = th.closest("table");
  const index = Array.from(th.parentNode.children).indexOf(th);
  const numeric = th.dataset.type === "number";
  const order = th.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
  const sign = order === "ascending" ? 1 : -1;
  const key = (row) => {
    const raw = row.children[index].dataset.sort;
    return numeric ? (raw === "" ? NaN : parseFloat(raw)) : raw;
  };
  const rows = Array.from(table.tBodies[0].rows);
  rows.sort((a, b) => {
    const x = key(a), y = key(b);
    if (numeric && (isNaN(x) || isNaN(y))) return isNaN(x) - isNaN(y);
    return x < y ? -sign : x > y ? sign : 0;
  });
  rows.forEach((row) => table.tBodies[0].appendChild(row));
  th.parentNode.querySelectorAll("th").forEach((h) => h.removeAttribute("aria-sort"));
  th.setAttribute("aria-sort", order);
}
document.querySelectorAll("table.sortable th").forEach((th) => {
  th.tabIndex = 0;
  th.addEventListener("click", () => sortBy(th));
  th.addEventListener("keydown", (e) => { if (e.key === "Enter") sortBy(th); });
});
"""


def _sort_value(value: float | str) -> str:
    if isinstance(value, str):
        return value
    if math.isnan(value):
        return ""
    return "Infinity" if value == math.inf else "-Infinity" if value == -math.inf else repr(value)


def _html_table(task: str, rows: Sequence[tuple[int, Entry]]) -> list[str]:
    cols = columns(task)
    esc = html.escape
    head = "".join(
        f'<th scope="col" data-type="{"number" if c.numeric else "text"}"'
        f"{' aria-sort=ascending' if c.header == 'Rank' else ''}>{esc(c.header)}</th>"
        for c in cols
    )
    out = [
        f'<table class="sortable" id="table-{esc(slug(task))}">',
        f"<thead><tr>{head}</tr></thead>",
        "<tbody>",
    ]
    for r, entry in rows:
        cells = "".join(
            f"<td{' class=num' if c.numeric else ''} "
            f'data-sort="{esc(_sort_value(c.sort(r, entry)))}">{esc(c.text(r, entry))}</td>'
            for c in cols
        )
        out.append(f'<tr data-submission="{esc(entry.name)}">{cells}</tr>')
    return [*out, "</tbody>", "</table>"]


def render_html(
    root: Path,
    board: Mapping[str, list[tuple[int, Entry]]],
    problems: Sequence[str],
    protocols: Mapping[str, TaskProtocol],
    date: str,
) -> str:
    """The board's static ``index.html`` (no external resources)."""
    from timegen import __version__

    esc = html.escape
    out = [
        "<!doctype html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>timegen leaderboard</title><style>{_CSS}</style></head><body>",
        "<h1>timegen leaderboard</h1>",
        f"<p>Protocol <strong>{VERSION}</strong> · timegen {esc(__version__)} · results as "
        f'of <strong>{esc(date)}</strong> · <a href="results.csv">results.csv</a> · '
        '<a href="README.md">README.md</a>. Click a column header to sort.</p>',
    ]
    if not board:
        out.append("<p>No ranked submissions yet.</p>")
    in_suite = False
    for task, rows in board.items():
        kind = get_task(task).kind
        if is_suite(task) and not in_suite:
            in_suite = True
            out.append(f'<h2 id="perturbation-suite">{esc(SUITE_TITLE)}</h2>')
            out.append(f"<p>{esc(SUITE_INTRO)}</p>")
        level = "h3" if in_suite else "h2"
        out.append(f'<section id="{esc(slug(task))}"><{level}>{esc(task)} ({kind} task)</{level}>')
        out.append(f"<p>{esc(ranking_rule(task))} {esc(protocol_line(protocols[task]))}</p>")
        out += _html_table(task, rows)
        for p in task_figures(root, task):
            out.append(
                f'<figure><a href="{esc(p.as_posix())}"><img src="{esc(p.as_posix())}" '
                f'alt="{esc(p.stem)}"></a><figcaption>{esc(p.stem)}</figcaption></figure>'
            )
        out.append("</section>")
    if problems:
        out.append('<section><h2>Not ranked</h2><ul class="problems">')
        out += [f"<li>{esc(_relative(p, root))}</li>" for p in problems]
        out.append("</ul></section>")
    out.append(f"<script>{_JS}</script></body></html>")
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------------ build


def _write_text(path: Path, text: str) -> Path:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path


def prune_results(root: Path, keep: set[str]) -> None:
    """Remove ``results/<name>/`` folders of submissions that are no longer on the board."""
    for folder in (root / "results").glob("*/"):
        if folder.name not in keep and (folder / "summary.json").is_file():
            shutil.rmtree(folder)


def names_to_keep(paths: Sequence[Path]) -> set[str] | None:
    """The names whose results a build keeps: every name a submission file declares, valid or
    not (None when some file's name cannot be read: then nothing may be removed)."""
    names = {declared_name(p) for p in paths}
    return None if None in names else names  # type: ignore[return-value]


def collect(
    root: Path,
    submissions: Sequence[Submission],
    protocols: Mapping[str, TaskProtocol],
    figures: bool = True,
    step_timeout: float = 10.0,
    log: Callable[[str], None] = lambda message: None,
) -> list[Entry]:
    """An entry per submission: the cached result when fresh, else a new score."""
    entries = []
    for sub in submissions:
        out = root / "results" / sub.name
        summary = cached_summary(out, cache_key(sub, protocols[sub.env_id]))
        if summary is not None:
            log(f"cached  {sub.name} ({sub.env_id})")
            entries.append(Entry(sub, "cached", summary))
            continue
        log(f"scoring {sub.name} ({sub.env_id}) ...")
        entry = score_entry(sub, protocols[sub.env_id], out, figures, step_timeout)
        log(f"{entry.status:7} {sub.name}" + (f": {entry.error}" if entry.error else ""))
        entries.append(entry)
    return entries


def build(
    root: str | Path = "leaderboard",
    protocols: Mapping[str, TaskProtocol] | None = None,
    figures: bool = True,
    step_timeout: float = 10.0,
    log: Callable[[str], None] = lambda message: None,
) -> BuildReport:
    """Score what is missing or stale and write the board's files into ``root``.

    ``protocols`` overrides the protocol of some tasks (tests use tiny ones); every other
    task uses protocol v1. Problems are collected in the report, never raised.
    """
    root = Path(root)
    (root / "results").mkdir(parents=True, exist_ok=True)
    files = submission_files(root)
    submissions, problems = load_all(files)
    chosen = {
        s.env_id: (protocols or {}).get(s.env_id) or task_protocol(s.env_id) for s in submissions
    }
    entries = collect(root, submissions, chosen, figures, step_timeout, log)
    problems += [f"{e.submission.path}: scoring failed: {e.error}" for e in entries if not e.ranked]
    keep = names_to_keep(files)
    if keep is not None:  # a file whose name cannot be read might own any folder
        prune_results(root, keep)
    board = rank(entries)
    written = [write_csv(entries, root / "results.csv")]
    written += write_plots(root, board) if figures else []
    date = board_date(entries)
    written.append(
        _write_text(root / "README.md", render_markdown(root, board, problems, chosen, date))
    )
    written.append(
        _write_text(root / "index.html", render_html(root, board, problems, chosen, date))
    )
    return BuildReport(entries, problems, written)
