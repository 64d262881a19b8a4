"""The paper's three claims, each judged from measured lifetimes: one verdict per row.

Schmidgall & Hays, "Stable Lifelong Learning" (``shared/paper``), claim:

1. plastic ANNs' lifespan grows roughly linearly with the training horizon H
   (``mean L = A·H + B``: ABCD ff A = 14.78, ABCD rnn 1.29, Oja ff 1.44, Oja rnn 1.04);
2. plastic SNNs (rate Oja, STDP; ff and rnn) balance CartPole indefinitely (to 10⁷ steps)
   for every H >= 400;
3. on the Ant, the plastic ANN's reward collapses after H while the plastic SNN keeps
   accumulating.

Each ``judge_*`` function reads the lifetimes table (:mod:`timegen.lifetimes`), the
experiment's cells table (one row per trained agent: ``agent``, ``horizon``, ``run``,
``reached_h``) and, where one was evaluated, the frozen twins' lifetimes table (same
columns and agent names; each cell's agent with its plasticity rates set to 0, on the same
seeds, :meth:`PlasticAgent.frozen`). It returns :class:`Verdict` rows. Only cells that
reached their horizon enter a CartPole verdict (the others are counted as excluded): an
agent that never learned the task at H says nothing about generalising beyond H.

**The trained agent is the statistical unit.** Every CI here is a two-stage bootstrap
(:func:`timegen.metrics.two_stage_interval`) whose unit is the trained agent, the cell
``(horizon, run)`` of a configuration, with its lifetimes resampled within it; the slope A
comes with :func:`timegen.metrics.horizon_regression`'s CI. The yardsticks (random and zero
action) are not trained agents: each of their lifetimes is its own unit.

**A verdict is one of three words**: *reproduces*, *does not reproduce*, or
*inconclusive (why)*, where *why* names the precondition of the test that did not hold,
so that a test that did not happen is never read as a failed one:

- ``under-trained``: the trained agents did not learn the task at H (no reached cell at a
  horizon the claim needs, a lifetime that fell before H, a reward rate not above a
  yardstick's);
- ``controller``: the agent fails with its plasticity switched off too, so the test
  measures the controller, not its plasticity;
- ``no frozen-twin control``: that control was not evaluated;
- ``cap below 10⁷``: the evaluation stopped before the paper's 10⁷ steps;
- ``frozen cap below 10⁶``: the frozen twin lived to a cap below claim 2's gate (e.g. the
  Quickstart's 10⁵), so whether it balances is not known;
- ``too few trained agents``: one trained agent, so no CI between trained agents;
- ``no yardstick``: a yardstick has fewer than two lifetimes at the agent's horizons;
- ``retention unclear``: claim 3's retention CI straddles 0.5 (or is undefined).

The rules, fixed here before the rerun with the controls, and stated in each verdict's
``reason``:

- **claim 1**, per plastic ANN configuration: *reproduces* when the 95 % trained-agent CI of
  A lies above 0 and contains the paper's A; *does not reproduce* when it does not, or when
  most (>= 50 %) lifetimes reach the cap (the ANN did not collapse at all, so A is only a
  lower bound); *inconclusive (under-trained)* with reached cells at fewer than two horizons,
  *inconclusive (too few trained agents)* when the CI of A is undefined (NaN).
  With the frozen table given, ``measured`` also reports the frozen twin's median lifespan
  (the median over trained agents of each one's median), its share of lifetimes at its cap
  and the horizons at which it balances (the gate of claim 2 below). The verdict does
  **not** depend on it: the paper's claim 1 is about how the plastic ANN's lifespan grows
  with H, which the plastic lifetimes measure whatever makes the ANN fall. The frozen twin
  tells *why* it falls: a twin that balances shows the fall is plasticity's doing (which
  supports reading A as the paper does, as a property of the plastic network); a twin that
  falls too means the lifespan is the controller's.
- **claim 2**, per plastic SNN configuration, on the reached cells at H >= 400:
  *reproduces* when every lifetime at every such H is censored at a cap of at least 10⁷
  steps. When a lifetime fails, the frozen twin decides what failed. The gate: **the frozen
  twin balances at H when the median over the trained agents (reached cells) at H of each
  agent's median frozen lifespan reaches 10⁶ steps** (:data:`FROZEN_BALANCE`, the frozen
  evaluation's CartPole cap; the same gate as the SNN front end of issue 25, "median
  lifespan at H = 800 reaches 10⁶ steps"). A median over agents of per-agent medians is a
  statement about a typical trained agent, not about pooled lifetimes that one agent could
  dominate; a frozen cap below 10⁶ cannot clear it. Then, per horizon with a failed
  lifetime: *does not reproduce* when at one such H the frozen twin balances (the
  controller balances and plasticity makes it fall: the claim is refuted at that H);
  otherwise *inconclusive (no frozen-twin control)* when it was not evaluated at every such
  H (``frozen`` is None, or lacks a failing horizon's cells), *inconclusive (frozen cap
  below 10⁶)* when at such an H its median reached a cap below the gate (not known to
  balance, not seen to fall), and *inconclusive (controller)* when it falls at every such
  H (median below the gate and below its cap). With no failure: *inconclusive
  (under-trained)* when a horizon >= 400 has no reached cell, *inconclusive (cap below
  10⁷)* when the cap is below 10⁷. ``measured`` reports the indefinite fraction (share of
  lifetimes censored) and the median L/H, both with the trained-agent CI, and the frozen
  twin's median-of-medians per H.
- **claim 3**, the Ant's ``ann`` against ``snn``. The test happened only when both agents
  learned the task within H, so the verdict is *inconclusive (under-trained)* unless (a)
  **each agent lives to H in every evaluation lifetime** (lifespan >= H): "the ANN's reward
  collapses after H" cannot be said of an ANN that fell before H, nor "the SNN keeps
  accumulating" of an SNN that did (the issue asks this of the ANN; the SNN is held to it
  for the same reason), and (b) **each agent beats both yardsticks within H**: its
  in-horizon forward-reward rate ``C(H)/H``, pooled over its evaluated horizons, has the
  lower end of its trained-agent CI above the upper end of the CI of each yardstick's
  (``random``: uniform random actions; ``static``: the zero action; rows of ``table``) mean
  ``C(H)/H`` over its lifetimes at the same horizons (those the two agents were evaluated
  at; an ordinary bootstrap, each lifetime its own unit). An agent that does not clear a
  policy with no skill did not walk, so there was no gait to keep or lose. A NaN bound never
  clears a bar, because a bar not measured is not cleared: one trained agent gives
  *inconclusive (too few trained agents)*, a yardstick with fewer than two lifetimes
  *inconclusive (no yardstick)*; when several preconditions fail, the verdict names
  under-trained if one of them is, and the reason lists them all. When the test happened:
  ``retention_10`` (the forward-reward rate in [H, 10·H] over that in [0, H],
  :func:`timegen.metrics.retention`), mean over lifetimes with the trained-agent CI, is
  *collapsed* when the CI lies below 0.5 and *kept* when it lies above; the claim
  *reproduces* when the ANN collapsed and the SNN kept it, *does not reproduce* when the ANN
  kept it or the SNN collapsed, *inconclusive (retention unclear)* otherwise. The cells
  table only counts trained agents (the Ant's training has no reached-H rule, so a cell is
  left out only when ``reached_h`` is False); the frozen table, when given, is reported in
  ``measured`` as context and does not change the verdict (the claim compares the plastic
  agents).
- **one row per claim** (:func:`by_claim`): a claim about every configuration
  *reproduces* when each of them does and *does not reproduce* when one does not, even if
  others are inconclusive: one configuration refuted with its controls in place refutes
  "every configuration", and the inconclusive ones cannot undo that. Otherwise it is
  *inconclusive (the reasons of its inconclusive rows)*. Its ``reason`` counts the
  configurations per outcome, each inconclusive reason apart.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from timegen import metrics
from timegen.baselines.yardsticks import BASELINE_AGENTS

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

FROZEN_BALANCE = 1_000_000
"""Claim 2's gate: a frozen twin balances at H when the median over its trained agents of
each one's median lifespan reaches this (the frozen evaluation's CartPole cap, 10⁶)."""

KEPT = 0.5
"""Claim 3: retention above this is reward kept, below it reward collapsed."""

REPRODUCES, FAILS, INCONCLUSIVE = "reproduces", "does not reproduce", "inconclusive"

UNDER_TRAINED = "under-trained"
CONTROLLER = "controller"
NO_CONTROL = "no frozen-twin control"
SHORT_CAP = "cap below 10⁷"
SHORT_FROZEN_CAP = "frozen cap below 10⁶"
FEW_AGENTS = "too few trained agents"
NO_YARDSTICK = "no yardstick"
UNCLEAR = "retention unclear"
"""Why a verdict is inconclusive (the module docstring says when each applies)."""

CLAIMS: dict[int, str] = {
    1: "plastic ANNs' lifespan grows roughly linearly with H (ABCD ff A = 14.78, ABCD rnn "
    "1.29, Oja ff 1.44, Oja rnn 1.04)",
    2: "plastic SNNs (rate Oja, STDP; ff and rnn) balance CartPole indefinitely (to 10⁷ "
    "steps) for every H >= 400",
    3: "on the Ant, the plastic ANN's reward collapses after H while the plastic SNN keeps "
    "accumulating",
}
"""The paper's three claims, in its words and numbers (one row each of the summary)."""

