"""The sensitivity tables as files and terminal lines: ``sensitivity.md`` (the headline rule,
headlines, one row per claim or configuration × setup, the setups) and ``sensitivity.csv``
(:func:`timegen.baselines.sensitivity.sensitivity_table`'s rows), written atomically."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import pandas as pd

from timegen.baselines.sensitivity import (
    NOT_IN_GRID,
    NOT_RUN,
    REFERENCE,
    SetupRun,
    sensitivity_table,
    setups_table,
)
from timegen.files import make_folder, write_atomic


def _cell(value: object) -> str:
    """A table cell: ``-`` for nothing, ``|`` escaped."""
    text = "-" if value is None or value == "" else str(value)
    return text.replace("|", "\\|")


def _row(values: Iterable[object]) -> str:
    return "| " + " | ".join(_cell(v) for v in values) + " |"


def _header(names: list[str]) -> list[str]:
    return [_row(names), "|" + "---|" * len(names)]


def _verdict_cell(row: Mapping[str, object]) -> str:
    return f"**{row['verdict']}**" if row["status"] == "run" else f"*{row['status']}*"


def _cells_cell(row: Mapping[str, object]) -> str:
    return f"{row['cells']} ({row['excluded']})" if row["status"] == "run" else "-"


def markdown_headlines(table: pd.DataFrame, level: str) -> str:
    """One row per claim (or configuration): its headline and how many setups it rests on."""
    rows = table[table["level"] == level]
    keys = ["number", "configuration"] if level == "configuration" else ["number"]
    first = ["claim (the paper's words and numbers)"] if level == "claim" else [
        "claim", "configuration"]  # fmt: skip
    lines = _header([*first, "headline", "setups run"])
    for _, group in rows.groupby(keys, sort=False):
        top = group.iloc[0]
        judged = group[group["status"] != NOT_IN_GRID]
        ran = int((judged["status"] == "run").sum())
        what = [f"{top['number']}. {top['claim']}"] if level == "claim" else [
            top["number"], f"`{top['configuration']}`"]  # fmt: skip
        lines.append(_row([*what, f"**{top['headline']}**", f"{ran} of {len(judged)}"]))
    return "\n".join(lines)


def markdown_rows(table: pd.DataFrame, level: str) -> str:
    """One row per (claim or configuration) × setup: verdict with its CI, budget beside it."""
    rows = table[table["level"] == level]
    first = "configuration" if level == "configuration" else "configurations"
    lines = _header(["claim", first, "setup (choice changed)", "measured (95 % CI)", "verdict",
                     "why", "budget", "cells (excluded)", "lifetimes"])  # fmt: skip
    for row in rows.to_dict("records"):
        names = [f"`{c}`" for c in str(row["configuration"]).split(", ") if c]
        what = [row["number"], ", ".join(names)]
        lines.append(_row([*what, f"`{row['setup']}` ({row['group']})", row["estimate"],
                           _verdict_cell(row), row["reason"], row["budget"], _cells_cell(row),
                           row["lifetimes"]]))  # fmt: skip
    return "\n".join(lines)


def markdown_setups(setups: pd.DataFrame) -> str:
    """The setups: folder, status, grid, evaluation and settings that differ."""
    lines = _header(["setup", "choice changed", "folder", "status", "grid", "evaluation",
                     "settings that differ from the full CartPole grid's"])  # fmt: skip
    for row in setups.to_dict("records"):
        named = [f"`{row['setup']}`", row["group"], f"`{row['folder']}`", row["status"]]
        lines.append(_row([*named, row["grid"], row["evaluation"], row["settings"]]))
    return "\n".join(lines)


RULE = (
    "Headline rule (`timegen.baselines.sensitivity`, fixed before any sensitivity result): "
    "*robust (V)* only when every setup (two at least) was run and each reached the same "
    "conclusive verdict V; *agrees (V) in n of N setups* when every setup run reached V but "
    "some were not run; *inconclusive in every setup run* when none reached a conclusive "
    "verdict; otherwise *depends on* the choices whose setups' verdicts differ from the "
    f"reference `{REFERENCE}`'s (all of them when the reference is not conclusive), listing "
    "the setups by verdict; an inconclusive setup counts as not agreeing. Each setup's "
    "verdicts are the ones its run wrote (`verdicts.csv`); a claim's, `by_claim` of its "
    "configurations'."
)


def markdown_document(table: pd.DataFrame, setups: pd.DataFrame) -> str:
    """``sensitivity.md``: the rule, headlines, the rows, the setups."""
    ran = int((setups["status"] == "run").sum())
    return (
        "# Sensitivity of the verdicts to what the paper leaves open\n\n"
        f"{RULE}\n\n{ran} of {len(setups)} setups run.\n\n"
        f"## Headline per claim\n\n{markdown_headlines(table, 'claim')}\n\n"
        f"## One row per claim and setup\n\n{markdown_rows(table, 'claim')}\n\n"
        f"## Headline per configuration\n\n{markdown_headlines(table, 'configuration')}\n\n"
        f"## One row per configuration and setup\n\n{markdown_rows(table, 'configuration')}\n\n"
        f"## The setups\n\n{markdown_setups(setups)}\n"
    )


def summary_lines(table: pd.DataFrame, setups: pd.DataFrame) -> list[str]:
    """The terminal summary: setups run, then one line per claim."""
    ran = setups.loc[setups["status"] == "run", "setup"].tolist()
    missing = setups.loc[setups["status"] != "run", "setup"].tolist()
    lines = [f"{len(ran)} of {len(setups)} setups run"
             + (f"; {NOT_RUN}: {', '.join(missing)}" if missing else "")]  # fmt: skip
    claims = table[table["level"] == "claim"].drop_duplicates("number")
    lines += [f"claim {r['number']}: {r['headline']}" for r in claims.to_dict("records")]
    return lines


def write_outputs(runs: list[SetupRun], out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Write ``sensitivity.md`` and ``sensitivity.csv`` into ``out`` (atomically); returns the
    table and the setups."""
    table, setups = sensitivity_table(runs), setups_table(runs)
    out = make_folder(out)
    write_atomic(out / "sensitivity.csv", table.to_csv(index=False))
    write_atomic(out / "sensitivity.md", markdown_document(table, setups))
    return table, setups


__all__ = ["RULE", "markdown_document", "summary_lines", "write_outputs"]
