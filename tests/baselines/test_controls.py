"""The controls of a reproduction run: every cell evaluated plastic, frozen and with its best
θ on the same seeds, a rerun evaluating only what is missing, a missing best checkpoint said
and skipped, yardsticks with seeds of their own at every horizon, and the plastic-vs-frozen
table on constructed lifetimes."""

from __future__ import annotations

import shutil
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

import timegen.baselines.reproduce as reproduce
import timegen.baselines.yardsticks as yardsticks
from tests.baselines.test_reproduce import TINY
from tests.tables import lifetime_row
from timegen import plots
from timegen.baselines import controls
from timegen.baselines.checkpoint import load_checkpoint
from timegen.baselines.reproduce import (
    CARTPOLE,
    CARTPOLE_QUICK,
    CARTPOLE_SHIPPED,
    EVALUATIONS,
    cell_file,
    run_experiment,
    shipped_checkpoints,
)
from timegen.baselines.yardsticks import (
    BASELINE_AGENTS,
    YardstickAgent,
    yardstick_file,
    yardstick_seeds,
)
from timegen.evaluate import evaluate
from timegen.lifetimes import make_table, read_table, write_table
from timegen.protocol import EVAL_SEED

GRID = replace(TINY, frozen_max_lifetime=150)
"""The tiny grid with the frozen twins capped below the plastic agents' 2,000 steps."""


@pytest.fixture(autouse=True)
def no_figures(monkeypatch):
    """Figures drawn as nothing (their data is tested in the plots' tests)."""
    monkeypatch.setattr(plots, "panels", lambda *args, **kwargs: None)


@pytest.fixture
def evaluations(monkeypatch):
    """Every call of :func:`timegen.evaluate.evaluate` from reproduce and the yardsticks:
    (name, cap) each."""
    calls: list[tuple[str, int]] = []

    def spy(agent, env_id, horizon, episodes, seed, max_lifetime, **kwargs):
        calls.append((kwargs["name"], max_lifetime))
        return evaluate(agent, env_id, horizon, episodes, seed, max_lifetime, **kwargs)

    monkeypatch.setattr(reproduce, "evaluate", spy)
    monkeypatch.setattr(yardsticks, "evaluate", spy)
    return calls


def _run(out, exp=GRID, say=None) -> dict:
    return run_experiment(exp, out, executor="serial", progress=False, say=say or (lambda _: None))


def test_frozen_cap_is_the_experiments_and_never_above_its_max_lifetime():
    assert CARTPOLE.frozen_cap == 1_000_000 and CARTPOLE.max_lifetime == 10_000_000
    assert CARTPOLE_QUICK.frozen_cap == CARTPOLE_QUICK.max_lifetime == 100_000
    assert CARTPOLE_SHIPPED.frozen_cap == 100_000
    assert reproduce.ANT.frozen_cap == reproduce.ANT.max_lifetime
    assert GRID.frozen_cap == 150


def test_every_cell_is_evaluated_plastic_frozen_and_best_on_the_same_seeds(tmp_path):
    _run(tmp_path)
    frozen = read_table(tmp_path / "lifetimes_frozen.csv")
    best = read_table(tmp_path / "lifetimes_best.csv")
    plastic = reproduce.configurations(read_table(tmp_path / "lifetimes.csv"))
    keys = ["agent", "horizon", "run", "episode", "seed"]
    for other in (frozen, best):
        pd.testing.assert_frame_equal(other[keys], plastic[keys].reset_index(drop=True))
    assert (frozen["max_lifetime"] == 150).all() and (plastic["max_lifetime"] == 2_000).all()
    for cell in GRID.cells():
        assert all(cell_file(tmp_path, cell, e).exists() for e in EVALUATIONS)
        checkpoints = {
            "frozen": load_checkpoint(tmp_path / "checkpoints" / f"{cell.name}.npz"),
            "best": load_checkpoint(tmp_path / "runs" / cell.name / "agent_best.npz"),
        }
        for evaluation, checkpoint in checkpoints.items():
            direct = evaluate(
                checkpoint.make_agent(frozen=evaluation == "frozen"), GRID.env_id, cell.horizon,
                GRID.episodes, EVAL_SEED, 150 if evaluation == "frozen" else 2_000,
                name=cell.agent, run=cell.seed,
            )  # fmt: skip
            stored = read_table(cell_file(tmp_path, cell, evaluation))
            pd.testing.assert_frame_equal(stored, read_table_roundtrip(direct, tmp_path))


