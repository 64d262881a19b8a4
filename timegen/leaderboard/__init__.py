"""The leaderboard: submissions in, ranked tables, figures and a static web page out.

:func:`build` reads ``ROOT/submissions/*.toml`` (the format of :mod:`timegen.submission`),
scores every submission whose result is missing or stale, and writes into ``ROOT``:

- ``results/<name>/``: ``lifetimes.csv`` and ``summary.json`` (the raw material) and the
  submission's own figures; ``summary.json`` carries a ``leaderboard`` record with the
  cache key and the scoring time;
- ``results/MANIFEST.json``: what the build wrote (:mod:`.evidence`): per entry its cache
  key, content key, protocol and the SHA-256 of its lifetimes; the board believes only
  lifetimes it vouches for and computes every summary again from them;
- ``results.csv``: one row per submission × task with the headline metrics and 95% CIs;
- ``README.md``: per task a table ranked by the task's headline metrics (on a reward task
  the entries that live to H first, :mod:`.ranking`), with CIs and what they resample, links
  to each entry's submission file and results, its description, each reference entry's
  frozen twin (the Twin column), why its lifetimes ended (when the results count it), the
  protocol, and captioned figures; then the incomplete submissions and the problems;
- ``plots/*.png``: per task, lifespan vs training horizon and the survival of the ratio the
  table ranks by (lifespan tasks), reward over time (reward tasks);
- ``index.html``: the same, tables sortable by clicking a column header; no network needed.

The package, one job per module: :mod:`.load` (submission files), :mod:`.board` (cache keys,
scoring, keeping what a failure did not replace, writing), :mod:`.evidence` (the manifest and
the checks a stored result passes before it is used), :mod:`.pull_request` (what a pull
request may not change), :mod:`.ranking` (who is ranked
and in which order, and that rule in words), :mod:`.results_csv`, :mod:`.columns` (what the
tables show), :mod:`.figures`, :mod:`.readme` (README.md), :mod:`.page` (index.html, with
``static/board.css`` and ``static/board.js``).
"""

from __future__ import annotations

from .board import build, cache_key, cached_summary, score_entry
from .columns import fmt, fmt_estimate
from .entry import BuildReport, Entry, metric
from .load import load_all, names_to_keep, requirements, submission_files, validate
from .page import render_html
from .ranking import rank, ranking_rule
from .readme import render_markdown
from .results_csv import read_results, results_frame, write_csv

__all__ = [
    "BuildReport",
    "Entry",
    "build",
    "cache_key",
    "cached_summary",
    "fmt",
    "fmt_estimate",
    "load_all",
    "metric",
    "names_to_keep",
    "rank",
    "ranking_rule",
    "read_results",
    "render_html",
    "render_markdown",
    "requirements",
    "results_frame",
    "score_entry",
    "submission_files",
    "validate",
    "write_csv",
]
