"""Horizon semantics: validation of ``horizon`` and ``max_lifetime``."""

import numpy as np
import pytest

from timegen.horizon import DEFAULT_MAX_LIFETIME, check_horizon, check_max_lifetime, step_limit


@pytest.mark.parametrize("value", [1, 7, 10_000_000, np.int64(5)])
def test_positive_ints_are_horizons(value):
    assert check_horizon(value) == int(value)


def test_none_is_uncapped():
    assert check_horizon(None) is None
    assert step_limit(None, 123) == 123
    assert step_limit(50, 123) == 50


@pytest.mark.parametrize(
    ("value", "error"),
    [
        (0, ValueError),
        (-3, ValueError),
        (2.5, TypeError),
        (400.0, TypeError),
        ("400", TypeError),
        (True, TypeError),
    ],
)
def test_bad_horizon_names_horizon_and_what_is_allowed(value, error):
    with pytest.raises(error, match=r"horizon must be a positive int .* or None"):
        check_horizon(value)


@pytest.mark.parametrize(
    ("value", "error"),
    [(0, ValueError), (-1, ValueError), (1e7, TypeError), ("10", TypeError), (None, TypeError)],
)
def test_bad_max_lifetime_names_max_lifetime(value, error):
    with pytest.raises(error, match="max_lifetime must be a positive int"):
        check_max_lifetime(value)


def test_default_max_lifetime_is_ten_million():
    assert DEFAULT_MAX_LIFETIME == 10_000_000
    assert check_max_lifetime(DEFAULT_MAX_LIFETIME) == 10_000_000
