"""Paper-style figures from the lifetimes table (matplotlib, headless).

- :func:`plot_lifespan_vs_horizon`: mean uncapped lifespan against training horizon with
  each agent's fitted line ``y = A·x + B`` (the paper's Figures 2–3);
- :func:`plot_survival`: Kaplan–Meier survival of lifespans per (agent, horizon);
- :func:`plot_ratio_survival`: Kaplan–Meier survival of the lifespan ratio per agent, in the
  metric the leaderboard ranks by (``L/H``, or ``(L − T)/H`` after a perturbation at T);
- :func:`plot_reward_over_time`: cumulative reward over time with the training horizons
  (the paper's Figures 6–7); :func:`reward_figure` draws one panel per horizon;
- :func:`per_agent_figure`: one of the above per agent in a grid of panels on shared axes,
  for tables of more than :data:`MAX_SERIES` agents (one panel with 27 series is unreadable).

Conventions every figure keeps: an axis is logarithmic when its values span more than
:data:`LOG_SPAN` (lifespans, steps); every line is named in the legend, which sits outside
the data; reference lines (lifespan = H, the training horizon, the perturbation step T) are
black, a colour no curve uses; series differ in colour *and* marker or line style, so
curves that coincide stay distinguishable.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from timegen import metrics

LOG_SPAN = 20.0
"""An axis is logarithmic when its largest positive value is over this many times its
smallest."""
REFERENCE = "black"
"""Colour of the reference lines: lifespan = H, training horizon, perturbation step."""
COLOURS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#bcbd22",
    "#17becf",
    "#393b79",
    "#637939",
    "#ad494a",
)
"""Series colours: matplotlib's tab10 without its grey, then darker shades (no black, no
grey: those are the reference lines')."""
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*", "h", "p")
LINESTYLES = ("-", "--", "-.", ":")
MAX_SERIES = 8
"""Most agents one panel shows; a table with more is drawn one panel per agent."""
PANEL_COLUMNS = 4
"""Columns of :func:`per_agent_figure`'s grid."""


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the headless Agg backend."""
    import matplotlib  # deferred: matplotlib is heavy and only figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: after the backend is chosen

    return plt


def new_figure(
    width: float, height: float, ncols: int = 1, sharey: bool = False
) -> tuple[Any, list[Any]]:
    """A figure of ``ncols`` panels side by side: ``(fig, axes)``."""
    fig, axes = pyplot().subplots(1, ncols, figsize=(width, height), squeeze=False, sharey=sharey)
    return fig, list(axes[0])


def style(i: int) -> dict[str, Any]:
    """Colour and marker of series ``i``."""
    return {"color": COLOURS[i % len(COLOURS)], "marker": MARKERS[i % len(MARKERS)]}


def spans_decades(values: Any) -> bool:
    """True when the positive finite ``values`` span more than :data:`LOG_SPAN`."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v) & (v > 0)]
    return v.size > 1 and v.max() > LOG_SPAN * v.min()


def legend(ax: Any, where: str = "right", *args: Any, **kwargs: Any) -> None:
    """The legend outside the data: ``right`` of the axes, ``below`` them (for panels side
    by side), or ``none``. ``args``/``kwargs`` go to ``ax.legend`` (e.g. handles, labels)."""
    places = {
        "right": {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0},
        "below": {"loc": "upper center", "bbox_to_anchor": (0.5, -0.16)},
    }
    if where in places:
        ax.legend(*args, fontsize=7, frameon=False, **places[where], **kwargs)


def _perturbation_steps(table: pd.DataFrame) -> dict[int, int]:
    """Horizon -> perturbation step T of the perturbed rows (empty when none is)."""
    perturbed = table[table["perturbed_at"] >= 0]
    return {int(h): int(g["perturbed_at"].iloc[0]) for h, g in perturbed.groupby("horizon")}


def _times_h(steps: dict[int, int]) -> str:
    """``T = 2·H`` when T is one multiple of H at every horizon, else ``T``."""
    ratios = {round(t / h, 6) for h, t in steps.items()}
    return f"T = {ratios.pop():g}·H" if len(ratios) == 1 else "T"


