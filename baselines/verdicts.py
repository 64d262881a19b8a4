"""The paper's three claims, each judged from measured lifetimes: one verdict per row.

Schmidgall & Hays, "Stable Lifelong Learning" (``shared/paper``), claim:

1. plastic ANNs' lifespan grows roughly linearly with the training horizon H
   (``mean L = A·H + B``: ABCD ff A = 14.78, ABCD rnn 1.29, Oja ff 1.44, Oja rnn 1.04);
2. plastic SNNs (rate Oja, STDP; ff and rnn) balance CartPole indefinitely (to 10⁷ steps)
   for every H >= 400;
3. on the Ant, the plastic ANN's reward collapses after H while the plastic SNN keeps
   accumulating.

Each ``judge_*`` function reads the lifetimes table (:mod:`timegen.lifetimes`) and the
experiment's cells table (one row per trained agent: ``agent``, ``horizon``, ``run``,
``reached_h``) and returns :class:`Verdict` rows. Only cells that reached their horizon
enter a verdict (the others are counted as excluded): an agent that never learned the task
at H says nothing about generalising beyond H. The rules are fixed here, before any
number is seen, and stated in each verdict's ``rule``:

- claim 1: *reproduces* when the 95 % CI of A lies above 0 and contains the paper's A;
  *does not reproduce* when it does not (or when most lifetimes reach the cap, so the ANN
  did not collapse at all); *inconclusive* with reached cells at fewer than two horizons;
- claim 2: *reproduces* when every lifetime of every reached cell at every H >= 400 is
  censored at a cap of at least 10⁷ steps; *does not reproduce* when a lifetime fails;
  *inconclusive* when a horizon >= 400 has no reached cell or the cap is below 10⁷;
- claim 3: the rate of forward reward after H relative to within H (``retention_10``,
  :func:`timegen.metrics.retention`) is judged *collapsed* when its CI lies below 0.5 and
  *kept* when it lies above 0.5; *reproduces* when the ANN collapsed and the SNN kept it,
  *does not reproduce* when the ANN kept it or the SNN collapsed, *inconclusive*
  otherwise, or when an agent's in-horizon rate is not above the random baseline's (it did
  not walk, so there was nothing to keep).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from timegen import metrics

PAPER_SLOPES: dict[str, float] = {
    "ann-abcd-ff": 14.78,
    "ann-abcd-rnn": 1.29,
    "ann-oja-ff": 1.44,
    "ann-oja-rnn": 1.04,
}
"""Claim 1: the paper's A of ``mean L = A·H + B`` per plastic ANN configuration."""

SNN_AGENTS = ("snn-oja-ff", "snn-oja-rnn", "snn-stdp-ff", "snn-stdp-rnn")
"""Claim 2: the plastic SNN configurations."""

INDEFINITE_FROM = 400
"""Claim 2: the horizons H >= 400 at which the SNNs are said to balance indefinitely."""

PAPER_LIFETIME = 10_000_000
"""The paper's evaluation cap, 10⁷ steps."""

KEPT = 0.5
"""Claim 3: retention above this is reward kept, below it reward collapsed."""

REPRODUCES, FAILS, INCONCLUSIVE = "reproduces", "does not reproduce", "inconclusive"

CLAIMS: dict[int, str] = {
    1: "plastic ANNs' lifespan grows roughly linearly with H (ABCD ff A = 14.78, ABCD rnn "
    "1.29, Oja ff 1.44, Oja rnn 1.04)",
    2: "plastic SNNs (rate Oja, STDP; ff and rnn) balance CartPole indefinitely (to 10⁷ "
    "steps) for every H >= 400",
    3: "on the Ant, the plastic ANN's reward collapses after H while the plastic SNN keeps "
    "accumulating",
}
"""The paper's three claims, in its words and numbers (one row each of the summary)."""


@dataclass(frozen=True)
class Verdict:
    """One row of the verdict table."""

    number: int
    """Which of the paper's claims (1-3, :data:`CLAIMS`)."""
    claim: str
    """The claim in the paper's words and numbers."""
    agent: str
    """The configuration judged (``ann-abcd-ff``...) or the comparison (``ANN vs SNN``)."""
    measured: str
    """What timegen measured, with its 95 % CI."""
    estimate: str
    """The headline number of ``measured`` with its CI (the per-claim summary's column)."""
    verdict: str
    """``reproduces``, ``does not reproduce`` or ``inconclusive``."""
    reason: str
    """Why, in one sentence."""
    cells: int
    """Trained agents (cells) behind the verdict: those that reached H."""
    excluded: int
    """Cells left out because they did not reach H."""
    lifetimes: int
    """Uncapped lifetimes behind the verdict."""

    def to_dict(self) -> dict[str, object]:
        """Plain dict (a row of ``verdicts.csv``)."""
        return asdict(self)


