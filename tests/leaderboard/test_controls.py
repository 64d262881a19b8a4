"""The board's controls (issue 23): on a reward task an entry that fell before H is ranked
after those that live to H, with the reason in its row; a reference entry's frozen twin is
its own row and each twin names the other; why the lifetimes ended and what the CIs resample
are shown when the results say."""

import os
import re
from pathlib import Path

import numpy as np
import pytest

from tests.leaderboard.test_render import ANT, CARTPOLE, entry, render
from timegen.baselines.checkpoint import load_checkpoint
from timegen.leaderboard import rank, ranking_rule, results_frame
from timegen.leaderboard.columns import UNRECORDED_CI, ends_text, twins
from timegen.scoring import reference_agent
from timegen.submission import SubmissionError, load_submission

SHIPPED = Path(__file__).parents[2] / "baselines" / "checkpoints"
FELL = "Fell before H in 6 of 6 lifetimes: ranked after the entries that live to H."


def with_summary(e, **fields):
    """``e`` with ``fields`` added to its summary."""
    e.summary.update(fields)
    return e


def reward(name, retention, fell, lifetimes=6, **kw):
    """An Ant entry with retention ``(value, low, high)`` and ``fell`` lifetimes before H."""
    e = entry(name, ANT, headline={"retention_10": retention}, **kw)
    return with_summary(e, lifetimes=lifetimes, fell_before_h=fell)


def table_rows(readme: str) -> dict[str, str]:
    """Submission name -> its README table row."""
    rows = (
        line for line in readme.splitlines() if line.startswith("| ") and "](submissions/" in line
    )
    return {re.search(r"\[(.+?)\]\(", line)[1]: line for line in rows}


def ranks(entries, task):
    return [(r, e.name) for r, e in rank(entries)[task]]


# ------------------------------------------------------------------- living to H


def test_on_a_reward_task_an_entry_that_fell_before_h_ranks_after_one_that_lived_past_it():
    fell = reward("fell", (0.0, 0.0, 0.0), fell=6)
    lived = reward("lived", (-0.1, -0.14, -0.04), fell=0)
    worse = reward("worse", (-0.5, -0.6, -0.4), fell=0)
    some = reward("some", (0.9, 0.8, 1.0), fell=1)  # one lifetime of six is enough
    assert ranks([fell, lived, worse, some], ANT) == [
        (1, "lived"), (2, "worse"), (3, "some"), (4, "fell")
    ]  # fmt: skip
    unknown = entry("unknown", ANT, headline={"retention_10": (0.5, 0.4, 0.6)})  # hand-made
    assert ranks([fell, lived, unknown], ANT) == [(1, "unknown"), (2, "lived"), (3, "fell")]


def test_on_a_lifespan_task_falling_before_h_changes_no_rank():
    short = with_summary(entry("short", headline={"indefinite_fraction": (0.9, 0, 1),
                                                  "km_median_lifespan_ratio": (0.5, 0.2, 1)}),
                         fell_before_h=6)  # fmt: skip
    long = with_summary(entry("long"), fell_before_h=0)  # indefinite fraction 0.5
    assert ranks([long, short], CARTPOLE) == [(1, "short"), (2, "long")]


def test_the_rule_and_the_reason_are_on_the_page_and_in_the_readme():
    readme, page = render([reward("fell", (0.0, 0.0, 0.0), fell=6),
                           reward("lived", (-0.1, -0.2, 0.0), fell=0)])  # fmt: skip
    rule = ranking_rule(ANT)
    assert rule.startswith("Entries that live to H (every lifetime lasts at least its training")
    assert "within each group ranked by mean retention at 10·H" in rule
    assert "Entries that live to H" not in ranking_rule(CARTPOLE)
    assert rule in readme and rule.split(" (")[0] in page
    rows = table_rows(readme)
    assert FELL in rows["fell"] and f"<br>**{FELL}**" in rows["fell"]
    assert "Fell before H" not in rows["lived"]
    assert rows["fell"].startswith("| 2 | [fell]") and rows["lived"].startswith("| 1 | [lived]")
    assert "| 0 of 6 |" in rows["fell"] and "| 6 of 6 |" in rows["lived"]  # Lived to H
    assert f'<div class="note">{FELL}</div>' in page


# ------------------------------------------------------------------- frozen twins


def frozen_submission(folder: Path, frozen: str = "true", agent: str = 'kind = "ann-oja"'):
    """A submission of the shipped ``ann-oja-ff-h100-s0`` checkpoint with ``frozen``."""
    relative = os.path.relpath(SHIPPED / "ann-oja-ff-h100-s0.npz", folder)
    path = folder / "twin.toml"
    path.write_text(
        'name = "twin"\nauthors = ["tests"]\nenv_id = "timegen/CartPole-v1"\n\n'
        f'[agent]\n{agent}\nfrozen = {frozen}\n\n[checkpoints]\n"100" = ["{relative}"]\n'
    )
    return path


def test_frozen_true_scores_the_frozen_twin_of_each_checkpoint(tmp_path):
    sub = load_submission(frozen_submission(tmp_path))
    assert sub.is_frozen
    agent = reference_agent(sub, sub.checkpoints[100][0], 100)
    ckpt = load_checkpoint(SHIPPED / "ann-oja-ff-h100-s0.npz")
    twin, plastic = ckpt.make_agent(frozen=True), ckpt.make_agent()
    mask = plastic.rate_mask
    assert mask.any() and np.any(plastic.params[..., mask] != 0)  # it has plasticity to lose
    assert np.array_equal(agent.params, twin.params) and not agent.params[..., mask].any()
    observations = np.random.default_rng(0).normal(scale=0.5, size=(300, 4))
    agent.reset(7)
    twin.reset(7)
    assert [agent.act(o) for o in observations] == [twin.act(o) for o in observations]
    assert not load_submission(frozen_submission(tmp_path, "false")).is_frozen