_CELL = list(metrics.TRAINED_AGENT)


def inconclusive(why: str) -> str:
    """The verdict ``inconclusive (why)``."""
    return f"{INCONCLUSIVE} ({why})"


def is_inconclusive(verdict: str) -> bool:
    """Whether ``verdict`` is *inconclusive*, whatever its reason."""
    return verdict.startswith(INCONCLUSIVE)


def why_inconclusive(verdict: str) -> str:
    """The reason in ``inconclusive (why)``; ``""`` for a bare or other verdict."""
    if not is_inconclusive(verdict) or "(" not in verdict:
        return ""
    return verdict[verdict.index("(") + 1 : verdict.rindex(")")]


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
    """``reproduces``, ``does not reproduce`` or ``inconclusive (why)``."""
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
    reached = cells.loc[cells["reached_h"].eq(True), _CELL]
    kept = table.merge(reached, on=_CELL, how="inner")
    return kept, len(reached), int((~cells["reached_h"].eq(True)).sum())


def _cells_of(cells: pd.DataFrame, agent: str) -> pd.DataFrame:
    return cells[cells["agent"] == agent]


def in_grid(cells: pd.DataFrame, agent: str) -> bool:
    """Whether the grid trained ``agent`` at all (a cell, reached H or not): a configuration
    it did not train gets no verdict row, not an *inconclusive* one (a CartPole setup's grid
    is ff only)."""
    return not _cells_of(cells, agent).empty


