"""The sensitivity table on constructed run folders whose headlines are known by rule."""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path

import pandas as pd
import pytest

from timegen.baselines import sensitivity, sensitivity_report, verdicts
from timegen.baselines.reproduce import CARTPOLE
from timegen.baselines.sensitivity import headline
from timegen.baselines.setups import with_rule_form
from timegen.cli import main

R, F = verdicts.REPRODUCES, verdicts.FAILS
CONTROLLER = verdicts.inconclusive(verdicts.CONTROLLER)
UNDER_TRAINED = verdicts.inconclusive(verdicts.UNDER_TRAINED)

GRID = replace(CARTPOLE, kinds=("ann-abcd", "snn-stdp"), extensions=(), topologies=("ff",),
               horizons=(400, 800), seeds=(0, 1))  # fmt: skip
"""A reduced grid: 2 kinds × ff × 2 horizons × 2 seeds = 8 cells."""

A_CI = "A = 14.10 [9.00, 20.00]"
FRACTION_CI = "indefinite fraction 1.00 [1.00, 1.00]"


def slope(outcome: str, estimate: str = A_CI) -> verdicts.Verdict:
    measured = f"{estimate} (trained-agent CI), R² = 0.90"
    return verdicts.Verdict(1, verdicts.CLAIMS[1], "ann-abcd-ff", measured, estimate, outcome,
                            "slope reason", 4, 0, 20)  # fmt: skip


def absent(number: int, agent: str) -> verdicts.Verdict:
    """The row a judge writes for a configuration the grid did not train."""
    return verdicts.Verdict(number, "c", agent, "-", "-", UNDER_TRAINED,
                            "cells reached H at 0 horizon(s); the regression needs two", 0, 0,
                            0)  # fmt: skip


def indefinite(outcome: str, estimate: str = FRACTION_CI) -> verdicts.Verdict:
    return verdicts.Verdict(2, "c", "snn-stdp-ff", estimate, estimate, outcome, "snn reason", 4,
                            0, 20)  # fmt: skip


def cells_table(experiment, generations: int = 40) -> pd.DataFrame:
    return pd.DataFrame([{"cell": c.name, "agent": c.agent, "horizon": c.horizon, "run": c.seed,
                          "generations": generations + c.seed * 10, "reached_at": generations,
                          "reached_h": True} for c in experiment.cells()])  # fmt: skip


def write_run(folder: Path, rows: list[verdicts.Verdict], experiment=GRID,
              generations: int = 40) -> Path:  # fmt: skip
    """A finished run folder, written as :func:`reproduce.write_outputs` writes its files."""
    folder.mkdir(parents=True)
    (folder / "experiment.json").write_text(json.dumps(asdict(experiment), indent=2) + "\n")
    cells_table(experiment, generations).to_csv(folder / "cells.csv", index=False)
    verdicts.verdict_table(rows).to_csv(folder / "verdicts.csv", index=False)
    (folder / "report.json").write_text(json.dumps({"verdicts": [v.to_dict() for v in rows]}))
    return folder


def write_grid(root: Path, claim1: dict[str, str], claim2: dict[str, str] | None = None) -> Path:
    """One run folder per setup of ``claim1`` (setup -> claim 1's verdict) under ``root``."""
    for setup, outcome in claim1.items():
        outcome2 = (claim2 or {}).get(setup, R)
        write_run(sensitivity.setup_folder(root, setup),
                  [slope(outcome), absent(1, "ann-oja-rnn"), indefinite(outcome2)])  # fmt: skip
    return root


ALL_REPRODUCE = dict.fromkeys(sensitivity.SETUPS, R)


# -- the rule, on verdicts alone ------------------------------------------------------------


