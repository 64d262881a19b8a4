"""The board's figures: per task, from the ranked entries' lifetimes, through
:mod:`timegen.plots`, each with a caption that says what it shows.

- lifespan tasks: ``<task>_lifespan_vs_horizon.png`` and ``<task>_survival.png`` (the
  survival of the ratio the table ranks by: ``L/H``, or ``(L − T)/H`` in the suite);
- reward tasks: ``<task>_reward_over_time.png``, one panel per training horizon.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from timegen import plots
from timegen.lifetimes import read_table
from timegen.tasks import get_task

from .columns import slug
from .entry import Entry


@dataclass(frozen=True)
class Figure:
    """A figure of the board: its path relative to the board's folder and its caption."""

    path: Path
    caption: str


def caption(env_id: str, kind: str) -> str:
    """What the figure ``kind`` (the file name's suffix) of task ``env_id`` shows."""
    suite = get_task(env_id).is_suite
    after = " The dash-dotted line is the perturbation step T." if suite else ""
    if kind == "lifespan_vs_horizon":
        return (
            "Mean uncapped lifespan (95% CI) of each agent's lifetimes against the training "
            "horizon H, with each agent's least-squares line y = A·H + B (dashed; its "
            "equation in the legend, or above the agent's panel when a task has more than "
            f"{plots.MAX_SERIES} agents, one panel each on shared axes). Above the dotted line "
            "lifespan = H an agent outlives the horizon it was trained for; in one panel, "
            f"points are shifted a little sideways so that they do not hide each other.{after}"
        )
    if kind == "survival":
        ratio = "(L − T)/H, the lifespan after the perturbation" if suite else "L/H"
        return (
            f"Kaplan–Meier survival of the lifespan ratio {ratio} over the training horizon, "
            "each agent's lifetimes pooled over horizons (one panel per agent past "
            f"{plots.MAX_SERIES} agents): the share still alive at each "
            "ratio. Where a curve crosses ½ is the table's KM median; a curve that ends "
            "above ½ has an infinite median (lifetimes censored at max_lifetime)."
        )
    return (
        "Mean cumulative reward C(t) of each agent over its lifetime, one panel per "
        "training horizon H (dashed line); retention compares the reward per step after H "
        f"with the reward per step before it.{after}"
    )


FIGURE_KINDS = {"lifespan": ("lifespan_vs_horizon", "survival"), "reward": ("reward_over_time",)}
"""Task kind -> the figures the board draws for it, in order."""


def task_figures(root: Path, env_id: str) -> list[Figure]:
    """The figures of ``env_id`` present under ``root/plots``, in order, with captions."""
    figures = []
    for kind in FIGURE_KINDS[get_task(env_id).kind]:
        path = Path("plots") / f"{slug(env_id)}_{kind}.png"
        if (root / path).is_file():
            figures.append(Figure(path, caption(env_id, kind)))
    return figures


def draw_task(env_id: str, table: pd.DataFrame, out: Path) -> list[Path]:
    """Draw the figures of one task's ranked submissions into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    name = slug(env_id)
    if get_task(env_id).kind == "reward":
        fig = plots.reward_figure(table, f"{env_id}: reward over time")
        return [plots.save(fig, out / f"{name}_reward_over_time.png")]
    written = []
    for kind, title in (("lifespan_vs_horizon", "lifespan vs training horizon"),
                        ("survival", "survival")):  # fmt: skip
        written.append(plots.save(_lifespan_figure(table, kind, f"{env_id}: {title}"),
                                  out / f"{name}_{kind}.png"))  # fmt: skip
    return written


def _lifespan_figure(table: pd.DataFrame, kind: str, title: str) -> object:
    """One panel, or one per agent past :data:`timegen.plots.MAX_SERIES` agents."""
    if table["agent"].nunique() > plots.MAX_SERIES:
        return plots.per_agent_figure(table, kind, title)
    fig, (ax,) = plots.new_figure(6.5, 4.5)
    if kind == "lifespan_vs_horizon":
        plots.plot_lifespan_vs_horizon(table, ax, title)
    else:
        plots.plot_ratio_survival(table, ax, title)
    return fig


def write_plots(root: Path, board: Mapping[str, Sequence[tuple[int, Entry]]]) -> list[Path]:
    """Every task's figures under ``root/plots`` (stale PNGs there are removed)."""
    written: list[Path] = []
    for env_id, rows in board.items():
        tables = [read_table(root / "results" / e.name / "lifetimes.csv") for _, e in rows]
        table = pd.concat(tables, ignore_index=True)
        if not table.empty:
            written += draw_task(env_id, table, root / "plots")
    for old in (root / "plots").glob("*.png"):
        if old not in written:
            old.unlink()
    return written