def _ci(estimate: metrics.Estimate, digits: int = 2) -> str:
    return f"{estimate.value:.{digits}f} [{estimate.low:.{digits}f}, {estimate.high:.{digits}f}]"


def _horizons(values: object) -> str:
    return ", ".join(str(int(h)) for h in values)


def agent_median_lifespan(rows: pd.DataFrame) -> float:
    """The median over trained agents of each one's median lifespan (NaN without rows)."""
    if rows.empty:
        return float("nan")
    return float(rows.groupby(_CELL)["lifespan"].median().median())


def frozen_rows(frozen: pd.DataFrame | None, agent: str, cells: pd.DataFrame) -> pd.DataFrame:
    """The frozen twin's lifetimes of ``agent``'s reached ``cells`` (none without ``frozen``)."""
    if frozen is None:
        return pd.DataFrame(columns=[*_CELL, "lifespan", "censored", "max_lifetime"])
    return reached_only(frozen[frozen["agent"] == agent], cells)[0]


def frozen_medians(rows: pd.DataFrame) -> dict[int, float]:
    """Per horizon of the frozen twin's lifetimes ``rows`` (:func:`frozen_rows`): its
    :func:`agent_median_lifespan`."""
    return {int(h): agent_median_lifespan(g) for h, g in rows.groupby("horizon", sort=True)}


