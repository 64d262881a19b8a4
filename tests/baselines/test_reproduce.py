"""The paper reproduction: a tiny grid end to end from the CLI (the quick grids themselves
behind ``-m slow``), resumable, same numbers on any executor, phase lines, wall time."""

import json
import math
import time
from dataclasses import asdict, replace
from pathlib import Path

import pandas as pd
import pytest

import timegen.baselines.report as report_module
import timegen.baselines.reproduce as reproduce
from timegen import metrics, plots
from timegen.baselines import snn_screen
from timegen.baselines.checkpoint import load_checkpoint
from timegen.baselines.reproduce import (
    ANT,
    ANT_QUICK,
    CARTPOLE,
    CARTPOLE_QUICK,
    RECIPE,
    RULE_PANELS,
    run_experiment,
)
from timegen.baselines.yardsticks import BASELINE_AGENTS
from timegen.cli import main
from timegen.lifetimes import read_table
from timegen.provenance import source_commit

TINY = replace(
    CARTPOLE_QUICK,
    kinds=("ann-abcd", "snn-stdp"),
    horizons=(50, 100),
    generations=3,
    episodes=2,
    max_lifetime=2_000,
    es=replace(CARTPOLE_QUICK.es, population=8),
    stop_at=0.2,
    patience=1,
    yardstick_episodes=3,
)
"""Two kinds at two horizons, at most 3 generations of 8 candidates, "reaching H" at 0.2·H,
3 lifetimes of each yardstick per H: seconds, not minutes, and cells that count in the
regression."""
TINY_ANT = replace(
    ANT_QUICK,
    horizons=(10, 20),
    max_lifetime=40,
    es=replace(ANT_QUICK.es, population=4),
    yardstick_episodes=3,
)
""":data:`ANT_QUICK` at shorter horizons and caps."""


@pytest.fixture
def no_figures(monkeypatch):
    """Figures drawn as nothing (their data is tested in the plots' tests); the calls are
    returned."""
    calls: list[tuple] = []
    monkeypatch.setattr(plots, "panels", lambda *args, **kwargs: calls.append(args))
    return calls


def _reproduce(experiment: str, out, *extra: str) -> list[str]:
    return ["reproduce", experiment, "--out", str(out), "--no-progress", *extra]


def _check_cartpole_outputs(out, experiment, printed: str) -> None:
    assert "mean uncapped lifespan" in printed and "mean lifespan =" in printed
    assert "What plasticity does" in printed and "The best θ beside the mean θ" in printed
    table = read_table(out / "lifetimes.csv")
    yardstick_rows = len(BASELINE_AGENTS) * len(experiment.horizons) * experiment.yardstick_episodes
    assert len(table) == len(experiment.cells()) * experiment.episodes + yardstick_rows
    agents = {f"{k}-ff" for k in experiment.kinds}
    assert set(table["agent"]) == agents | set(BASELINE_AGENTS)
    assert (table["censored"] == (table["lifespan"] == table["max_lifetime"])).all()
    for name in ("lifetimes_frozen.csv", "lifetimes_best.csv"):  # the same agents, plastic ones
        other = read_table(out / name)
        assert len(other) == len(experiment.cells()) * experiment.episodes
        assert set(other["agent"]) == agents
    for name in ("results_by_horizon.csv", "regression.csv", "report.json", "fig_ann_ff.png",
                 "verdicts.csv", "verdicts.md", "plasticity.csv", "plasticity.md", "best.csv",
                 "best.md", "fig_snn_ff.png"):  # fmt: skip
        assert (out / name).stat().st_size > 0
    for name in ("fig_ann_rnn.png", "fig_snn_rnn.png", "fig_extensions.png"):
        assert not (out / name).exists(), name  # the grid has none of their agents
    regression = pd.read_csv(out / "regression.csv")
    # Every table with CIs says how many trained agents (the CIs' unit) they came from; a
    # yardstick's lifetimes are independent draws, each its own unit.
    by_h = pd.read_csv(out / "results_by_horizon.csv")
    trained = by_h["agent"].isin(agents)
    assert (by_h.loc[trained, "n_agents"] == by_h.loc[trained, "cells"]).all()
    assert (by_h.loc[~trained, "n_agents"] == by_h.loc[~trained, "n"]).all()
    assert f"CIs: {metrics.CI_METHOD}" in printed
    assert set(regression["agent"]) == agents  # no fit for a yardstick
    for name in ("plasticity.csv", "best.csv"):
        compared = pd.read_csv(out / name)
        assert sorted(zip(compared["agent"], compared["horizon"], strict=True)) == sorted(
            (f"{k}-ff", h) for k in experiment.kinds for h in experiment.horizons
        )


