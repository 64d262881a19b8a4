"""README.md and index.html rendered from hand-made entries: what a researcher reads (task
order, links, descriptions with their code spans, readable agent names, captions, the
incomplete list, a kept result's mark) and what a hostile submission cannot smuggle in."""

import html
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from timegen.leaderboard import Entry, rank, render_html, render_markdown
from timegen.leaderboard.figures import caption
from timegen.metrics import MEANINGS
from timegen.submission import Submission
from timegen.tasks import get_task

CARTPOLE, ANT = "timegen/CartPole-v1", "timegen/Ant-v5"
SUITE = "timegen/CartPole-HeavyPole-v1"
PROTOCOLS = {t: get_task(t).protocol for t in (CARTPOLE, ANT, SUITE)}
DATE = "2026-12-15"
LIFESPAN = {"indefinite_fraction": (0.5, 0.1, 0.9), "km_median_lifespan_ratio": (2.0, 1.0, 3.0)}


def entry(name, env_id=CARTPOLE, agent=None, authors=("a",), description="", **kw) -> Entry:
    """An entry with a hand-made result (``headline``: name -> (value, low, high))."""
    headline = kw.pop("headline", LIFESPAN if get_task(env_id).kind == "lifespan" else
                      {"retention_10": (0.3, 0.1, 0.5)})  # fmt: skip
    path = kw.pop("path", Path(f"/board/submissions/{name}.toml"))
    sub = Submission(path, name, tuple(authors), env_id, description,
                     agent or {"kind": "ann-oja", "topology": "ff"},
                     kw.pop("checkpoints", {}))  # fmt: skip
    summary = {
        "lifetimes": 10,
        "headline": {
            k: dict(zip(("value", "low", "high"), v, strict=True)) for k, v in headline.items()
        },
        "leaderboard": {"scored_at": "2026-12-01T10:00:00+00:00"},
    }
    return Entry(sub, kw.pop("status", "cached"), summary, **kw)


def render(entries, problems=(), root=Path("/board")):
    board = rank(entries)
    return (
        render_markdown(root, board, entries, list(problems), PROTOCOLS, DATE),
        render_html(root, board, entries, list(problems), PROTOCOLS, DATE),
    )


def test_the_paper_task_comes_first_then_ant_then_the_suite():
    readme, page = render([entry("s", SUITE), entry("ant", ANT), entry("cp", CARTPOLE)])
    heads = [line for line in readme.splitlines() if line.startswith("#")]
    order = [h for h in heads if "task)" in h]
    assert order == [
        f"## {CARTPOLE} (lifespan task)",
        f"## {ANT} (reward task)",
        f"### {SUITE} (lifespan task)",
    ]
    assert (
        page.index('id="CartPole-v1"')
        < page.index('id="Ant-v5"')
        < page.index('id="perturbation-suite"')
    )


def test_ranking_rule_prose_is_made_of_the_headline_facts():
    readme, _ = render([entry("cp"), entry("r", ANT), entry("s", SUITE)])
    for task in (CARTPOLE, ANT, SUITE):
        section = readme.split(f" {task} (")[1]
        rule = section.splitlines()[2]
        positions = [rule.index(MEANINGS[m]) for m in get_task(task).headline]
        assert positions == sorted(positions)  # in ranking order
        assert "Only complete submissions are ranked" in rule
    assert "Perturbation `pole_mass:scale=5@2H`: the world changes after step T = 2·H." in readme


def test_entries_link_to_their_file_and_results_and_show_description_and_agent():
    third = {"entry_point": "linear_controller:make_agent", "path": "../agents"}
    described = "trained by `timegen reproduce cartpole --out runs/x` (seeds 0, 1)"
    readme, page = render([entry("ref", description=described), entry("mine", agent=third),
                           entry("ppo", agent={"onnx": True})])  # fmt: skip
    assert "| ONNX policy (third-party) |" in readme
    row = next(line for line in readme.splitlines() if "[ref](" in line)
    assert "[ref](submissions/ref.toml) · [results](results/ref/)" in row
    assert "<br>trained by <code>timegen reproduce cartpole --out runs/x</code> (seeds" in row
    assert "`" not in row  # the code span is rendered, not shown as backticks
    assert "| ann-oja (ff) |" in row
    assert "| linear\\_controller (third-party) |" in readme
    assert "linear_controller:make_agent" not in readme + page
    assert '<a href="submissions/ref.toml">ref</a>' in page
    assert '<a class="results" href="results/ref/">results</a>' in page
    assert "<code>timegen reproduce cartpole --out runs/x</code>" in page