def _balances(median: float) -> bool:
    return bool(median >= FROZEN_BALANCE)


def frozen_context(rows: pd.DataFrame) -> str:
    """Claim 1's context from the frozen twin's lifetimes ``rows``: its median lifespan
    (over trained agents), its share of lifetimes at its cap and the horizons at which it
    balances (:data:`FROZEN_BALANCE`)."""
    if rows.empty:
        return NO_CONTROL
    balanced = [h for h, m in frozen_medians(rows).items() if _balances(m)]
    return (f"frozen twin: median lifespan {agent_median_lifespan(rows):,.0f}, "
            f"{rows['censored'].mean():.0%} of {len(rows)} lifetimes at its cap "
            f"{int(rows['max_lifetime'].min()):,}, balances (median >= {FROZEN_BALANCE:,}) at "
            f"H = {_horizons(balanced) or 'none'}")  # fmt: skip


def judge_ann_slopes(table: pd.DataFrame, cells: pd.DataFrame,
                     frozen: pd.DataFrame | None = None) -> list[Verdict]:  # fmt: skip
    """Claim 1, one verdict per plastic ANN configuration of :data:`PAPER_SLOPES` that the
    grid trained (:func:`in_grid`); ``frozen`` (the frozen twins' lifetimes) is reported
    beside it, not judged."""
    verdicts = []
    for agent, paper_a in PAPER_SLOPES.items():
        claim = f"plastic ANN lifespan grows roughly linearly with H (A = {paper_a})"
        grid = _cells_of(cells, agent)
        if not in_grid(cells, agent):
            continue
        kept, n_cells, excluded = reached_only(table[table["agent"] == agent], grid)
        horizons = sorted(kept["horizon"].unique())
        if len(horizons) < 2:
            reason = f"cells reached H at {len(horizons)} horizon(s); the regression needs two"
            verdicts.append(Verdict(1, claim, agent, "-", "-", inconclusive(UNDER_TRAINED),
                                    reason, n_cells, excluded, len(kept)))  # fmt: skip
            continue
        (row,) = metrics.horizon_regression(kept).to_dict("records")
        a = metrics.Estimate(row["A"], row["A_low"], row["A_high"])
        indefinite = float(kept["censored"].mean())
        measured = (f"A = {_ci(a)} (trained-agent CI), R² = {row['r2']:.2f} over H = "
                    f"{_horizons(horizons)}; {indefinite:.0%} of lifetimes reach the cap; "
                    f"{frozen_context(frozen_rows(frozen, agent, grid))}")  # fmt: skip
        verdict, reason = _slope_verdict(a, paper_a, indefinite)
        verdicts.append(Verdict(1, claim, agent, measured, f"A = {_ci(a)}", verdict, reason,
                                n_cells, excluded, len(kept)))  # fmt: skip
    return verdicts


def _slope_verdict(a: metrics.Estimate, paper_a: float, indefinite: float) -> tuple[str, str]:
    """Claim 1's rule on the CI of A and the share of lifetimes at the cap."""
    if indefinite >= 0.5:
        return FAILS, ("most lifetimes reach the cap: the ANN does not collapse, so its "
                       "lifespan is not a multiple of H (A is only a lower bound)")  # fmt: skip
    if np.isnan(a.low) or np.isnan(a.high):
        return inconclusive(FEW_AGENTS), "the CI of A is undefined (too few trained agents)"
    if a.low > 0 and a.low <= paper_a <= a.high:
        return REPRODUCES, "A > 0 and the CI contains the paper's A"
    if a.low > 0:
        return (
            FAILS,
            f"lifespan grows with H (A > 0), but the CI excludes the paper's A = {paper_a}",
        )
    return FAILS, "the CI of A reaches 0: no growth with H is shown"


