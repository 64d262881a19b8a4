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
    yardsticks = report.get("yardsticks", [])
    for row in report["by_horizon"]:
        mark = ""
        trained = row["agent"] not in yardsticks
        if (trained and not unjudged and row.get("cells")
                and row.get("cells_reached_h") != row["cells"]):  # fmt: skip
            mark = f"  (reached H: {row['cells_reached_h']:.0f} of {row['cells']:.0f} cells)"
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
    lines += control_lines(report)
    lines += ["", *plain_words(report)]
    lines.append(
        f"wall time {report['wall_seconds_this_invocation']:.0f} s "
        f"(process time: train {report['cpu_seconds_train']:.0f} s, evaluate "
        f"{report['cpu_seconds_eval']:.0f} s, summed over cells)"
    )
    return "\n".join(lines)


def control_lines(report: dict[str, Any]) -> list[str]:
    """The controls, one line per configuration × H: plastic beside frozen twin
    (``plasticity``), then the best θ beside the mean θ (``best``)."""
    lines = []
    plasticity, best = report.get("plasticity", []), report.get("best", [])
    if plasticity:
        lines.append("What plasticity does (the same θ plastic and frozen, same seeds; "
                     "plasticity.csv):")  # fmt: skip
    for row in plasticity:
        lines.append(
            f"{row['agent']:>14} H={row['horizon']:>5}  median lifespan plastic "
            f"{row['plastic_median_lifespan']:>12,.0f}, frozen "
            f"{row['frozen_median_lifespan']:>12,.0f}"
            f"  plastic/frozen {row['plastic_over_frozen']:6.2f}  censored "
            f"{row['plastic_censored']:.0%} (cap {row['plastic_cap']:,}) / "
            f"{row['frozen_censored']:.0%} (cap {row['frozen_cap']:,})"
            + _reward_note(row, ("plastic", "frozen"))
        )
    if best:
        lines.append("The best θ beside the mean θ (the headline; best.csv):")
    for row in best:
        lines.append(
            f"{row['agent']:>14} H={row['horizon']:>5}  median lifespan best "
            f"{row['best_median_lifespan']:>12,.0f}, mean {row['mean_median_lifespan']:>12,.0f}"
            f"  best/mean {row['best_over_mean']:6.2f}" + _reward_note(row, ("best", "mean"))
        )
    return lines


def _reward_note(row: dict[str, Any], names: tuple[str, str]) -> str:
    """A reward task's in-horizon reward rate and ``retention_10`` of both sides ('' for a
    lifespan task's row)."""
    if f"{names[0]}_reward_rate_within_h" not in row:
        return ""
    rates = " / ".join(f"{row[f'{n}_reward_rate_within_h']:.3f}" for n in names)
    kept = " / ".join(f"{row[f'{n}_retention_10']:.2f}" for n in names)
    return f"  reward/step in H {rates}  retention 10H {kept}"


def _clear_horizons(rows: list[dict[str, Any]], ratio: str) -> dict[str, list[str]]:
    """Per side of 1, the configurations whose ``ratio``'s 95 % CI lies wholly above or below
    1, each with the horizons where it does: ``{"above": ["x at H = 400, 800"], "below": [...]}``.
    A row without CI bounds (one trained agent) counts by its estimate."""
    found: dict[str, dict[str, list[int]]] = {"above": {}, "below": {}}
    for row in rows:
        low, high = row.get(f"{ratio}_low", row[ratio]), row.get(f"{ratio}_high", row[ratio])
        low, high = (row[ratio], row[ratio]) if low != low or high != high else (low, high)
        side = "above" if low > 1 else "below" if high < 1 else None
        if side:
            found[side].setdefault(row["agent"], []).append(int(row["horizon"]))
    return {side: [f"{a} at H = {', '.join(map(str, hs))}" for a, hs in agents.items()]
            for side, agents in found.items()}  # fmt: skip


def _compared(rows: list[dict[str, Any]], ratio: str, intro: str, above: str,
              below: str) -> str:  # fmt: skip
    """One plain-words line of a control table: where its ``ratio`` is clearly above and
    clearly below 1 (:func:`_clear_horizons`)."""
    found = _clear_horizons(rows, ratio)
    return (f"{intro} (95 % CI over trained agents): {above}: "
            f"{'; '.join(found['above']) or 'nowhere'}; {below}: "
            f"{'; '.join(found['below']) or 'nowhere'}; elsewhere the CI contains 1")  # fmt: skip


def controls_in_words(report: dict[str, Any]) -> list[str]:
    """The yardsticks, what plasticity does and how the best θ compares, in plain words."""
    lines = []
    yardsticks = report.get("yardsticks", [])
    rows = [r for r in report["by_horizon"] if r["agent"] in yardsticks]
    for name in yardsticks:
        mine = [r for r in rows if r["agent"] == name]
        if mine and "median_lifespan" in mine[0]:
            values = ", ".join(f"{r['median_lifespan']:,.0f}" for r in mine)
            lines.append(f"Yardstick {name} ({mine[0]['n']} independent lifetimes per H): "
                         f"median lifespan {values} steps at H = "
                         f"{', '.join(str(r['horizon']) for r in mine)}")  # fmt: skip
        elif mine:
            values = ", ".join(f"{r['reward_rate_within_h']:.3f}" for r in mine)
            lines.append(f"Yardstick {name} ({mine[0]['n']} independent lifetimes per H): "
                         f"reward/step within H {values} at H = "
                         f"{', '.join(str(r['horizon']) for r in mine)}")  # fmt: skip
    if report.get("plasticity"):
        lines.append(_compared(
            report["plasticity"], "plastic_over_frozen",
            "What plasticity does (median lifespan, plastic over frozen twin)",
            "longer with plasticity", "shorter with plasticity (the frozen twin outlives it)",
        ))  # fmt: skip
    if report.get("best"):
        lines.append(_compared(
            report["best"], "best_over_mean",
            "The best θ beside the mean θ (median lifespan, best over mean; the headline stays "
            "the mean)", "the best lives longer", "the best lives shorter",
        ))  # fmt: skip
    missing = report.get("cells_without_best", [])
    if missing:
        lines.append(f"{len(missing)} of {report['cells']} cells have no best checkpoint: their "
                     "best θ was not evaluated")  # fmt: skip
    return lines


def plain_words(report: dict[str, Any]) -> list[str]:
    """Which agents outlive their horizon, which are indefinite, and the verdict on each of
    the paper's claims (the Quickstart's last lines)."""
    lines = []
    yardsticks = report.get("yardsticks", [])
    rows = [r for r in report["by_horizon"]
            if "indefinite_fraction" in r and r["agent"] not in yardsticks]  # fmt: skip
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
    lines += controls_in_words(report)
    lines.append("What this says about the paper's claims:")
    found = [Verdict(**v) for v in report.get("verdicts", [])]
    for claim in by_claim(found):
        lines.append(f"Claim {claim.number}, {claim.claim}: {claim.verdict.upper()} "
                     f"({claim.reason})")  # fmt: skip
        for v in found:
            if v.number == claim.number:
                lines.append(f"  {v.agent}: {v.verdict} ({v.reason})")
    return lines


__all__ = ["control_lines", "controls_in_words", "format_report", "plain_words"]
