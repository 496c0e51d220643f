"""The published rankings judged from per-seed results: hand-worked cells and verdicts."""

from __future__ import annotations

import pandas as pd
import pytest

from patrol_cli.studies import rankings
from patrol_cli.studies.rankings import CLAIMS, Verdict, judge, pair

CLAIM = {c.id: c for c in CLAIMS}
NODES = {"cumberland": 40, "grid": 36, "map_a": 50}
TREE = {"cumberland": False, "grid": False, "map_a": True}


def _rows(map_name, agents, strategy, values, params=""):
    return [
        {
            "map": map_name,
            "agents": agents,
            "strategy": strategy,
            "params": params,
            "seed": i,
            rankings.AVG: v,
        }  # fmt: skip
        for i, v in enumerate(values)
    ]


LOW, HIGH, MID = [1, 2, 3, 4, 5], [6, 7, 8, 9, 10], [2.5, 3.5, 1.5, 4.5, 3]


def test_a_pair_holds_fails_or_ties_on_five_seeds():
    # 5 against 5 without overlap: the exact two-sided p is 2 / C(10, 5) = 0.0079 < 0.05.
    assert pair(LOW, HIGH) == 1 and pair(HIGH, LOW) == -1
    assert pair(LOW, MID) == 0  # overlapping: no significant difference


def test_a_claim_holds_in_its_cells_only():
    df = pd.DataFrame(
        _rows("cumberland", 1, "sebs", HIGH) + _rows("cumberland", 1, "gbs", LOW)  # r < 2: out
        + _rows("cumberland", 2, "sebs", LOW) + _rows("cumberland", 2, "gbs", HIGH)  # holds
        + _rows("cumberland", 4, "sebs", LOW) + _rows("cumberland", 4, "gbs", MID)  # ties
        + _rows("map_a", 2, "sebs", HIGH) + _rows("map_a", 2, "gbs", LOW)  # not patrolling_sim
    )  # fmt: skip
    v = judge(df, CLAIM["A1"], NODES, TREE)
    assert (v.holds, v.ties, v.fails) == (1, 1, 0)
    assert not v.passes and v.text() == "FAIL 1/1/0"


def test_a_claim_against_a_set_holds_against_each():
    cell = (
        _rows("grid", 4, "sebs", LOW) + _rows("grid", 4, "cr", HIGH) + _rows("grid", 4, "hcr", HIGH)
    )
    # hpcc missing: the cell is not played by every side, so it is not in scope.
    assert judge(pd.DataFrame(cell), CLAIM["A3"], NODES, TREE).cells == 0
    both = pd.DataFrame(cell + _rows("grid", 4, "hpcc", HIGH))
    assert judge(both, CLAIM["A3"], NODES, TREE) == Verdict(1, 0, 0)
    tie = pd.DataFrame(cell + _rows("grid", 4, "hpcc", MID))
    assert judge(tie, CLAIM["A3"], NODES, TREE) == Verdict(0, 1, 0)
    fail = pd.DataFrame(cell + _rows("grid", 4, "hpcc", [0.1, 0.2, 0.3, 0.4, 0.5]))
    assert judge(fail, CLAIM["A3"], NODES, TREE) == Verdict(0, 0, 1)


def test_a_variant_with_parameters_is_not_the_strategy():
    df = pd.DataFrame(
        _rows("grid", 2, "dtap", LOW) + _rows("grid", 2, "dtag", HIGH)
        + _rows("grid", 2, "dtag", [0.0] * 5, params="x=1")
    )  # fmt: skip
    assert judge(df, CLAIM["C2"], NODES, TREE) == Verdict(1, 0, 0)


