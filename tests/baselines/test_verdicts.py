"""The verdict rules on lifetimes whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tests.tables import lifetime_row
from timegen import metrics
from timegen.baselines import verdicts
from timegen.lifetimes import make_table

HORIZONS = (400, 800, 1600)
CONTROLLER = verdicts.inconclusive(verdicts.CONTROLLER)
UNDER_TRAINED = verdicts.inconclusive(verdicts.UNDER_TRAINED)


Curve = tuple[list[int], list[float]]


def row(agent: str, horizon: int, run: int, episode: int, lifespan: int, censored: bool,
        cap: int = 10_000_000, curve: Curve | None = None) -> dict:  # fmt: skip
    steps, returns = curve or ([lifespan], [float(lifespan)])
    return lifetime_row(
        agent, horizon, lifespan, censored, steps, [float(r) for r in returns], run=run,
        seed=episode, episode=episode, max_lifetime=cap,
        return_within_h=float(min(lifespan, horizon)),
        return_beyond_h=float(max(lifespan - horizon, 0)),
    )  # fmt: skip


def cells_of(table: pd.DataFrame, unreached: tuple[tuple[str, int, int], ...] = ()) -> pd.DataFrame:
    cells = table[["agent", "horizon", "run"]].drop_duplicates().reset_index(drop=True)
    cells["reached_h"] = [tuple(c) not in unreached for c in cells.itertuples(index=False)]
    return cells


def ann_table(agent: str, slope: float, rng: np.random.Generator, censor: bool = False):
    return make_table(
        row(agent, h, run, e, int(slope * h * rng.uniform(0.95, 1.05)), censor)
        for h in HORIZONS for run in range(3) for e in range(5)
    )  # fmt: skip


def test_an_ann_whose_lifespan_is_the_papers_multiple_of_h_reproduces():
    table = ann_table("ann-abcd-ff", 14.78, np.random.default_rng(0))
    (v,) = [v for v in verdicts.judge_ann_slopes(table, cells_of(table))
            if v.agent == "ann-abcd-ff"]  # fmt: skip
    assert v.verdict == verdicts.REPRODUCES
    assert (v.cells, v.excluded, v.lifetimes) == (9, 0, 45)
    assert v.measured.startswith("A = 14.")


def test_a_slope_whose_ci_excludes_the_papers_does_not_reproduce():
    table = ann_table("ann-oja-ff", 3.0, np.random.default_rng(1))
    (v,) = [v for v in verdicts.judge_ann_slopes(table, cells_of(table))
            if v.agent == "ann-oja-ff"]  # fmt: skip
    assert v.verdict == verdicts.FAILS
    assert "excludes the paper's A = 1.44" in v.reason


def test_an_ann_that_never_collapses_does_not_reproduce_claim_1():
    table = ann_table("ann-oja-rnn", 1.0, np.random.default_rng(2), censor=True)
    (v,) = [v for v in verdicts.judge_ann_slopes(table, cells_of(table))
            if v.agent == "ann-oja-rnn"]  # fmt: skip
    assert v.verdict == verdicts.FAILS and "does not collapse" in v.reason


def test_one_trained_agent_with_one_lifetime_per_horizon_leaves_a_without_a_ci():
    table = make_table(row("ann-oja-ff", h, 0, 0, 2 * h, False) for h in HORIZONS)
    (v,) = [v for v in verdicts.judge_ann_slopes(table, cells_of(table))
            if v.agent == "ann-oja-ff"]  # fmt: skip
    assert v.verdict == "inconclusive (too few trained agents)"
    assert v.estimate == "A = 2.00 [nan, nan]"


def test_cells_that_did_not_reach_h_are_excluded_and_counted():
    table = ann_table("ann-abcd-rnn", 1.29, np.random.default_rng(3))
    unreached = tuple(("ann-abcd-rnn", h, r) for h in (800, 1600) for r in range(3))
    (v,) = [v for v in verdicts.judge_ann_slopes(table, cells_of(table, unreached))
            if v.agent == "ann-abcd-rnn"]  # fmt: skip
    assert v.verdict == verdicts.inconclusive(verdicts.UNDER_TRAINED)  # one horizon: no fit
    assert (v.cells, v.excluded, v.lifetimes) == (3, 6, 15)


def frozen_table(agent: str, lifespans: dict[int, list[int]], cap: int = 1_000_000,
                 runs: int = 3) -> pd.DataFrame:  # fmt: skip
    """Frozen-twin lifetimes: at each H, every trained agent (run) lives ``lifespans[H]``."""
    return make_table(
        row(agent, h, run, e, min(length, cap), length >= cap, cap)
        for h, lengths in lifespans.items() for run in range(runs)
        for e, length in enumerate(lengths)
    )  # fmt: skip


BALANCES = [1_000_000] * 5
FALLS = [900, 1000, 1100, 1200, 1300]


@pytest.mark.parametrize(("frozen", "said"), [
    ({h: BALANCES for h in HORIZONS}, "100% of 45 lifetimes at its cap 1,000,000, balances "
     "(median >= 1,000,000) at H = 400, 800, 1600"),
    ({400: FALLS, 800: BALANCES, 1600: BALANCES}, "balances (median >= 1,000,000) at "
     "H = 800, 1600"),
    ({h: FALLS for h in HORIZONS}, "frozen twin: median lifespan 1,100, 0% of 45 lifetimes "
     "at its cap 1,000,000, balances (median >= 1,000,000) at H = none"),
])  # fmt: skip
def test_claim_1_reports_the_frozen_twin_but_does_not_judge_by_it(frozen, said):
    table = ann_table("ann-abcd-ff", 14.78, np.random.default_rng(0))
    (plain,) = [v for v in verdicts.judge_ann_slopes(table, cells_of(table))
                if v.agent == "ann-abcd-ff"]  # fmt: skip
    (v,) = [v for v in verdicts.judge_ann_slopes(table, cells_of(table),
                                                 frozen_table("ann-abcd-ff", frozen))
            if v.agent == "ann-abcd-ff"]  # fmt: skip
    assert said in v.measured
    assert "no frozen-twin control" in plain.measured
    assert (v.verdict, v.reason, v.estimate) == (plain.verdict, plain.reason, plain.estimate)


def snn_table(agent: str, failures: int = 0, cap: int = 10_000_000) -> pd.DataFrame:
    rows = [row(agent, h, run, e, cap, True, cap) for h in HORIZONS for run in range(3)
            for e in range(5)]  # fmt: skip
    for i in range(failures):
        rows[i] = row(agent, rows[i]["horizon"], rows[i]["run"], rows[i]["episode"], 5000, False)
    return make_table(rows)


def judge_snn(table: pd.DataFrame, agent: str, cells: pd.DataFrame | None = None,
              frozen: pd.DataFrame | None = None):  # fmt: skip
    cells = cells_of(table) if cells is None else cells
    found = verdicts.judge_snn_indefinite(table, cells, frozen)
    return next(v for v in found if v.agent == agent)


def failing_snn(agent: str) -> pd.DataFrame:
    """An SNN whose every lifetime at every H fails, after five horizons."""
    return make_table(row(agent, h, run, e, 5 * h, False) for h in HORIZONS for run in range(3)
                      for e in range(5))  # fmt: skip


def test_an_snn_censored_at_ten_million_everywhere_reproduces():
    v = judge_snn(snn_table("snn-stdp-ff"), "snn-stdp-ff")
    assert v.verdict == verdicts.REPRODUCES
    assert "45 of 45 lifetimes" in v.measured


def test_one_failed_lifetime_with_a_balancing_frozen_twin_does_not_reproduce_claim_2():
    frozen = frozen_table("snn-oja-rnn", {h: BALANCES for h in HORIZONS})
    v = judge_snn(snn_table("snn-oja-rnn", failures=1), "snn-oja-rnn", frozen=frozen)
    assert v.verdict == verdicts.FAILS
    assert v.reason.startswith("1 lifetime(s) failed, at H = 400; the frozen twin balances at "
                               "H = 400")  # fmt: skip
    assert "plasticity is what fails" in v.reason


def test_a_plastic_snn_that_fails_while_its_frozen_twin_falls_too_is_the_controllers():
    frozen = frozen_table("snn-stdp-ff", {h: FALLS for h in HORIZONS})
    v = judge_snn(failing_snn("snn-stdp-ff"), "snn-stdp-ff", frozen=frozen)
    assert v.verdict == "inconclusive (controller)"
    assert "the controller fails, not its plasticity" in v.reason
    assert "H = 400: 1,100; H = 800: 1,100; H = 1600: 1,100" in v.measured


def test_a_frozen_twin_that_lives_to_a_cap_below_the_gate_is_not_known_to_balance():
    """The Quickstart caps the twins at 10⁵: a twin censored there neither balances (the
    gate is 10⁶) nor falls; one that falls below that cap is still the controller's."""
    lives = [100_000] * 5
    frozen = frozen_table("snn-stdp-ff", {h: lives for h in HORIZONS}, cap=100_000)
    v = judge_snn(failing_snn("snn-stdp-ff"), "snn-stdp-ff", frozen=frozen)
    assert v.verdict == "inconclusive (frozen cap below 10⁶)"
    assert "the frozen twin lived to its cap 100,000 at H = 400, 800, 1600" in v.reason
    frozen = frozen_table("snn-stdp-ff", {h: FALLS for h in HORIZONS}, cap=100_000)
    v = judge_snn(failing_snn("snn-stdp-ff"), "snn-stdp-ff", frozen=frozen)
    assert v.verdict == "inconclusive (controller)"