def judge_snn_indefinite(table: pd.DataFrame, cells: pd.DataFrame,
                         frozen: pd.DataFrame | None = None) -> list[Verdict]:  # fmt: skip
    """Claim 2, one verdict per plastic SNN configuration of :data:`SNN_AGENTS` that the grid
    trained (:func:`in_grid`); a failure is judged against the frozen twin (``frozen``, the
    frozen twins' lifetimes)."""
    verdicts = []
    claim = f"plastic SNNs balance indefinitely (to 10⁷ steps) for every H >= {INDEFINITE_FROM}"
    for agent in SNN_AGENTS:
        if not in_grid(cells, agent):
            continue
        mine = table[(table["agent"] == agent) & (table["horizon"] >= INDEFINITE_FROM)]
        grid = _cells_of(cells, agent)
        grid = grid[grid["horizon"] >= INDEFINITE_FROM]
        kept, n_cells, excluded = reached_only(mine, grid)
        twins = frozen_rows(frozen, agent, grid)
        medians = frozen_medians(twins)
        caps = {int(h): int(g["max_lifetime"].min()) for h, g in twins.groupby("horizon")}
        estimate, measured = _indefinite_measured(kept, medians)
        verdict, reason = _indefinite_verdict(kept, grid, frozen is not None, medians, caps)
        verdicts.append(Verdict(2, claim, agent, measured, estimate, verdict, reason, n_cells,
                                excluded, len(kept)))  # fmt: skip
    return verdicts


def _indefinite_measured(kept: pd.DataFrame, medians: dict[int, float]) -> tuple[str, str]:
    """Claim 2's ``estimate`` (the indefinite fraction) and ``measured`` (with the median L/H
    and the frozen twin's median lifespan per H), CIs over trained agents."""
    if kept.empty:
        return "-", "-"
    censored = kept["censored"].to_numpy(bool)
    units = metrics.trained_agents(kept)
    fraction = metrics.two_stage_interval(metrics.indefinite_fraction, censored, units=units)
    ratio = metrics.two_stage_interval(
        np.median, metrics.lifespan_ratio(kept).to_numpy(), units=units
    )
    estimate = f"indefinite fraction {_ci(fraction)}"
    frozen = "; ".join(f"H = {h}: {m:,.0f}" for h, m in medians.items()) or NO_CONTROL
    measured = (f"{estimate} ({int(censored.sum())} of {len(kept)} lifetimes); median "
                f"lifespan {_ci(ratio, 1)} × H (trained-agent CIs); frozen twin's median "
                f"lifespan over trained agents: {frozen}")  # fmt: skip
    return estimate, measured


def _indefinite_verdict(kept: pd.DataFrame, grid: pd.DataFrame, controlled: bool,
                        medians: dict[int, float],
                        caps: dict[int, int]) -> tuple[str, str]:  # fmt: skip
    """Claim 2's rule: failures first (judged against the frozen twin's medians and caps per
    H, ``controlled`` when a frozen table was given), then missing horizons, then the cap."""
    failed = [int(h) for h in sorted(kept.loc[~kept["censored"], "horizon"].unique())]
    if failed:
        lost = f"{int((~kept['censored']).sum())} lifetime(s) failed, at H = {_horizons(failed)}"
        refuted = [h for h in failed if _balances(medians.get(h, np.nan))]
        if refuted:
            return FAILS, (f"{lost}; the frozen twin balances at H = {_horizons(refuted)} "
                           f"(median >= {FROZEN_BALANCE:,}): plasticity is what fails")  # fmt: skip
        unchecked = [h for h in failed if h not in medians]
        if unchecked:
            where = "" if not controlled else f" at H = {_horizons(unchecked)}"
            return inconclusive(NO_CONTROL), (f"{lost}; no frozen twin was evaluated{where}, "
                                              "so the controller may be what fails")  # fmt: skip
        short = [h for h in failed if caps[h] < FROZEN_BALANCE and medians[h] >= caps[h]]
        if short:
            return inconclusive(SHORT_FROZEN_CAP), (
                f"{lost}; the frozen twin lived to its cap {min(caps[h] for h in short):,} at "
                f"H = {_horizons(short)}, below the {FROZEN_BALANCE:,}-step gate: whether it "
                "balances is not known"
            )
        return inconclusive(CONTROLLER), (f"{lost}; the frozen twin falls too (median < "
                                          f"{FROZEN_BALANCE:,} there): the controller fails, "
                                          "not its plasticity")  # fmt: skip
    horizons = sorted(grid["horizon"].unique())
    missing = [h for h in horizons if h not in set(kept["horizon"])]
    if not horizons or missing:
        return inconclusive(UNDER_TRAINED), (f"no cell reached H at H = "
                                             f"{_horizons(missing) or 'any'}")  # fmt: skip
    cap = int(kept["max_lifetime"].min())
    if cap < PAPER_LIFETIME:
        return inconclusive(SHORT_CAP), f"the evaluation cap {cap:,} is below 10⁷ steps"
    return REPRODUCES, "every lifetime reached 10⁷ steps at every H >= 400"


