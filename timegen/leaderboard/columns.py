"""What the board's tables show, shared by README.md and index.html: the columns of a task's
table, number formats, readable agent names, links and the protocol in words.

A cell's text is plain text taken from the submission or the result; each renderer escapes
it for its own format (:mod:`.readme`, :mod:`.page`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal
from urllib.parse import quote

from timegen.metrics import LABELS
from timegen.protocol import TaskProtocol
from timegen.tasks import get_task
from timegen.text import clean_text

from .entry import Entry, metric
from .ranking import completeness_rule, ranking_rule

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


def fmt_estimate(summary: Mapping[str, Any], name: str, ci: bool = True) -> str:
    """``value [low, high]`` of a headline metric (``value`` alone without ``ci``)."""
    spec = ".3g" if name in RATIO_METRICS else ".2f"
    value, low, high = metric(summary, name)
    if not ci or (math.isnan(low) and math.isnan(high)):
        return fmt(value, spec)
    return f"{fmt(value, spec)} [{fmt(low, spec)}, {fmt(high, spec)}]"


def agent_label(entry: Entry) -> str:
    """A readable name of the agent: a reference kind with its topology and neuron, and
    ``frozen`` for a frozen twin (``ann-abcd (ff)``, ``ann-abcd (ff, frozen)``), or
    third-party code by its module (``linear_controller (third-party)``, ``ONNX policy
    (third-party)``)."""
    agent = entry.submission.agent
    if "kind" in agent:
        details = [str(agent[k]) for k in ("topology", "neuron") if agent.get(k)]
        details += ["frozen"] if entry.submission.is_frozen else []
        return f"{agent['kind']} ({', '.join(details)})" if details else str(agent["kind"])
    if entry.submission.is_onnx:
        return "ONNX policy (third-party)"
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


Rows = Sequence[tuple[int, Entry]]
"""A task's ranked rows: ``(rank, entry)``, best first (:func:`timegen.leaderboard.rank`)."""


def twin_key(entry: Entry) -> tuple[Any, ...] | None:
    """What a reference entry shares with its frozen twin: the task, the agent (kind,
    topology, neuron) and the checkpoint files; None for a third-party agent."""
    sub = entry.submission
    if not sub.is_reference:
        return None
    agent = tuple(sub.agent.get(k) for k in ("kind", "topology", "neuron"))
    return (sub.env_id, agent, tuple(sorted(sub.checkpoints.items())))


def twins(rows: Rows) -> dict[str, tuple[int, Entry]]:
    """Entry name -> ``(rank, entry)`` of its twin among ``rows``: each plastic reference
    entry and the one frozen entry of the same agent and checkpoints, both ways (an agent
    entered more than once plastic or frozen has no twin shown)."""
    groups: dict[tuple[Any, ...], list[tuple[int, Entry]]] = {}
    for r, e in rows:
        key = twin_key(e)
        if key is not None:
            groups.setdefault(key, []).append((r, e))
    out: dict[str, tuple[int, Entry]] = {}
    for group in groups.values():
        frozen = [row for row in group if row[1].submission.is_frozen]
        plastic = [row for row in group if not row[1].submission.is_frozen]
        if len(frozen) == 1 and len(plastic) == 1:
            out[plastic[0][1].name], out[frozen[0][1].name] = frozen[0], plastic[0]
    return out


def headline_values(entry: Entry) -> str:
    """The entry's headline values without their CIs, ``·``-separated (``0.88 · ∞``)."""
    task = get_task(entry.submission.env_id)
    return " · ".join(fmt_estimate(entry.summary, name, ci=False) for name in task.headline)


def twin_text(entry: Entry, pairs: Mapping[str, tuple[int, Entry]]) -> str:
    """The Twin cell: the other twin's rank and headline values (empty when it has none)."""
    if entry.name not in pairs:
        return ""
    r, twin = pairs[entry.name]
    which = "plastic" if entry.submission.is_frozen else "frozen"
    return f"{which} #{r}: {headline_values(twin)}"


END_LABELS = {
    "pole_angle": "pole",
    "cart_position": "cart",
    "max_lifetime": "cap",
    "horizon": "H",
    "": "unknown",
}
"""Short names of lifetime end causes (:mod:`timegen.lifetimes` ``end``) in the tables;
another cause shows as itself with blanks for underscores (``unhealthy``, ``diverged``)."""
END_MEANINGS = {
    "pole": "the pole fell",
    "cart": "the cart left the track",
    "cap": "reached max_lifetime",
    "H": "truncated at H",
    "unknown": "not recorded",
}
"""What each short name of :data:`END_LABELS` means (the table's legend)."""


def end_label(cause: str) -> str:
    """A lifetime end cause's short name in the tables."""
    return END_LABELS.get(cause, cause.replace("_", " "))


def end_counts(summary: Mapping[str, Any]) -> list[tuple[str, int]]:
    """``(short name, count)`` of ``summary["ends"]`` (cause -> lifetimes), most frequent
    first; empty for a result scored before ends were counted."""
    ends = summary.get("ends") or {}
    counts: dict[str, int] = {}
    for cause, n in ends.items():
        label = end_label(str(cause))
        counts[label] = counts.get(label, 0) + int(n)
    return sorted(counts.items(), key=lambda item: (-item[1], item[0]))


