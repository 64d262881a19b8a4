"""Counting a lifetime as it runs: the one counter behind the scalar and vector recorders."""

import numpy as np
import pytest

from timegen.horizon import NO_HORIZON
from timegen.recording import LifetimeCounters, count_step
from timegen.windows import checkpoint_steps


@pytest.mark.parametrize("python", [True, False])
def test_counting_a_known_lifetime_gives_its_record(python):
    """Gains 1, 2, 3, ... (C(t) = t (t + 1) / 2) for 12 steps at H = 4."""
    counts = LifetimeCounters([4, None], limit=100, python=python)
    for step in range(1, 13):
        for i in (0, 1):
            count_step(i, step, float(step), *counts.arguments)
    record = counts.record(0, 12, terminated=True, truncated=False)
    expected = checkpoint_steps(100, 4)
    expected = expected[expected <= 12]
    assert record["checkpoint_steps"].tolist() == expected.tolist()  # 12 is a sample (3·H)
    assert record["checkpoint_returns"].tolist() == (expected * (expected + 1) / 2).tolist()
    assert (record["total_return"], record["return_within_h"]) == (78.0, 10.0)
    assert record["return_beyond_h"] == 68.0 and not record["censored"]
    unsplit = counts.record(1, 12, terminated=False, truncated=True)
    assert unsplit["censored"] and unsplit["return_within_h"] == 78.0
    assert unsplit["checkpoint_steps"].tolist()[-1] == 12


def test_reset_starts_one_lifetime_again():
    counts = LifetimeCounters([2, 2], limit=10)
    for step in (1, 2, 3):
        for i in (0, 1):
            count_step(i, step, 1.0, *counts.arguments)
    counts.reset([1])
    assert counts.total.tolist() == [3.0, 0.0] and counts.taken.tolist()[1] == 0
    count_step(1, 1, 5.0, *counts.arguments)
    assert counts.record(1, 1, True, False)["checkpoint_returns"].tolist() == [5.0]


def test_schedules_end_with_a_step_never_reached():
    counts = LifetimeCounters([None], limit=10)
    assert counts.schedule[0, -1] == 0 and counts.horizon.tolist() == [NO_HORIZON]
    for step in range(1, 11):
        count_step(0, step, 1.0, *counts.arguments)
    assert counts.taken[0] == checkpoint_steps(10).size  # every sample taken, none beyond


def test_records_of_a_vector_env_are_none_where_no_lifetime_ended():
    counts = LifetimeCounters([3, 3, 3], limit=10)
    for i in range(3):
        count_step(i, 1, 1.0, *counts.arguments)
    ended = np.array([False, True, False])
    why = np.array(["a", "b", "c"], dtype=object)
    out = counts.records(ended, np.array([1, 1, 1]), np.array([False, True, False]),
                         np.zeros(3, bool), why)  # fmt: skip
    assert out[0] is None and out[2] is None
    assert out[1]["lifespan"] == 1 and out[1]["terminated"] and out[1]["end"] == "b"
