"""The paper reproduction: quick grids end to end, resumable, same numbers on any executor."""

from dataclasses import replace

import pandas as pd
import pytest

from timegen.cli import main
from timegen.lifetimes import read_table
from timegen.baselines.reproduce import CARTPOLE_QUICK, run_experiment

TINY = replace(
    CARTPOLE_QUICK,
    kinds=("ann-abcd", "snn-stdp"),
    horizons=(50, 100),
    population=8,
    generations=3,
    episodes=2,
    max_lifetime=2_000,
)


def test_cartpole_quick_runs_end_to_end_from_the_cli(tmp_path, capsys):
    assert main(["reproduce", "cartpole", "--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "mean uncapped lifespan" in printed and "mean lifespan =" in printed
    table = read_table(tmp_path / "lifetimes.csv")
    cells = CARTPOLE_QUICK.cells()
    assert len(table) == len(cells) * CARTPOLE_QUICK.episodes
    assert set(table["agent"]) == {f"{k}-ff" for k in CARTPOLE_QUICK.kinds}
    assert (table["censored"] == (table["lifespan"] == CARTPOLE_QUICK.max_lifetime)).all()
    for name in ("results_by_horizon.csv", "regression.csv", "report.json", "fig_ann_ff.png"):
        assert (tmp_path / name).stat().st_size > 0
    regression = pd.read_csv(tmp_path / "regression.csv")
    assert set(regression["agent"]) == set(table["agent"])


def test_ant_quick_runs_end_to_end_from_the_cli(tmp_path, capsys):
    assert main(["reproduce", "ant", "--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    assert "retention 2H" in capsys.readouterr().out
    table = read_table(tmp_path / "lifetimes.csv")
    assert set(table["agent"]) == {"ann-abcd-ff", "snn-abcd-ff"}
    assert (tmp_path / "fig_ant.png").stat().st_size > 0


def test_same_numbers_on_serial_and_process_and_finished_cells_are_skipped(tmp_path):
    serial = run_experiment(TINY, tmp_path / "serial", executor="serial", progress=False)
    process = run_experiment(TINY, tmp_path / "process", executor="process", progress=False)
    a = read_table(tmp_path / "serial" / "lifetimes.csv")
    b = read_table(tmp_path / "process" / "lifetimes.csv")
    pd.testing.assert_frame_equal(a, b)
    assert serial["by_horizon"] == process["by_horizon"]
    stamp = (tmp_path / "serial" / "cells" / "ann-abcd-ff-h50-s0.csv").stat().st_mtime_ns
    run_experiment(TINY, tmp_path / "serial", executor="serial", progress=False)
    assert (tmp_path / "serial" / "cells" / "ann-abcd-ff-h50-s0.csv").stat().st_mtime_ns == stamp


def test_shipped_option_errors_name_what_was_wrong(tmp_path, capsys):
    assert main(["reproduce", "ant", "--shipped", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "CartPole checkpoints only" in err and "--quick" not in err
    assert main(["reproduce", "cartpole", "--shipped", "--quick", "--out", str(tmp_path)]) == 2
    assert "takes no --quick" in capsys.readouterr().err


def test_max_lifetime_option_caps_the_evaluation(tmp_path, monkeypatch):
    """``--max-lifetime`` replaces the experiment's cap (checked before any cell runs)."""
    import timegen.baselines.reproduce

    seen = {}

    def fake_run(experiment, out, *args, **kwargs):
        seen["max_lifetime"] = experiment.max_lifetime
        return {"stop": True}

    monkeypatch.setattr(timegen.baselines.reproduce, "run_experiment", fake_run)
    monkeypatch.setattr(timegen.baselines.reproduce, "format_report", lambda report: "")
    args = ["reproduce", "cartpole", "--max-lifetime", "1234", "--out", str(tmp_path)]
    assert main(args) == 0
    assert seen["max_lifetime"] == 1234
    with pytest.raises(SystemExit) as exit_info:  # argparse: a usage error
        main(["reproduce", "cartpole", "--max-lifetime", "0", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
