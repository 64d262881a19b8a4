"""summarize(): the summary.json of a scored table."""

from tests.tables import lifetime_row
from timegen.lifetimes import make_table
from timegen.summary import summarize
from timegen.tasks import task_protocol

CARTPOLE = "timegen/CartPole-v1"


def test_ends_counts_why_every_lifetime_ended():
    rows = [
        lifetime_row(lifespan=120, end="pole_angle"),
        lifetime_row(lifespan=90, end="cart_position", episode=1),
        lifetime_row(lifespan=300, end="pole_angle", episode=2),
        lifetime_row(lifespan=10_000_000, censored=True, end="max_lifetime", episode=3),
        lifetime_row(lifespan=7, end="error", error="boom", episode=4),
        lifetime_row(lifespan=50, episode=5),  # an old row: end unknown
    ]
    summary = summarize(make_table(rows), CARTPOLE, task_protocol(CARTPOLE))
    assert summary["ends"] == {
        "pole_angle": 2, "cart_position": 1, "error": 1, "max_lifetime": 1, "unknown": 1,
    }  # fmt: skip
    assert sum(summary["ends"].values()) == summary["lifetimes"] == 6


def test_an_empty_table_has_no_ends():
    summary = summarize(make_table([]), CARTPOLE, task_protocol(CARTPOLE))
    assert summary["ends"] == {}
