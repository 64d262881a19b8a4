"""The lifetimes table: round trips, the one record format, the one row producer."""

import numpy as np
import pandas as pd
import pytest

from timegen.lifetimes import (
    COLUMNS,
    IDENTITY_COLUMNS,
    decode_series,
    lifetime_record,
    make_table,
    read_table,
    row_from_record,
    unit_reward_record,
    write_table,
)

IDENTITY = {"agent": "a", "env_id": "timegen/CartPole-v1", "horizon": 5, "run": 0, "seed": 3,
            "episode": 1, "max_lifetime": 100}  # fmt: skip


def test_unit_reward_record_of_lifespan_7_at_horizon_5():
    """By hand: C(t) = t; log steps 1..6, grid every max(1, 5 // 10) = 1 step: 1..7 sampled."""
    record = unit_reward_record(7, 5, "terminated", "pole_angle")
    assert {k: record[k] for k in ("lifespan", "terminated", "censored")} == {
        "lifespan": 7,
        "terminated": True,
        "censored": False,
    }
    assert (record["total_return"], record["return_within_h"], record["return_beyond_h"]) == (
        7.0,
        5.0,
        2.0,
    )
    assert record["checkpoint_steps"].tolist() == [1, 2, 3, 4, 5, 6, 7]
    assert record["checkpoint_returns"].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    assert "diverged" not in record


@pytest.mark.parametrize(
    ("ending", "cause", "flags", "end"),
    [
        ("terminated", "cart_position", (True, False, False, -1), "cart_position"),
        ("censored", "", (False, True, False, -1), "max_lifetime"),
        ("diverged", "", (False, False, True, 7), "diverged"),
    ],
)
def test_unit_reward_row_for_each_ending(ending, cause, flags, end):
    row = row_from_record(unit_reward_record(7, 5, ending, cause), **IDENTITY)
    assert (row["terminated"], row["censored"], row["diverged"], row["diverged_at"]) == flags
    assert row["end"] == end
    assert row["checkpoint_steps"] == "[1, 2, 3, 4, 5, 6, 7]"
    assert (row["return_within_h"], row["return_beyond_h"]) == (5.0, 2.0)


def test_unit_reward_record_shorter_than_the_horizon_samples_its_last_step():
    """Lifespan 12 at H = 100: log steps 1, 2, 3, 4, 5, 6, 8, 10 and the grid's 10, then 12."""
    record = unit_reward_record(12, 100, "terminated", "pole_angle")
    assert record["checkpoint_steps"].tolist() == [1, 2, 3, 4, 5, 6, 8, 10, 12]
    assert (record["return_within_h"], record["return_beyond_h"]) == (12.0, 0.0)


def test_unit_reward_record_rejects_an_unknown_ending():
    with pytest.raises(ValueError, match="ending must be"):
        unit_reward_record(7, 5, "failed")


@pytest.mark.parametrize(("ending", "cause"), [("terminated", ""), ("censored", "pole_angle")])
def test_unit_reward_record_needs_the_cause_of_a_termination_and_only_of_one(ending, cause):
    with pytest.raises(ValueError, match="a terminated lifetime needs its cause"):
        unit_reward_record(7, 5, ending, cause)


def test_lifetime_record_keeps_its_end_and_row_from_record_defaults_it_to_unknown():
    steps, returns = np.array([1, 0]), np.array([1.0, 0.0])
    record = lifetime_record(1, True, False, 1.0, 0.0, 5, steps, returns, 1, "pole_angle")
    assert record["end"] == "pole_angle"
    assert row_from_record(record, **IDENTITY)["end"] == "pole_angle"
    unknown = {k: v for k, v in record.items() if k != "end"}
    assert row_from_record(unknown, **IDENTITY)["end"] == ""


def test_lifetime_record_splits_at_the_horizon_and_appends_the_last_step():
    steps = np.array([1, 2, 4, 0])
    returns = np.array([0.5, 1.5, 2.0, 0.0])
    record = lifetime_record(5, False, True, 2.25, 1.5, 2, steps, returns, taken=3)
    assert record["censored"] and not record["terminated"]
    assert (record["return_within_h"], record["return_beyond_h"]) == (1.5, 0.75)
    assert record["checkpoint_steps"].tolist() == [1, 2, 4, 5]
    assert record["checkpoint_returns"].tolist() == [0.5, 1.5, 2.0, 2.25]
    unsplit = lifetime_record(4, True, False, 2.0, 0.0, None, steps, returns, taken=3)
    assert (unsplit["return_within_h"], unsplit["return_beyond_h"]) == (2.0, 0.0)
    assert unsplit["checkpoint_steps"].tolist() == [1, 2, 4]  # step 4 was a sample


