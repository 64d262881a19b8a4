"""The CartPole sensitivity setups (budget, plasticity scale): each changes exactly what it
says of the sensitivity grid, is one command, and runs end to end and resumes."""

from __future__ import annotations

import json
from dataclasses import asdict, replace

import pandas as pd
import pytest

import timegen.baselines.reproduce as reproduce
from timegen.baselines import load_checkpoint, setups
from timegen.baselines.reproduce import CARTPOLE, rule_panels
from timegen.baselines.setups import ALL_SETUPS as SETUPS
from timegen.baselines.setups import (
    CARTPOLE_SENSITIVITY,
    CARTPOLE_SENSITIVITY_QUICK,
    SETUP_NOTES,
    setup_grid,
)
from timegen.cli import main

INTENDED = {
    "until-h": {},
    "fixed-after-h": {"extra_generations"},
    "five-lifetimes": {"train_episodes"},
    "scale-1e-2": {"rate_scale"},
    "scale-1e-1": {"rate_scale"},
}
"""The fields each setup is meant to change (written here, not read from the code)."""


def _changed(grid, base) -> dict:
    """The fields of ``grid`` other than its name that differ from ``base``: name -> value."""
    a, b = asdict(replace(grid, name=base.name)), asdict(base)
    return {k: a[k] for k in a if a[k] != b[k]}


@pytest.mark.parametrize("name", list(INTENDED))
@pytest.mark.parametrize("quick", [False, True], ids=["full", "quick"])
def test_each_setup_changes_exactly_its_field(name, quick):
    base = CARTPOLE_SENSITIVITY_QUICK if quick else CARTPOLE_SENSITIVITY
    grid = SETUPS[("cartpole", name, quick)]
    assert set(_changed(grid, base)) == set(INTENDED[name])
    assert grid.name == f"cartpole-{name}"


def test_the_setups_values_are_the_issues():
    full = {n: _changed(SETUPS[("cartpole", n, False)], CARTPOLE_SENSITIVITY) for n in INTENDED}
    assert full == {
        "until-h": {},
        "fixed-after-h": {"extra_generations": 100},
        "five-lifetimes": {"train_episodes": 5},
        "scale-1e-2": {"rate_scale": 0.01},
        "scale-1e-1": {"rate_scale": 0.1},
    }
    assert (CARTPOLE.extra_generations, CARTPOLE.train_episodes, CARTPOLE.rate_scale) == (
        0,
        1,
        1e-3,
    )


def test_the_sensitivity_grid_is_the_paper_grids_ff_rows_at_h_400_to_1600():
    assert _changed(CARTPOLE_SENSITIVITY, CARTPOLE) == {
        "kinds": ("ann-oja", "ann-abcd", "snn-oja", "snn-stdp"),
        "extensions": (),
        "topologies": ("ff",),
        "horizons": (400, 800, 1600),
    }  # evaluated as CARTPOLE: 5 lifetimes to 10⁷, frozen twins to 10⁶, 300 generations
    assert len(CARTPOLE_SENSITIVITY.cells()) == 36
    assert set(_changed(CARTPOLE_SENSITIVITY_QUICK, CARTPOLE_SENSITIVITY)) == {
        "horizons", "seeds", "generations", "episodes", "max_lifetime", "es"}  # fmt: skip


def test_every_setup_has_one_note_saying_what_and_why():
    cartpole = {s for e, s, _ in SETUPS if e == "cartpole"}
    assert cartpole == set(SETUP_NOTES) >= set(INTENDED)
    for note in SETUP_NOTES.values():
        assert note.what and note.why and "paper" in note.why
    table = setups.setup_table().splitlines()
    assert table[0].startswith("| setup | changes | what it changes | why it is open |")
    assert len(table) == 2 + len(SETUP_NOTES)
    assert table[3].startswith("| `fixed-after-h` | extra_generations=100 | train 100 more")


