"""The SNN screen's tables (:mod:`timegen.baselines.snn_screen`): its ranked rows as CSV
and as Markdown with the gate's result."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

COLUMNS = ("rank", "front_end", "encoding", "substeps", "tau_m", "input_gain", "budget",
           "agents")  # fmt: skip


def table_csv(rows: Sequence[dict[str, Any]], gate_horizon: int, tie_horizon: int) -> str:
    """The ranked rows as CSV."""
    cols = [*COLUMNS, f"S_{gate_horizon}", f"S_{tie_horizon}", f"reached_{gate_horizon}", "cap"]
    lines = [",".join(cols)]
    lines += [",".join(f"{row[c]:.6g}" if isinstance(row[c], float) else str(row[c])
                       for c in cols) for row in rows]  # fmt: skip
    return "\n".join(lines) + "\n"


def _steps(x: float) -> str:
    """A lifespan statistic for the table: an integer, or one decimal (a median of two)."""
    if math.isnan(x):
        return "-"
    return f"{x:,.0f}" if float(x).is_integer() else f"{x:,.1f}"


def table_markdown(rows: Sequence[dict[str, Any]], verdict: dict[str, Any] | None,
                   gate_horizon: int, tie_horizon: int, title: str) -> str:  # fmt: skip
    """The ranked rows as Markdown, with the gate's result (``verdict``) when given."""
    g, t = gate_horizon, tie_horizon
    lines = [f"# {title}", ""]
    if verdict is not None:
        if verdict["passed"]:
            lines.append(f"**Gate: passed.** `{verdict['front_end']}` lives longest; its median "
                         f"lifespan at H = {g} is {_steps(verdict['statistic'])} "
                         f"(>= {verdict['cap']:,}).")  # fmt: skip
        else:
            lines.append(f"**Gate: failed.** No front end's median lifespan at H = {g} reaches "
                         f"{verdict['cap']:,}; the best, `{verdict['front_end']}`, reached "
                         f"{_steps(verdict['statistic'])}.")  # fmt: skip
        lines.append("")
    cap = f"{rows[0]['cap']:,}" if rows else "-"
    lines.append(f"S_H: median over seeds of each agent's median lifespan at H (cap {cap}); "
                 f"ranked by S_{g}, then S_{t}, then the share of H = {g} lifetimes at the "
                 f"cap, then fewer sub-steps.")  # fmt: skip
    lines.append("")
    head = ["rank", "front end", "budget", "agents (all H)", f"S_{g}", f"S_{t}",
            f"at cap (H={g})"]  # fmt: skip
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        share = r[f"reached_{g}"]
        lines.append("| " + " | ".join([
            str(r["rank"]), f"`{r['front_end']}`", r["budget"], str(r["agents"]),
            _steps(r[f"S_{g}"]), _steps(r[f"S_{t}"]), "-" if math.isnan(share) else f"{share:.0%}",
        ]) + " |")  # fmt: skip
    return "\n".join(lines) + "\n"
