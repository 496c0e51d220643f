"""The leaderboard: the spec's crowded-team skip, and a report computed from known numbers."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from patrol_cli.experiment.spec import load_spec, parse_spec
from patrol_cli.experiment.tasks import check_tasks, expand
from patrol_cli.reporting import results
from patrol_cli.studies import leaderboard


def test_leaderboard_spec_skips_teams_larger_than_the_map():
    spec = load_spec(Path(__file__).resolve().parents[1] / "configs" / "leaderboard.yaml")
    tasks = expand(spec)
    sizes = {}
    for t in tasks:
        sizes.setdefault(t.map, set()).add(t.agents)
    assert sizes["1r5"] == {1, 2, 4, 5, 6, 8, 10, 12}  # 12 nodes
    assert sizes["map_a"] == {1, 2, 4, 5, 6, 8, 10, 12, 15, 25}
    assert {t.strategy for t in tasks} >= {"sc", "cgg", "msp", "gbs", "sebs"}
    check_tasks(tasks)
    # Without the option the same spec is refused before anything runs.
    plain = parse_spec({"name": "x", "maps": ["1r5"], "strategies": ["cr"], "agents": [25]})
    with pytest.raises(Exception, match="cannot start on distinct nodes"):
        check_tasks(expand(plain))


def _rows():
    # Two maps, two team sizes, strategies a, b, c; seed medians chosen by hand.
    rows = []
    avg = {
        ("m1", 1): {"a": [1.0, 1.2, 5.0], "b": [2.0, 2.0, 2.0], "c": [3.0, 3.0, 3.0]},
        ("m1", 2): {"a": [2.0, 2.0, 2.0], "b": [1.0, 1.0, 9.0], "c": [3.0, 3.0, 3.0]},
        ("m2", 1): {"a": [1.0, 1.0, 1.0], "b": [1.0, 1.0, 1.0], "c": [0.5, 0.5, 0.5]},
    }
    for (m, r), per in avg.items():
        for s, values in per.items():
            for seed, x in enumerate(values):
                rows.append(
                    {
                        "spec": "leaderboard",
                        "map": m,
                        "weights": "real",
                        "strategy": s,
                        "params": "",
                        "agents": r,
                        "seed": seed,
                        "warmup": 10,
                        "cycles": 100,
                        "average_idleness": x,
                        "worst_idleness": 2 * x,
                        "normalized_average_idleness": x,
                        "normalized_worst_idleness": 2 * x,
                        "interval_qmean": 10 * x,
                        "unvisited_nodes": int(s == "c" and m == "m2"),
                        "wall_s": 0.5,
                        "sc_tour_cycles": 12,
                        "sc_predicted_normalized_average": 0.25,
                        "sc_predicted_normalized_worst": 0.5,
                        "lower_bound_normalized_average": 0.125,
                    }
                )
    return pd.DataFrame(rows)


def test_ranks_from_known_medians():
    df = leaderboard.prepare(_rows())
    rk = leaderboard.ranks(df)
    got = {
        (m, r, e): k
        for m, r, e, k in rk[["map", "agents", "entry", "rank"]].itertuples(index=False)
    }
    # m1/1: medians a 1.2, b 2, c 3; m1/2: b 1, a 2, c 3; m2/1: c 0.5, a = b = 1 (tie: 2.5).
    assert got[("m1", 1, "a")] == 1 and got[("m1", 2, "b")] == 1 and got[("m2", 1, "c")] == 1
    assert got[("m2", 1, "a")] == got[("m2", 1, "b")] == 2.5
    table = leaderboard.rank_table(rk)
    assert table.loc["a", "mean rank"] == pytest.approx((1 + 2 + 2.5) / 3)
    assert table.loc["c", "mean rank"] == pytest.approx((3 + 3 + 1) / 3)
    assert table.loc["c", "best"] == 1 and table.loc["c", "worst"] == 3
    assert list(table.index) == ["a", "b", "c"]  # 1.83, 2.17, 2.33


def test_report_bolds_the_best_and_prints_references(tmp_path):
    runs = tmp_path / "runs"
    results.write_csv(_rows(), runs / "results.csv")
    path = leaderboard.write_leaderboard(runs, tmp_path, wall_s=123.0)
    text = path.read_text()
    assert "123 s" in text
    m1 = text.split("## m1")[1].split("## m2")[0]
    avg_table = m1.split("**median normalized worst")[0]
    assert "| a | **1.200** | 2.000 |" in avg_table
    assert "| b | 2.000 | **1.000** |" in avg_table
    assert "| *SC prediction* | *0.250* | *0.250* |" in avg_table
    assert "| *lower bound* | *0.125* | *0.125* |" in avg_table
    m2 = text.split("## m2")[1]
    assert "**0.500 †**" in m2  # c is best on m2 but left a node unvisited
    assert (tmp_path / "leaderboard_ranks.png").stat().st_size > 0


def test_report_without_results_is_one_line_error(tmp_path):
    from typer.testing import CliRunner

    from patrol_cli.cli import app

    res = CliRunner().invoke(
        app,
        ["study", "leaderboard", "--report-only", "--runs", str(tmp_path), "--out", str(tmp_path)],
    )
    assert res.exit_code == 2
    assert "results.csv" in res.output
    assert not (tmp_path / "LEADERBOARD.md").exists()
