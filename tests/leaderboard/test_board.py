"""Builds of small boards: only complete submissions are ranked (the others are listed with
what they lack), a failed rebuild keeps the previous result on the board and marks it, and a
build says what it is doing."""

import json
import shutil
from pathlib import Path

import pytest

from tests.test_leaderboard import (
    CARTPOLE,
    EXAMPLE_AGENTS,
    REFERENCES,
    SCRIPTED,
    THIRD_PARTY,
    TINY,
    balancer,
    make_board,
    write_submission,
)
from timegen import scoring
from timegen.cli import main
from timegen.leaderboard import build, rank, read_results
from timegen.tasks import get_task


def partial_balancer(folder: Path) -> Path:
    """The balancer at horizon 100 only (TINY's protocol has 100 and 200)."""
    agent = (
        'entry_point = "linear_controller:make_agent"\npath = "../agents"\n'
        "kwargs = { gains = [0.5, 1.0, 10.0, 2.0] }"
    )
    return write_submission(folder, "partial", agent, '"100" = []')


def test_an_incomplete_submission_is_listed_with_what_it_lacks_and_not_ranked(tmp_path, capsys):
    subs = tmp_path / "submissions"
    subs.mkdir()
    shutil.copytree(EXAMPLE_AGENTS, tmp_path / "agents")
    balancer(subs, "complete")
    partial_balancer(subs)
    report = build(tmp_path, protocols=TINY, progress=True, log=print)
    assert report.ok, report.problems
    assert sorted(report.names("scored")) == ["complete", "partial"]
    assert [e.name for _, e in rank(report.entries)[CARTPOLE]] == ["complete"]
    (partial,) = [e for e in report.entries if e.name == "partial"]
    assert partial.missing == ("H = 200: no runs",) and not partial.ranked
    for e in report.entries:  # the headline the table ranks by is the task's own
        assert tuple(e.summary["headline"]) == get_task(CARTPOLE).headline

    readme = (tmp_path / "README.md").read_text()
    incomplete = readme.split("## Incomplete submissions")[1]
    assert "[partial](submissions/partial.toml) (timegen/CartPole-v1): H = 200: no runs" in (
        incomplete
    )
    assert "[partial]" not in readme.split("## Incomplete submissions")[0]
    page = (tmp_path / "index.html").read_text()
    assert 'id="incomplete"' in page and page.count("<tr data-submission=") == 1
    csv = read_results(tmp_path / "results.csv").set_index("submission")
    assert csv.loc["partial", "status"] == "incomplete" and csv.loc["complete", "status"] == "ok"
    assert csv.loc["partial", "missing"] == "H = 200: no runs"

    out = capsys.readouterr()
    assert "reading 2 submission files" in out.out and "scoring partial" in out.out
    assert "drawing the figures of 1 task" in out.out
    assert "leaderboard: 100%" in out.err and "3/3" in out.err  # one bar over the 3 runs


def kept_board(tmp_path: Path, monkeypatch) -> tuple[Path, dict[str, str]]:
    """A built board whose next rebuild fails for two entries: ``ref-ann-oja``'s file is
    invalid (a checkpoint went missing) and the balancer's rescoring raises."""
    root = make_board(tmp_path)
    build(root, protocols=TINY, figures=False)
    before = {p.name: (p / "summary.json").read_text() for p in (root / "results").glob("*/")}
    (root / "submissions" / "ckpt" / "ann-oja-h200.npz").unlink()
    with (root / "agents" / "linear_controller.py").open("a") as code:
        code.write("\n# changed: stale (the cache keys by content)\n")

    def broken(*args, **kwargs):
        raise RuntimeError("the machine ran out of disk")

    monkeypatch.setattr(scoring, "score_submission", broken)
    return root, before


def test_a_failed_rebuild_keeps_the_previous_result_on_the_board_marked(tmp_path, monkeypatch):
    root, before = kept_board(tmp_path, monkeypatch)
    report = build(root, protocols=TINY, figures=False)
    assert not report.ok
    states = {e.name: e.state for e in report.entries}
    assert states == {
        "ref-snn-stdp": "ok",
        "ref-ann-oja": "failed-kept",
        THIRD_PARTY: "failed-kept",
    }
    ranked = [e.name for _, e in rank(report.entries)[CARTPOLE]]
    assert sorted(ranked) == sorted([*REFERENCES, THIRD_PARTY])  # nobody vanished
    after = {p.name: (p / "summary.json").read_text() for p in (root / "results").glob("*/")}
    assert after == before

    readme = (root / "README.md").read_text()
    assert readme.count(" †](submissions/") == 2
    assert f"† {THIRD_PARTY}: the latest rebuild failed" in readme
    problems = readme.split("## Not ranked")[1]
    assert "ann-oja-h200.npz" in problems and "ran out of disk" in problems
    assert "(the previous result is kept)" in problems  # the rescoring that raised
    assert "ref-ann-oja.toml: its result scored on 20" in problems  # the invalid file
    csv = read_results(root / "results.csv").set_index("submission")
    assert csv.loc[THIRD_PARTY, "status"] == "failed-kept"
    previous = json.loads(before[THIRD_PARTY])["headline"]["indefinite_fraction"]["value"]
    assert csv.loc[THIRD_PARTY, "indefinite_fraction"] == previous
    assert "ran out of disk" in csv.loc[THIRD_PARTY, "error"]

    monkeypatch.undo()
    again = build(root, protocols=TINY, figures=False)
    assert {e.name: e.state for e in again.entries}[THIRD_PARTY] == "ok"  # rescored now


def test_an_agent_that_now_misbehaves_keeps_its_previous_result(tmp_path):
    root = make_board(tmp_path)
    shutil.copytree(SCRIPTED, root / "scripted", ignore=shutil.ignore_patterns("__pycache__"))
    build(root, protocols=TINY, figures=False)
    table = (root / "results" / THIRD_PARTY / "lifetimes.csv").read_text()
    broken = 'entry_point = "scripted_agents:misbehaving"\npath = "../scripted"\n'
    broken += 'kwargs = { what = "raise", at = 5 }'
    write_submission(root / "submissions", THIRD_PARTY, broken, '"100" = []\n"200" = []')
    report = build(root, protocols=TINY, figures=False)
    (entry,) = [e for e in report.entries if e.name == THIRD_PARTY]
    assert entry.state == "failed-kept" and "step 5" in entry.error
    assert (root / "results" / THIRD_PARTY / "lifetimes.csv").read_text() == table


@pytest.mark.parametrize("progress", [False, True])
def test_the_build_command_says_what_it_does_and_how_long_it_took(tmp_path, capsys, progress):
    (tmp_path / "submissions").mkdir()
    balancer(tmp_path / "submissions", "nowhere", env_id="timegen/NoSuchTask-v0")
    argv = ["leaderboard", "build", "--root", str(tmp_path)] + (
        [] if progress else ["--no-progress"]
    )
    assert main(argv) == 1
    out = capsys.readouterr()
    assert "reading 1 submission files" in out.err and "writing README.md" in out.err
    assert "(wall time " in out.out
    assert ("leaderboard:" in out.err) == progress