def reached_only(table: pd.DataFrame, cells: pd.DataFrame) -> tuple[pd.DataFrame, int, int]:
    """The lifetimes of cells that reached H, how many cells that is, and how many were
    excluded; ``cells`` has ``agent``, ``horizon``, ``run`` and ``reached_h``."""
    keys = ["agent", "horizon", "run"]
    reached = cells.loc[cells["reached_h"].eq(True), keys]
    kept = table.merge(reached, on=keys, how="inner")
    return kept, len(reached), int((~cells["reached_h"].eq(True)).sum())


def _cells_of(cells: pd.DataFrame, agent: str) -> pd.DataFrame:
    return cells[cells["agent"] == agent]


def _ci(estimate: tuple[float, float, float], digits: int = 2) -> str:
    value, low, high = estimate
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def judge_ann_slopes(table: pd.DataFrame, cells: pd.DataFrame,
                     frozen: pd.DataFrame | None = None) -> list[Verdict]:  # fmt: skip
    """Claim 1, one verdict per plastic ANN configuration of :data:`PAPER_SLOPES`;
    ``frozen``: the frozen twins' lifetimes (same columns and agent names)."""
    verdicts = []
    for agent, paper_a in PAPER_SLOPES.items():
        claim = f"plastic ANN lifespan grows roughly linearly with H (A = {paper_a})"
        kept, n_cells, excluded = reached_only(table[table["agent"] == agent],
                                               _cells_of(cells, agent))  # fmt: skip
        horizons = sorted(kept["horizon"].unique())
        if len(horizons) < 2:
            reason = f"cells reached H at {len(horizons)} horizon(s); the regression needs two"
            verdicts.append(Verdict(1, claim, agent, "-", "-", INCONCLUSIVE, reason, n_cells,
                                    excluded, len(kept)))  # fmt: skip
            continue
        (row,) = metrics.horizon_regression(kept).to_dict("records")
        a = (row["A"], row["A_low"], row["A_high"])
        indefinite = float(kept["censored"].mean())
        measured = (f"A = {_ci(a)}, R² = {row['r2']:.2f} over H = "
                    f"{', '.join(map(str, horizons))}; {indefinite:.0%} of lifetimes reach "
                    f"the cap")  # fmt: skip
        if indefinite >= 0.5:
            verdict, reason = (
                FAILS,
                (
                    "most lifetimes reach the cap: the ANN does not collapse, so its lifespan is "
                    "not a multiple of H (A is only a lower bound)"
                ),
            )
        elif a[1] > 0 and a[1] <= paper_a <= a[2]:
            verdict, reason = REPRODUCES, "A > 0 and the CI contains the paper's A"
        elif a[1] > 0:
            verdict, reason = (
                FAILS,
                (f"lifespan grows with H (A > 0), but the CI excludes the paper's A = {paper_a}"),
            )
        else:
            verdict, reason = FAILS, "the CI of A reaches 0: no growth with H is shown"
        verdicts.append(Verdict(1, claim, agent, measured, f"A = {_ci(a)}", verdict, reason,
                                n_cells, excluded, len(kept)))  # fmt: skip
    return verdicts