@pytest.mark.parametrize(("outcomes", "expected"), [
    (dict.fromkeys(sensitivity.SETUPS, R), "robust (reproduces)"),
    (dict.fromkeys(sensitivity.SETUPS, F), "robust (does not reproduce)"),
    ({"until-h": R, "fixed-after-h": F, "scale-1e-1": R},
     "depends on budget: reproduces in until-h, scale-1e-1; does not reproduce in fixed-after-h"),
    ({"until-h": R, "scale-1e-2": CONTROLLER, "stdp-soft-bound": R},
     "depends on plasticity scale: reproduces in until-h, stdp-soft-bound; inconclusive in "
     "scale-1e-2 (controller)"),
    ({"until-h": R, "five-lifetimes": None, "scale-1e-2": R},
     "agrees (reproduces) in 2 of 3 setups; not run: five-lifetimes"),
    ({"until-h": UNDER_TRAINED, "scale-1e-2": R, "stdp-soft-bound": F},
     "depends on budget, plasticity scale, rule form: reproduces in scale-1e-2; does not "
     "reproduce in stdp-soft-bound; inconclusive in until-h (under-trained)"),
    ({"until-h": None, "fixed-after-h": R, "scale-1e-1": F},
     "depends on budget, plasticity scale: reproduces in fixed-after-h; does not reproduce in "
     "scale-1e-1; not run: until-h (rests on 2 of 3 setups)"),
    ({"until-h": F, "fixed-after-h": F, "stdp-soft-bound": R, "snn-oja-as-printed": None},
     "depends on rule form: reproduces in stdp-soft-bound; does not reproduce in until-h, "
     "fixed-after-h; not run: snn-oja-as-printed (rests on 3 of 4 setups)"),
    ({"until-h": CONTROLLER, "fixed-after-h": UNDER_TRAINED},
     "inconclusive in every setup run: until-h (controller), fixed-after-h (under-trained)"),
    ({"until-h": None, "fixed-after-h": None}, "not run in any setup (until-h, fixed-after-h)"),
    ({"scale-1e-2": R}, "reproduces in scale-1e-2 only: no other setup judges it"),
    ({"scale-1e-2": None}, "not run in scale-1e-2 only: no other setup judges it"),
])  # fmt: skip
def test_the_headline_follows_the_rule_written_before_the_results(outcomes, expected):
    assert headline(outcomes) == expected


def test_a_setup_outside_the_grid_is_its_own_group():
    outcomes = {"until-h": R, "my-setup": F}
    assert (
        headline(outcomes)
        == "depends on other: reproduces in until-h; does not reproduce in my-setup"
    )


# -- run folders ----------------------------------------------------------------------------


def test_a_run_folder_reads_back_the_verdicts_its_run_wrote(tmp_path):
    rows = [slope(R), absent(1, "ann-oja-rnn"), indefinite(CONTROLLER, "-")]
    write_run(tmp_path / "run", rows)
    assert sensitivity.read_verdicts(tmp_path / "run" / "verdicts.csv") == rows
    run = sensitivity.load_run("until-h", tmp_path / "run")
    assert run.ran and run.found == (rows[0], rows[2])  # the untrained configuration left out


def test_an_absent_or_unfinished_folder_is_not_run_and_says_why(tmp_path):
    assert (
        sensitivity.load_run("x", tmp_path / "nope").problem == f"folder {tmp_path / 'nope'} absent"
    )
    folder = write_run(tmp_path / "going", [slope(R)])
    (folder / "report.json").unlink()
    assert sensitivity.load_run("x", folder).problem == f"{folder} lacks report.json"
    (folder / "report.json").write_text("{}")
    cells_table(GRID).head(5).to_csv(folder / "cells.csv", index=False)
    assert sensitivity.load_run("x", folder).problem == (
        f"{folder}/cells.csv has 5 of the grid's 8 cells (a run still going?)"
    )


def test_a_table_that_is_not_a_verdict_table_is_refused_by_name(tmp_path):
    path = tmp_path / "verdicts.csv"
    pd.DataFrame({"number": [1], "verdict": [R]}).to_csv(path, index=False)
    with pytest.raises(ValueError, match=r"verdicts.csv is not a verdict table: it lacks "
                       r"column\(s\) claim, agent, measured"):  # fmt: skip
        sensitivity.read_verdicts(path)


