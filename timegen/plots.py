"""Paper-style figures from the lifetimes table (matplotlib, headless).

- :func:`plot_lifespan_vs_horizon`: mean uncapped lifespan against training horizon with
  the fitted line ``y = A·x + B`` (the paper's Figures 2–3);
- :func:`plot_survival`: Kaplan–Meier survival curves per training horizon;
- :func:`plot_reward_over_time`: cumulative reward over time with the training horizon as a
  red dashed vertical line (the paper's Figures 6–7).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from timegen import metrics


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_lifespan_vs_horizon(table: pd.DataFrame, ax: Any, title: str | None = None) -> None:
    """Mean uncapped lifespan (95% CI) per training horizon, with the least-squares line."""
    summary = metrics.lifespan_by_horizon(table)
    fits = metrics.horizon_regression(table).set_index("agent")
    for agent, rows in summary.groupby("agent"):
        x = rows["horizon"].to_numpy(float)
        y = rows["mean_lifespan"].to_numpy(float)
        err = np.vstack([y - rows["mean_lifespan_low"], rows["mean_lifespan_high"] - y])
        points = ax.errorbar(x, y, yerr=np.nan_to_num(err), fmt="o", capsize=3, label=agent)
        a, b = fits.loc[agent, "A"], fits.loc[agent, "B"]
        if np.isfinite(a):
            grid = np.linspace(0, x.max() * 1.05, 50)
            ax.plot(grid, a * grid + b, "--", color=points[0].get_color(),
                    label=f"y = {a:.2f}x + {b:.0f}")  # fmt: skip
    limit = table["max_lifetime"].max()
    if (table["censored"]).any():
        ax.axhline(limit, color="grey", lw=0.8, ls=":", label=f"max_lifetime {limit:,}")
    ax.set_xlabel("training horizon H (steps)")
    ax.set_ylabel("mean uncapped lifespan (steps)")
    ax.set_title(title or "lifespan vs training horizon")
    ax.legend(fontsize=7)


def plot_survival(table: pd.DataFrame, ax: Any, title: str | None = None) -> None:
    """Kaplan–Meier survival S(t) of uncapped lifetimes, one curve per (agent, horizon)."""
    for (agent, horizon), (times, survival) in metrics.survival_curves(table).items():
        t = np.concatenate([[1.0], times])
        s = np.concatenate([[1.0], survival])
        ax.step(t, s, where="post", label=f"{agent} H={horizon}")
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("step t")
    ax.set_ylabel("S(t): share of lifetimes still alive")
    ax.set_title(title or "Kaplan–Meier survival")
    ax.legend(fontsize=7)


def plot_reward_over_time(table: pd.DataFrame, ax: Any, title: str | None = None) -> None:
    """Mean cumulative reward C(t) per horizon; the training horizon as a red dashed line."""
    end = int(table["lifespan"].max())
    steps = np.unique(np.linspace(1, end, 400).astype(int))
    curves = metrics.reward_curves(table, steps)
    for (agent, horizon), rows in curves.groupby(["agent", "horizon"]):
        line = ax.plot(rows["step"], rows["cumulative_return"], label=f"{agent} H={horizon}")
        ax.axvline(horizon, color="red", ls="--", lw=1, alpha=0.8)
        ax.annotate(f"H={horizon}", (horizon, 0), color=line[0].get_color(), fontsize=7)
    ax.set_xlabel("step t")
    ax.set_ylabel("cumulative reward C(t)")
    ax.set_title(title or "reward over time (red dashed: training horizon)")
    ax.legend(fontsize=7)


def save(fig: Any, path: Path) -> Path:
    """Save and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def submission_figures(table: pd.DataFrame, kind: str, out: Path) -> list[Path]:
    """The figures of one scored submission, written into ``out``."""
    plt = _pyplot()
    written = []
    if kind == "lifespan":
        fig, ax = plt.subplots(figsize=(5, 4))
        plot_lifespan_vs_horizon(table, ax)
        written.append(save(fig, out / "lifespan_vs_horizon.png"))
        fig, ax = plt.subplots(figsize=(5, 4))
        plot_survival(table, ax)
        written.append(save(fig, out / "survival.png"))
    else:
        fig, ax = plt.subplots(figsize=(6, 4))
        plot_reward_over_time(table, ax)
        written.append(save(fig, out / "reward_over_time.png"))
    return written


def panels(table: pd.DataFrame, groups: dict[str, list[str]], path: Path, kind: str) -> Path:
    """One panel per group of agents (e.g. per rule), lifespan-vs-horizon or reward curves."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(groups), figsize=(4.5 * len(groups), 4), squeeze=False)
    for ax, (title, agents) in zip(axes[0], groups.items(), strict=True):
        subset = table[table["agent"].isin(agents)]
        if subset.empty:
            ax.set_title(f"{title} (no data)")
            continue
        if kind == "lifespan":
            plot_lifespan_vs_horizon(subset, ax, title)
        else:
            plot_reward_over_time(subset, ax, title)
    return save(fig, path)