def test_a_failing_snn_without_a_frozen_twin_is_inconclusive_for_want_of_the_control():
    v = judge_snn(snn_table("snn-oja-rnn", failures=1), "snn-oja-rnn")
    assert v.verdict == "inconclusive (no frozen-twin control)"
    assert "1 lifetime(s) failed, at H = 400; no frozen twin was evaluated," in v.reason


def test_a_frozen_twin_missing_at_a_failing_horizon_is_no_control_there():
    frozen = frozen_table("snn-oja-ff", {800: FALLS, 1600: FALLS})
    v = judge_snn(failing_snn("snn-oja-ff"), "snn-oja-ff", frozen=frozen)
    assert v.verdict == verdicts.inconclusive(verdicts.NO_CONTROL)
    assert "no frozen twin was evaluated at H = 400" in v.reason


def test_a_frozen_twin_balancing_only_where_the_plastic_one_did_not_fail_refutes_nothing():
    rows = [row("snn-oja-ff", h, run, e, 10_000_000, True) for h in (800, 1600)
            for run in range(3) for e in range(5)]  # fmt: skip
    rows += [row("snn-oja-ff", 400, run, e, 2000, False) for run in range(3) for e in range(5)]
    frozen = frozen_table("snn-oja-ff", {400: FALLS, 800: BALANCES, 1600: BALANCES})
    v = judge_snn(make_table(rows), "snn-oja-ff", frozen=frozen)
    assert v.verdict == verdicts.inconclusive(verdicts.CONTROLLER)