def judge_snn_indefinite(table: pd.DataFrame, cells: pd.DataFrame,
                         frozen: pd.DataFrame | None = None) -> list[Verdict]:  # fmt: skip
    """Claim 2, one verdict per plastic SNN configuration of :data:`SNN_AGENTS`;
    ``frozen``: the frozen twins' lifetimes (same columns and agent names)."""
    verdicts = []
    claim = f"plastic SNNs balance indefinitely (to 10⁷ steps) for every H >= {INDEFINITE_FROM}"
    for agent in SNN_AGENTS:
        mine = table[(table["agent"] == agent) & (table["horizon"] >= INDEFINITE_FROM)]
        grid = _cells_of(cells, agent)
        grid = grid[grid["horizon"] >= INDEFINITE_FROM]
        kept, n_cells, excluded = reached_only(mine, grid)
        horizons = sorted(grid["horizon"].unique())
        missing = [h for h in horizons if h not in set(kept["horizon"])]
        censored = kept["censored"].to_numpy(bool)
        fraction = metrics.interval(metrics.indefinite_fraction, censored) if len(kept) else None
        estimate = "-" if fraction is None else (
            f"indefinite fraction {_ci((fraction.value, fraction.low, fraction.high))}"
        )  # fmt: skip
        if fraction is not None:
            ratio = metrics.interval(np.median, (kept["lifespan"] / kept["horizon"]).to_numpy())
            measured = (f"{estimate} ({int(censored.sum())} of {len(kept)} lifetimes); median "
                        f"lifespan {_ci((ratio.value, ratio.low, ratio.high), 1)} × H")  # fmt: skip
        else:
            measured = "-"
        cap = int(kept["max_lifetime"].min()) if len(kept) else 0
        failed = sorted(kept.loc[~kept["censored"], "horizon"].unique())
        if failed:
            verdict, reason = (
                FAILS,
                (
                    f"{int((~censored).sum())} lifetime(s) failed, at H = "
                    + ", ".join(map(str, failed))
                ),
            )
        elif not horizons or missing:
            verdict, reason = (
                INCONCLUSIVE,
                (f"no cell reached H at H = {', '.join(map(str, missing or ['any']))}"),
            )
        elif cap < PAPER_LIFETIME:
            verdict, reason = INCONCLUSIVE, f"the evaluation cap {cap:,} is below 10⁷ steps"
        else:
            verdict, reason = REPRODUCES, "every lifetime reached 10⁷ steps at every H >= 400"
        verdicts.append(Verdict(2, claim, agent, measured, estimate, verdict, reason, n_cells,
                                excluded, len(kept)))  # fmt: skip
    return verdicts