def test_row_from_record_fills_defaults_and_encodes_checkpoints():
    row = row_from_record(unit_reward_record(7, 5, "censored"), **IDENTITY)
    assert set(row) == set(COLUMNS)
    assert (row["perturbation"], row["perturbed_at"], row["error"]) == ("", -1, "")
    assert decode_series(row["checkpoint_returns"]).tolist() == [1, 2, 3, 4, 5, 6, 7]


def test_row_from_record_names_what_is_wrong():
    record = unit_reward_record(7, 5, "censored")
    with pytest.raises(TypeError, match=r"missing \['seed'\]"):
        row_from_record(record, **{k: v for k, v in IDENTITY.items() if k != "seed"})
    with pytest.raises(TypeError, match=r"not identity columns \['colour'\]"):
        row_from_record(record, **IDENTITY, colour="red")
    with pytest.raises(ValueError, match=r"lacks \['return_within_h'\]"):
        row_from_record({k: v for k, v in record.items() if k != "return_within_h"}, **IDENTITY)
    with pytest.raises(ValueError, match=r"horizon 7, but the row says .* horizon 5"):
        row_from_record({**record, "horizon": 7}, **IDENTITY)


def test_write_then_read_is_the_same_table(tmp_path):
    rows = [
        row_from_record(unit_reward_record(7, 5, "terminated", "pole_angle"), **IDENTITY),
        row_from_record(
            {
                **unit_reward_record(30, 5, "censored"),
                "perturbation": "pole_mass:scale=2@2H",
                "perturbed_at": 10,
            },
            **{**IDENTITY, "episode": 2, "seed": 4},
        ),
        {**row_from_record(unit_reward_record(3, 5, "diverged"), **IDENTITY), "error": "boom"},
    ]
    table = make_table(rows)
    write_table(table, tmp_path / "lifetimes.csv")
    again = read_table(tmp_path / "lifetimes.csv")
    pd.testing.assert_frame_equal(again, table)
    assert list(again.columns) == list(COLUMNS)
    assert again["perturbation"].tolist() == ["", "pole_mass:scale=2@2H", ""]
    assert again["error"].tolist() == ["", "", "boom"]
    assert again["diverged_at"].tolist() == [-1, -1, 3]
    assert again["end"].tolist() == ["pole_angle", "max_lifetime", "diverged"]


def test_a_table_written_before_the_end_column_reads_back_with_unknown_ends(tmp_path):
    table = make_table([row_from_record(unit_reward_record(7, 5, "censored"), **IDENTITY)])
    table.drop(columns=["end"]).to_csv(tmp_path / "old.csv", index=False)
    assert read_table(tmp_path / "old.csv")["end"].tolist() == [""]


def test_a_table_written_before_the_perturbation_columns_reads_back(tmp_path):
    table = make_table(
        [row_from_record(unit_reward_record(7, 5, "terminated", "pole_angle"), **IDENTITY)]
    )
    table.drop(columns=["perturbation", "perturbed_at"]).to_csv(tmp_path / "old.csv", index=False)
    again = read_table(tmp_path / "old.csv")
    assert (again["perturbation"].tolist(), again["perturbed_at"].tolist()) == ([""], [-1])


def test_read_table_refuses_a_file_that_is_not_a_table(tmp_path):
    pd.DataFrame({"agent": ["a"]}).to_csv(tmp_path / "other.csv", index=False)
    with pytest.raises(ValueError, match="not a lifetimes table, missing column"):
        read_table(tmp_path / "other.csv")


def test_make_table_checks_columns_and_keeps_empty_tables_typed():
    with pytest.raises(ValueError, match="lack column"):
        make_table([{"agent": "a"}])
    empty = make_table([])
    assert list(empty.columns) == list(COLUMNS) and empty["lifespan"].dtype == np.int64
    assert set(IDENTITY_COLUMNS) < set(COLUMNS)


def test_read_table_can_decode_the_series_columns(tmp_path):
    row = row_from_record(unit_reward_record(7, 5, "terminated", "pole_angle"), **IDENTITY)
    write_table(make_table([row]), tmp_path / "t.csv")
    assert isinstance(read_table(tmp_path / "t.csv")["checkpoint_steps"][0], str)
    steps = read_table(tmp_path / "t.csv", decode=True)["checkpoint_steps"][0]
    assert steps.dtype == np.float64 and steps[-1] == 7