def test_the_help_lists_every_setup(capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", "cartpole", "--help"])
    text = "".join(capsys.readouterr().out.split())  # argparse may wrap a name at a hyphen
    for name in SETUP_NOTES:
        assert name in text, name


def test_a_setup_is_refused_for_the_other_experiment(tmp_path, capsys):
    assert main(["reproduce", "ant", "--setup", "scale-1e-2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "applies to the CartPole only" in err and "reproduce cartpole --setup scale-1e-2" in err


TINY = {
    "kinds": ("ann-oja", "snn-oja"),
    "horizons": (50, 100),
    "generations": 3,
    "episodes": 2,
    "max_lifetime": 2_000,
    "es": replace(CARTPOLE_SENSITIVITY_QUICK.es, population=8),
    "stop_at": 0.2,
    "patience": 1,
    "yardstick_episodes": 3,
}
"""A grid of seconds (as ``tests/baselines/test_reproduce.py``'s), "reaching H" at 0.2·H."""


def test_a_quick_setup_runs_end_to_end_from_the_cli_in_its_own_folder_and_resumes(
    tmp_path, monkeypatch, capsys
):
    key = ("cartpole", "fixed-after-h", True)
    monkeypatch.setitem(SETUPS, key, replace(SETUPS[key], **TINY, extra_generations=4))
    monkeypatch.setattr(reproduce.plots, "panels", lambda *args, **kwargs: None)
    monkeypatch.chdir(tmp_path)
    command = ["reproduce", "cartpole", "--setup", "fixed-after-h", "--quick", "--executor",
               "serial", "--no-progress"]  # fmt: skip
    assert main(command) == 0
    out = tmp_path / "reproduce-cartpole-fixed-after-h-quick"
    report = json.loads((out / "report.json").read_text())
    assert report["experiment"] == "cartpole-fixed-after-h"
    assert report["settings"]["extra_generations"] == 4
    cells = pd.read_csv(out / "cells.csv")
    reached = cells[cells["reached_h"]]
    assert len(reached) and (reached["generations"] == reached["reached_at"] + 4).all()
    assert (cells.loc[~cells["reached_h"], "generations"] == 3).all()
    capsys.readouterr()
    assert main(command) == 0  # resumes: every cell is done, nothing is trained again
    assert "running" not in capsys.readouterr().err
    pd.testing.assert_frame_equal(pd.read_csv(out / "cells.csv"), cells)


def test_a_scale_setup_trains_its_agents_at_its_scale(tmp_path, monkeypatch):
    key = ("cartpole", "scale-1e-1", True)
    tiny = replace(SETUPS[key], **{**TINY, "kinds": ("snn-stdp",), "horizons": (50,)})
    cell = tiny.cells()[0]
    (tmp_path / "cells").mkdir()
    reproduce.train_cell(cell, tmp_path, "test")
    checkpoint = load_checkpoint(reproduce.mean_checkpoint(cell, tmp_path))
    assert checkpoint.spec.rate_scale == 0.1
    assert reproduce.evaluation_agent(cell, tmp_path, "frozen").layout.rate_scale == 0.1


def test_rule_form_setups_are_judged_in_the_paper_agents_roles():
    """A rule-form grid trains only the kind it replaces, and its verdicts read that kind's
    agents as the paper's (``snn-oja-printed-ff`` judged as claim 2's ``snn-oja-ff``)."""
    grid = SETUPS[("cartpole", "snn-oja-as-printed", False)]
    assert grid.kinds == ("snn-oja-printed",) and len(grid.cells()) == 9
    table = pd.DataFrame({"agent": ["snn-oja-printed-ff", "random", "snn-oja-ff"]})
    renamed = reproduce.in_paper_roles(grid, table)
    assert renamed["agent"].tolist() == ["snn-oja-ff", "random", "snn-oja-ff"]
    assert reproduce.in_paper_roles(CARTPOLE_SENSITIVITY, table) is table  # no roles: as is
    assert reproduce.in_paper_roles(grid, None) is None


def test_the_sensitivity_table_knows_every_cartpole_setup_and_its_group():
    from timegen.baselines import sensitivity

    assert set(sensitivity.SETUPS) == set(SETUP_NOTES)
    assert sensitivity.SETUP_GROUPS["rule form"] == ("snn-oja-as-printed", "stdp-soft-bound")
    assert sensitivity.REFERENCE in sensitivity.SETUP_GROUPS["budget"]


def test_a_rule_form_setup_draws_its_stand_in_kind_in_the_paper_kinds_panel():
    """``stdp-soft-bound`` trains ``snn-stdp-soft``: its SNN figure's STDP panel draws it (an
    empty "no data" panel before), and the grid has no other panel to draw."""
    panels = rule_panels(setup_grid("stdp-soft-bound", quick=False))
    assert panels == {"fig_snn_ff.png": {"SNN STDP (ff)": ["snn-stdp-soft-ff"]}}
