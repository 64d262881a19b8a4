"""Shipping a finished run: checkpoints copied byte for byte, the manifest recording each
file's training, and valid leaderboard entries whose descriptions say how they were trained
and whether they reached H (including the perturbation-suite entries), each reference entry
beside its frozen twin."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from tests.baselines.test_reproduce import TINY
from timegen.baselines.reproduce import run_experiment
from timegen.baselines.shipping import SUITE_AGENTS, ship, suite_tasks
from timegen.submission import load_submission

COMMAND = "timegen reproduce cartpole --out runs/x"
GRID = replace(TINY, kinds=("ann-abcd", "snn-abcd"), extensions=("snn-abcd",), horizons=(100, 200))
"""A tiny grid, one rule an extension, at horizons of the CartPole protocol (so its entries
are valid)."""


def test_a_shipped_run_gives_valid_entries_that_say_how_they_were_trained(tmp_path, monkeypatch):
    monkeypatch.setattr("timegen.plots.panels", lambda *args, **kwargs: None)
    out = tmp_path / "run"
    run_experiment(GRID, out, executor="serial", progress=False)
    checkpoints = tmp_path / "board" / "baselines" / "checkpoints"
    submissions = tmp_path / "board" / "leaderboard" / "submissions"
    written = ship(GRID, out, checkpoints, submissions, COMMAND)

    suite_agent = SUITE_AGENTS["cartpole"]
    perturbations = [p for p, _ in suite_tasks("timegen/CartPole-v1")]
    assert perturbations == ["LongPole", "HeavyPole", "WeakPush", "SensorNoise", "SensorBias"]
    names = sorted(p.stem for p in written)
    expected = [f"{k}-ff{twin}" for k in GRID.kinds for twin in ("", "-frozen")]
    expected += [f"{suite_agent}-{p.lower()}" for p in perturbations]
    assert names == sorted(expected)
    cells = {c.name: json.loads((out / "cells" / f"{c.name}.json").read_text())
             for c in GRID.cells()}  # fmt: skip
    manifest = json.loads((checkpoints / "MANIFEST.json").read_text())
    assert manifest["experiments"]["cartpole"]["command"] == COMMAND
    for cell in GRID.cells():
        shipped = checkpoints / f"{cell.name}.npz"
        assert shipped.read_bytes() == (out / "checkpoints" / f"{cell.name}.npz").read_bytes()
        entry = manifest["files"][f"{cell.name}.npz"]
        assert entry["reached_h"] == cells[cell.name]["reached_h"]
        assert entry["reached_at"] == cells[cell.name]["reached_at"]
        best = checkpoints / f"{cell.name}-best.npz"  # the ES run's best candidate
        assert best.read_bytes() == (out / "runs" / cell.name / "agent_best.npz").read_bytes()
        assert (entry["theta"], entry["best"]) == ("mean", best.name)
        best_entry = manifest["files"][best.name]
        assert (best_entry["theta"], best_entry["mean"]) == ("best", shipped.name)
        assert {k: v for k, v in best_entry.items() if k not in ("theta", "mean")} == {
            k: v for k, v in entry.items() if k not in ("theta", "best")
        }
    for path in written:
        submission = load_submission(path, root=tmp_path / "board")
        reached = sum(c["reached_h"] for name, c in cells.items()
                      if name.startswith(f"{submission.agent['kind']}-ff-"))  # fmt: skip
        assert f"by `{COMMAND}`; {reached} of 2 agents reached H." in submission.description
        assert sorted(submission.checkpoints) == sorted(GRID.horizons)
    for kind in GRID.kinds:
        text = load_submission(submissions / f"{kind}-ff.toml", root=tmp_path / "board").description
        assert text.startswith(f"Extension: the paper does not run {kind}.") == (
            kind in GRID.extensions
        )
    heavy = load_submission(submissions / f"{suite_agent}-heavypole.toml", root=tmp_path / "board")
    assert heavy.env_id == "timegen/CartPole-HeavyPole-v1"
    assert heavy.description.startswith("Perturbation suite (HeavyPole at 2H)")
    for kind in GRID.kinds:  # each reference entry's frozen twin, beside it
        plastic = load_submission(submissions / f"{kind}-ff.toml", root=tmp_path / "board")
        twin = load_submission(submissions / f"{kind}-ff-frozen.toml", root=tmp_path / "board")
        assert twin.is_frozen and not plastic.is_frozen and twin.name == f"{kind}-ff-frozen"
        assert twin.checkpoints == plastic.checkpoints and twin.env_id == plastic.env_id
        assert {**twin.agent, "frozen": False} == {**plastic.agent, "frozen": False}
        assert twin.description == (
            f"Frozen twin of {kind}-ff: the same checkpoints with every plasticity rate set to "
            f"0 (everything else kept), to show what plasticity buys or costs. "
            f"{plastic.description}"
        )
    assert not any(p.stem.endswith("-frozen") for p in written if "pole" in p.stem)  # no suite


def test_a_run_without_its_best_checkpoints_is_refused_before_anything_is_copied(
    tmp_path, monkeypatch
):
    monkeypatch.setattr("timegen.plots.panels", lambda *args, **kwargs: None)
    out = tmp_path / "run"
    run_experiment(GRID, out, executor="serial", progress=False)
    cell = GRID.cells()[2]
    (out / "runs" / cell.name / "agent_best.npz").unlink()
    checkpoints = tmp_path / "board" / "baselines" / "checkpoints"
    with pytest.raises(
        FileNotFoundError, match=f"1 of 4 cells .* no best checkpoint .*{cell.name}"
    ):
        ship(GRID, out, checkpoints, tmp_path / "board" / "submissions", COMMAND)
    assert not checkpoints.exists()