def _dodge(x: np.ndarray, i: int, n: int, log: bool) -> np.ndarray:
    """``x`` shifted a little for series ``i`` of ``n``, so error bars do not hide each other."""
    offset = i - (n - 1) / 2
    if log:
        return x * 10 ** (0.012 * offset)
    return x + 0.006 * offset * (x.max() - x.min() if x.size > 1 else 1.0)


def plot_lifespan_vs_horizon(
    table: pd.DataFrame, ax: Any, title: str | None = None, where: str = "right"
) -> tuple[list[Any], list[str]]:
    """Mean uncapped lifespan (95% CI) per training horizon and agent, with each agent's
    least-squares line, the line lifespan = H and, for a perturbed table, the step T; returns
    the legend's handles and labels (the agents' first, then the reference lines')."""
    from matplotlib.legend_handler import HandlerTuple  # deferred with matplotlib

    summary = metrics.lifespan_by_horizon(table)
    fits = metrics.horizon_regression(table).set_index("agent")
    horizons = np.sort(summary["horizon"].unique().astype(float))
    log_x = spans_decades(horizons)
    log_y = spans_decades(np.concatenate([summary["mean_lifespan"], horizons]))
    low, high = horizons.min() / 1.2, horizons.max() * 1.2
    grid = np.geomspace(low, high, 60) if log_x else np.linspace(low, high, 60)
    handles, labels = [], []
    agents = list(summary.groupby("agent", sort=True))
    for i, (agent, rows) in enumerate(agents):
        x = rows["horizon"].to_numpy(float)
        y = rows["mean_lifespan"].to_numpy(float)
        err = np.vstack([y - rows["mean_lifespan_low"], rows["mean_lifespan_high"] - y])
        look = style(i)
        points = ax.errorbar(
            _dodge(x, i, len(agents), log_x),
            y,
            yerr=np.nan_to_num(err),
            fmt=look["marker"],
            color=look["color"],
            capsize=3,
            ms=5,
        )
        a, b = fits.loc[agent, "A"], fits.loc[agent, "B"]
        a = 0.0 if abs(a) < 0.005 else a  # no "-0.00" from rounding noise
        label = str(agent)
        if np.isfinite(a):
            line_y = a * grid + b
            (fit,) = ax.plot(
                grid,
                np.where(line_y > 0, line_y, np.nan) if log_y else line_y,
                ls="--",
                lw=1,
                color=look["color"],
            )
            handles.append((points, fit))
            label += f": fit y = {a:.2f}·H {'+' if b >= 0 else '−'} {abs(b):,.0f}"
        else:
            handles.append(points)
        labels.append(label)
    (same,) = ax.plot(grid, grid, color=REFERENCE, ls=":", lw=1.2)
    handles.append(same)
    labels.append("lifespan = H (training horizon)")
    steps = _perturbation_steps(table)
    if steps:
        hs = np.array(sorted(steps), dtype=float)
        (mark,) = ax.plot(hs, [steps[int(h)] for h in hs], color=REFERENCE, ls="-.", lw=1.2)
        handles.append(mark)
        labels.append(f"perturbation step {_times_h(steps)}")
    if table["censored"].any():
        limit = int(table["max_lifetime"].max())
        handles.append(ax.axhline(limit, color="0.55", lw=0.8, ls=(0, (1, 3))))
        labels.append(f"max_lifetime {limit:,} (censored)")
    ax.set_xscale("log" if log_x else "linear")
    ax.set_yscale("log" if log_y else "linear")
    ax.set_xlabel("training horizon H (steps)" + (", log scale" if log_x else ""))
    ax.set_ylabel("mean uncapped lifespan (steps)" + (", log scale" if log_y else ""))
    ax.set_title(title or "lifespan vs training horizon")
    legend(ax, where, handles, labels, handler_map={tuple: HandlerTuple(ndivide=None)})
    return handles, labels


def _step_curve(ax: Any, t: np.ndarray, s: np.ndarray, i: int, n: int, label: str) -> None:
    """A survival step curve of series ``i`` of ``n``: colour, line style and markers spaced
    along it with a per-series offset, so coinciding curves stay visible."""
    look = style(i)
    ax.step(
        t,
        s,
        where="post",
        color=look["color"],
        ls=LINESTYLES[i % len(LINESTYLES)],
        marker=look["marker"],
        ms=4,
        markevery=(0.1 * i / max(n, 1), 0.1),
        label=label,
    )