def in_horizon_rate(rows: pd.DataFrame) -> np.ndarray:
    """Per lifetime: the in-horizon reward rate ``C(H)/H``."""
    return np.array(
        [metrics.cumulative_return(r, np.array([r["horizon"]]))[0] / r["horizon"]
         for r in rows.to_dict("records")],
        dtype=np.float64,
    )  # fmt: skip


def _retention_10(rows: pd.DataFrame) -> np.ndarray:
    """Per lifetime: ``retention_10`` (:func:`timegen.metrics.retention`)."""
    return np.array([metrics.retention(r, 10) for r in rows.to_dict("records")], np.float64)


def yardstick_rate(table: pd.DataFrame, name: str, horizons: object) -> metrics.Estimate:
    """The mean in-horizon rate ``C(H)/H`` of yardstick ``name``'s lifetimes at ``horizons``
    with an ordinary bootstrap CI (each lifetime its own unit); NaN with fewer than two."""
    rows = table[(table["agent"] == name) & table["horizon"].isin(list(horizons))]
    if rows.empty:
        return metrics.Estimate(np.nan, np.nan, np.nan)
    return metrics.interval(np.mean, in_horizon_rate(rows))


def _judged_cells(table: pd.DataFrame, cells: pd.DataFrame | None,
                  agent: str) -> tuple[pd.DataFrame, int, int]:  # fmt: skip
    """``agent``'s Ant lifetimes, its trained agents and those left out (``reached_h`` False;
    the Ant's training has no reached-H rule, so ``reached_h`` is usually unset)."""
    mine = table[table["agent"] == agent]
    if cells is None:
        return mine, len(mine[_CELL].drop_duplicates()), 0
    grid = _cells_of(cells, agent)
    left_out = grid.loc[grid["reached_h"].eq(False), _CELL]
    keep = ~pd.MultiIndex.from_frame(mine[_CELL]).isin(pd.MultiIndex.from_frame(left_out))
    return mine[keep], len(grid) - len(left_out), len(left_out)


@dataclass(frozen=True)
class _Walk:
    """One Ant agent's measurements for claim 3 (CIs over its trained agents)."""

    rows: pd.DataFrame
    rate: metrics.Estimate
    retention: metrics.Estimate | None

    @classmethod
    def of(cls, rows: pd.DataFrame) -> _Walk:
        if rows.empty:
            nan = metrics.Estimate(np.nan, np.nan, np.nan)
            return cls(rows, nan, None)
        units = metrics.trained_agents(rows)
        retention = metrics.defined_interval(np.mean, _retention_10(rows), units)
        rate = metrics.two_stage_interval(np.mean, in_horizon_rate(rows), units=units)
        return cls(rows, rate, None if np.isnan(retention.value) else retention)

    @property
    def lived(self) -> int:
        """Lifetimes that lived to H."""
        return int((self.rows["lifespan"] >= self.rows["horizon"]).sum())

    @property
    def judged(self) -> str:
        """``collapsed``, ``kept``, ``unclear`` or ``undefined`` after H."""
        r = self.retention
        if r is None:
            return "undefined"
        return "collapsed" if r.high < KEPT else "kept" if r.low > KEPT else "unclear"

    def describe(self, agent: str) -> str:
        retention = "undefined" if self.retention is None else _ci(self.retention)
        return (f"{agent}: retention_10 {retention}, forward reward per step within H "
                f"{_ci(self.rate, 3)}, lives to H in {self.lived} of {len(self.rows)} "
                "lifetimes")  # fmt: skip