def _retention_10(table: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Per lifetime: ``retention_10`` and the in-horizon reward rate ``C(H)/H``."""
    records = table.to_dict("records")
    kept = np.array([metrics.retention(r, 10) for r in records], dtype=np.float64)
    rate = np.array(
        [metrics.cumulative_return(r, np.array([r["horizon"]]))[0] / r["horizon"]
         for r in records],
        dtype=np.float64,
    )  # fmt: skip
    return kept, rate


def judge_ant(table: pd.DataFrame, cells: pd.DataFrame, frozen: pd.DataFrame | None = None,
              ann: str = "ann-abcd-ff", snn: str = "snn-abcd-ff") -> list[Verdict]:  # fmt: skip
    """Claim 3 from the Ant lifetimes of ``ann`` and ``snn`` in ``table``, which also holds
    the ``random`` and ``static`` yardsticks'; ``cells``: the trained agents, ``frozen``: the
    frozen twins' lifetimes (same columns and agent names). The bar an agent must clear to
    count as walking is the upper end of the CI of the random yardstick's forward reward
    per step within H (∞ with fewer than two random lifetimes)."""
    claim = CLAIMS[3]
    _, rates = _retention_10(table[table["agent"] == "random"])
    random_rate = metrics.interval(np.mean, rates).high if rates.size > 1 else math.inf
    judged: dict[str, str] = {}
    parts, estimates, walked, counts = [], [], True, 0
    for agent in (ann, snn):
        rows = table[table["agent"] == agent]
        counts += len(rows)
        kept, rate = _retention_10(rows)
        finite = kept[np.isfinite(kept)]
        if finite.size == 0:
            judged[agent] = "undefined"
            parts.append(f"{agent}: retention undefined")
            estimates.append(f"{agent}: retention undefined")
            continue
        r = metrics.interval(np.mean, finite)
        w = metrics.interval(np.mean, rate)
        walked &= w.low > random_rate
        judged[agent] = "collapsed" if r.high < KEPT else "kept" if r.low > KEPT else "unclear"
        retention = f"{agent}: retention_10 {_ci((r.value, r.low, r.high))}"
        estimates.append(retention)
        parts.append(f"{retention}, forward reward per step within H "
                     f"{_ci((w.value, w.low, w.high), 3)}")  # fmt: skip
    measured = "; ".join(parts) + f"; random baseline <= {random_rate:.3f} per step"
    if not walked:
        verdict, reason = INCONCLUSIVE, "an agent's in-horizon rate is not above random"
    elif judged[ann] == "collapsed" and judged[snn] == "kept":
        verdict, reason = REPRODUCES, "the ANN's reward rate collapsed after H, the SNN's kept"
    elif judged[ann] == "kept" or judged[snn] == "collapsed":
        verdict, reason = FAILS, f"ANN {judged[ann]}, SNN {judged[snn]} after H"
    else:
        verdict, reason = INCONCLUSIVE, f"ANN {judged[ann]}, SNN {judged[snn]} after H"
    n_cells = table[table["agent"].isin([ann, snn])][["agent", "horizon", "run"]].drop_duplicates()
    return [Verdict(3, claim, f"{ann} vs {snn}", measured, "; ".join(estimates), verdict, reason,
                    len(n_cells), 0, counts)]  # fmt: skip


def by_claim(verdicts: list[Verdict]) -> list[Verdict]:
    """One verdict per claim from its configurations' rows: a claim about every
    configuration *reproduces* when each of them does, *does not reproduce* when one does
    not, and is *inconclusive* otherwise; ``estimate`` lists each configuration's."""
    summary = []
    for number in sorted({v.number for v in verdicts}):
        rows = [v for v in verdicts if v.number == number]
        outcomes = [v.verdict for v in rows]
        if all(o == REPRODUCES for o in outcomes):
            verdict = REPRODUCES
        elif FAILS in outcomes:
            verdict = FAILS
        else:
            verdict = INCONCLUSIVE
        counts = [f"{o}: {outcomes.count(o)}" for o in (REPRODUCES, FAILS, INCONCLUSIVE)
                  if o in outcomes]  # fmt: skip
        reason = f"of {len(rows)} configuration(s): " + ", ".join(counts)
        estimate = "; ".join(f"`{v.agent}` {v.estimate}" for v in rows) if len(rows) > 1 else (
            rows[0].estimate
        )  # fmt: skip
        summary.append(Verdict(
            number, CLAIMS[number], ", ".join(v.agent for v in rows), estimate, estimate,
            verdict, reason, sum(v.cells for v in rows), sum(v.excluded for v in rows),
            sum(v.lifetimes for v in rows),
        ))  # fmt: skip
    return summary


def verdict_table(verdicts: list[Verdict]) -> pd.DataFrame:
    """The verdicts as a table (``verdicts.csv``)."""
    return pd.DataFrame([v.to_dict() for v in verdicts])


def markdown_table(verdicts: list[Verdict]) -> str:
    """The verdicts, one row per configuration, as a Markdown table for REPRODUCTION.md."""
    header = "| claim | configuration | measured (95 % CI) | verdict | why | cells (excluded) | lifetimes |"  # noqa: E501
    lines = [header, "|" + "---|" * 7]
    for v in verdicts:
        lines.append(f"| {v.number} | `{v.agent}` | {v.measured} | **{v.verdict}** | {v.reason} "
                     f"| {v.cells} ({v.excluded}) | {v.lifetimes} |")  # fmt: skip
    return "\n".join(lines)


def markdown_claims(verdicts: list[Verdict]) -> str:
    """One row per claim (:func:`by_claim`) as a Markdown table for REPRODUCTION.md."""
    header = "| claim (the paper's words and numbers) | measured (95 % CI) | verdict | why | cells (excluded) | lifetimes |"  # noqa: E501
    lines = [header, "|" + "---|" * 6]
    for v in by_claim(verdicts):
        lines.append(f"| {v.number}. {v.claim} | {v.estimate} | **{v.verdict}** | {v.reason} "
                     f"| {v.cells} ({v.excluded}) | {v.lifetimes} |")  # fmt: skip
    return "\n".join(lines)


def markdown_document(verdicts: list[Verdict]) -> str:
    """``verdicts.md``: the per-claim table, then the per-configuration one."""
    return (f"## One row per claim\n\n{markdown_claims(verdicts)}\n\n"
            f"## One row per configuration\n\n{markdown_table(verdicts)}\n")  # fmt: skip


__all__ = [
    "CLAIMS",
    "FAILS",
    "INCONCLUSIVE",
    "PAPER_SLOPES",
    "REPRODUCES",
    "SNN_AGENTS",
    "Verdict",
    "by_claim",
    "judge_ann_slopes",
    "judge_ant",
    "judge_snn_indefinite",
    "markdown_claims",
    "markdown_document",
    "markdown_table",
    "reached_only",
    "verdict_table",
]