def test_the_frozen_gate_is_the_median_over_trained_agents_not_over_pooled_lifetimes():
    # run 0 balances in 5 of 5 lifetimes, runs 1 and 2 in 2 of 5: pooled, 9 of 15 lifetimes
    # reach 10⁶ (pooled median 10⁶); per trained agent the medians are 10⁶, 1,200, 1,200.
    balanced = [1_000_000] * 5
    partly = [1_000_000, 1_000_000, 1200, 1200, 1200]
    frozen = make_table(
        row("snn-stdp-rnn", h, run, e, length, length >= 1_000_000, 1_000_000)
        for h in HORIZONS for run, lengths in enumerate((balanced, partly, partly))
        for e, length in enumerate(lengths)
    )  # fmt: skip
    assert frozen[frozen["horizon"] == 400]["lifespan"].median() == 1_000_000
    v = judge_snn(failing_snn("snn-stdp-rnn"), "snn-stdp-rnn", frozen=frozen)
    assert v.verdict == verdicts.inconclusive(verdicts.CONTROLLER)
    assert "H = 400: 1,200" in v.measured


def test_a_censored_snn_reproduces_whatever_its_frozen_twin_does():
    frozen = frozen_table("snn-stdp-ff", {h: FALLS for h in HORIZONS})
    v = judge_snn(snn_table("snn-stdp-ff"), "snn-stdp-ff", frozen=frozen)
    assert v.verdict == verdicts.REPRODUCES


def test_the_indefinite_fraction_has_the_trained_agent_ci():
    # runs 0 and 1 are censored in every lifetime, run 2 in none: resampling the 3 trained
    # agents spreads the fraction over [0, 1]; resampling 15 lifetimes alone would not.
    rows = [row("snn-oja-ff", h, run, e, 10_000_000 if run < 2 else 4000, run < 2)
            for h in HORIZONS for run in range(3) for e in range(5)]  # fmt: skip
    table = make_table(rows)
    v = judge_snn(table, "snn-oja-ff")
    units = metrics.trained_agents(table)
    expected = metrics.two_stage_interval(
        metrics.indefinite_fraction, table["censored"].to_numpy(bool), units=units
    )
    assert v.estimate == (f"indefinite fraction {expected.value:.2f} [{expected.low:.2f}, "
                          f"{expected.high:.2f}]")  # fmt: skip
    assert expected.value == pytest.approx(2 / 3) and expected.low < 0.5 < expected.high


