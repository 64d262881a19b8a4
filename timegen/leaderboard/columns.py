"""What the board's tables show, shared by README.md and index.html: the columns of a task's
table, number formats, readable agent names, links and the protocol in words.

A cell's text is plain text taken from the submission or the result; each renderer escapes
it for its own format (:mod:`.readme`, :mod:`.page`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal
from urllib.parse import quote

from timegen.metrics import LABELS
from timegen.protocol import TaskProtocol
from timegen.tasks import get_task

from .entry import Entry, metric

RATIO_METRICS = {"km_median_lifespan_ratio", "km_median_post_ratio"}
"""Headline metrics shown with three significant digits (the others: two decimals)."""


def slug(env_id: str) -> str:
    """A file-name form of an env id: ``timegen/CartPole-v1`` -> ``CartPole-v1``."""
    return env_id.split("/")[-1]


def fmt(value: float, spec: str) -> str:
    """A number for a table: ``∞`` for infinity, ``–`` when unknown."""
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "-∞"
    return format(value, spec)


def fmt_estimate(summary: Mapping[str, Any], name: str) -> str:
    """``value [low, high]`` of a headline metric."""
    spec = ".3g" if name in RATIO_METRICS else ".2f"
    value, low, high = metric(summary, name)
    if math.isnan(low) and math.isnan(high):
        return fmt(value, spec)
    return f"{fmt(value, spec)} [{fmt(low, spec)}, {fmt(high, spec)}]"


def agent_label(entry: Entry) -> str:
    """A readable name of the agent: a reference kind with its topology and neuron
    (``ann-abcd (ff)``), or third-party code by its module (``linear_controller
    (third-party)``)."""
    agent = entry.submission.agent
    if "kind" in agent:
        details = [str(agent[k]) for k in ("topology", "neuron") if agent.get(k)]
        return f"{agent['kind']} ({', '.join(details)})" if details else str(agent["kind"])
    module = str(agent.get("entry_point", "?")).split(":")[0]
    return f"{module} (third-party)"


def submission_href(entry: Entry, root: Path) -> str:
    """The entry's submission file, as a link relative to the board's folder."""
    relative = os.path.relpath(entry.submission.path, Path(root).resolve())
    return quote(Path(relative).as_posix())


def results_href(entry: Entry) -> str:
    """The entry's results folder, as a link relative to the board's folder."""
    return f"results/{quote(entry.name)}/"


@dataclass(frozen=True)
class Column:
    """A table column: header, cell text, sort value and kind of an entry's cell."""

    header: str
    text: Callable[[int, Entry], str]
    sort: Callable[[int, Entry], float | str]
    kind: Literal["number", "text", "entry"] = "number"
    """``entry``: the submission itself, which each renderer shows as its name linked to the
    submission file, a link to its results folder and its description (the submitter's
    Markdown, rendered safely)."""

    @property
    def numeric(self) -> bool:
        """True for a column of numbers (right-aligned, sorted numerically)."""
        return self.kind == "number"


def columns(task: str) -> list[Column]:
    """The columns of ``task``'s table."""

    def estimate(name: str) -> Column:
        return Column(
            f"{LABELS[name]} [95% CI]",
            lambda r, e: fmt_estimate(e.summary, name),
            lambda r, e: metric(e.summary, name)[0],
        )

    def text(header: str, of: Callable[[Entry], str], kind: Any = "text") -> Column:
        return Column(header, lambda r, e: of(e), lambda r, e: of(e).lower(), kind)

    return [
        Column("Rank", lambda r, e: str(r), lambda r, e: r),
        text("Submission", lambda e: e.name + (" †" if e.previous else ""), "entry"),
        text("Agent", agent_label),
        text("Authors", lambda e: ", ".join(e.submission.authors)),
        *(estimate(name) for name in get_task(task).headline),
        Column(
            "Lifetimes",
            lambda r, e: str(e.summary.get("lifetimes", "")),
            lambda r, e: e.summary.get("lifetimes", math.nan),
        ),
    ]


def protocol_line(protocol: TaskProtocol) -> str:
    """The protocol settings of a task, in words."""
    return (
        f"Protocol {protocol.version}: training horizons {', '.join(map(str, protocol.horizons))}; "
        f"{protocol.episodes} uncapped lifetimes per checkpoint; max_lifetime "
        f"{protocol.max_lifetime:,} steps; 95% confidence intervals from a two-stage bootstrap "
        "that resamples trained agents (checkpoints, one per horizon and run), then lifetimes "
        "within each: an entry with one checkpoint has none."
    )


def kept_note(entry: Entry) -> str:
    """Why an entry's result is an earlier one (the † of its table row)."""
    when = (entry.summary.get("leaderboard", {}).get("scored_at") or "?")[:10]
    return f"{entry.name}: the latest rebuild failed; shown is the result scored on {when}."


def relative_problem(problem: str, root: Path) -> str:
    """A problem message with the board's absolute path shortened."""
    return problem.replace(str(Path(root).resolve()) + os.sep, "")


def task_heading(task: str) -> str:
    """A task section's heading: the id and its kind."""
    return f"{task} ({get_task(task).kind} task)"


def code_spans(text: str) -> list[tuple[bool, str]]:
    """``text`` split into ``(is_code, part)``: the Markdown a description may use is
    `` `code` `` spans (an unpaired backtick stays literal); every other character is text."""
    pieces = " ".join(text.split()).split("`")  # one line: newlines and runs of blanks
    if len(pieces) % 2 == 0:  # an odd number of backticks: the last one is literal
        pieces[-2:] = [pieces[-2] + "`" + pieces[-1]]
    return [(i % 2 == 1, piece) for i, piece in enumerate(pieces) if piece]
