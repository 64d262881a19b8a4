"""The verdict rules on lifetimes whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from tests.tables import lifetime_row
from timegen.baselines import verdicts
from timegen.lifetimes import make_table

HORIZONS = (400, 800, 1600)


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


def test_cells_that_did_not_reach_h_are_excluded_and_counted():
    table = ann_table("ann-abcd-rnn", 1.29, np.random.default_rng(3))
    unreached = tuple(("ann-abcd-rnn", h, r) for h in (800, 1600) for r in range(3))
    (v,) = [v for v in verdicts.judge_ann_slopes(table, cells_of(table, unreached))
            if v.agent == "ann-abcd-rnn"]  # fmt: skip
    assert v.verdict == verdicts.INCONCLUSIVE  # one horizon left: no regression
    assert (v.cells, v.excluded, v.lifetimes) == (3, 6, 15)


def snn_table(agent: str, failures: int = 0, cap: int = 10_000_000) -> pd.DataFrame:
    rows = [row(agent, h, run, e, cap, True, cap) for h in HORIZONS for run in range(3)
            for e in range(5)]  # fmt: skip
    for i in range(failures):
        rows[i] = row(agent, rows[i]["horizon"], rows[i]["run"], rows[i]["episode"], 5000, False)
    return make_table(rows)


def judge_snn(table: pd.DataFrame, agent: str, cells: pd.DataFrame | None = None):
    found = verdicts.judge_snn_indefinite(table, cells_of(table) if cells is None else cells)
    return next(v for v in found if v.agent == agent)


def test_an_snn_censored_at_ten_million_everywhere_reproduces():
    v = judge_snn(snn_table("snn-stdp-ff"), "snn-stdp-ff")
    assert v.verdict == verdicts.REPRODUCES
    assert "45 of 45 lifetimes" in v.measured


def test_one_failed_lifetime_does_not_reproduce_claim_2():
    v = judge_snn(snn_table("snn-oja-rnn", failures=1), "snn-oja-rnn")
    assert v.verdict == verdicts.FAILS and "1 lifetime(s) failed, at H = 400" in v.reason


def test_a_cap_below_ten_million_is_inconclusive():
    v = judge_snn(snn_table("snn-oja-ff", cap=1_000_000), "snn-oja-ff")
    assert v.verdict == verdicts.INCONCLUSIVE and "below 10⁷" in v.reason


def test_a_horizon_without_a_reached_cell_is_inconclusive():
    table = snn_table("snn-stdp-rnn")
    cells = cells_of(table, tuple(("snn-stdp-rnn", 1600, r) for r in range(3)))
    v = judge_snn(table, "snn-stdp-rnn", cells)
    assert v.verdict == verdicts.INCONCLUSIVE and "H = 1600" in v.reason


def ant_rows(agent: str, keeps: bool, rate: float = 1.0) -> list[dict]:
    rows = []
    for h in (250, 500):
        steps = [h // 2, h, 2 * h, 5 * h, 10 * h]
        returns = [rate * t if (keeps or t <= h) else rate * h for t in steps]
        rows += [row(agent, h, run, 0, 10 * h, True, 10 * h, (steps, returns))
                 for run in range(3)]  # fmt: skip
    return rows


RANDOM_AT_0_1 = ant_rows("random", False, 0.1)
"""The random yardstick's rows: 0.1 reward per step within H in every lifetime, so the
upper end of its CI, the bar to walk, is 0.1."""


@pytest.mark.parametrize(
    ("ann_keeps", "snn_keeps", "expected"),
    [(False, True, verdicts.REPRODUCES), (True, True, verdicts.FAILS),
     (False, False, verdicts.FAILS)],
)  # fmt: skip
def test_claim_3_compares_the_reward_kept_after_h(ann_keeps, snn_keeps, expected):
    agents = ant_rows("ann-abcd-ff", ann_keeps) + ant_rows("snn-abcd-ff", snn_keeps)
    table = make_table(agents + RANDOM_AT_0_1)
    (v,) = verdicts.judge_ant(table, cells_of(make_table(agents)))
    assert v.verdict == expected
    assert v.cells == 12
    assert "random baseline <= 0.100 per step" in v.measured


def test_agents_that_do_not_walk_make_claim_3_inconclusive():
    agents = ant_rows("ann-abcd-ff", False, 0.05) + ant_rows("snn-abcd-ff", True, 0.05)
    table = make_table(agents + RANDOM_AT_0_1)
    (v,) = verdicts.judge_ant(table, cells_of(make_table(agents)))
    assert v.verdict == verdicts.INCONCLUSIVE and "not above random" in v.reason


def test_the_markdown_table_has_one_row_per_verdict():
    table = snn_table("snn-stdp-ff")
    found = verdicts.judge_snn_indefinite(table, cells_of(table))
    lines = verdicts.markdown_table(found).splitlines()
    assert len(lines) == 2 + len(verdicts.SNN_AGENTS)


def test_an_snn_living_five_horizons_reports_its_median_lifespan_as_a_multiple_of_h():
    rows = [row("snn-oja-ff", h, run, e, 5 * h, False) for h in HORIZONS for run in range(3)
            for e in range(5)]  # fmt: skip
    table = make_table(rows)
    v = judge_snn(table, "snn-oja-ff")
    assert v.verdict == verdicts.FAILS
    assert "median lifespan 5.0 [5.0, 5.0] × H" in v.measured


def verdict(number: int, outcome: str, agent: str = "a") -> verdicts.Verdict:
    return verdicts.Verdict(number, "claim", agent, "m", f"{agent} estimate", outcome, "r", 3, 1,
                            15)  # fmt: skip


@pytest.mark.parametrize(
    ("outcomes", "expected"),
    [((verdicts.REPRODUCES, verdicts.REPRODUCES), verdicts.REPRODUCES),
     ((verdicts.REPRODUCES, verdicts.FAILS), verdicts.FAILS),
     ((verdicts.REPRODUCES, verdicts.INCONCLUSIVE), verdicts.INCONCLUSIVE),
     ((verdicts.INCONCLUSIVE, verdicts.FAILS), verdicts.FAILS)],
)  # fmt: skip
def test_a_claim_about_every_configuration_holds_only_when_each_does(outcomes, expected):
    rows = [verdict(1, o, f"agent{i}") for i, o in enumerate(outcomes)]
    (summary,) = verdicts.by_claim(rows)
    assert summary.verdict == expected
    assert (summary.cells, summary.excluded, summary.lifetimes) == (6, 2, 30)
    assert summary.claim == verdicts.CLAIMS[1]
    assert summary.estimate == "`agent0` agent0 estimate; `agent1` agent1 estimate"


def test_the_claims_table_has_one_row_per_claim_in_order():
    rows = [verdict(2, verdicts.FAILS), verdict(1, verdicts.REPRODUCES), verdict(2, verdicts.FAILS)]
    lines = verdicts.markdown_claims(rows).splitlines()
    assert len(lines) == 4
    assert lines[2].startswith("| 1. plastic ANNs") and "**reproduces**" in lines[2]
    assert lines[3].startswith("| 2. plastic SNNs") and "does not reproduce: 2" in lines[3]