def _untested(walks: dict[str, _Walk], bars: dict[str, metrics.Estimate]) -> list[tuple[str, str]]:
    """Claim 3's preconditions that failed, as (inconclusive reason, sentence)."""
    found = []
    for agent, walk in walks.items():
        if walk.rows.empty:
            found.append((UNDER_TRAINED, f"{agent} has no lifetimes"))
            continue
        fell = walk.rows.loc[walk.rows["lifespan"] < walk.rows["horizon"], "lifespan"]
        if len(fell):
            span = f"{fell.min()}–{fell.max()} steps"
            found.append((UNDER_TRAINED, f"{agent} fell before H in {len(fell)} of "
                          f"{len(walk.rows)} lifetimes ({span})"))  # fmt: skip
        if np.isnan(walk.rate.low):
            found.append((FEW_AGENTS, f"{agent} has one trained agent, so no CI between "
                          "trained agents: its rate clears no yardstick"))  # fmt: skip
            continue
        for name, bar in bars.items():
            if np.isnan(bar.high):
                found.append((NO_YARDSTICK, f"{name} has fewer than two lifetimes at the "
                              "agents' horizons"))  # fmt: skip
            elif not walk.rate.low > bar.high:
                found.append((UNDER_TRAINED, f"{agent}'s in-horizon rate ({walk.rate.low:.3f} "
                              f"at its CI's low end) does not clear {name}'s "
                              f"({bar.high:.3f} at its CI's high end)"))  # fmt: skip
    return list(dict.fromkeys(found))


def judge_ant(table: pd.DataFrame, cells: pd.DataFrame | None = None,
              frozen: pd.DataFrame | None = None, ann: str = "ann-abcd-ff",
              snn: str = "snn-abcd-ff", budget: str = "") -> list[Verdict]:  # fmt: skip
    """Claim 3 from the Ant lifetimes of ``ann`` and ``snn``, against the yardsticks
    (:data:`BASELINE_AGENTS`, rows of ``table``); ``frozen`` is reported, not judged.
    ``budget``: what training until the agents walk to H would cost, said after the reason
    of an *inconclusive (under-trained)* verdict."""
    judged = {agent: _judged_cells(table, cells, agent) for agent in (ann, snn)}
    walks = {agent: _Walk.of(rows) for agent, (rows, _, _) in judged.items()}
    horizons = sorted({int(h) for w in walks.values() for h in w.rows["horizon"]})
    bars = {name: yardstick_rate(table, name, horizons) for name in BASELINE_AGENTS}
    yardsticks = ", ".join(f"{name} {_ci(bar, 3)}" for name, bar in bars.items())
    measured = "; ".join(w.describe(a) for a, w in walks.items()) + (
        f"; yardsticks' forward reward per step within H: {yardsticks}"
        f"; {_frozen_walks(frozen, (ann, snn))}"
    )  # fmt: skip
    estimate = "; ".join(
        f"{a}: retention_10 {'undefined' if w.retention is None else _ci(w.retention)}"
        for a, w in walks.items()
    )
    verdict, reason = _ant_verdict(walks[ann].judged, walks[snn].judged, _untested(walks, bars))
    if budget and verdict == inconclusive(UNDER_TRAINED):
        reason = f"{reason}; {budget}"
    return [Verdict(3, CLAIMS[3], f"{ann} vs {snn}", measured, estimate, verdict, reason,
                    sum(n for _, n, _ in judged.values()), sum(x for _, _, x in judged.values()),
                    sum(len(w.rows) for w in walks.values()))]  # fmt: skip


