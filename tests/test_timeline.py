"""``patrol plot timeline``: windowed idleness of real runs, medians over seeds, events."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from patrol_cli.cli import app
from patrol_cli.reporting.timeline import load_runs, timeline

EVENTS = [{"at": 100, "remove_agents": 1}, {"at": 250, "add_agents": 1}]


def _eval(tmp_path, name, **change):
    """A tiny evaluation: cr and random, 3 seeds, 400 cycles in windows of 50, two events."""
    spec = {
        "name": name,
        "maps": ["map_a"],
        "strategies": ["cr", "random"],
        "agents": [3],
        "seeds": [0, 1, 2],
        "eval": {"cycles": 400, "series_every": 50, "steady_windows": 2},
        "events": EVENTS,
        **change,
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / name
    res = CliRunner().invoke(app, ["eval", str(path), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return _eval(tmp_path_factory.mktemp("timeline"), "dyn")


def test_patrol_plot_timeline_writes_the_figure(runs, tmp_path):
    res = CliRunner().invoke(
        app, ["plot", "timeline", str(runs), "-o", str(tmp_path / "tl"), "--svg"]
    )
    assert res.exit_code == 0, res.output
    assert (tmp_path / "tl.png").stat().st_size > 5000 and (tmp_path / "tl.svg").is_file()
    default = CliRunner().invoke(app, ["plot", "timeline", str(runs)])
    assert default.exit_code == 0 and (runs / "timeline.png").is_file()


def test_the_timeline_is_the_median_over_seeds_with_events(runs):
    series, events = load_runs([runs])
    assert events == [(100, "remove_agents"), (250, "add_agents")]
    assert set(series["arm"]) == {"cr", "random"} and len(series) == 2 * 3 * 8
    fig = timeline(series, "average_idleness", events)
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    # The cr line, worked out from the three runs' own series.csv files.
    results = pd.read_csv(runs / "results.csv")
    own = pd.concat(
        [
            pd.read_csv(runs / r / "series.csv")
            for r in results.loc[results["strategy"] == "cr", "run_id"]
        ]
    )
    assert len(own) == 3 * 8
    median = own.groupby("cycle")["average_idleness"].median()
    assert np.array_equal(lines["cr"].get_xdata(), median.index)
    assert np.allclose(lines["cr"].get_ydata(), median.to_numpy())
    assert len(ax.collections) == 2  # one IQR band per strategy
    vertical = sorted(
        line.get_xdata()[0]
        for line in ax.get_lines()
        if line.get_label().startswith("_") and len(set(line.get_xdata())) == 1
    )
    assert vertical == [100, 250]
    # The agents column shows the events themselves: 3, then 2 after cycle 100, then 3.
    agents = own.groupby("cycle")["agents"].median()
    assert agents[100] == 3 and agents[150] == 2 and agents[300] == 3


def test_two_directories_label_their_arms(runs, tmp_path):
    other = _eval(tmp_path, "dyn2", strategies=["cr"])
    series, _ = load_runs([runs, other])
    assert set(series["arm"]) == {"cr (dyn)", "random (dyn)", "cr (dyn2)"}
    res = CliRunner().invoke(
        app, ["plot", "timeline", str(runs), str(other), "-o", str(tmp_path / "both")]
    )
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plot", "timeline"], "timeline: give one or more output directories"),
        (["plot", "timeline", "{empty}"], "no results.csv"),
        (["plot", "timeline", "{runs}", "--value", "speed"], "--value: one of average_idleness"),
        (["plot", "timeline", "{static}"], "series.csv: no such file"),
        (["plot", "{runs}", "{runs}"], "OUTPUT: one output directory, not 2"),
    ],
    ids=["no-dirs", "no-results", "value", "no-series", "plot-two"],
)
def test_bad_timeline_input_is_one_line_exit_2(runs, tmp_path, args, message):
    static = runs.parent / "static"
    if not static.exists():
        static = _eval(runs.parent, "static", events=[], strategies=["cr"], seeds=[0])
    dirs = {"runs": str(runs), "empty": str(tmp_path), "static": str(static)}
    res = CliRunner().invoke(app, [a.format(**dirs) for a in args])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]


def test_an_empty_series_or_a_broken_spec_is_one_line_exit_2(runs, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(runs, copy)
    run_dir = next(p for p in sorted(copy.iterdir()) if (p / "series.csv").is_file())
    (run_dir / "series.csv").write_text("")
    res = CliRunner().invoke(app, ["plot", "timeline", str(copy)])
    assert res.exit_code == 2 and res.output.strip().splitlines() == [
        f"error: {run_dir / 'series.csv'}: not a series.csv (No columns to parse from file)"
    ]
    shutil.copyfile(runs / run_dir.name / "series.csv", run_dir / "series.csv")
    (run_dir / "spec.yaml").write_text("events:\n  - {at: 5}\n")
    res = CliRunner().invoke(app, ["plot", "timeline", str(copy)])
    assert res.exit_code == 2 and res.output.strip().splitlines() == [
        f"error: {run_dir / 'spec.yaml'}: events.0: expected {{at: CYCLE, <kind>: ...}}"
    ]