def read_table_roundtrip(table: pd.DataFrame, tmp_path) -> pd.DataFrame:
    """``table`` as it reads back from a file (the stored tables' dtypes)."""
    write_table(table, tmp_path / "roundtrip.csv")
    return read_table(tmp_path / "roundtrip.csv")


def test_a_rerun_evaluates_only_what_is_missing(tmp_path, evaluations, monkeypatch):
    _run(tmp_path)
    first, second = GRID.cells()[0], GRID.cells()[-1]
    kept = cell_file(tmp_path, first, "frozen").read_bytes()
    cell_file(tmp_path, first, "frozen").unlink()
    cell_file(tmp_path, second, "best").unlink()
    yardstick_file(tmp_path, "random", 50).unlink()
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "cells").glob("*.csv")}
    evaluations.clear()

    def no_training(*args, **kwargs):
        raise AssertionError("a trained cell was trained again")

    monkeypatch.setattr(reproduce, "train_agent", no_training)
    said: list[str] = []
    _run(tmp_path, say=said.append)
    assert sorted(evaluations) == sorted(
        [(first.agent, 150), (second.agent, 2_000), ("random", 2_000)]
    )
    assert said[0].startswith("running 2 of 4 cells")
    assert cell_file(tmp_path, first, "frozen").read_bytes() == kept  # the same lifetimes
    assert all(p.stat().st_mtime_ns == stamp for p, stamp in stamps.items())  # the rest kept
    evaluations.clear()
    _run(tmp_path)
    assert evaluations == []  # every cell is done


def test_a_missing_best_checkpoint_is_said_and_skipped(tmp_path, evaluations):
    _run(tmp_path)
    cell = GRID.cells()[1]
    cell_file(tmp_path, cell, "best").unlink()
    (tmp_path / "runs" / cell.name / "agent_best.npz").unlink()
    evaluations.clear()
    said: list[str] = []
    report = _run(tmp_path, say=said.append)
    assert evaluations == []  # the cell counts as done: there is nothing left to evaluate
    assert f"no best checkpoint for 1 of 4 cells (e.g. {tmp_path / 'runs' / cell.name}" in said[0]
    assert report["cells_without_best"] == [cell.name]
    best = read_table(tmp_path / "lifetimes_best.csv")
    assert len(best) == 3 * GRID.episodes and cell.agent in set(best["agent"])  # the other one
    assert not ((best["agent"] == cell.agent) & (best["horizon"] == cell.horizon)).any()


def test_shipped_checkpoints_without_a_best_file_are_evaluated_plastic_and_frozen(
    tmp_path, monkeypatch
):
    shipped = tmp_path / "shipped"  # the shipped mean checkpoint, without its best beside it
    shipped.mkdir()
    for name in ("ann-oja-ff-h800-s0.npz", "MANIFEST.json"):
        shutil.copyfile(shipped_checkpoints() / name, shipped / name)
    monkeypatch.setattr("timegen.baselines.reproduce.shipped_checkpoints", lambda: shipped)
    exp = replace(CARTPOLE_SHIPPED, kinds=("ann-oja",), topologies=("ff",), horizons=(800,),
                  seeds=(0,), episodes=1, max_lifetime=25_000, frozen_max_lifetime=20_000,
                  yardstick_episodes=2)  # fmt: skip
    said: list[str] = []
    report = _run(tmp_path, exp, said.append)
    assert any(line.startswith("no best checkpoint for 1 of 1 cells") for line in said)
    (row,) = report["plasticity"]
    # ann-oja-ff-h800-s0 falls after 18,698 steps plastic; frozen it balances to the cap
    assert (row["plastic_median_lifespan"], row["frozen_median_lifespan"]) == (18_698, 20_000)
    assert row["plastic_over_frozen"] == pytest.approx(18_698 / 20_000)
    assert row["frozen_censored"] == 1.0 and row["plastic_censored"] == 0.0
    assert report["best"] == [] and len(read_table(tmp_path / "lifetimes_best.csv")) == 0


