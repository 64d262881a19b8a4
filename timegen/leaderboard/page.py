"""The board's static ``index.html``: the README's tables, sortable by clicking a column
header, and its figures, linked relatively; it needs no network.

The style and the sorting script are the package's ``static/board.css`` and
``static/board.js``, inlined so the page is one file. Every string a submission supplies is
HTML-escaped; a description's `` `code` `` spans become ``<code>`` with escaped content.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from importlib.resources import files
from pathlib import Path

import timegen
from timegen.protocol import VERSION, TaskProtocol
from timegen.tasks import get_task

from .columns import (
    code_spans,
    columns,
    kept_note,
    relative_problem,
    results_href,
    slug,
    submission_href,
    task_heading,
    task_text,
)
from .entry import Entry
from .figures import task_figures
from .ranking import fell_before_h_note, incomplete
from .readme import INCOMPLETE_INTRO, SUITE_INTRO, SUITE_TITLE

esc = html.escape


def static(name: str) -> str:
    """A file of the package's ``static/`` folder."""
    return files("timegen.leaderboard").joinpath("static", name).read_text(encoding="utf-8")


def html_inline(text: str) -> str:
    """A description: its `` `code` `` spans as ``<code>``, everything else escaped text."""
    return "".join(
        f"<code>{esc(part)}</code>" if is_code else esc(part) for is_code, part in code_spans(text)
    )


def _sort_value(value: float | str) -> str:
    if isinstance(value, str):
        return value
    if math.isnan(value):
        return ""
    return "Infinity" if value == math.inf else "-Infinity" if value == -math.inf else repr(value)


def entry_cell(entry: Entry, root: Path, text: str) -> str:
    """The Submission cell: the name linked to the file, the results, why it is ranked
    after others (if it is), the description."""
    cell = (
        f'<a href="{esc(submission_href(entry, root))}">{esc(text)}</a> · '
        f'<a class="results" href="{esc(results_href(entry))}">results</a>'
    )
    note = fell_before_h_note(entry)
    if note:
        cell += f'<div class="note">{esc(note)}</div>'
    description = html_inline(entry.submission.description)
    return f'{cell}<div class="description">{description}</div>' if description else cell


def _table(task: str, rows: Sequence[tuple[int, Entry]], root: Path) -> list[str]:
    cols = columns(task, rows)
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
        cells = []
        for c in cols:
            text = c.text(r, entry)
            content = entry_cell(entry, root, text) if c.kind == "entry" else esc(text)
            sort = esc(_sort_value(c.sort(r, entry)))
            cells.append(f'<td class="{c.kind}" data-sort="{sort}">{content}</td>')
        out.append(f'<tr data-submission="{esc(entry.name)}">{"".join(cells)}</tr>')
    out += ["</tbody>", "</table>"]
    out += [f'<p class="note">† {esc(kept_note(e))}</p>' for _, e in rows if e.previous]
    return out


def _figures(root: Path, task: str) -> list[str]:
    out = []
    for figure in task_figures(root, task):
        src = esc(figure.path.as_posix())
        out.append(
            f'<figure><a href="{src}"><img src="{src}" alt="{esc(figure.caption)}"></a>'
            f"<figcaption>{esc(figure.caption)}</figcaption></figure>"
        )
    return out


def _nav(board: Mapping[str, object], incomplete: bool, problems: bool) -> str:
    def links(tasks: list[str]) -> str:
        return " ".join(f'<a href="#{esc(slug(t))}">{esc(slug(t))}</a>' for t in tasks)

    paper = [t for t in board if not get_task(t).is_suite]
    suite = [t for t in board if get_task(t).is_suite]
    parts = [f"Tasks: {links(paper)}"] if paper else []
    parts += [f"Perturbation suite: {links(suite)}"] if suite else []
    parts += ['<a href="#incomplete">Incomplete submissions</a>'] if incomplete else []
    parts += ['<a href="#not-ranked">Not ranked</a>'] if problems else []
    return f"<nav>{' · '.join(parts)}</nav>" if parts else ""


def _incomplete(waiting: Sequence[Entry], root: Path) -> list[str]:
    out = [
        '<section id="incomplete"><h2>Incomplete submissions</h2>',
        f"<p>{esc(INCOMPLETE_INTRO)}</p>",
        "<ul>",
    ]
    for e in waiting:
        out.append(
            f'<li><a href="{esc(submission_href(e, root))}">{esc(e.name)}</a> '
            f"({esc(e.submission.env_id)}): {esc('; '.join(e.missing))} · "
            f'<a href="{esc(results_href(e))}">results</a></li>'
        )
    return [*out, "</ul></section>"]


def render_html(
    root: Path,
    board: Mapping[str, list[tuple[int, Entry]]],
    entries: Sequence[Entry],
    problems: Sequence[str],
    protocols: Mapping[str, TaskProtocol],
    date: str,
) -> str:
    """The board's static ``index.html`` (no external resources)."""
    waiting = incomplete(entries)
    out = [
        "<!doctype html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>timegen leaderboard</title><style>{static('board.css')}</style></head><body>",
        "<h1>timegen leaderboard</h1>",
        f"<p>Protocol <strong>{VERSION}</strong> · timegen {esc(timegen.__version__)} · "
        f'results as of <strong>{esc(date)}</strong> · <a href="results.csv">results.csv</a> · '
        '<a href="README.md">README.md</a>. Click a column header to sort.</p>',
        _nav(board, bool(waiting), bool(problems)),
    ]
    if not board:
        out.append("<p>No ranked submissions yet.</p>")
    in_suite = False
    for task, rows in board.items():
        if get_task(task).is_suite and not in_suite:
            in_suite = True
            out.append(f'<h2 id="perturbation-suite">{esc(SUITE_TITLE)}</h2>')
            out.append(f"<p class=rule>{html_inline(SUITE_INTRO)}</p>")
        level = "h3" if in_suite else "h2"
        out.append(f'<section id="{esc(slug(task))}"><{level}>{esc(task_heading(task))}</{level}>')
        out.append(f'<p class="rule">{html_inline(task_text(task, rows, protocols[task]))}</p>')
        out += _table(task, rows, root)
        out += _figures(root, task)
        out.append("</section>")
    if waiting:
        out += _incomplete(waiting, root)
    if problems:
        out.append('<section id="not-ranked"><h2>Not ranked</h2><ul class="problems">')
        out += [f"<li>{esc(relative_problem(p, root))}</li>" for p in problems]
        out.append("</ul></section>")
    out.append(f"<script>{static('board.js')}</script></body></html>")
    return "\n".join(out) + "\n"