def claim_headlines(root: Path) -> dict[int, str]:
    table = sensitivity.sensitivity_table(sensitivity.find_runs(root))
    claims = table[table["level"] == "claim"].drop_duplicates("number")
    return dict(zip(claims["number"], claims["headline"], strict=True))


def test_every_setup_agreeing_is_robust(tmp_path):
    assert claim_headlines(write_grid(tmp_path, ALL_REPRODUCE)) == {
        1: "robust (reproduces)", 2: "robust (reproduces)"}  # fmt: skip


def test_one_setup_disagreeing_makes_the_claim_depend_on_its_choice(tmp_path):
    root = write_grid(tmp_path, ALL_REPRODUCE | {"scale-1e-1": F})
    assert claim_headlines(root)[1] == (
        "depends on plasticity scale: reproduces in until-h, fixed-after-h, five-lifetimes, "
        "scale-1e-2, snn-oja-as-printed, stdp-soft-bound; does not reproduce in scale-1e-1"
    )


def test_one_inconclusive_setup_counts_as_not_agreeing(tmp_path):
    root = write_grid(tmp_path, ALL_REPRODUCE, {"five-lifetimes": CONTROLLER})
    assert claim_headlines(root) == {
        1: "robust (reproduces)",
        2: "depends on budget: reproduces in until-h, fixed-after-h, scale-1e-2, scale-1e-1, "
        "snn-oja-as-printed, stdp-soft-bound; inconclusive in five-lifetimes (controller)",
    }


def test_a_missing_setup_is_not_run_and_the_headline_rests_on_fewer(tmp_path):
    root = write_grid(tmp_path, {s: R for s in sensitivity.SETUPS if s != "stdp-soft-bound"})
    assert claim_headlines(root)[1] == (
        "agrees (reproduces) in 6 of 7 setups; not run: stdp-soft-bound"
    )
    table = sensitivity.sensitivity_table(sensitivity.find_runs(root))
    (row,) = table[(table["level"] == "claim") & (table["number"] == 1)
                   & (table["setup"] == "stdp-soft-bound")].to_dict("records")  # fmt: skip
    assert row["status"] == "not run" and row["verdict"] == ""
    assert row["reason"] == f"folder {root / 'cartpole-stdp-soft-bound'} absent"


def test_a_setup_whose_grid_lacks_a_claim_leaves_that_claims_headline(tmp_path):
    root = write_grid(tmp_path, {s: R for s in sensitivity.SETUPS if s != "until-h"})
    ann_only = replace(GRID, kinds=("ann-abcd",))
    write_run(sensitivity.setup_folder(root, "until-h"), [slope(R), absent(2, "snn-stdp-ff")],
              ann_only)  # fmt: skip
    assert claim_headlines(root) == {1: "robust (reproduces)", 2: "robust (reproduces)"}
    table = sensitivity.sensitivity_table(sensitivity.find_runs(root))
    row = table[(table["number"] == 2) & (table["setup"] == "until-h")].iloc[0]
    assert row["status"] == "not in its grid"


