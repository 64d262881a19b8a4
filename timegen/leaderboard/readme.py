"""The board's ``README.md``.

Every string a submission supplies (names, authors, descriptions, error messages) passes
through :func:`md_text`: HTML entities for ``<``, ``>``, ``&`` and a backslash before each
Markdown markup character, so no tag, link, image, code span or extra table cell survives.
A description's `` `code` `` spans are rendered as ``<code>`` with the same escaping inside.
Numbers, links and figure paths are timegen's own text.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import timegen
from timegen.protocol import PERTURBATION_VERSION, VERSION, TaskProtocol
from timegen.tasks import get_task

from .columns import (
    code_spans,
    columns,
    kept_note,
    relative_problem,
    results_href,
    submission_href,
    task_heading,
    task_text,
)
from .entry import Entry
from .figures import task_figures
from .ranking import fell_before_h_note, incomplete

SUITE_TITLE = f"Perturbation suite (protocol {PERTURBATION_VERSION}): an extension beyond the paper"
SUITE_INTRO = (
    "Agents trained on the unperturbed task at horizon H live uncapped while the world "
    "changes after step T = 2·H (limb damage, altered physics, noisy or biased sensors; "
    "`timegen/perturbations.py` documents each change). The paper measures an unchanging "
    "world only; these tables are timegen's extension, scored under their own protocol."
)
INCOMPLETE_INTRO = (
    "Scored, but not ranked: a ranked submission has runs at every training horizon of its "
    "task's protocol, so that no subset of horizons can be chosen for a better headline."
)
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

_MARKDOWN_SPECIAL = "\\`*_{}[]!|~"
"""Characters a Markdown renderer could read as markup inside a line (emphasis, code, links
and images, table cells, strikethrough): each gets a backslash. With ``[`` and ``]`` escaped
no ``](`` can start a link, so parentheses stay as typed. No such string starts a line."""
_HTML_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}


_AUTOLINKS = re.compile(r"(?<=:)(?=//)|(?<=www)(?=\.)|(?<=@)", re.IGNORECASE)
"""Where GitHub would start an autolink (``scheme://``, ``www.``, ``name@host``): a
zero-width space goes there, so the text shows as typed but links nowhere."""


def md_text(text: str) -> str:
    """``text`` as literal Markdown on one line (every string a submission supplies)."""
    out = []
    text = _AUTOLINKS.sub("\u200b", text)
    for ch in text.replace("\r", " ").replace("\n", " "):
        if ch in _HTML_ENTITIES:
            out.append(_HTML_ENTITIES[ch])
        elif ch in _MARKDOWN_SPECIAL:
            out.append("\\" + ch)
        else:
            out.append(ch)
    return "".join(out)


def md_inline(text: str) -> str:
    """A description: its `` `code` `` spans as ``<code>``, everything else literal."""
    return "".join(
        f"<code>{md_text(part)}</code>" if is_code else md_text(part)
        for is_code, part in code_spans(text)
    )


def entry_cell(entry: Entry, root: Path, text: str) -> str:
    """The Submission cell: the name linked to the file, the results, why it is ranked
    after others (if it is), the description."""
    cell = f"[{md_text(text)}]({submission_href(entry, root)}) · [results]({results_href(entry)})"
    note = fell_before_h_note(entry)
    parts = [cell, f"**{md_text(note)}**" if note else "", md_inline(entry.submission.description)]
    return "<br>".join(p for p in parts if p)


def _table(task: str, rows: Sequence[tuple[int, Entry]], root: Path) -> list[str]:
    cols = columns(task, rows)
    lines = ["| " + " | ".join(c.header for c in cols) + " |"]
    lines.append("|" + "|".join(" ---: " if c.numeric else " --- " for c in cols) + "|")
    for r, entry in rows:
        cells = []
        for c in cols:
            text = c.text(r, entry)
            kinds = {"number": lambda t: t, "text": md_text}
            cells.append(
                entry_cell(entry, root, text) if c.kind == "entry" else kinds[c.kind](text)
            )
        lines.append("| " + " | ".join(cells) + " |")
    notes = [kept_note(e) for _, e in rows if e.previous]
    return [*lines, "", *(f"† {md_text(n)}" for n in notes)] if notes else lines


def _task_section(
    task: str, rows: Sequence[tuple[int, Entry]], root: Path, protocol: TaskProtocol, level: str
) -> list[str]:
    lines = [
        "",
        f"{level} {task_heading(task)}",
        "",
        task_text(task, rows, protocol),
        "",
        *_table(task, rows, root),
        "",
    ]
    for figure in task_figures(root, task):
        lines += [f"![{figure.path.stem}]({figure.path.as_posix()})", "", f"*{figure.caption}*", ""]
    return lines


def _incomplete(entries: Sequence[Entry], root: Path) -> list[str]:
    waiting = incomplete(entries)
    if not waiting:
        return []
    lines = ["", "## Incomplete submissions", "", INCOMPLETE_INTRO, ""]
    for e in waiting:
        lines.append(
            f"- [{md_text(e.name)}]({submission_href(e, root)}) ({md_text(e.submission.env_id)}): "
            f"{md_text('; '.join(e.missing))} · [results]({results_href(e)})"
        )
    return lines


def render_markdown(
    root: Path,
    board: Mapping[str, list[tuple[int, Entry]]],
    entries: Sequence[Entry],
    problems: Sequence[str],
    protocols: Mapping[str, TaskProtocol],
    date: str,
) -> str:
    """The board's ``README.md``."""
    lines = [
        "# timegen leaderboard",
        "",
        "Generated by `timegen leaderboard build`; do not edit by hand (add a file to "
        "`submissions/` instead). Every entry is scored by the same versioned protocol "
        "from the raw lifetimes in `results/<name>/`.",
        "",
        f"Protocol **{VERSION}** · timegen {timegen.__version__} · results as of **{date}** · "
        "[web page](index.html) (sortable) · [results.csv](results.csv)",
    ]
    if not board:
        lines += ["", "No ranked submissions yet."]
    in_suite = False
    for task, rows in board.items():
        if get_task(task).is_suite and not in_suite:
            in_suite = True
            lines += ["", f"## {SUITE_TITLE}", "", SUITE_INTRO]
        lines += _task_section(task, rows, root, protocols[task], "###" if in_suite else "##")
    lines += _incomplete(entries, root)
    if problems:
        lines += ["", "## Not ranked", ""]
        lines += [f"- {md_text(relative_problem(p, root))}" for p in problems]
    return "\n".join([*lines, "", *HOW_TO_SUBMIT]) + "\n"
