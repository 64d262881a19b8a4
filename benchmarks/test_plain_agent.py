"""A plain isolated agent over the full CartPole protocol against the same agent and env in
one process, quiet and with one more process spinning (issue 26, part 5).

Run: ``pytest benchmarks/test_plain_agent.py -s`` (a few minutes; the measurement is
``benchmarks/plain_agent.py``, which also runs as a script). Targets: x0.7 quiet, x0.5 busy.
"""

from __future__ import annotations

import pytest

from benchmarks.plain_agent import run

TARGETS = {"quiet": 0.7, "busy": 0.5}
REPORT: list[str] = []


@pytest.fixture(scope="module", autouse=True)
def _report(end_of_run_section):
    end_of_run_section("timegen-plain-agent", "timegen plain agent (same run)", lambda _: REPORT)


def test_plain_agent_ratio_quiet_and_busy(rounds: int = 3):
    """The per-round ratios of ``timegen score``'s default executor, and the verdicts."""
    lines, results = run(rounds)
    for condition, target in TARGETS.items():
        ratio = sorted(results[condition]["score auto"])[rounds // 2]
        verdict = "OK" if ratio >= target else "BELOW"
        lines.append(f"{condition}: score auto x{ratio:.2f} (target x{target}: {verdict})")
    REPORT[:] = lines
    print("\n" + "\n".join(lines))