def test_figures_have_captions_that_say_what_they_show(tmp_path):
    (tmp_path / "plots").mkdir()
    for name in ("CartPole-v1_lifespan_vs_horizon", "CartPole-v1_survival"):
        (tmp_path / "plots" / f"{name}.png").write_bytes(b"png")
    readme, page = render([entry("cp")], root=tmp_path)
    text = caption(CARTPOLE, "survival")
    assert f"*{text}*" in readme and f"<figcaption>{html.escape(text)}</figcaption>" in page
    assert "Kaplan–Meier survival of the lifespan ratio L/H" in text
    assert "(L − T)/H" in caption(SUITE, "survival")
    assert "perturbation step T" in caption(SUITE, "lifespan_vs_horizon")
    assert "lifespan = H" in caption(CARTPOLE, "lifespan_vs_horizon")


def test_incomplete_and_kept_entries_are_shown_for_what_they_are():
    waiting = entry("partial", missing=("H = 400: no runs", "H = 800: no runs"))
    kept = entry("kept", status="failed", previous=True, error="scoring raised OSError")
    readme, page = render([entry("full"), waiting, kept])
    ranked = [line for line in readme.splitlines() if line.startswith("| ") and "](" in line]
    assert [re.search(r"\[(.+?)\]", r)[1] for r in ranked] == ["full", "kept †"]  # tied
    assert "## Incomplete submissions" in readme
    assert (
        "- [partial](submissions/partial.toml) (timegen/CartPole-v1): H = 400: no runs; "
        "H = 800: no runs · [results](results/partial/)" in readme
    )
    assert "† kept: the latest rebuild failed; shown is the result scored on 2026-12-01." in readme
    assert 'id="incomplete"' in page and "H = 400: no runs; H = 800: no runs" in page
    assert "† kept: the latest rebuild failed" in page


HOSTILE = (
    "<img src=x onerror=alert(2)>",
    "<script>alert(1)</script>",
    "![x](javascript:alert(3))",
    "[click](http://evil.example)",
    "`code` *bold* a|b",
    "see www.evil.example or mail me@evil.example",
    "<a href='http://evil.example'>x</a>",
)
OURS = ("submissions/", "results/", "plots/", "index.html", "results.csv", "README.md", "#")


class Elements(HTMLParser):
    """Every start tag of a page with its attributes."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


@pytest.mark.parametrize("where", ["authors", "description", "problem", "file"])
def test_a_hostile_submission_leaves_no_tag_link_or_script_in_either_file(where):
    """Every string a submission supplies is text in README.md and index.html (issue 16,
    case 6): no tag, link, image, script, code span or extra table cell of the submitter's."""
    hostile = " ".join(HOSTILE)
    kw = {"authors": HOSTILE} if where == "authors" else {}
    if where == "description":
        kw["description"] = hostile + " `<script>alert(4)</script> | x`"
    if where == "file":
        kw["path"] = Path("/board/submissions/a b<c>(d)'\".toml")
    problems = [f"/board/submissions/x.toml:1: {hostile}"] if where == "problem" else []
    evil = entry("evil", **kw, error=hostile)
    readme, page = render([evil, entry("ok"), entry("partial", missing=(hostile,))], problems)

    ours = re.sub(r"(?<!\\)`[^`]*(?<!\\)`", "", readme)  # timegen's own code spans
    assert set(re.findall(r"<[^>]*>", ours)) <= {"<br>", "<code>", "</code>"}
    targets = re.findall(r"(?<!\\)\]\(([^)]*)\)", readme)  # a link needs an unescaped ]
    assert targets and all(t.startswith(OURS) for t in targets), targets
    assert "://" not in readme and "www." not in readme and "@e" not in readme  # no autolink
    header, _, *rows = [line for line in readme.splitlines() if line.startswith("| ")]
    assert all(r.count(" | ") == header.count(" | ") for r in rows)  # pipes stayed in cells

    elements = Elements()
    elements.feed(page)
    tags = [tag for tag, _ in elements.tags]
    assert tags.count("script") == 1 and "img" not in tags  # only the sorting script
    links = [a.get("href", "") for _, a in elements.tags if "href" in a]
    assert all(h.startswith(OURS) for h in links), links
    assert all(not k.startswith("on") for _, a in elements.tags for k in a)  # no handlers
    assert set(tags) <= {"html", "head", "meta", "title", "style", "body", "h1", "h2", "h3",
                         "p", "strong", "a", "nav", "section", "table", "thead", "tbody", "tr",
                         "th", "td", "div", "code", "ul", "li", "script"}  # fmt: skip


def test_problems_lose_the_board_path(tmp_path):
    readme, page = render([entry("ok")], [f"{tmp_path}/submissions/x.toml:3: bad"], tmp_path)
    assert "- submissions/x.toml:3: bad" in readme and str(tmp_path) not in readme + page