def ends_text(summary: Mapping[str, Any]) -> str:
    """Why the lifetimes ended, compactly: ``pole 85 · cart 3 · cap 2`` (a no-break space
    inside each pair, so a narrow cell breaks only between pairs)."""
    return " · ".join(f"{label}\u00a0{n}" for label, n in end_counts(summary))


def lived_text(entry: Entry) -> str:
    """The Lived to H cell: ``4 of 6`` lifetimes lasted at least H (empty when unknown)."""
    fell, n = entry.summary.get("fell_before_h"), entry.summary.get("lifetimes")
    return "" if fell is None or n is None else f"{n - fell} of {n}"


def lived_fraction(entry: Entry) -> float:
    """Share of the entry's lifetimes that lasted at least H (NaN when unknown)."""
    fell, n = entry.summary.get("fell_before_h"), entry.summary.get("lifetimes")
    return math.nan if fell is None or not n else (n - fell) / n


def columns(task: str, rows: Rows = ()) -> list[Column]:
    """The columns of ``task``'s table of ``rows``; a column only some results can fill is
    shown when one of ``rows`` fills it: Twin (an entry with its frozen twin on the board),
    Lived to H (reward tasks), Ended by (results that count why their lifetimes ended)."""

    def estimate(name: str) -> Column:
        return Column(
            f"{LABELS[name]} [95% CI]",
            lambda r, e: fmt_estimate(e.summary, name),
            lambda r, e: metric(e.summary, name)[0],
        )

    def text(header: str, of: Callable[[Entry], str], kind: Any = "text") -> Column:
        return Column(header, lambda r, e: of(e), lambda r, e: of(e).lower(), kind)

    pairs = twins(rows)
    optional = []
    if pairs:
        optional.append(
            Column(
                "Twin",
                lambda r, e: twin_text(e, pairs),
                lambda r, e: pairs[e.name][0] if e.name in pairs else math.nan,
            )
        )
    if get_task(task).kind == "reward" and any(lived_text(e) for _, e in rows):
        optional.append(
            Column("Lived to H", lambda r, e: lived_text(e), lambda r, e: lived_fraction(e))
        )
    if any(end_counts(e.summary) for _, e in rows):
        optional.append(text("Ended by", lambda e: ends_text(e.summary)))
    return [
        Column("Rank", lambda r, e: str(r), lambda r, e: r),
        text("Submission", lambda e: e.name + (" †" if e.previous else ""), "entry"),
        text("Agent", agent_label),
        text("Authors", lambda e: ", ".join(e.submission.authors)),
        *(estimate(name) for name in get_task(task).headline),
        *optional,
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
        f"{protocol.max_lifetime:,} steps."
    )


UNRECORDED_CI = "95% bootstrap confidence intervals (these results do not record their unit)."
"""The CI sentence of a result scored before summaries named the CI's unit."""


def ci_sentence(summary: Mapping[str, Any]) -> str:
    """What a result's 95% CIs resample: its ``summary["ci"]`` (a sentence naming the unit:
    trained agents, then lifetimes), after ``95% CIs:`` unless it names the level itself."""
    said = " ".join(str(summary.get("ci") or "").split()).rstrip(".")
    if not said:
        return UNRECORDED_CI
    return (said if "95%" in said else f"95% CIs: {said}") + "."


def ci_line(rows: Rows) -> str:
    """The CI sentence of a table: the one its results share, else each with its entries."""
    by_sentence: dict[str, list[str]] = {}
    for _, e in rows:
        by_sentence.setdefault(ci_sentence(e.summary), []).append(e.name)
    if len(by_sentence) <= 1:
        return next(iter(by_sentence), UNRECORDED_CI)
    return " ".join(f"{', '.join(names)}: {s}" for s, names in by_sentence.items())


def legend(rows: Rows) -> str:
    """What the optional columns of a table of ``rows`` mean, in words (empty when none)."""
    parts = []
    if twins(rows):
        parts.append(
            "Twin: a reference entry and its frozen twin (the same checkpoints with every "
            "plasticity rate set to 0) are ranked as rows of their own; each row gives the "
            "other's rank and headline values, so the difference is what plasticity buys or "
            "costs."
        )
    labels = sorted({label for _, e in rows for label, _ in end_counts(e.summary)})
    if labels:
        meanings = ", ".join(
            f"{label}: {END_MEANINGS[label]}" for label in labels if label in END_MEANINGS
        )
        parts.append(
            "Ended by: why the lifetimes ended, counted" + (f" ({meanings})." if meanings else ".")
        )
    return " ".join(parts)


def task_text(task: str, rows: Rows, protocol: TaskProtocol) -> str:
    """The paragraph above a task's table: how it is ranked, what the CIs resample, the
    protocol, which submissions are ranked, and what the optional columns mean."""
    parts = (ranking_rule(task), ci_line(rows), protocol_line(protocol),
             completeness_rule(protocol), legend(rows))  # fmt: skip
    return " ".join(p for p in parts if p)


def kept_note(entry: Entry) -> str:
    """Why an entry's result is an earlier one (the † of its table row)."""
    when = (entry.summary.get("leaderboard", {}).get("scored_at") or "?")[:10]
    return f"{entry.name}: the latest rebuild failed; shown is the result scored on {when}."


def relative_problem(problem: str, root: Path) -> str:
    """A problem message with the board's absolute path shortened, cleaned and capped
    (:func:`timegen.text.clean_text`: it may carry an agent's text)."""
    return clean_text(problem.replace(str(Path(root).resolve()) + os.sep, ""))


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
