"""LEARNERS.md: learner cells beside the board's best, with places computed from known medians."""

from __future__ import annotations

import pandas as pd
import pytest

from patrol_cli.reporting import results
from patrol_cli.studies import leaderboard, leaderboard_learners


def _row(strategy, agents, seed, x, unvisited=0):
    return {
        "spec": "s",
        "map": "m1",
        "weights": "real",
        "strategy": strategy,
        "params": "",
        "agents": agents,
        "seed": seed,
        "warmup": 10,
        "cycles": 100,
        "train_cycles": 600,
        "average_idleness": x,
        "worst_idleness": 2 * x,
        "normalized_average_idleness": x,
        "normalized_worst_idleness": 2 * x,
        "interval_qmean": 10 * x,
        "unvisited_nodes": unvisited,
        "wall_s": 1.0,
        "sc_tour_cycles": 12,
        "sc_predicted_normalized_average": 0.25,
        "sc_predicted_normalized_worst": 0.5,
        "lower_bound_normalized_average": 0.125,
    }


def _tables(tmp_path):
    # Board on m1: sc 2.0 / 1.0, hc 3.0 / 4.0, cr 5.0 / 0.5 at 2 / 5 agents.
    board = [
        _row(s, a, seed, x)
        for s, per in {
            "sc": {2: 2.0, 5: 1.0},
            "hc": {2: 3.0, 5: 4.0},
            "cr": {2: 5.0, 5: 0.5},
        }.items()
        for a, x in per.items()
        for seed in range(2)
    ]
    # gbla: medians 2.5 (seeds 2, 3) at 2 agents and 6.0 at 5 (a node unvisited in one seed).
    learn = [
        _row("gbla", 2, 0, 2.0),
        _row("gbla", 2, 1, 3.0),
        _row("gbla", 5, 0, 6.0, unvisited=1),
        _row("gbla", 5, 1, 6.0),
    ]
    results.write_csv(pd.DataFrame(board), tmp_path / "board" / "results.csv")
    results.write_csv(pd.DataFrame(learn), tmp_path / "learn" / "results.csv")
    return leaderboard.prepare(pd.DataFrame(learn)), leaderboard.prepare(pd.DataFrame(board))


def test_places_from_known_medians(tmp_path):
    learn, board = _tables(tmp_path)
    pl = leaderboard_learners.places(learn, board).set_index("agents")
    # 2 agents: 2.5 is beaten by sc (2.0) only -> place 2 of 4; 5 agents: worst -> 4 of 4.
    assert pl.loc[2, "place"] == 2 and pl.loc[2, "best_entry"] == "sc"
    assert pl.loc[2, "ratio"] == pytest.approx(2.5 / 2.0)
    assert pl.loc[5, "place"] == 4 and pl.loc[5, "best_entry"] == "cr"
    assert (pl["of"] == 4).all()


def test_report_marks_training_and_the_board_rows(tmp_path):
    _tables(tmp_path)
    path = leaderboard_learners.write_learners(
        tmp_path / "learn", tmp_path / "board", tmp_path, wall_s=42.0
    )
    text = path.read_text()
    assert "600 cycles" in text and "42 s" in text
    assert "| gbla (trained on this map) | 2.500 | 6.000 † |" in text
    assert "| *best non-learner (board)* | 2.000 (sc) | 0.500 (cr) |" in text
    assert "| *hc (board)* | 3.000 | 4.000 |" in text
    assert "| gbla | 3.00 of 4 | 2 | 4 | 2 |" in text


def test_missing_board_is_one_line_error(tmp_path, capsys):
    _tables(tmp_path)
    from typer.testing import CliRunner

    from patrol_cli.cli import app

    args = [
        "study",
        "leaderboard-learners",
        "--report-only",
        "--runs",
        str(tmp_path / "learn"),
        "--board",
        str(tmp_path / "nope"),
        "--out",
        str(tmp_path),
    ]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2
    assert "make leaderboard" in res.output
    assert not (tmp_path / "LEARNERS.md").exists()
