"""timegen.baselines.run_directory: the history rows, log.csv, run.json checks and the files
written from a snapshot, with values computed here by hand (run_es itself: test_es.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from timegen.baselines.es import ESHyperParams, OpenES
from timegen.baselines.run_directory import (
    LOG_COLUMNS,
    History,
    RunDirectory,
    RunDirectoryError,
    Snapshot,
    check_run_directory,
    log_csv,
)

HEADER = ",".join(LOG_COLUMNS) + "\n"


def _history() -> History:
    history = History()
    history.append(np.array([1.0, 3.0, 2.0]), np.array([0.0, 1.0, 1.0]), 0.1, 0.5)
    history.append(np.array([2.0, 2.0, 2.0]), np.zeros(3), 0.09, 0.25)
    return history


def _snapshot(history: History) -> Snapshot:
    params, state = OpenES(2, ESHyperParams(population=4)).init(np.zeros(2), seed=0)
    return Snapshot(params, state, history.arrays())


def test_history_rows_by_hand():
    history = _history()
    assert history.columns == {
        "mean": [2.0, 2.0],
        "max": [3.0, 2.0],
        "min": [1.0, 2.0],
        "sigma": [0.1, 0.09],
        "seconds": [0.5, 0.25],
        "diverged": [2.0, 0.0],
        "tied": [0.0, 1.0],  # the second generation's candidates all scored 2
    }
    assert (history.ties, history.last("sigma")) == (1, 0.09)
    assert all(a.dtype == np.float64 for a in history.arrays().values())


def test_log_csv_rows_by_hand():
    history = _history().arrays()
    rows = ["0,2.0,3.0,1.0,0.1,0.500000,2,0\n", "1,2.0,2.0,2.0,0.09,0.250000,0,1\n"]
    assert log_csv(history).decode() == HEADER + "".join(rows)
    assert log_csv(history, start=1, header=False).decode() == rows[1]


def test_a_state_without_every_history_column_is_refused(tmp_path):
    arrays = {f"history_{k}": v for k, v in _history().arrays().items() if k != "tied"}
    with pytest.raises(RunDirectoryError, match=r"older timegen \(it lacks history_tied\)"):
        History.from_state(arrays, tmp_path / "es_state.npz")


def test_log_is_written_whole_then_appended_and_extras_are_throttled(tmp_path):
    seen = []
    directory = RunDirectory(tmp_path, lambda out, p, s: seen.append(out), extras_interval=60)
    history = History()
    history.append(np.array([1.0, 3.0, 2.0]), np.zeros(3), 0.1, 0.5)
    directory.save_derived(_snapshot(history), last=False)
    (tmp_path / "log.csv").write_text(HEADER + "kept\n")  # appends must keep what is there
    history.append(np.array([2.0, 2.0, 2.0]), np.zeros(3), 0.09, 0.25)
    directory.save_derived(_snapshot(history), last=False)
    assert (tmp_path / "log.csv").read_text() == HEADER + "kept\n1,2.0,2.0,2.0,0.09,0.250000,0,1\n"
    assert seen == [tmp_path]  # the second call came within extras_interval
    directory.save_derived(_snapshot(history), last=True)
    assert seen == [tmp_path, tmp_path]  # the last one is always written


def test_open_writes_run_json_and_resumes_exactly(tmp_path):
    identity = {"seed": 0, "problem": {"env": "x"}}
    directory = RunDirectory(tmp_path)
    assert directory.open(identity, resume=False) is None
    assert json.loads((tmp_path / "run.json").read_text()) == identity
    history = _history()
    snapshot = _snapshot(history)
    directory.save(snapshot, last=True)
    params, state, resumed = RunDirectory(tmp_path).open(identity, resume=True)
    np.testing.assert_array_equal(params.mean, snapshot.params.mean)
    assert (state.seed, state.generation, state.sigma) == (0, 0, 0.1)
    assert resumed.columns == history.columns
    assert not list(tmp_path.glob(".*.tmp"))


def test_the_run_json_check_names_each_difference(tmp_path):
    (tmp_path / "run.json").write_text(json.dumps({"seed": 0, "problem": {"env": "x"}}))
    with pytest.raises(RunDirectoryError, match="pass --resume"):
        check_run_directory(tmp_path, {"seed": 0, "problem": {"env": "x"}}, resume=False)
    with pytest.raises(RunDirectoryError) as error:
        check_run_directory(tmp_path, {"seed": 1, "problem": {}}, resume=True)
    assert "(problem.env only in the stored run; seed: stored 0, now 1)" in str(error.value)
    assert not check_run_directory(tmp_path / "new", {"seed": 0}, resume=False)