def plot_survival(
    table: pd.DataFrame, ax: Any, title: str | None = None, where: str = "right"
) -> None:
    """Kaplan–Meier survival S(t) of uncapped lifetimes, one curve per (agent, horizon)."""
    curves = metrics.survival_curves(table)
    for i, ((agent, horizon), (times, survival)) in enumerate(curves.items()):
        t = np.concatenate([[1.0], times, [table["lifespan"].max()]])
        s = np.concatenate([[1.0], survival, survival[-1:] if survival.size else [1.0]])
        _step_curve(ax, t, s, i, len(curves), f"{agent} H={horizon}")
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("step t (log scale)")
    ax.set_ylabel("S(t): share of lifetimes still alive")
    ax.set_title(title or "Kaplan–Meier survival")
    legend(ax, where)


def plot_ratio_survival(
    table: pd.DataFrame,
    ax: Any,
    title: str | None = None,
    where: str = "right",
    left: float | None = None,
) -> None:
    """Kaplan–Meier survival of the lifespan ratio, one curve per agent (horizons pooled):
    ``L/H``, or for a perturbed table ``(L − T)/H``, the lifespan after the perturbation
    (0 for a lifetime that died before T; its share is given in the legend). ``left``: where
    the curves start (default: below the smallest positive ratio on a log axis, else 0)."""
    perturbed = bool(_perturbation_steps(table))
    ratios = _survival_ratios(table)
    positive = ratios[ratios > 0]
    log_x = spans_decades(positive)
    if left is None:
        left = positive.min() / 1.5 if positive.size and log_x else 0.0
    agents = sorted(table["agent"].unique())
    for i, agent in enumerate(agents):
        mine = (table["agent"] == agent).to_numpy()
        ratio, censored = ratios[mine], table["censored"].to_numpy(bool)[mine]
        times, survival = metrics.kaplan_meier(ratio, censored)
        died = times <= 0
        start = survival[died][-1] if died.any() else 1.0
        t = np.concatenate([[left], times[~died], [ratio.max()]])
        s = np.concatenate([[start], survival[~died], [survival[-1] if survival.size else 1.0]])
        label = str(agent)
        if perturbed:
            label += f" ({np.mean(ratio <= 0):.0%} died before T)"
        _step_curve(ax, t, s, i, len(agents), label)
    ax.axhline(
        0.5, color=REFERENCE, lw=0.8, ls=":", label="S = ½: where a curve crosses is its KM median"
    )
    if not perturbed:
        ax.axvline(1.0, color=REFERENCE, lw=1, ls="--", label="L = H (training horizon)")
    ax.set_xscale("log" if log_x else "linear")
    ax.set_ylim(-0.02, 1.02)
    what = "(L − T)/H: lifespan after the perturbation" if perturbed else "L/H: lifespan"
    ax.set_xlabel(f"{what} / training horizon" + (", log scale" if log_x else ""))
    ax.set_ylabel("share of lifetimes still alive")
    ax.set_title(title or f"Kaplan–Meier survival of {what.split(':')[0]}")
    legend(ax, where)