def _frozen_walks(frozen: pd.DataFrame | None, agents: tuple[str, str]) -> str:
    """Claim 3's context: each agent's frozen twin, measured like the agent."""
    if frozen is None:
        return NO_CONTROL
    return "; ".join(
        _Walk.of(frozen[frozen["agent"] == a]).describe(f"{a} frozen twin") for a in agents
    )


def _ant_verdict(ann: str, snn: str, untested: list[tuple[str, str]]) -> tuple[str, str]:
    """Claim 3's rule: a failed precondition first (under-trained ones named first), then
    the retention of each agent (``collapsed``, ``kept``, ``unclear`` or ``undefined``)."""
    if untested:
        labels = [label for label, _ in untested]
        label = UNDER_TRAINED if UNDER_TRAINED in labels else labels[0]
        return inconclusive(label), "; ".join(text for _, text in untested)
    if ann == "collapsed" and snn == "kept":
        return REPRODUCES, "the ANN's reward rate collapsed after H, the SNN's kept"
    if ann == "kept" or snn == "collapsed":
        return FAILS, f"ANN {ann}, SNN {snn} after H"
    return inconclusive(UNCLEAR), f"ANN {ann}, SNN {snn} after H"


def _claim_verdict(outcomes: list[str]) -> str:
    """A claim about every configuration from its configurations' verdicts."""
    if all(o == REPRODUCES for o in outcomes):
        return REPRODUCES
    if FAILS in outcomes:
        return FAILS
    whys = list(dict.fromkeys(why_inconclusive(o) for o in outcomes if is_inconclusive(o)))
    whys = [w for w in whys if w]
    return inconclusive("; ".join(whys)) if whys else INCONCLUSIVE


def by_claim(verdicts: list[Verdict]) -> list[Verdict]:
    """One verdict per claim from its configurations' rows: a claim about every
    configuration *reproduces* when each of them does, *does not reproduce* when one does
    not (whatever the others), and is *inconclusive (their reasons)* otherwise; ``reason``
    counts the configurations per outcome, ``estimate`` lists each configuration's."""
    summary = []
    for number in sorted({v.number for v in verdicts}):
        rows = [v for v in verdicts if v.number == number]
        outcomes = [v.verdict for v in rows]
        order = [o for o in (REPRODUCES, FAILS) if o in outcomes] + list(
            dict.fromkeys(o for o in outcomes if o not in (REPRODUCES, FAILS))
        )
        counts = [f"{o}: {outcomes.count(o)}" for o in order]
        reason = f"of {len(rows)} configuration(s): " + ", ".join(counts)
        estimate = "; ".join(f"`{v.agent}` {v.estimate}" for v in rows) if len(rows) > 1 else (
            rows[0].estimate
        )  # fmt: skip
        summary.append(Verdict(
            number, CLAIMS[number], ", ".join(v.agent for v in rows), estimate, estimate,
            _claim_verdict(outcomes), reason, sum(v.cells for v in rows),
            sum(v.excluded for v in rows), sum(v.lifetimes for v in rows),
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
    "CONTROLLER",
    "FAILS",
    "FEW_AGENTS",
    "FROZEN_BALANCE",
    "INCONCLUSIVE",
    "NO_CONTROL",
    "NO_YARDSTICK",
    "PAPER_SLOPES",
    "REPRODUCES",
    "SHORT_CAP",
    "SHORT_FROZEN_CAP",
    "SNN_AGENTS",
    "UNCLEAR",
    "UNDER_TRAINED",
    "Verdict",
    "agent_median_lifespan",
    "by_claim",
    "frozen_context",
    "frozen_medians",
    "frozen_rows",
    "in_horizon_rate",
    "inconclusive",
    "is_inconclusive",
    "judge_ann_slopes",
    "judge_ant",
    "judge_snn_indefinite",
    "markdown_claims",
    "markdown_document",
    "markdown_table",
    "reached_only",
    "verdict_table",
    "why_inconclusive",
    "yardstick_rate",
]