def test_a_tiny_grid_runs_end_to_end_from_the_cli_and_says_each_phase(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setitem(reproduce.EXPERIMENTS, ("cartpole", True), TINY)
    assert main(_reproduce("cartpole", tmp_path, "--quick", "--executor", "serial")) == 0
    captured = capsys.readouterr()
    _check_cartpole_outputs(tmp_path, TINY, captured.out)
    lines = captured.err.splitlines()
    cells = next(i for i, line in enumerate(lines) if line.startswith("running 4 of 4 cells"))
    assert "compiles the kernels" in lines[cells]
    summary = next(i for i, line in enumerate(lines) if line.startswith("summarising"))
    assert cells < summary and "bootstrap" in lines[summary]
    assert "wall time" in captured.out
    recorded = json.loads((tmp_path / "report.json").read_text())
    command = f"timegen reproduce cartpole --out {tmp_path} --no-progress --quick --executor serial"
    assert recorded["command"] == command
    assert recorded["commit"] == source_commit()
    assert (pd.read_csv(tmp_path / "cells.csv")["commit"] == recorded["commit"]).all()
    claims = (tmp_path / "verdicts.md").read_text()
    assert "| 1. plastic ANNs" in claims and "| 2. plastic SNNs" in claims


def test_the_wall_time_covers_the_tables_and_figures(tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "panels", lambda *args, **kwargs: time.sleep(0.1))
    said: list[str] = []
    report = run_experiment(TINY, tmp_path, executor="serial", progress=False, say=said.append)
    assert report["wall_seconds_this_invocation"] >= 0.1 * len(RULE_PANELS["cartpole"])
    assert [line.split(" ")[0] for line in said] == ["running", "evaluating", "summarising:"]
    said.clear()
    run_experiment(TINY, tmp_path, executor="serial", progress=False, say=said.append)
    assert [line.split(" ")[0] for line in said] == ["summarising:"]  # no cell left to run


def test_the_grids_take_their_es_settings_as_one_es_hyperparams():
    assert CARTPOLE.es == RECIPE
    assert CARTPOLE_QUICK.es == replace(RECIPE, population=32)
    assert ANT.es == replace(RECIPE, population=32, sigma=0.05)
    assert ANT_QUICK.es == replace(RECIPE, population=8, sigma=0.05)
    assert reproduce.CARTPOLE_SHIPPED.es == RECIPE
    # the extension rows are CartPole's: the Ant's rate-ABCD SNN is the paper's
    assert set(CARTPOLE.extensions) <= set(CARTPOLE.kinds) and ANT.extensions == ()


@pytest.mark.slow
def test_cartpole_quick_runs_end_to_end_from_the_cli(tmp_path, capsys):
    assert main(_reproduce("cartpole", tmp_path, "--quick")) == 0
    _check_cartpole_outputs(tmp_path, CARTPOLE_QUICK, capsys.readouterr().out)


def _check_ant_outputs(out, printed: str) -> None:
    assert "retention 2H" in printed
    table = read_table(out / "lifetimes.csv")
    assert set(table["agent"]) == {"ann-abcd-ff", "snn-abcd-ff", "random", "static"}  # yardsticks
    assert (out / "fig_ant.png").stat().st_size > 0
    plasticity = pd.read_csv(out / "plasticity.csv")
    for column in ("reward_rate_within_h", "retention_10"):  # a reward task's controls
        assert {f"plastic_{column}", f"frozen_{column}"} <= set(plasticity.columns)


def test_a_tiny_ant_grid_runs_end_to_end_from_the_cli(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(reproduce.EXPERIMENTS, ("ant", True), TINY_ANT)
    assert main(_reproduce("ant", tmp_path, "--quick", "--executor", "serial")) == 0
    _check_ant_outputs(tmp_path, capsys.readouterr().out)


@pytest.mark.slow
def test_ant_quick_runs_end_to_end_from_the_cli(tmp_path, capsys):
    assert main(_reproduce("ant", tmp_path, "--quick")) == 0
    _check_ant_outputs(tmp_path, capsys.readouterr().out)


@pytest.mark.slow
def test_same_numbers_on_serial_and_process(tmp_path, no_figures):
    serial = run_experiment(TINY, tmp_path / "serial", executor="serial", progress=False)
    process = run_experiment(TINY, tmp_path / "process", executor="process", progress=False)
    a = read_table(tmp_path / "serial" / "lifetimes.csv")
    b = read_table(tmp_path / "process" / "lifetimes.csv")
    pd.testing.assert_frame_equal(a, b)
    assert serial["by_horizon"] == process["by_horizon"]


def test_finished_cells_are_skipped(tmp_path, no_figures):
    run_experiment(TINY, tmp_path / "serial", executor="serial", progress=False)
    stamp = (tmp_path / "serial" / "cells" / "ann-abcd-ff-h50-s0.csv").stat().st_mtime_ns
    run_experiment(TINY, tmp_path / "serial", executor="serial", progress=False)
    assert (tmp_path / "serial" / "cells" / "ann-abcd-ff-h50-s0.csv").stat().st_mtime_ns == stamp


def test_shipped_option_errors_name_what_was_wrong(tmp_path, capsys):
    assert main(["reproduce", "ant", "--shipped", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "CartPole checkpoints only" in err and "--quick" not in err
    assert "timegen reproduce ant'" in err  # what to run instead
    assert main(["reproduce", "cartpole", "--shipped", "--quick", "--out", str(tmp_path)]) == 2
    assert "takes no --quick" in capsys.readouterr().err


def test_max_lifetime_option_caps_the_evaluation(tmp_path, monkeypatch):
    """``--max-lifetime`` replaces the experiment's cap (checked before any cell runs)."""
    seen = {}

    def fake_run(experiment, out, *args, **kwargs):
        seen["max_lifetime"] = experiment.max_lifetime
        return {"stop": True}

    monkeypatch.setattr(reproduce, "run_experiment", fake_run)
    monkeypatch.setattr(report_module, "format_report", lambda outcome: "")
    args = ["reproduce", "cartpole", "--max-lifetime", "1234", "--out", str(tmp_path)]
    assert main(args) == 0
    assert seen["max_lifetime"] == 1234
    with pytest.raises(SystemExit) as exit_info:  # argparse: a usage error
        main(["reproduce", "cartpole", "--max-lifetime", "0", "--out", str(tmp_path)])
    assert exit_info.value.code == 2


def test_the_report_says_in_plain_words_what_it_found():
    rows = [
        {"agent": "snn-stdp-ff", "horizon": h, "median_lifespan_ratio": 10_000_000 / h,
         "indefinite_fraction": 1.0} for h in (400, 800)
    ] + [
        {"agent": "ann-oja-ff", "horizon": h, "median_lifespan_ratio": r,
         "indefinite_fraction": 0.0} for h, r in ((400, 3.0), (800, 0.5))
    ]  # fmt: skip
    verdicts = [
        {"number": 2, "claim": "c2", "agent": agent, "measured": "m", "estimate": "e",
         "verdict": verdict, "reason": reason, "cells": 2, "excluded": 0, "lifetimes": 10}
        for agent, verdict, reason in (("snn-stdp-ff", "reproduces", "every lifetime"),
                                       ("snn-oja-ff", "does not reproduce", "1 failed"))
    ]  # fmt: skip
    report = {"by_horizon": rows, "settings": {"max_lifetime": 10_000_000}, "cells": 4,
              "cells_reached_h": 3, "cells_unjudged": 0, "verdicts": verdicts,
              "extension_kinds": ["snn-abcd"]}  # fmt: skip
    lines = report_module.plain_words(report)
    assert lines[0].endswith("(median lifespan > H): snn-stdp-ff")  # ann-oja-ff fails at 800
    assert lines[1].endswith("10,000,000-step cap): snn-stdp-ff")
    assert lines[2].startswith("3 of 4 trained agents reached their horizon")
    assert lines[3] == "Extensions, not in the paper (no verdict reads them): snn-abcd"
    claim = next(line for line in lines if line.startswith("Claim 2"))
    assert "DOES NOT REPRODUCE" in claim and "reproduces: 1, does not reproduce: 1" in claim
    assert lines[-2:] == ["  snn-stdp-ff: reproduces (every lifetime)",
                          "  snn-oja-ff: does not reproduce (1 failed)"]  # fmt: skip
    unjudged = report_module.plain_words({**report, "cells_unjudged": 4})
    assert "do not record whether their training reached H" in unjudged[2]


def test_the_report_names_the_controls_and_keeps_yardsticks_apart():
    def ratios(name: str, per_agent: dict[str, list[float]]) -> list[dict]:
        """Rows of a control table (:func:`controls.comparison`) with these ratios."""
        sides = {
            f"{n}_{key}": value
            for n in name.split("_over_")
            for key, value in (("median_lifespan", 100.0), ("censored", 0.0), ("cap", 1000))
        }
        return [{"agent": a, "horizon": h, name: r, f"{name}_low": r * 0.8,
                 f"{name}_high": r * 1.2, **sides} for a, rs in per_agent.items()
                for h, r in zip((400, 800), rs, strict=True)]  # fmt: skip

    # the yardstick would outlive H and be indefinite, were it counted among the agents
    rows = [{"agent": agent, "horizon": h, "n": 20, "median_lifespan": m, "mean_lifespan": m,
             "mean_lifespan_low": m, "mean_lifespan_high": m,
             "median_lifespan_ratio": ratio, "indefinite_fraction": indefinite,
             "cells": math.nan if agent == "random" else 3,
             "cells_reached_h": math.nan if agent == "random" else 3}
            for agent, ratio, indefinite in (("random", 5.0, 1.0), ("x", 0.5, 0.0))
            for h, m in ((400, 21), (800, 23))]  # fmt: skip
    report = {
        "by_horizon": rows, "settings": {"max_lifetime": 1000}, "cells": 6,
        "cells_reached_h": 6, "cells_unjudged": 0, "yardsticks": ["random", "static"],
        "plasticity": ratios("plastic_over_frozen",
                             {"x": [0.5, 0.2], "y": [2.0, 3.0], "z": [0.5, 0.9]}),
        "best": ratios("best_over_mean", {"x": [1.5, 1.2]}),
        "cells_without_best": ["x-h400-s0"],
    }  # fmt: skip
    lines = report_module.plain_words(report)
    assert lines[0].endswith(": none") and lines[1].endswith(": none")  # not the yardstick
    assert (
        "Yardstick random (20 independent lifetimes per H): median lifespan 21, 23 steps at "
        "H = 400, 800" in lines
    )
    (plasticity,) = [line for line in lines if line.startswith("What plasticity does")]
    # clear only where the CI (here ±20 %) lies wholly on one side of 1: z's 0.9 does not
    assert "longer with plasticity: y at H = 400, 800;" in plasticity
    assert ("shorter with plasticity (the frozen twin outlives it): x at H = 400, 800; z at "
            "H = 400; elsewhere the CI contains 1") in plasticity  # fmt: skip
    (best,) = [line for line in lines if line.startswith("The best θ beside")]
    assert "the best lives longer: x at H = 400;" in best  # 1.2 ± 20 % contains 1
    assert "the best lives shorter: nowhere;" in best
    assert "1 of 6 cells have no best checkpoint: their best θ was not evaluated" in lines
    timings = {"wall_seconds_this_invocation": 1.0, "cpu_seconds_train": 0, "cpu_seconds_eval": 0}
    printed = report_module.format_report({**report, **timings}).splitlines()
    yardstick = [line for line in printed if line.strip().startswith("random H=")]
    assert len(yardstick) == 2 and not any("reached H" in line for line in yardstick)
    partly = {**report, "by_horizon": [{**rows[2], "cells": 3.0, "cells_reached_h": 1.0}]}
    (row,) = [line for line in report_module.format_report({**partly, **timings}).splitlines()
              if "reached H:" in line]  # fmt: skip
    assert row.strip().startswith("x H=") and row.endswith("(reached H: 1 of 3 cells)")
    assert any(line.strip().startswith("x H=  400  median lifespan best") for line in printed)


def test_the_front_end_option_trains_every_snn_cell_with_it_and_no_ann_cell(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setitem(reproduce.EXPERIMENTS, ("cartpole", True), TINY)
    front_end = "direct-n4-tau4-g6.667"
    argv = _reproduce("cartpole", tmp_path, "--quick", "--executor", "serial")
    assert main([*argv, "--front-end", front_end]) == 0
    capsys.readouterr()
    for cell in TINY.cells():
        spec = load_checkpoint(reproduce.mean_checkpoint(cell, tmp_path)).spec.to_dict()
        settings = spec["settings"]
        if cell.kind.startswith("snn"):
            assert (settings["encoding"], settings["substeps"]) == ("direct", 4)
            assert settings["input_gain"] == pytest.approx(20 / 3)
        else:
            assert "encoding" not in settings
    recorded = json.loads((tmp_path / "experiment.json").read_text())
    assert recorded["front_end"]["encoding"] == "direct"


def test_front_end_errors_name_what_was_wrong_and_what_would_be_right(capsys):
    assert main(["reproduce", "cartpole", "--quick", "--front-end", "rate-n5"]) == 2
    assert "ENCODING-nSUBSTEPS-tauTAU-gGAIN, e.g. rate-n4-tau2-g5" in capsys.readouterr().err
    assert main(["reproduce", "cartpole", "--shipped", "--front-end", "direct-n4-tau4-g6.667"]) == 2
    assert "drop --front-end" in capsys.readouterr().err


def test_a_folder_made_under_other_settings_is_not_continued(tmp_path, capsys, monkeypatch):
    """Its finished cells would otherwise be read back as this experiment's."""
    monkeypatch.setitem(reproduce.EXPERIMENTS, ("cartpole", True), TINY)
    (tmp_path / "experiment.json").write_text(json.dumps(asdict(TINY)) + "\n")
    argv = _reproduce("cartpole", tmp_path, "--quick", "--executor", "serial")
    assert main([*argv, "--front-end", "direct-n4-tau4-g6.667"]) == 2
    err = capsys.readouterr().err
    assert "holds a run with other settings (front_end differ" in err
    assert "Give another --out" in err
    assert not (tmp_path / "cells").exists()  # nothing ran
    with pytest.raises(ValueError, match="max_lifetime"):
        run_experiment(replace(TINY, max_lifetime=999), tmp_path, executor="serial")


def test_a_record_without_a_newer_setting_counts_as_its_default():
    recorded = json.loads(json.dumps(asdict(TINY)))
    del recorded["rate_scale"]
    assert reproduce.changed_settings(TINY, recorded) == []
    assert reproduce.changed_settings(replace(TINY, rate_scale=0.01), recorded) == ["rate_scale"]


def test_the_front_end_a_record_lacks_is_the_one_before_the_screen():
    """A record without ``front_end`` predates the field: its SNNs had the pre-screen front
    end, not today's reference; one of None (written while None meant the reference) has the
    reference's; new records write it out."""
    recorded = json.loads(json.dumps(asdict(TINY)))
    assert recorded["front_end"] is None
    assert reproduce.changed_settings(TINY, recorded) == []
    del recorded["front_end"]
    assert reproduce.changed_settings(TINY, recorded) == ["front_end"]
    assert reproduce.changed_settings(replace(TINY, front_end=snn_screen.TODAY), recorded) == []
    written = reproduce.recorded_settings(TINY)["front_end"]
    assert written == asdict(snn_screen.reference_front_end())


PRE_SCREEN_RECORDS = {"ant"}
"""Committed runs made before the SNN screen chose the reference front end (their SNN cells
have the front end before it): they differ from today's grid in it alone."""


@pytest.mark.parametrize("name", ["cartpole", "ant"])
def test_the_committed_runs_were_made_with_todays_full_grids(name):
    folder = Path(__file__).resolve().parents[2] / "reproduction" / name
    recorded = json.loads((folder / "experiment.json").read_text())
    changed = reproduce.changed_settings(reproduce.EXPERIMENTS[(name, False)], recorded)
    assert changed == (["front_end"] if name in PRE_SCREEN_RECORDS else [])