def plot_reward_over_time(
    table: pd.DataFrame,
    ax: Any,
    title: str | None = None,
    where: str = "right",
    agents: Sequence[str] | None = None,
) -> None:
    """Mean cumulative reward C(t) per (agent, horizon), each curve ending with its longest
    lifetime, on an axis reaching 2·H at least; each training horizon H as a black dashed
    line, a perturbation step T as a black dash-dotted one, labelled at the top.

    ``agents`` fixes the colour of each agent (e.g. across panels); with one agent the
    colours tell the horizons apart.
    """
    horizons = sorted(int(h) for h in table["horizon"].unique())
    # to 2·H at least: H and what follows it are shown even when every lifetime fell before H
    end = max(int(table["lifespan"].max()), 2 * horizons[-1])
    log_x = spans_decades([1, end])
    start = max(1, horizons[0] // 10) if log_x else 0  # C(t) before H/10 says little
    grid = np.geomspace(start, end, 400) if log_x else np.linspace(1, end, 400)
    steps = np.unique(grid.astype(int))
    curves = metrics.reward_curves(table, steps)
    agents = list(agents or sorted(table["agent"].unique()))
    series = list(curves.groupby(["agent", "horizon"], sort=True))
    lived = table.groupby(["agent", "horizon"])["lifespan"].max()
    for (agent, horizon), rows in series:
        rows = rows[rows["step"] <= lived[(agent, horizon)]]  # C(t) ends with the last lifetime
        i = agents.index(agent) if len(agents) > 1 else horizons.index(horizon)
        look = style(i)
        dash = LINESTYLES[horizons.index(horizon) % 4] if len(agents) > 1 else "-"
        ax.plot(
            rows["step"],
            rows["cumulative_return"],
            color=look["color"],
            ls=dash,
            marker=look["marker"],
            ms=4,
            markevery=(0.1 * i / len(series), 0.1),
            label=str(agent) if len(horizons) == 1 else f"{agent} H={horizon}",
        )
    ax.set_xscale("log" if log_x else "linear")
    if log_x:  # labels at the decades only: under two decades the minor ones collide
        ax.xaxis.set_minor_formatter(pyplot().NullFormatter())
    ax.set_xlim(start, end)
    marks = [(h, f"H={h}", "--") for h in horizons]
    marks += [(t, f"T={t}", "-.") for t in sorted(set(_perturbation_steps(table).values()))]
    for x, _, dash in marks:
        ax.axvline(x, color=REFERENCE, ls=dash, lw=1)
    _label_marks(ax, [(x, text) for x, text, _ in marks])
    ax.plot([], [], color=REFERENCE, ls="--", lw=1, label="training horizon H")
    if len(marks) > len(horizons):
        ax.plot([], [], color=REFERENCE, ls="-.", lw=1, label="perturbation step T")
    ax.set_xlabel("step t" + (" (log scale)" if log_x else ""))
    ax.set_ylabel("mean cumulative reward C(t)")
    ax.set_title(title or "reward over time")
    legend(ax, where)


def _label_marks(ax: Any, marks: Sequence[tuple[float, str]]) -> None:
    """Label vertical lines at the top of the axes, a row lower wherever a label would
    overlap one already placed (measured as drawn, so it holds for narrow panels too); a
    line outside the x range gets no label."""
    renderer = ax.figure.canvas.get_renderer()
    placed: list[Any] = []
    low, high = sorted(ax.get_xlim())
    for x, text in sorted(m for m in marks if low <= m[0] <= high):
        for row in range(len(marks)):
            label = ax.text(x, 0.97 - 0.07 * row, f" {text}", transform=ax.get_xaxis_transform(),
                            fontsize=7, va="top", ha="left", color=REFERENCE)  # fmt: skip
            box = label.get_window_extent(renderer)
            if not any(box.overlaps(other) for other in placed):
                placed.append(box)
                break
            label.remove()


def reward_figure(table: pd.DataFrame, title: str) -> Any:
    """One :func:`plot_reward_over_time` panel per training horizon, agents coloured alike."""
    horizons = sorted(int(h) for h in table["horizon"].unique())
    agents = sorted(table["agent"].unique())
    fig, axes = new_figure(3.6 * len(horizons) + 2.2, 4.2, ncols=len(horizons), sharey=True)
    for k, (ax, horizon) in enumerate(zip(axes, horizons, strict=True)):
        subset = table[table["horizon"] == horizon]
        where = "right" if k == len(horizons) - 1 else "none"
        plot_reward_over_time(subset, ax, f"trained at H = {horizon}", where, agents)
        if k:
            ax.set_ylabel("")
    fig.suptitle(title, y=1.03)
    return fig


def per_agent_figure(table: pd.DataFrame, kind: str, title: str) -> Any:
    """One panel per agent (sorted by name) in a grid of :data:`PANEL_COLUMNS`, every panel on
    the same axes: ``kind`` ``lifespan_vs_horizon`` (each panel titled with the agent's fit)
    or ``survival`` (:func:`plot_ratio_survival`); the reference lines are named once, in a
    legend below the grid."""
    agents = sorted(table["agent"].unique())
    rows = -(-len(agents) // PANEL_COLUMNS)
    fig, grid = pyplot().subplots(rows, PANEL_COLUMNS, figsize=(3.1 * PANEL_COLUMNS, 2.5 * rows),
                                  sharex=True, sharey=True, squeeze=False)  # fmt: skip
    axes = list(grid.flat)
    for ax, agent in zip(axes, agents, strict=False):
        mine = table[table["agent"] == agent]
        if kind == "lifespan_vs_horizon":
            handles, labels = plot_lifespan_vs_horizon(mine, ax, where="none")
            ax.set_title(labels[0].replace(": fit", "\nfit"), fontsize=7)
            references = handles[1:], labels[1:]
        else:
            plot_ratio_survival(mine, ax, where="none", left=_survival_start(table))
            ax.set_title(str(agent), fontsize=7)
            handles, labels = ax.get_legend_handles_labels()
            references = handles[1:], labels[1:]
    xlabel, ylabel = axes[0].get_xlabel(), axes[0].get_ylabel()
    for ax in axes:
        ax.set_xlabel("")
        ax.set_ylabel("")
    for ax in axes[len(agents) :]:
        ax.set_visible(False)
    _shared_scales(table, kind, axes[0])
    fig.supxlabel(xlabel, fontsize=9)
    fig.supylabel(ylabel, fontsize=9)
    fig.legend(*references, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=3, fontsize=7,
               frameon=False)  # fmt: skip
    fig.suptitle(title)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.98))
    return fig