def test_each_verdict_is_printed_with_its_ci_and_budget_beside_it(tmp_path):
    root = write_grid(tmp_path, ALL_REPRODUCE | {"fixed-after-h": F})
    runs = sensitivity.find_runs(root)
    document = sensitivity_report.markdown_document(sensitivity.sensitivity_table(runs),
                                             sensitivity.setups_table(runs))  # fmt: skip
    lines = document.splitlines()
    assert ("| 1 | `ann-abcd-ff` | `fixed-after-h` (budget) | A = 14.10 [9.00, 20.00] | "
            "**does not reproduce** | of 1 configuration(s): does not reproduce: 1 | 64 "
            "candidates × 1 lifetime(s); ≤ 300 generations, until 0.95·H (3 in a row); ran "
            "40–50 (median 45) | 4 (0) | 20 |") in lines  # fmt: skip
    assert ("| 2 | `snn-stdp-ff` | `until-h` (budget) | indefinite fraction 1.00 [1.00, 1.00] "
            "| **reproduces** | snn reason | 64 candidates × 1 lifetime(s); ≤ 300 generations, "
            "until 0.95·H (3 in a row); ran 40–50 (median 45) | 4 (0) | 20 |") in lines  # fmt: skip
    assert ("| 1. " + verdicts.CLAIMS[1] + " | **depends on budget: reproduces in until-h, "
            "five-lifetimes, scale-1e-2, scale-1e-1, snn-oja-as-printed, stdp-soft-bound; does "
            "not reproduce in fixed-after-h** | 7 of 7 |") in lines  # fmt: skip


def test_the_setups_table_names_what_each_run_changed(tmp_path):
    five = replace(GRID, train_episodes=5, es=replace(GRID.es, population=32))
    write_run(sensitivity.setup_folder(tmp_path, "five-lifetimes"), [slope(R)], five)
    runs = sensitivity.find_runs(tmp_path)
    setups = sensitivity.setups_table(runs).set_index("setup")
    assert setups.loc["five-lifetimes", "settings"] == "es.population 32; train_episodes 5"
    assert setups.loc["five-lifetimes", "grid"] == (
        "ann-abcd, snn-stdp × ff × H = 400, 800 × seeds 0, 1"
    )
    assert setups.loc["five-lifetimes", "evaluation"] == (
        "5 lifetimes to 10,000,000 (frozen twins to 1,000,000)"
    )
    assert (
        setups.loc["until-h", "status"]
        == f"not run (folder {tmp_path / 'cartpole-until-h'} absent)"
    )
    (row,) = sensitivity.claim_rows(runs, 1)[2:3]
    assert (row["population"], row["lifetimes_per_candidate"]) == (32, 5)


@pytest.mark.parametrize(("text", "expected"), [
    ("until-h=/data/x", ("until-h", Path("/data/x"))),
    ("runs/cartpole-scale-1e-2", ("scale-1e-2", Path("runs/cartpole-scale-1e-2"))),
])  # fmt: skip
def test_a_run_is_named_explicitly_or_by_its_folder(text, expected):
    assert sensitivity.parse_run(text) == expected


def test_a_folder_whose_name_says_no_setup_is_refused():
    with pytest.raises(ValueError, match="cannot tell the setup of folder runs/x: its name is "
                       "not cartpole-NAME; give it as NAME=runs/x"):  # fmt: skip
        sensitivity.parse_run("runs/x")


# -- the command ----------------------------------------------------------------------------


def test_the_command_writes_both_tables_and_prints_the_headlines(tmp_path, capsys):
    root = write_grid(tmp_path / "runs", {s: R for s in sensitivity.SETUPS if s != "scale-1e-1"})
    elsewhere = write_run(tmp_path / "mine", [slope(F), indefinite(R)])
    out = tmp_path / "out"
    argv = ["reproduce", "sensitivity", "--runs", str(root), "--out", str(out), "--run",
            f"stdp-soft-bound={elsewhere}"]  # fmt: skip
    assert main(argv) == 0
    assert capsys.readouterr().out.splitlines() == [
        "6 of 7 setups run; not run: scale-1e-1",
        "claim 1: depends on rule form: reproduces in until-h, fixed-after-h, five-lifetimes, "
        "scale-1e-2, snn-oja-as-printed; does not reproduce in stdp-soft-bound; not run: "
        "scale-1e-1 (rests on 6 of 7 setups)",
        "claim 2: agrees (reproduces) in 6 of 7 setups; not run: scale-1e-1",
        f"tables in {out}/: sensitivity.md, sensitivity.csv",
    ]
    table = pd.read_csv(out / "sensitivity.csv", keep_default_na=False)
    assert list(table.columns) == list(sensitivity.COLUMNS)
    assert len(table) == 2 * 7 + 2 * 7  # claims 1, 2 and configurations ann-abcd-ff, snn-stdp-ff
    mine = table[(table["setup"] == "stdp-soft-bound") & (table["level"] == "claim")]
    assert mine["folder"].tolist() == [str(elsewhere)] * 2
    assert mine["verdict"].tolist() == [F, R]
    assert mine["estimate"].tolist() == [A_CI, FRACTION_CI]
    assert pd.to_numeric(mine["generations_median"]).tolist() == [45.0, 45.0]
    assert (out / "sensitivity.md").read_text().startswith("# Sensitivity of the verdicts")