def test_a_cap_below_ten_million_is_inconclusive():
    v = judge_snn(snn_table("snn-oja-ff", cap=1_000_000), "snn-oja-ff")
    assert v.verdict == "inconclusive (cap below 10⁷)" and "below 10⁷" in v.reason


def test_a_horizon_without_a_reached_cell_is_inconclusive():
    table = snn_table("snn-stdp-rnn")
    cells = cells_of(table, tuple(("snn-stdp-rnn", 1600, r) for r in range(3)))
    v = judge_snn(table, "snn-stdp-rnn", cells)
    assert v.verdict == "inconclusive (under-trained)" and "H = 1600" in v.reason


ANT_HORIZONS = (250, 500)


def ant_rows(agent: str, keeps: bool, rate: float = 1.0, lives: float = 10.0,
             runs: int = 3) -> list[dict]:  # fmt: skip
    """Forward reward ``rate`` per step within H, then kept or stopped, for ``lives``·H
    steps (censored at 10·H when it lives that long)."""
    rows = []
    for h in ANT_HORIZONS:
        end = int(lives * h)
        steps = [t for t in (h // 2, h, 2 * h, 5 * h, 10 * h) if t < end] + [end]
        returns = [rate * t if (keeps or t <= h) else rate * h for t in steps]
        rows += [row(agent, h, run, 0, end, end >= 10 * h, 10 * h, (steps, returns))
                 for run in range(runs)]  # fmt: skip
    return rows


def yardstick_rows(name: str, rate: float, lifetimes: int = 4) -> list[dict]:
    """A yardstick's independent lifetimes at each horizon, rate ``rate``·(1 ± 10 %)."""
    rows = []
    for h in ANT_HORIZONS:
        for e in range(lifetimes):
            r = rate * (0.9 + 0.2 * e / (lifetimes - 1))
            steps = [h, 10 * h]
            rows.append(row(name, h, 0, e, 10 * h, True, 10 * h, (steps, [r * t for t in steps])))
    return rows


YARDSTICKS = yardstick_rows("random", 0.1) + yardstick_rows("static", -0.01)


def judge_claim_3(*rows: list[dict], cells: pd.DataFrame | None = None,
                  frozen: pd.DataFrame | None = None) -> verdicts.Verdict:  # fmt: skip
    (v,) = verdicts.judge_ant(make_table(r for part in rows for r in part), cells, frozen)
    return v


@pytest.mark.parametrize(
    ("ann_keeps", "snn_keeps", "expected"),
    [(False, True, verdicts.REPRODUCES), (True, True, verdicts.FAILS),
     (False, False, verdicts.FAILS)],
)  # fmt: skip
def test_claim_3_compares_the_reward_kept_after_h(ann_keeps, snn_keeps, expected):
    v = judge_claim_3(ant_rows("ann-abcd-ff", ann_keeps), ant_rows("snn-abcd-ff", snn_keeps),
                      YARDSTICKS)  # fmt: skip
    assert v.verdict == expected
    assert (v.cells, v.lifetimes) == (12, 12)
    assert "yardsticks' forward reward per step within H: random 0.100 [" in v.measured


def test_an_ann_that_falls_before_h_leaves_claim_3_untested():
    # it stops earning at H/2, as a collapse would, but by falling: it never reached H
    v = judge_claim_3(ant_rows("ann-abcd-ff", False, lives=0.5), ant_rows("snn-abcd-ff", True),
                      YARDSTICKS)  # fmt: skip
    assert v.verdict == "inconclusive (under-trained)"
    assert v.reason == "ann-abcd-ff fell before H in 6 of 6 lifetimes (125–250 steps)"
    assert "lives to H in 0 of 6 lifetimes" in v.measured


def test_an_snn_that_falls_before_h_leaves_claim_3_untested_too():
    v = judge_claim_3(ant_rows("ann-abcd-ff", False), ant_rows("snn-abcd-ff", True, lives=0.5),
                      YARDSTICKS)  # fmt: skip
    assert v.verdict == verdicts.inconclusive(verdicts.UNDER_TRAINED)
    assert v.reason.startswith("snn-abcd-ff fell before H")


@pytest.mark.parametrize(("random", "static", "beaten"), [(2.0, -0.01, "random"),
                                                          (0.1, 1.5, "static")])  # fmt: skip
def test_agents_that_do_not_beat_a_yardstick_leave_claim_3_untested(random, static, beaten):
    yardsticks = yardstick_rows("random", random) + yardstick_rows("static", static)
    v = judge_claim_3(ant_rows("ann-abcd-ff", False), ant_rows("snn-abcd-ff", True), yardsticks)
    assert v.verdict == "inconclusive (under-trained)"
    for agent in ("ann-abcd-ff", "snn-abcd-ff"):
        said = f"{agent}'s in-horizon rate (1.000 at its CI's low end) does not clear {beaten}'s"
        assert said in v.reason
    assert ({"random", "static"} - {beaten}).pop() + "'s" not in v.reason


@pytest.mark.parametrize(("random", "expected"), [(0.97, UNDER_TRAINED),
                                                   (0.95, verdicts.REPRODUCES)])  # fmt: skip
def test_an_agent_beats_a_yardstick_only_above_the_high_end_of_its_ci(random, expected):
    # the agents' CI is [1, 1]; random's mean is below 1 either way, its CI's high end is
    # 1.02 at 0.97 (not cleared) and 0.997 at 0.95 (cleared)
    yardsticks = yardstick_rows("random", random) + yardstick_rows("static", -0.01)
    v = judge_claim_3(ant_rows("ann-abcd-ff", False), ant_rows("snn-abcd-ff", True), yardsticks)
    assert v.verdict == expected
    assert ("does not clear random's (1.01" in v.reason) == (random == 0.97)


def test_one_trained_agent_per_agent_has_no_ci_and_clears_no_yardstick():
    one = [r for r in ant_rows("ann-abcd-ff", False, runs=1) if r["horizon"] == 250]
    v = judge_claim_3(one, [r for r in ant_rows("snn-abcd-ff", True) if r["horizon"] == 250],
                      YARDSTICKS)  # fmt: skip
    assert v.verdict == "inconclusive (too few trained agents)"
    assert v.reason.startswith("ann-abcd-ff has one trained agent")


def test_a_missing_yardstick_leaves_claim_3_untested():
    v = judge_claim_3(ant_rows("ann-abcd-ff", False), ant_rows("snn-abcd-ff", True),
                      yardstick_rows("random", 0.1))  # fmt: skip
    assert v.verdict == "inconclusive (no yardstick)"
    assert v.reason == "static has fewer than two lifetimes at the agents' horizons"


def test_claim_3_reports_the_frozen_twins_without_judging_by_them():
    rows = ant_rows("ann-abcd-ff", False), ant_rows("snn-abcd-ff", True), YARDSTICKS
    frozen = make_table(ant_rows("ann-abcd-ff", True, 0.5) + ant_rows("snn-abcd-ff", True, 0.5))
    plain, controlled = judge_claim_3(*rows), judge_claim_3(*rows, frozen=frozen)
    assert plain.verdict == controlled.verdict == verdicts.REPRODUCES
    assert plain.measured.endswith("; no frozen-twin control")
    assert (
        "ann-abcd-ff frozen twin: retention_10 1.00 [1.00, 1.00], forward reward per step "
        "within H 0.500 [0.500, 0.500], lives to H in 6 of 6 lifetimes"
    ) in controlled.measured


def test_claim_3_leaves_out_cells_marked_as_not_reached_and_counts_them():
    table = make_table(ant_rows("ann-abcd-ff", False) + ant_rows("snn-abcd-ff", True) + YARDSTICKS)
    cells = cells_of(table[table["agent"].str.contains("abcd")], (("snn-abcd-ff", 500, 2),))
    cells["reached_h"] = cells["reached_h"].where(~cells["reached_h"], None)  # unjudged
    (v,) = verdicts.judge_ant(table, cells)
    assert (v.cells, v.excluded, v.lifetimes) == (11, 1, 11)
    assert v.verdict == verdicts.REPRODUCES


def test_the_markdown_table_has_one_row_per_verdict():
    table = snn_table("snn-stdp-ff")
    found = verdicts.judge_snn_indefinite(table, cells_of(table))
    lines = verdicts.markdown_table(found).splitlines()
    assert len(lines) == 2 + len(found) and len(found) == 1


def test_a_configuration_the_grid_did_not_train_gets_no_verdict():
    """A grid of ``snn-stdp-ff`` alone (a CartPole setup's grid is ff only) is judged on it
    alone: no *inconclusive (under-trained)* row for the configurations it lacks, and the
    claim's count is of the one it has."""
    table = snn_table("snn-stdp-ff")
    found = verdicts.judge_snn_indefinite(table, cells_of(table))
    assert [v.agent for v in found] == ["snn-stdp-ff"]
    (claim,) = verdicts.by_claim(found)
    assert claim.reason.startswith("of 1 configuration(s)")
    assert verdicts.judge_ann_slopes(table, cells_of(table)) == []


def test_an_snn_living_five_horizons_reports_its_median_lifespan_as_a_multiple_of_h():
    v = judge_snn(failing_snn("snn-oja-ff"), "snn-oja-ff")
    assert "median lifespan 5.0 [5.0, 5.0] × H" in v.measured


def verdict(number: int, outcome: str, agent: str = "a") -> verdicts.Verdict:
    return verdicts.Verdict(number, "claim", agent, "m", f"{agent} estimate", outcome, "r", 3, 1,
                            15)  # fmt: skip


@pytest.mark.parametrize(
    ("outcomes", "expected"),
    [((verdicts.REPRODUCES, verdicts.REPRODUCES), verdicts.REPRODUCES),
     ((verdicts.REPRODUCES, verdicts.FAILS), verdicts.FAILS),
     ((verdicts.REPRODUCES, CONTROLLER), CONTROLLER),
     ((CONTROLLER, verdicts.FAILS), verdicts.FAILS),
     ((UNDER_TRAINED, CONTROLLER), "inconclusive (under-trained; controller)")],
)  # fmt: skip
def test_a_claim_about_every_configuration_holds_only_when_each_does(outcomes, expected):
    rows = [verdict(1, o, f"agent{i}") for i, o in enumerate(outcomes)]
    (summary,) = verdicts.by_claim(rows)
    assert summary.verdict == expected
    assert (summary.cells, summary.excluded, summary.lifetimes) == (6, 2, 30)
    assert summary.claim == verdicts.CLAIMS[1]
    assert summary.estimate == "`agent0` agent0 estimate; `agent1` agent1 estimate"


def test_a_claims_reason_counts_each_inconclusive_reason_apart():
    outcomes = (CONTROLLER, verdicts.FAILS, CONTROLLER, UNDER_TRAINED)
    (summary,) = verdicts.by_claim([verdict(2, o, f"a{i}") for i, o in enumerate(outcomes)])
    assert summary.verdict == verdicts.FAILS  # one refutation, the others untested
    assert summary.reason == ("of 4 configuration(s): does not reproduce: 1, inconclusive "
                              "(controller): 2, inconclusive (under-trained): 1")  # fmt: skip


@pytest.mark.parametrize(("verdict_", "why"), [
    ("inconclusive (no frozen-twin control)", "no frozen-twin control"),
    ("inconclusive", ""), (verdicts.FAILS, ""), (verdicts.REPRODUCES, ""),
])  # fmt: skip
def test_the_reason_of_an_inconclusive_verdict_is_read_back(verdict_, why):
    assert verdicts.why_inconclusive(verdict_) == why
    assert verdicts.is_inconclusive(verdict_) == verdict_.startswith("inconclusive")


def test_the_claims_table_has_one_row_per_claim_in_order():
    rows = [verdict(2, verdicts.FAILS), verdict(1, verdicts.REPRODUCES), verdict(2, verdicts.FAILS)]
    lines = verdicts.markdown_claims(rows).splitlines()
    assert len(lines) == 4
    assert lines[2].startswith("| 1. plastic ANNs") and "**reproduces**" in lines[2]
    assert lines[3].startswith("| 2. plastic SNNs") and "does not reproduce: 2" in lines[3]


def test_an_under_trained_claim_3_says_the_budget_it_needs():
    table = make_table(ant_rows("ann-abcd-ff", False, lives=0.5) + ant_rows("snn-abcd-ff", True)
                       + YARDSTICKS)  # fmt: skip
    (plain,) = verdicts.judge_ant(table)
    (v,) = verdicts.judge_ant(table, budget="needs ~1,000 core-hours")
    assert v.verdict == plain.verdict == "inconclusive (under-trained)"
    assert v.reason == f"{plain.reason}; needs ~1,000 core-hours"
    trained = make_table(ant_rows("ann-abcd-ff", False) + ant_rows("snn-abcd-ff", True)
                         + YARDSTICKS)  # fmt: skip
    (walked,) = verdicts.judge_ant(trained, budget="needs ~1,000 core-hours")
    assert "core-hours" not in walked.reason  # said only where the ANN is under-trained
