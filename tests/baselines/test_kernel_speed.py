"""Regression guard: every kernel's speed, as a ratio to the naive loop on one thread in CPU
time (``tests/kernel_speed.py``), stays above half the ratio recorded in ``RECORDED``.

Half is generous against noise (repeated runs on a busy 2-core machine vary by about a
quarter); a kernel that lost half its speed fails here instead of going unnoticed.
Re-record with ``pytest benchmarks/test_agents.py -k kernel_ratios --benchmark-enable -s``
after a change that is meant to make a kernel faster or slower.
"""

import pytest

from tests.kernel_speed import CASES, ratios

RECORDED = {  # 2026-12-21 on this 2-core VM: the lower of a busy and a quiet measurement
    "latency ann-hebbian ff": 59,
    "latency ann-oja ff": 48,
    "latency ann-abcd ff": 61,
    "latency snn-stdp ff": 40,
    "latency snn-oja ff": 32,
    "latency snn-abcd ff": 34,
    "throughput ann-oja ff P=64": 78,
    "throughput snn-stdp ff P=64": 21,
}


def test_every_case_is_recorded():
    assert set(RECORDED) == set(CASES)


@pytest.fixture(scope="module")
def measured() -> dict[str, float]:
    return ratios(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_kernel_is_not_far_below_its_recorded_speed(measured, name):
    assert measured[name] >= RECORDED[name] / 2, (
        f"{name}: x{measured[name]:.1f} the naive loop, below half of the recorded "
        f"x{RECORDED[name]} (a kernel regression, or re-record after an intended change)"
    )