def test_the_command_defaults_its_output_beside_the_runs(tmp_path, capsys):
    root = write_grid(tmp_path, ALL_REPRODUCE)
    assert main(["reproduce", "sensitivity", "--runs", str(root)]) == 0
    assert "claim 1: robust (reproduces)" in capsys.readouterr().out
    assert (root / "sensitivity" / "sensitivity.csv").is_file()


@pytest.mark.parametrize(("extra", "message"), [
    (["--quick"], "sensitivity takes no --quick"),
    (["--setup", "najarro-risi"], "sensitivity takes no --setup"),
    (["--run", "not-a-setup-folder"], "cannot tell the setup of folder not-a-setup-folder"),
])  # fmt: skip
def test_the_command_refuses_what_it_cannot_use(tmp_path, capsys, extra, message):
    assert main(["reproduce", "sensitivity", "--runs", str(tmp_path), *extra]) == 2
    assert message in capsys.readouterr().err


def test_setups_judging_different_configurations_say_so_in_the_claims_headline(tmp_path):
    root = write_grid(tmp_path, {s: R for s in sensitivity.SETUPS if s != "until-h"})
    with_oja = replace(GRID, kinds=("ann-abcd", "ann-oja", "snn-stdp"))
    oja = replace(slope(F), agent="ann-oja-ff")
    write_run(sensitivity.setup_folder(root, "until-h"), [slope(R), oja, indefinite(R)],
              with_oja)  # fmt: skip
    headlines = claim_headlines(root)
    assert headlines[1] == (
        "depends on budget, plasticity scale, rule form: reproduces in fixed-after-h, "
        "five-lifetimes, scale-1e-2, scale-1e-1, snn-oja-as-printed, stdp-soft-bound; does not "
        f"reproduce in until-h; {sensitivity.DIFFERENT_GRIDS}"
    )
    assert headlines[2] == "robust (reproduces)"
    table = sensitivity.sensitivity_table(sensitivity.find_runs(root))
    per_configuration = table[table["level"] == "configuration"].drop_duplicates("configuration")
    assert dict(zip(per_configuration["configuration"], per_configuration["headline"],
                    strict=True)) == {
        "ann-abcd-ff": "robust (reproduces)",
        "ann-oja-ff": "does not reproduce in until-h only: no other setup judges it",
        "snn-stdp-ff": "robust (reproduces)",
    }  # fmt: skip


def test_a_rule_form_setups_budget_counts_the_cells_of_its_stand_in_kind(tmp_path):
    """``stdp-soft-bound`` trains ``snn-stdp-soft`` in ``snn-stdp``'s part: the budget beside
    its claim-2 verdict is read from those cells (not "not recorded")."""
    grid = with_rule_form(GRID, "stdp-soft-bound")
    folder = write_run(tmp_path / "cartpole-stdp-soft-bound", [indefinite(F)], grid)
    run = sensitivity.load_run("stdp-soft-bound", folder)
    budget = sensitivity.Budget.of(run, ["snn-stdp-ff"], min_horizon=400)
    assert budget.generations == (40.0, 45.0, 50.0)
    assert sensitivity.Budget.of(run, ["ann-abcd-ff"]).describe().endswith("ran: not recorded")
