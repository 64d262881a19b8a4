"""Regression guard: every kernel's speed, as a ratio to the naive loop on one thread in CPU
time (``tests/kernel_speed.py``), stays above half the ratio recorded in ``RECORDED``.

Half is generous against noise (repeated runs on a busy 2-core machine vary by about a
fifth since each ratio is the median of naive and kernel rounds timed back to back); a
kernel that lost half its speed fails here instead of going unnoticed. The ratios were
recorded again when the machine changed (Intel to Zen 5, where the naive loop is
relatively faster: the same kernels at 49ccdbd measured 0.46–0.96 of the Intel ratios in
one run, and the old single naive measurement moved every ratio by up to ×1.7 between runs).
Re-record with ``pytest benchmarks/test_agents.py -k kernel_ratios --benchmark-enable -s``
after a change that is meant to make a kernel faster or slower.
"""

import pytest

from tests.kernel_speed import CASES, ratios

RECORDED = {  # 2026-12-25, Zen 5 VM, SNNs at the reference front end: the lowest of 3 quiet
    # and 2 busy (both cores loaded) measurements, each the median of 5 interleaved rounds
    "latency ann-hebbian ff": 38,
    "latency ann-oja ff": 29,
    "latency ann-abcd ff": 35,
    "latency snn-stdp ff": 26,
    "latency snn-oja ff": 18,
    "latency snn-abcd ff": 20,
    "throughput ann-oja ff P=64": 75,
    "throughput snn-stdp ff P=64": 15,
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
