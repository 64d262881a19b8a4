"""Why a lifetime ended: the end column's vocabulary and its rules."""

import numpy as np

from timegen.ends import count_ends, end_of, ends_of, truncation_end


def test_truncation_ends_at_the_horizon_or_at_the_cap():
    assert truncation_end(400) == "horizon"
    assert truncation_end(None) == "max_lifetime"


def test_termination_wins_over_a_truncation_on_the_same_step():
    assert end_of(True, True, "pole_angle", "horizon") == "pole_angle"
    assert end_of(False, True, "pole_angle", "horizon") == "horizon"
    assert end_of(False, False, "pole_angle", "horizon") == ""


def test_ends_of_arrays_is_end_of_each():
    terminated = np.array([True, True, False, False])
    truncated = np.array([False, True, True, False])
    causes = np.array(["pole_angle", "cart_position", "pole_angle", "x"], dtype=object)
    truncations = np.array(["horizon", "horizon", "max_lifetime", "horizon"], dtype=object)
    assert ends_of(terminated, truncated, causes, truncations).tolist() == [
        "pole_angle", "cart_position", "max_lifetime", "",
    ]  # fmt: skip
    assert ends_of(terminated[:1], truncated[:1], "unhealthy", "horizon").tolist() == ["unhealthy"]


def test_count_ends_most_frequent_first_and_unknown_named():
    counts = count_ends(["pole_angle", "", "cart_position", "pole_angle", "", "error"])
    assert counts == {"pole_angle": 2, "unknown": 2, "cart_position": 1, "error": 1}
    assert list(counts) == ["pole_angle", "unknown", "cart_position", "error"]
    assert count_ends([]) == {}
