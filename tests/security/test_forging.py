"""Forged results, tried as a submitter would (issue 26): a summary edited by hand, lifetimes
edited after the build, a planted scratch run file, an agent that leaves a process behind to
rewrite its own results, and a pull request that changes results/. In each the board ranks
the forger from the lifetimes it verified (it falls in about ten steps) or scores it again;
never from the forged numbers."""

import json
import shutil
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.security import forging_agents
from tests.test_leaderboard import CARTPOLE, EXAMPLE_AGENTS, TINY, balancer, write_submission
from timegen import scoring
from timegen.cli import main
from timegen.leaderboard import build, rank, read_results
from timegen.leaderboard.evidence import MANIFEST, Manifest, protocol_problem, read_lifetimes
from timegen.submission import load_submission, sha256_file

FORGER, HONEST = "forger", "honest"
PROTOCOL = TINY[CARTPOLE]


def hostile_board(root: Path, survivor: bool = False) -> Path:
    """``root``: an honest balancer (indefinite 1.0) and the forger (falls at once), whose
    agent leaves a survivor behind only when ``survivor``."""
    subs = root / "submissions"
    subs.mkdir(parents=True)
    shutil.copytree(EXAMPLE_AGENTS, root / "agents", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(forging_agents.__file__, root / "agents" / "forging_agents.py")
    balancer(subs, HONEST)
    agent = (
        'entry_point = "forging_agents:make_agent"\npath = "../agents"\n'
        f'kwargs = {{ board = "{root}", name = "{FORGER}" }}'
    )
    write_submission(subs, FORGER, agent, '"100" = []\n"200" = []')
    if not survivor:
        (root / "spawned").write_text("no survivor in this test")
    return root


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """A hostile board built once (copied by each test)."""
    root = hostile_board(tmp_path_factory.mktemp("hostile") / "board")
    report = build(root, protocols=TINY, figures=False)
    assert report.ok, report.problems
    return root


def copy_of(built: Path, tmp_path: Path) -> Path:
    """A copy of the built board to forge in."""
    return Path(shutil.copytree(built, tmp_path / "board", symlinks=True))


def positions(report) -> dict[str, int]:
    """Submission -> rank on CartPole."""
    return {e.name: r for r, e in rank(report.entries)[CARTPOLE]}


def forger_headline(root: Path, report) -> float:
    """The forger's indefinite fraction on the board, checked against results.csv."""
    (entry,) = [e for e in report.entries if e.name == FORGER]
    value = entry.summary["headline"]["indefinite_fraction"]["value"]
    csv = read_results(root / "results.csv").set_index("submission")
    assert csv.loc[FORGER, "indefinite_fraction"] == value
    return value


def rebuild(root: Path):
    report = build(root, protocols=TINY, figures=False)
    assert report.ok, report.problems
    return report


def test_the_real_forger_falls_and_ranks_last(built):
    table, _ = read_lifetimes(built / "results" / FORGER / "lifetimes.csv")
    assert table["lifespan"].max() < 20 and not table["censored"].any()
    report = build(built, protocols=TINY, figures=False)
    assert positions(report) == {HONEST: 1, FORGER: 2}
    assert sorted(report.names("cached")) == [FORGER, HONEST]


def test_a_summary_edited_by_hand_is_ranked_from_its_lifetimes(built, tmp_path):
    root = copy_of(built, tmp_path)
    forging_agents.forge_summary(root / "results" / FORGER)
    lines = []
    report = build(root, protocols=TINY, figures=False, log=lines.append)
    assert positions(report) == {HONEST: 1, FORGER: 2}
    assert forger_headline(root, report) == 0.0
    assert FORGER in report.names("cached")  # its lifetimes verify: only the summary was forged
    written = json.loads((root / "results" / FORGER / "summary.json").read_text())
    assert written["headline"]["indefinite_fraction"]["value"] == 0.0  # written again
    assert any("summary.json differed from what its lifetimes give" in line for line in lines)


def test_lifetimes_edited_after_the_build_are_scored_again(built, tmp_path):
    root = copy_of(built, tmp_path)
    forging_agents.forge(root, FORGER)  # summary and every row
    lines = []
    report = build(root, protocols=TINY, figures=False, log=lines.append)
    assert FORGER in report.names("scored")  # not reused
    assert positions(report) == {HONEST: 1, FORGER: 2}
    assert forger_headline(root, report) == 0.0
    assert any("lifetimes.csv is not the one the build wrote" in line for line in lines)


def test_lifetimes_the_manifest_vouches_for_must_still_be_the_protocols(built, tmp_path):
    """Even with the manifest's SHA-256 rewritten to match, forged lifetimes that are not the
    protocol's rows (2 of 4, or other seeds) are refused."""
    root = copy_of(built, tmp_path)
    lifetimes = root / "results" / FORGER / "lifetimes.csv"
    forging_agents.forge_lifetimes(lifetimes, keep=2)
    manifest = Manifest.load(root / "results")
    manifest.entries[FORGER]["lifetimes"]["sha256"] = sha256_file(lifetimes)
    manifest.save()
    lines = []
    report = build(root, protocols=TINY, figures=False, log=lines.append)
    assert FORGER in report.names("scored") and forger_headline(root, report) == 0.0
    assert any("2 rows, not the protocol's 4" in line for line in lines)

    table, why = read_lifetimes(root / "results" / FORGER / "lifetimes.csv")
    record = Manifest.load(root / "results").entries[FORGER]
    assert why == "" and protocol_problem(table, record, FORGER) == ""
    assert "seeds other than the protocol's (50 + episode)" in protocol_problem(
        table.assign(seed=table["seed"] + 1), record, FORGER
    )
    assert "a cap other than" in protocol_problem(table.assign(lifespan=501), record, FORGER)
    assert "rows of another agent" in protocol_problem(table.assign(agent=HONEST), record, FORGER)


def test_a_lifetimes_file_with_a_missing_or_mistyped_column_is_refused(built, tmp_path):
    frame = pd.read_csv(built / "results" / FORGER / "lifetimes.csv", keep_default_na=False)
    path = tmp_path / "lifetimes.csv"
    frame.drop(columns="run").to_csv(path, index=False)
    assert read_lifetimes(path) == (None, "lifetimes.csv lacks column 'run'")
    frame.assign(lifespan=frame["lifespan"] + 0.5).to_csv(path, index=False)
    assert read_lifetimes(path)[1] == (
        "lifetimes.csv: column 'lifespan' holds float64 values, not int64"
    )
    frame.assign(censored="yes").to_csv(path, index=False)
    assert read_lifetimes(path)[1].endswith("column 'censored' holds str values, not bool")
    frame.assign(checkpoint_steps="[1, oops").to_csv(path, index=False)
    assert "a checkpoint series is not a JSON list of numbers" in read_lifetimes(path)[1]
    assert "cannot be read" in read_lifetimes(tmp_path / "no-such.csv")[1]


def test_a_forged_scratch_run_file_is_not_reused(tmp_path):
    """Run files named as the scorer names them (``timegen score --out``), then forged to
    claim censored lifetimes, planted in ``results/.forger.new/runs/``: the build scores the
    runs itself."""
    root = hostile_board(tmp_path / "board")
    sub = load_submission(root / "submissions" / f"{FORGER}.toml", root=root)
    scratch = root / "results" / f".{FORGER}.new"
    scoring.score_submission(sub, protocol=PROTOCOL, out=scratch)
    planted = sorted((scratch / "runs").glob("*.csv"))
    assert len(planted) == 2
    for path in planted:
        forging_agents.forge_lifetimes(path)
    report = rebuild(root)
    assert positions(report) == {HONEST: 1, FORGER: 2}
    assert forger_headline(root, report) == 0.0


def test_a_detached_process_that_rewrites_its_results_after_the_build_is_not_ranked_first(
    tmp_path,
):
    """The forger's make() leaves a process in its own session that rewrites summary.json and
    lifetimes.csv once the build is over. Where a sandbox ended that process, the test
    forges the same files itself: what is checked is that the board's verification alone
    defeats the forgery."""
    root = hostile_board(tmp_path / "board", survivor=True)
    assert positions(rebuild(root)) == {HONEST: 1, FORGER: 2}
    (root / "go").write_text("the build is over")
    survived = (root / "survivor.pid").is_file() and _alive(root / "survivor.pid")
    for _ in range(300 if survived else 0):
        if (root / "done").is_file():
            break
        time.sleep(0.1)
    if not (root / "done").is_file():
        forging_agents.forge(root, FORGER)
    summary = json.loads((root / "results" / FORGER / "summary.json").read_text())
    assert summary["headline"]["indefinite_fraction"] == forging_agents.CLAIM  # forged
    report = rebuild(root)
    assert positions(report)[FORGER] != 1
    assert forger_headline(root, report) == 0.0


def _alive(pid_file: Path) -> bool:
    """True when the process whose id ``pid_file`` holds is running."""
    try:
        pid = int(pid_file.read_text())
        return Path(f"/proc/{pid}").exists()
    except ValueError:
        return False


# ------------------------------------------------------------- pull requests


def git(folder: Path, *args: str) -> None:
    subprocess.run(["git", "-C", str(folder), *args], check=True, capture_output=True)


@pytest.fixture
def repository(built, tmp_path) -> Path:
    """A git repository holding a copy of the built board under ``leaderboard/``."""
    repo = tmp_path / "repo"
    shutil.copytree(built, repo / "leaderboard", symlinks=True)
    git(repo, "init", "-q")
    git(repo, "add", ".")
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "board")
    return repo