def test_yardstick_seeds_are_their_own_at_every_horizon(tmp_path):
    _run(tmp_path)
    table = read_table(tmp_path / "lifetimes.csv")
    agents = reproduce.configurations(table)
    seen: dict[int, set[int]] = {}
    for name in BASELINE_AGENTS:
        for h in GRID.horizons:
            rows = table[(table["agent"] == name) & (table["horizon"] == h)]
            assert list(rows["seed"]) == list(yardstick_seeds(h, GRID.yardstick_episodes))
            assert list(rows["run"]) == list(range(GRID.yardstick_episodes))  # each its own unit
            seen.setdefault(h, set()).update(rows["seed"])
    assert not seen[50] & seen[100]
    assert not (seen[50] | seen[100]) & set(agents["seed"])
    assert set(agents["seed"]) == set(range(EVAL_SEED, EVAL_SEED + GRID.episodes))


def test_yardstick_seed_ranges_never_meet():
    assert yardstick_seeds(100, 20) == range(2_100_000, 2_100_020)
    horizons = CARTPOLE.horizons + reproduce.ANT.horizons
    ranges = [set(yardstick_seeds(h, 1_000)) for h in horizons]  # the longest allowed
    assert sum(map(len, ranges)) == len(set().union(*ranges))
    agents = set(range(EVAL_SEED, EVAL_SEED + CARTPOLE.episodes))
    assert not agents & set().union(*ranges)
    with pytest.raises(ValueError, match="yardstick_episodes must be 1 to 1000"):
        yardstick_seeds(100, 1_001)


def test_yardsticks_act_in_a_discrete_space():
    space = gym.spaces.Discrete(2)
    static = YardstickAgent("static", space)
    static.reset(0)
    assert [static.act(None) for _ in range(3)] == [0, 0, 0]
    random = YardstickAgent("random", space)
    random.reset(5)
    actions = [int(random.act(None)) for _ in range(50)]
    random.reset(5)
    assert [int(random.act(None)) for _ in range(50)] == actions  # seeded per lifetime
    assert set(actions) == {0, 1}
    box = YardstickAgent("static", gym.spaces.Box(-1.0, 3.0, (2,), np.float32))
    np.testing.assert_array_equal(box.act(None), [1.0, 1.0])


def _lifetimes(agent: str, lifespans: list[list[int]], cap: int, **extra) -> list[dict]:
    """One row per lifetime, ``lifespans[run][episode]``, censored at ``cap``."""
    return [
        lifetime_row(agent, 100, life, censored=life >= cap, run=run, episode=e,
                     max_lifetime=cap, **extra)
        for run, lives in enumerate(lifespans) for e, life in enumerate(lives)
    ]  # fmt: skip


def test_the_plasticity_table_pairs_lifetimes_and_compares_at_the_common_cap():
    plastic = make_table(
        _lifetimes("a", [[100, 300], [200, 400]], 10_000_000)
        + _lifetimes("b", [[5_000, 5_000], [5_000, 5_000]], 10_000_000)
    )
    frozen = make_table(
        _lifetimes("a", [[50, 150], [100, 200]], 1_000)
        + _lifetimes("b", [[1_000, 1_000], [1_000, 1_000]], 1_000)
        + _lifetimes("c", [[7, 7]], 1_000)  # no plastic twin: not compared
    )
    table = controls.comparison(plastic, frozen, ("plastic", "frozen"))
    assert list(zip(table["agent"], table["horizon"], strict=True)) == [("a", 100), ("b", 100)]
    a, b = table.to_dict("records")
    # a: medians of 100, 300, 200, 400 and of 50, 150, 100, 200
    assert (a["plastic_median_lifespan"], a["frozen_median_lifespan"]) == (250, 125)
    assert a["plastic_over_frozen"] == 2.0 and (a["cells"], a["lifetimes"]) == (2, 4)
    assert a["plastic_over_frozen_low"] <= 2.0 <= a["plastic_over_frozen_high"]
    # b: 5,000 plastic against 1,000 censored frozen; at the common cap of 1,000: equal
    assert (b["plastic_median_lifespan"], b["frozen_median_lifespan"]) == (5_000, 1_000)
    assert b["plastic_over_frozen"] == 1.0
    assert (b["plastic_censored"], b["frozen_censored"]) == (0.0, 1.0)
    assert (b["plastic_cap"], b["frozen_cap"]) == (10_000_000, 1_000)
    assert "| `a` | 100 | 2 (4) | 250 [" in controls.markdown(table, ("plastic", "frozen"))
