"""The text report of a reproduction run: its tables, then what they say in plain words.

Reads only the report dict that :func:`timegen.baselines.reproduce.write_outputs` returns
(and writes to ``report.json``), so a finished run's report can be printed again from the
file.
"""

from __future__ import annotations

import math
from typing import Any

from timegen.baselines.verdicts import Verdict, by_claim


def format_report(report: dict[str, Any]) -> str:
    """The results as a short text table, then what they say, in plain words."""
    lines = []
    unjudged = report.get("cells_unjudged", 0) == report.get("cells") and report.get("cells")
    for row in report["by_horizon"]:
        mark = ""
        if not unjudged and row.get("cells") and row.get("cells_reached_h") != row["cells"]:
            mark = f"  (reached H: {row['cells_reached_h']} of {row['cells']} cells)"
        if "mean_lifespan" in row:
            lines.append(
                f"{row['agent']:>14} H={row['horizon']:>5}  mean uncapped lifespan "
                f"{row['mean_lifespan']:>12,.0f} [{row['mean_lifespan_low']:,.0f}, "
                f"{row['mean_lifespan_high']:,.0f}]  indefinite {row['indefinite_fraction']:.0%}"
                + mark
            )
        else:
            lines.append(
                f"{row['agent']:>14} H={row['horizon']:>5}  reward/step in H "
                f"{row['reward_rate_within_h']:8.3f}  retention 2H {row['retention_2']:6.2f}"
                f"  5H {row['retention_5']:6.2f}  10H {row['retention_10']:6.2f}"
            )
    for fit in report.get("regression", []):
        left_out = fit["cells_excluded"]
        note = f"; {left_out} cell{'s' * (left_out != 1)} that did not reach H left out"
        if math.isnan(fit["A"]) and unjudged:
            lines.append(f"{fit['agent']:>14} no horizon regression: whether training reached H "
                         "is not recorded")  # fmt: skip
            continue
        if math.isnan(fit["A"]):
            lines.append(f"{fit['agent']:>14} no horizon regression: cells reached H at fewer "
                         f"than two horizons{note}")  # fmt: skip
            continue
        lines.append(
            f"{fit['agent']:>14} mean lifespan = {fit['A']:.2f}·H {'-' if fit['B'] < 0 else '+'} "
            f"{abs(fit['B']):.0f}  "
            f"(A 95% CI [{fit['A_low']:.2f}, {fit['A_high']:.2f}], R² {fit['r2']:.2f}{note})"
        )
    if "ci" in report:
        lines.append(f"CIs: {report['ci']}; n_agents in the tables counts them")
    lines += ["", *plain_words(report)]
    lines.append(
        f"wall time {report['wall_seconds_this_invocation']:.0f} s "
        f"(process time: train {report['cpu_seconds_train']:.0f} s, evaluate "
        f"{report['cpu_seconds_eval']:.0f} s, summed over cells)"
    )
    return "\n".join(lines)


def plain_words(report: dict[str, Any]) -> list[str]:
    """Which agents outlive their horizon, which are indefinite, and the verdict on each of
    the paper's claims (the Quickstart's last lines)."""
    lines = []
    rows = [r for r in report["by_horizon"] if "indefinite_fraction" in r]
    if rows:
        cap = report["settings"]["max_lifetime"]
        by_agent: dict[str, list[dict[str, Any]]] = {}
        for row in rows:
            by_agent.setdefault(row["agent"], []).append(row)
        outlive = [
            a for a, rs in by_agent.items() if all(r["median_lifespan_ratio"] > 1 for r in rs)
        ]
        indefinite = [
            a for a, rs in by_agent.items() if all(r["indefinite_fraction"] == 1 for r in rs)
        ]
        lines.append(
            "Outlive their training horizon at every H (median lifespan > H): "
            + (", ".join(outlive) or "none")
        )
        lines.append(
            f"Indefinite at every H (every lifetime reached the {cap:,}-step cap): "
            + (", ".join(indefinite) or "none")
        )
        if report["cells_unjudged"] == report["cells"]:
            lines.append(
                "These checkpoints do not record whether their training reached H (they "
                "predate training to the horizon), so no cell counts as having reached it and "
                "every verdict below is inconclusive; 'timegen reproduce cartpole' trains them "
                "to H."
            )
        else:
            lines.append(
                f"{report['cells_reached_h']} of {report['cells']} trained agents reached "
                "their horizon in training; the regression and the verdicts use only those."
            )
    extensions = report.get("extension_kinds", [])
    if extensions and rows:
        lines.append(
            f"Extensions, not in the paper (no verdict reads them): {', '.join(extensions)}"
        )
    lines.append("What this says about the paper's claims:")
    found = [Verdict(**v) for v in report.get("verdicts", [])]
    for claim in by_claim(found):
        lines.append(f"Claim {claim.number}, {claim.claim}: {claim.verdict.upper()} "
                     f"({claim.reason})")  # fmt: skip
        for v in found:
            if v.number == claim.number:
                lines.append(f"  {v.agent}: {v.verdict} ({v.reason})")
    return lines


__all__ = ["format_report", "plain_words"]