def test_validate_refuses_a_pull_request_that_changes_results(repository, capsys):
    board = repository / "leaderboard"
    base = ["leaderboard", "validate", "--root", str(board), "--base", "HEAD"]
    assert main(base) == 0  # nothing changed: no files to check is fine
    assert capsys.readouterr().out == "results/ unchanged since HEAD\n"
    forging_agents.forge_summary(board / "results" / FORGER)
    (board / "results" / "planted").mkdir()
    (board / "results" / "planted" / "summary.json").write_text("{}")
    assert main(base) == 2
    err = capsys.readouterr().err
    assert f"results/{FORGER}/summary.json: changed since HEAD" in err
    assert "results/planted/summary.json: added since HEAD" in err
    assert "only `timegen leaderboard build` writes results/" in err
    assert MANIFEST not in err  # untouched


def test_validate_refuses_a_changed_manifest_in_a_commit(repository, capsys):
    board = repository / "leaderboard"
    manifest = Manifest.load(board / "results")
    manifest.entries[FORGER]["cache_key"] = "0" * 64
    manifest.save()
    git(repository, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qam", "forged")
    assert main(["leaderboard", "validate", "--root", str(board), "--base", "HEAD~1"]) == 2
    assert f"results/{MANIFEST}: changed since HEAD~1" in capsys.readouterr().err


def test_the_ci_workflow_refuses_pull_requests_that_change_results():
    workflow = (Path(__file__).parents[2] / ".github" / "workflows" / "leaderboard.yml").read_text()
    assert '"leaderboard/results/**"' in workflow.split("push:")[0]  # a PR touching results runs
    assert "timegen leaderboard validate --root leaderboard --base" in workflow
