"""Shared reporting for the pytest-benchmark suites.

A benchmark may set in ``benchmark.extra_info``:

- ``items``: work items per round (env steps, agent steps, ...), to report items/s;
- ``baseline``: the name of another benchmark in the same run (e.g.
  ``"test_gymnasium_vector_cartpole"``) and ``target``: the minimum speed-up wanted.

At the end of the run a table prints each benchmark's throughput and its speed-up over its
baseline, both measured in the same run: the ratio of throughputs (items/s) when both
declare ``items``, else the ratio of median times.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' fixtures (tests/)


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """Benchmarks run in one process: the test run's ``-n auto`` (pyproject's addopts,
    pytest-xdist) would make pytest-benchmark disable every benchmark."""
    if getattr(config.option, "numprocesses", None):
        config.option.numprocesses = 0


def _benchmarks(config):
    session = getattr(config, "_benchmarksession", None)
    if session is None:
        return []
    return [b for b in session.benchmarks if getattr(b, "stats", None) is not None]


def _median(bench) -> float:
    stats = bench.stats
    return getattr(stats, "stats", stats).median


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    benches = _benchmarks(config)
    if not benches:
        return
    by_name = {b.name: b for b in benches}
    terminalreporter.section("timegen benchmark ratios (same run)")
    for bench in benches:
        extra = bench.extra_info
        median = _median(bench)
        line = f"{bench.name:60s} median {median * 1e3:10.3f} ms"
        if "items" in extra:
            line += f"  {extra['items'] / median:14,.0f} items/s"
        base = by_name.get(extra.get("baseline", ""))
        if base is not None:
            ratio = _median(base) / median
            if "items" in extra and "items" in base.extra_info:  # throughput, not time
                ratio *= extra["items"] / base.extra_info["items"]
            target = extra.get("target")
            verdict = "" if target is None else ("  OK" if ratio >= target else "  BELOW TARGET")
            line += f"  x{ratio:7.2f} vs {base.name}"
            if target is not None:
                line += f" (target x{target}){verdict}"
        terminalreporter.write_line(line)


def throughputs(config) -> dict[str, tuple[float, dict]]:
    """Benchmark name -> (items/s from this run's median, its ``extra_info``)."""
    return {
        b.name: (b.extra_info["items"] / _median(b), b.extra_info)
        for b in _benchmarks(config)
        if "items" in b.extra_info
    }


@pytest.fixture(scope="session")
def end_of_run_section(request) -> Callable[[str, str, Callable], None]:
    """``add(name, title, lines)``: at the end of the run print ``lines(throughputs(config))``
    (a list of strings; nothing when empty) as a section titled ``title``, once per ``name``."""
    manager = request.config.pluginmanager

    def add(name: str, title: str, lines: Callable[[dict], list[str]]) -> None:
        if manager.has_plugin(name):
            return

        class _Section:
            def pytest_terminal_summary(self, terminalreporter, exitstatus, config):
                out = lines(throughputs(config))
                if out:
                    terminalreporter.section(title)
                    for line in out:
                        terminalreporter.write_line(line)

        manager.register(_Section(), name)

    return add