def _survival_ratios(table: pd.DataFrame) -> np.ndarray:
    """The ratio :func:`plot_ratio_survival` draws: ``L/H``, or ``(L − T)/H`` when perturbed."""
    perturbed = bool(_perturbation_steps(table))
    ratios = metrics.post_perturbation_ratio(table) if perturbed else metrics.lifespan_ratio(table)
    return ratios.to_numpy(float)


def _survival_start(table: pd.DataFrame) -> float:
    """Where every panel's survival curve starts: below the whole table's smallest positive
    ratio on a log axis, else 0 (as :func:`plot_ratio_survival` starts one panel's)."""
    ratios = _survival_ratios(table)
    positive = ratios[ratios > 0]
    return positive.min() / 1.5 if positive.size and spans_decades(positive) else 0.0


def _shared_scales(table: pd.DataFrame, kind: str, ax: Any) -> None:
    """The scales of the whole ``table`` on shared axes (one panel's data alone may not span
    enough decades for the log scale the others need)."""
    if kind == "lifespan_vs_horizon":
        summary = metrics.lifespan_by_horizon(table)
        horizons = summary["horizon"].to_numpy(float)
        ax.set_xscale("log" if spans_decades(horizons) else "linear")
        both = np.concatenate([summary["mean_lifespan"], horizons])
        ax.set_yscale("log" if spans_decades(both) else "linear")
    else:
        ratios = _survival_ratios(table)
        ax.set_xscale("log" if spans_decades(ratios[ratios > 0]) else "linear")


def save(fig: Any, path: Path) -> Path:
    """Save (legends outside the axes included) and close a figure."""
    fig.savefig(path, dpi=110, bbox_inches="tight")
    pyplot().close(fig)
    return path


def submission_figures(table: pd.DataFrame, kind: str, out: Path) -> list[Path]:
    """The figures of one scored submission, written into ``out``."""
    if kind == "lifespan":
        fig, (ax,) = new_figure(5, 4)
        plot_lifespan_vs_horizon(table, ax)
        written = [save(fig, out / "lifespan_vs_horizon.png")]
        fig, (ax,) = new_figure(5, 4)
        plot_survival(table, ax)
        return [*written, save(fig, out / "survival.png")]
    fig, (ax,) = new_figure(6, 4)
    plot_reward_over_time(table, ax)
    return [save(fig, out / "reward_over_time.png")]


def panels(table: pd.DataFrame, groups: dict[str, list[str]], path: Path, kind: str) -> Path:
    """One panel per group of agents (e.g. per rule), lifespan-vs-horizon or reward curves."""
    fig, axes = new_figure(4.5 * len(groups), 4, ncols=len(groups))
    for ax, (title, agents) in zip(axes, groups.items(), strict=True):
        subset = table[table["agent"].isin(agents)]
        if subset.empty:
            ax.set_title(f"{title} (no data)")
            continue
        if kind == "lifespan":
            plot_lifespan_vs_horizon(subset, ax, title, where="below")
        else:
            plot_reward_over_time(subset, ax, title, where="below")
    return save(fig, path)
