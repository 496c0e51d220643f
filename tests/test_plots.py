"""Plots take a DataFrame and return a Figure whose lines carry the data."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from patrol_cli.maps import load_map
from patrol_cli.reporting import plots


def _df():
    rows = []
    for s, base in (("cr", 6.0), ("gbla", 4.0)):
        for r in (2, 5, 10):
            for seed in range(3):
                rows.append(
                    {
                        "map": "map_b",
                        "weights": "real",
                        "strategy": s,
                        "params": "",
                        "agents": r,
                        "seed": seed,
                        "normalized_average_idleness": base + (0, 1, 5)[seed],
                        "normalized_worst_idleness": 3 * base + seed,
                        "average_idleness": base,
                        "sc_predicted_normalized_average": 2.0,
                        "lower_bound_normalized_average": 1.0,
                        "sc_predicted_normalized_worst": 4.0,
                    }
                )
    return pd.DataFrame(rows)


def _containers(ax):
    return {
        c.get_label(): c for c in ax.containers if not c.get_label().startswith("_container")
    }  # unlabelled IQR bars


def test_fig4_plots_medians_with_iqr_bars_and_the_references():
    fig = plots.fig4(_df())
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    marks = _containers(ax)
    assert set(marks) == {"cr", "gbla"}  # no mean unless asked for
    cr = marks["cr"]
    np.testing.assert_allclose(cr.lines[0].get_ydata(), [7.0, 7.0, 7.0])  # median of 6, 7, 11
    # The IQR bar of each population: 25th and 75th percentiles, 6.5 and 9.0.
    for segment in cr.lines[2][0].get_segments():
        np.testing.assert_allclose(segment[:, 1], [6.5, 9.0])
    refs = {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}
    assert set(refs) == {"Single Cycle prediction", "lower bound"}
    np.testing.assert_allclose(refs["lower bound"].get_ydata(), [1.0, 1.0, 1.0])
    # Side by side within a population, centred on it.
    x_cr, x_gbla = cr.lines[0].get_xdata(), marks["gbla"].lines[0].get_xdata()
    np.testing.assert_allclose((x_cr + x_gbla) / 2, [2, 5, 10])
    assert (x_cr < x_gbla).all()


def test_fig4_mean_is_optional():
    marks = _containers(plots.fig4(_df(), show_mean=True).axes[0])
    np.testing.assert_allclose(marks["_mean cr"].lines[0].get_ydata(), [8.0, 8.0, 8.0])


def test_legend_outside_the_axes_once_for_all_panels():
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    df = pd.concat([_df(), _df().assign(map="map_a")])
    fig = plots.fig4(df)
    FigureCanvasAgg(fig).draw()
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    legend = fig.legends[0]
    assert [t.get_text() for t in legend.get_texts()] == [
        "cr",
        "gbla",
        "Single Cycle prediction",
        "lower bound",
    ]
    box = legend.get_window_extent()
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent())


def test_one_colour_per_strategy_everywhere_and_learners_bolder():
    alone = _containers(plots.fig4(_df()[_df()["strategy"] == "gbla"]).axes[0])
    both = _containers(plots.fig4(_df()).axes[0])
    gbla = both["gbla"].lines[0]
    assert alone["gbla"].lines[0].get_color() == gbla.get_color() == plots.colour("gbla")
    assert both["cr"].lines[0].get_color() == plots.colour("cr") != plots.colour("gbla")
    assert gbla.get_linewidth() > both["cr"].lines[0].get_linewidth()
    curve = pd.DataFrame(
        {
            "strategy": "gbla",
            "params": "",
            "seed": [0, 0],
            "cycle": [100, 200],
            "average_idleness": [10, 6],
        }
    )
    assert plots.curves(curve).axes[0].get_lines()[0].get_color() == plots.colour("gbla")
    # Every name gets the same colour in every run of the program; variants are shades.
    assert plots.colour("my.plugin:S") == plots.colour("my.plugin:S")
    assert plots.colour("gbla[reward=team]") not in (plots.colour("gbla"), plots.colour("cr"))
    assert len({plots.colour(s) for s in plots.COLOURS}) == len(plots.COLOURS)


def test_paper_style_one_bar_group_per_population():
    df = _df()
    ax = plots.fig4(df, style="paper").axes[0]
    bars = _containers(ax)
    assert set(bars) == {"cr", "gbla"}
    assert [t.get_text() for t in ax.get_xticklabels()] == ["2", "5", "10"]
    for name, median in (("cr", 7.0), ("gbla", 5.0)):
        heights = [p.get_height() for p in bars[name].patches]
        np.testing.assert_allclose(heights, [median] * 3)
    centres = {n: [p.get_x() + p.get_width() / 2 for p in bars[n].patches] for n in bars}
    np.testing.assert_allclose(
        (np.array(centres["cr"]) + centres["gbla"]) / 2, [0, 1, 2], atol=1e-12
    )
    assert bars["gbla"].patches[0].get_linewidth() > bars["cr"].patches[0].get_linewidth()
    assert ax.get_yscale() == "linear"


def test_worst_and_curves_and_fig3():
    assert set(_containers(plots.worst(_df()).axes[0])) == {"cr", "gbla"}
    curve = pd.DataFrame(
        {
            "strategy": "gbla",
            "params": "reward=selfish",
            "seed": [0, 0, 1, 1],
            "cycle": [100, 200, 100, 200],
            "average_idleness": [10, 6, 12, 8],
        }
    )
    fig = plots.curves(curve)
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), [11, 7])
    res = _df().assign(params="reward=selfish")
    fig3 = plots.fig3(res[res["strategy"] == "gbla"], curve)
    assert len(fig3.axes) == 2


def test_territories_colours_each_node_by_its_main_visitor():
    g = load_map("ring:6")
    visits = np.zeros((2, 6), int)
    visits[0, :3] = 5
    visits[1, 3:5] = 5  # node 5 never visited
    fig = plots.territories(g, visits)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PathCollection

    FigureCanvasAgg(fig).draw()
    nodes = [c for c in fig.axes[0].collections if isinstance(c, PathCollection)][0]
    colours = [tuple(np.round(c, 3)) for c in nodes.get_facecolors()]
    assert colours[0] == colours[1] == colours[2] != colours[3] == colours[4]
    assert colours[5] not in colours[:5]  # unvisited: the 'bad' colour


def test_plot_command_rejects_an_unknown_style(tmp_path):
    from typer.testing import CliRunner

    from patrol_cli.cli import app

    res = CliRunner().invoke(app, ["plot", str(tmp_path), "--style", "fancy"])
    assert res.exit_code == 2 and "--style: lines or paper, not 'fancy'" in res.output