def test_frozen_must_be_a_boolean_of_a_reference_agent(tmp_path):
    with pytest.raises(SubmissionError) as info:
        load_submission(frozen_submission(tmp_path, '"yes"'))
    assert info.value.problems == [
        f"{tmp_path / 'twin.toml'}:7: frozen must be true or false (a TOML boolean), got 'yes'"
    ]
    third_party = 'entry_point = "scripted_agents:balancer"'
    with pytest.raises(SubmissionError) as info:
        load_submission(frozen_submission(tmp_path, "true", third_party))
    (problem,) = [p for p in info.value.problems if ":7: " in p]
    assert problem.startswith(f"{tmp_path / 'twin.toml'}:7: frozen is only for a reference agent")


def twin_pair():
    """A plastic reference entry and its frozen twin (same agent and checkpoints)."""
    files = {100: (Path("/ckpt/a-h100.npz"),)}
    plastic = entry("ann-oja-ff", checkpoints=files)
    frozen = entry("ann-oja-ff-frozen", agent={"kind": "ann-oja", "topology": "ff",
                                               "frozen": True}, checkpoints=files,
                   headline={"indefinite_fraction": (0.9, 0.8, 1.0),
                             "km_median_lifespan_ratio": (None, None, None)})  # fmt: skip
    return plastic, frozen


def test_each_twin_is_its_own_row_and_names_the_other():
    plastic, frozen = twin_pair()
    other = entry("other-ff", checkpoints={100: (Path("/ckpt/b.npz"),)})  # no twin
    board = rank([plastic, frozen, other])
    assert {name: (r, e.name) for name, (r, e) in twins(board[CARTPOLE]).items()} == {
        "ann-oja-ff": (1, "ann-oja-ff-frozen"),
        "ann-oja-ff-frozen": (2, "ann-oja-ff"),
    }
    readme, page = render([plastic, frozen, other])
    lines = table_rows(readme)
    assert "| Twin |" in readme
    assert "| frozen #1: 0.90 · ∞ |" in lines["ann-oja-ff"]
    assert "| plastic #2: 0.50 · 2 |" in lines["ann-oja-ff-frozen"]
    assert "| ann-oja (ff, frozen) |" in lines["ann-oja-ff-frozen"]
    assert lines["other-ff"].count("|  |") == 1  # its Twin cell is empty
    assert "Twin: a reference entry and its frozen twin" in readme
    assert ">frozen #1: 0.90 · ∞</td>" in page
    csv = results_frame([plastic, frozen]).set_index("submission")
    assert csv["frozen"].to_dict() == {"ann-oja-ff-frozen": True, "ann-oja-ff": False}


def test_a_board_without_twins_ends_or_reward_counts_has_no_such_columns():
    readme, _ = render([entry("a"), entry("b")])
    header = next(line for line in readme.splitlines() if line.startswith("| Rank"))
    assert header == (
        "| Rank | Submission | Agent | Authors | Indefinite fraction [95% CI] | "
        "KM median L/H [95% CI] | Lifetimes |"
    )


# ------------------------------------------------------------ end causes and the CI


def test_end_counts_are_shown_compactly_when_the_results_count_them():
    ends = {"cart_position": 3, "pole_angle": 85, "max_lifetime": 2}
    counted = with_summary(entry("counted"), ends=ends)
    shown = "pole\u00a085 · cart\u00a03 · cap\u00a02"  # a pair never breaks across lines
    assert ends_text(counted.summary) == shown
    assert ends_text({"ends": {"unhealthy": 4, "diverged": 1, "": 1}}).replace("\u00a0", " ") == (
        "unhealthy 4 · diverged 1 · unknown 1"
    )
    readme, page = render([counted, entry("older")])  # an older result: no counts
    lines = table_rows(readme)
    assert "| Ended by |" in readme
    assert f"| {shown} | 10 |" in lines["counted"]
    assert lines["older"].endswith("|  | 10 |")
    assert "Ended by: why the lifetimes ended, counted (cap: reached max_lifetime, cart: the " \
           "cart left the track, pole: the pole fell)." in readme  # fmt: skip
    assert f">{shown}</td>" in page
    csv = results_frame([counted]).iloc[0]
    assert csv["ends"] == "pole_angle=85; cart_position=3; max_lifetime=2"


CI = "two-stage bootstrap over trained agents (checkpoints), then lifetimes within each"


def test_the_cis_unit_is_stated_next_to_the_ranking_rule():
    a, b = with_summary(entry("a"), ci=CI), with_summary(entry("b"), ci=CI)
    readme, page = render([a, b])
    rule = ranking_rule(CARTPOLE)
    assert f"{rule} 95% CIs: {CI}. Protocol v3:" in readme
    assert f"95% CIs: {CI}." in page
    readme, _ = render([entry("old")])
    assert f"{rule} {UNRECORDED_CI} Protocol v3:" in readme
    readme, _ = render([a, entry("old")])  # mixed: each sentence names its entries
    assert f"{rule} a: 95% CIs: {CI}. old: {UNRECORDED_CI} Protocol" in readme