def test_scaling_is_judged_per_map_on_raw_idleness():
    # Raw average idleness = normalized x n / r. grid: normalized 2, 3, 5 at r = 2, 4, 8
    # is raw 36, 27, 22.5, falling: holds. cumberland: normalized 1, 3 at r = 2, 4 is
    # raw 20, 30, rising: fails.
    df = pd.DataFrame(
        _rows("grid", 2, "gbs", [2] * 5) + _rows("grid", 4, "gbs", [3] * 5)
        + _rows("grid", 8, "gbs", [5] * 5) + _rows("cumberland", 2, "gbs", [1] * 5)
        + _rows("cumberland", 4, "gbs", [3] * 5)
    )  # fmt: skip
    assert judge(df, CLAIM["A5"], NODES, TREE) == Verdict(1, 0, 1)


def test_unbalanced_means_tree_like_maps():
    df = pd.DataFrame(
        _rows("map_a", 8, "msp", LOW) + _rows("map_a", 8, "sc", HIGH)
        + _rows("grid", 8, "msp", LOW) + _rows("grid", 8, "sc", HIGH)
        + _rows("map_a", 4, "msp", LOW) + _rows("map_a", 4, "sc", HIGH)
    )  # fmt: skip
    assert judge(df, CLAIM["D2"], NODES, TREE) == Verdict(1, 0, 0)


@pytest.mark.parametrize("name", ["grid", "1r5", "map_corridor"])
def test_tree_like_is_edges_per_node(name):
    from patrol_cli.maps import load_map

    g = load_map(name)
    assert rankings.tree_like(g) == (g.neighbors.size / 2 / g.n_nodes < 1.3)


def test_every_world_but_the_ideal_ones_is_a_spec_in_seconds(tmp_path):
    from patrol_cli.experiment.spec import load_spec

    base = load_spec("configs/leaderboard.yaml")
    for name, world, _ in rankings.WORLDS:
        s = rankings.world_spec(base, name, world, tmp_path)
        if name == "readings":  # the ideal world, the five field strategies at our readings
            assert s.world.ideal and s.eval == base.eval and s.maps == base.maps
            assert {x.name: x.params for x in s.strategies} == rankings.READINGS
            assert s.output_dir() == tmp_path / name / "runs"
            continue
        if world is None:
            assert s is base
            continue
        assert s.world.units == "metres" and s.world.resolution == 5, name
        assert (s.eval.cycles, s.eval.warmup) == (115_000, 10_000)
        assert s.output_dir() == tmp_path / name / "runs"
        assert s.strategies == base.strategies and s.maps == base.maps


BETWEEN = [5.5, 5.6, 5.7, 5.8, 5.9]  # above every LOW, below every HIGH


def test_the_readings_board_is_the_ideal_one_with_their_runs_in_place():
    ideal = pd.DataFrame(
        _rows("grid", 4, "gbs", HIGH) + _rows("grid", 4, "cr", BETWEEN)
        + _rows("grid", 4, "grav", LOW, params="combine=max")
    )  # fmt: skip
    readings = pd.DataFrame(_rows("grid", 4, "gbs", LOW, params="g2=derived"))
    board = rankings.readings_board(ideal, readings)
    by = {(s, p): g[rankings.AVG].tolist() for (s, p), g in board.groupby(["strategy", "params"])}
    assert by == {("gbs", ""): LOW, ("cr", ""): BETWEEN, ("grav", "combine=max"): LOW}
    # On the readings board GBS is below CR in this cell; on the ideal one it is not.
    a2 = CLAIM["A2"]
    cr_only = rankings.Claim(**{**a2.__dict__, "bs": ("cr",)})
    assert judge(board, cr_only, NODES, TREE).holds == 1
    assert judge(ideal, cr_only, NODES, TREE).fails == 1


def test_the_follow_share_table_is_a_mean_over_seeds():
    df = pd.DataFrame(
        [
            {
                "world": w,
                "map": "cumberland",
                "agents": 4,
                "strategy": "gbs",
                "seed": s,
                "follow_share": x,
            }  # fmt: skip
            for w, s, x in [
                ("ideal", 0, 0.5),
                ("ideal", 1, 0.7),
                ("robots", 0, 0.1),
                ("robots", 1, 0.2),
            ]  # fmt: skip
        ]
    )
    lines = rankings._following_lines(df)
    assert "| cumberland | 4 | gbs | 60% | 15% |" in lines
