"""The figures, checked on what they plot: axis scales, the names in the legend, the
reference lines (lifespan = H, training horizon, perturbation step) and their colour, labels
that do not overlap, a legend that does not cover the data, curves that stay apart."""

import math
from itertools import combinations

import numpy as np
import pytest
from matplotlib.colors import to_rgba

from tests.tables import lifetime_row
from timegen import metrics, plots
from timegen.lifetimes import make_table

BLACK = to_rgba(plots.REFERENCE)


def row(agent, horizon, episode, lifespan, censored=False, perturbed_at=-1, rate=1.0, cap=10**6):
    """One lifetime: ``rate`` reward per step up to H, then half of it (a reward profile)."""
    steps = sorted({s for s in (1, horizon // 2, horizon, 2 * horizon, lifespan) if s <= lifespan})
    returns = [rate * min(s, horizon) + 0.5 * rate * max(s - horizon, 0) for s in steps]
    within = returns[min(2, len(returns) - 1)]
    return lifetime_row(
        agent,
        horizon,
        lifespan,
        censored,
        steps,
        returns,
        seed=episode,
        episode=episode,
        max_lifetime=cap,
        perturbation="pole_mass:scale=5@2H" if perturbed_at >= 0 else "",
        perturbed_at=perturbed_at,
        return_within_h=within,
        return_beyond_h=returns[-1] - within,
    )


HORIZONS = (100, 200, 400, 800, 1600, 3000)


def spanning_table(perturbed=False):
    """Two agents on CartPole: one short-lived (about 2·H), one that reaches 10⁶ at H = 3000."""
    rows = []
    for h in HORIZONS:
        t = 2 * h if perturbed else -1
        for e in range(3):
            rows.append(row("short", h, e, 2 * h + 10 * e + 5, perturbed_at=t))
            long = 10**6 if h == 3000 else 50 * h + e
            rows.append(row("long", h, e, long, censored=long == 10**6, perturbed_at=t))
    return make_table(rows)


def axes():
    fig, (ax,) = plots.new_figure(6, 4)
    return fig, ax


def legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def curve_colours(ax):
    """Colours of the data lines (every line not labelled as a reference)."""
    references = ("lifespan = H", "max_lifetime", "perturbation", "S = ", "L = H", "training")
    return {
        to_rgba(line.get_color())
        for line in ax.get_lines()
        if not str(line.get_label()).startswith(references)
        and not str(line.get_label()).startswith("_")
    }


def test_lifespan_vs_horizon_is_log_log_when_lifespans_span_decades_and_names_every_agent():
    fig, ax = axes()
    plots.plot_lifespan_vs_horizon(spanning_table(), ax)
    assert ax.get_yscale() == "log" and ax.get_xscale() == "log"
    texts = legend_texts(ax)
    assert any(t.startswith("long: fit y = ") for t in texts)
    assert any(t.startswith("short: fit y = 2.00·H") for t in texts)  # L = 2H + 10: slope 2
    assert "lifespan = H (training horizon)" in texts
    assert "max_lifetime 1,000,000 (censored)" in texts
    (same,) = [line for line in ax.get_lines() if line.get_color() == plots.REFERENCE]
    np.testing.assert_allclose(same.get_ydata(), same.get_xdata())  # the line y = H
    plots.pyplot().close(fig)


def test_lifespan_vs_horizon_stays_linear_when_values_span_little():
    table = make_table([row("a", h, e, 3 * h + e) for h in (250, 500, 1000) for e in range(2)])
    fig, ax = axes()
    plots.plot_lifespan_vs_horizon(table, ax)
    assert ax.get_xscale() == "linear" and ax.get_yscale() == "linear"  # 250..3000: x12
    plots.pyplot().close(fig)


def test_the_perturbation_step_is_a_black_line_no_curve_uses():
    fig, ax = axes()
    plots.plot_lifespan_vs_horizon(spanning_table(perturbed=True), ax)
    (step,) = [line for line in ax.get_lines() if line.get_linestyle() == "-."]
    assert to_rgba(step.get_color()) == BLACK
    np.testing.assert_allclose(step.get_ydata(), 2 * np.asarray(step.get_xdata()))  # T = 2H
    assert "perturbation step T = 2·H" in legend_texts(ax)
    cap = to_rgba("0.55")  # the max_lifetime line
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    fits = [line for line in dashed if to_rgba(line.get_color()) != cap]
    markers = [line for line in ax.get_lines() if line.get_marker() in plots.MARKERS]
    assert len(fits) == 2 and len(markers) == 2  # the agents' fitted lines and points
    assert BLACK not in {to_rgba(line.get_color()) for line in fits + markers}
    plots.pyplot().close(fig)


def test_the_legend_sits_outside_the_data():
    fig, ax = axes()
    plots.plot_lifespan_vs_horizon(spanning_table(), ax)
    fig.canvas.draw()
    box, frame = ax.get_legend().get_window_extent(), ax.get_window_extent()
    assert box.x0 >= frame.x1  # right of the axes: it covers no point
    plots.pyplot().close(fig)


def test_survival_of_a_perturbed_table_is_in_the_ranked_ratio():
    table = spanning_table(perturbed=True)
    fig, ax = axes()
    plots.plot_ratio_survival(table, ax)
    assert "(L − T)/H" in ax.get_xlabel()
    short = next(line for line in ax.get_lines() if line.get_label().startswith("short"))
    ratios = metrics.post_perturbation_ratio(table[table["agent"] == "short"])
    assert max(short.get_xdata()) == pytest.approx(ratios.max())  # (L − T)/H, not L/H
    assert "short (0% died before T)" in legend_texts(ax)
    plots.pyplot().close(fig)


def test_survival_of_an_unperturbed_table_is_in_l_over_h_with_the_median_line():
    fig, ax = axes()
    plots.plot_ratio_survival(spanning_table(), ax)
    assert ax.get_xlabel().startswith("L/H") and ax.get_xscale() == "log"
    texts = legend_texts(ax)
    assert {"long", "short"} <= set(texts)
    assert any(t.startswith("S = ½") for t in texts) and "L = H (training horizon)" in texts
    plots.pyplot().close(fig)


def test_identical_curves_stay_distinguishable():
    rows = [row(a, h, e, 3 * h + e) for a in ("twin-a", "twin-b") for h in (100, 200)
            for e in range(3)]  # fmt: skip
    fig, ax = axes()
    plots.plot_ratio_survival(make_table(rows), ax)
    a, b = (line for line in ax.get_lines() if line.get_label().startswith("twin"))
    np.testing.assert_array_equal(a.get_ydata(), b.get_ydata())  # the same curve ...
    assert (a.get_linestyle(), a.get_marker()) != (b.get_linestyle(), b.get_marker())
    assert a.get_markevery() != b.get_markevery()  # ... marked at different places
    plots.pyplot().close(fig)


def reward_table(perturbed=False):
    """Ant-like: three horizons, lifetimes of 10,000 steps."""
    return make_table(
        [
            row(a, h, e, 10_000, censored=True, perturbed_at=2 * h if perturbed else -1, cap=10**4)
            for a in ("ant-a", "ant-b")
            for h in (250, 500, 1000)
            for e in range(2)
        ]
    )


def overlapping(texts):
    boxes = [t.get_window_extent() for t in texts]
    return [(i, j) for (i, a), (j, b) in combinations(enumerate(boxes), 2) if a.overlaps(b)]


@pytest.mark.parametrize("perturbed", [False, True])
def test_reward_over_time_labels_every_horizon_apart_in_black(perturbed):
    fig, ax = axes()
    plots.plot_reward_over_time(reward_table(perturbed), ax)
    fig.canvas.draw()
    labels = [t.get_text().strip() for t in ax.texts]
    expected = ["H=250", "H=500", "H=1000"] + (["T=500", "T=1000", "T=2000"] if perturbed else [])
    assert sorted(labels) == sorted(expected)
    assert overlapping(ax.texts) == []  # not "H=250H=1000"
    assert ax.get_xscale() == "log"  # steps 25 ... 10,000
    verticals = [line for line in ax.get_lines() if len(set(line.get_xdata())) == 1]
    assert {to_rgba(line.get_color()) for line in verticals} == {BLACK}
    assert BLACK not in curve_colours(ax)
    assert {"ant-a H=250", "ant-b H=1000", "training horizon H"} <= set(legend_texts(ax))
    assert ("perturbation step T" in legend_texts(ax)) == perturbed
    plots.pyplot().close(fig)


def test_agents_that_all_fall_before_h_still_show_every_horizon_inside_the_axes():
    table = make_table([row("ant-ann", h, e, 40 + e, cap=10**4) for h in (250, 500, 1000)
                        for e in range(2)])  # fmt: skip
    fig, ax = axes()
    plots.plot_reward_over_time(table, ax)
    fig.canvas.draw()
    low, high = ax.get_xlim()
    assert low <= 250 and high >= 2000  # H and 2·H, not only the 41 steps lived
    curves = [line for line in ax.get_lines() if "ant-ann" in line.get_label()]
    assert curves and all(max(line.get_xdata()) <= 41 for line in curves)  # ends when it fell
    assert all(not t.get_text() for t in ax.xaxis.get_minorticklabels())  # no colliding labels
    assert sorted(t.get_text().strip() for t in ax.texts) == ["H=1000", "H=250", "H=500"]
    inside = ax.get_window_extent()
    assert all(inside.x0 <= t.get_window_extent().x0 <= inside.x1 for t in ax.texts)
    plots.pyplot().close(fig)


def test_reward_figure_has_one_panel_per_horizon_with_agents_coloured_alike():
    fig = plots.reward_figure(reward_table(perturbed=True), "Ant")
    panels = fig.axes
    assert [ax.get_title() for ax in panels] == [f"trained at H = {h}" for h in (250, 500, 1000)]
    colours = [
        {line.get_label(): line.get_color() for line in ax.get_lines() if "ant" in line.get_label()}
        for ax in panels
    ]
    assert colours[0] == colours[1] == colours[2] and len(colours[0]) == 2
    fig.canvas.draw()
    for ax in panels:  # narrow panels: "H=250" and "T=500" are close, yet apart
        assert [t.get_text().strip() for t in ax.texts] == [
            f"H={ax.get_title()[15:]}",
            f"T={2 * int(ax.get_title()[15:])}",
        ]
        assert overlapping(ax.texts) == []
    plots.pyplot().close(fig)


def test_submission_and_panel_figures_are_written(tmp_path):
    table = spanning_table()
    table = table[table["horizon"] <= 200]
    written = plots.submission_figures(table, "lifespan", tmp_path)
    assert [p.name for p in written] == ["lifespan_vs_horizon.png", "survival.png"]
    path = plots.panels(table, {"one": ["short"], "two": ["long"]}, tmp_path / "p.png", "lifespan")
    assert all(p.stat().st_size > 10_000 for p in [*written, path])


def test_spans_decades():
    assert plots.spans_decades([100, 10**6]) and not plots.spans_decades([250, 1000])
    assert not plots.spans_decades([0, 5, math.nan]) and not plots.spans_decades([7])


def many_agents_table(n=plots.MAX_SERIES + 2):
    """``n`` agents, agent ``k`` living ``(k + 2)·H`` (agent 0 to 10⁶ at H = 3000)."""
    rows = []
    for k in range(n):
        for h in HORIZONS:
            for e in range(2):
                life = 10**6 if (k == 0 and h == 3000) else (k + 2) * h + e
                rows.append(row(f"agent-{k:02d}", h, e, life, censored=life == 10**6))
    return make_table(rows)


@pytest.mark.parametrize("kind", ["lifespan_vs_horizon", "survival"])
def test_past_max_series_agents_each_agent_gets_its_own_panel_on_shared_axes(kind):
    table = many_agents_table()
    fig = plots.per_agent_figure(table, kind, "many")
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == table["agent"].nunique()  # the grid's spare panels are hidden
    titles = [ax.get_title().split("\n")[0] for ax in shown]
    assert titles == sorted(table["agent"].unique())
    if kind == "lifespan_vs_horizon":
        assert all("fit y = " in ax.get_title() for ax in shown)
        assert {ax.get_yscale() for ax in shown} == {"log"}  # the whole table spans decades
        assert shown[-1].get_ylim() == shown[0].get_ylim()  # shared
    assert {ax.get_xscale() for ax in shown} == {"log"}
    if kind == "survival":  # every curve starts at the same ratio, the whole table's
        assert len({float(ax.get_lines()[0].get_xdata()[0]) for ax in shown}) == 1
    names = [t.get_text() for t in fig.legends[0].get_texts()]
    reference = "lifespan = H" if kind == "lifespan_vs_horizon" else "L = H"
    assert any(name.startswith(reference) for name in names)  # named once, below the grid
    plots.pyplot().close(fig)


def test_the_board_draws_one_panel_per_agent_only_past_max_series(tmp_path, monkeypatch):
    from timegen.leaderboard.figures import draw_task

    drawn = []
    monkeypatch.setattr(plots, "per_agent_figure", lambda *a: drawn.append(a[1]) or axes()[0])
    draw_task("timegen/CartPole-v1", many_agents_table(plots.MAX_SERIES), tmp_path)
    assert drawn == []  # up to MAX_SERIES agents: one panel
    draw_task("timegen/CartPole-v1", many_agents_table(plots.MAX_SERIES + 1), tmp_path)
    assert drawn == ["lifespan_vs_horizon", "survival"]
