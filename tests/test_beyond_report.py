"""BEYOND.md's verdicts from synthetic results with known answers."""

from __future__ import annotations

import pandas as pd

from patrol_cli.studies import beyond


def _rows(map_name, strategy, params, agents, values, unvisited=0):
    return [
        {
            "map": map_name,
            "weights": "real",
            "strategy": strategy,
            "params": params,
            "agents": agents,
            "seed": i,
            "normalized_average_idleness": v,
            "normalized_worst_idleness": 2 * v,
            "unvisited_nodes": unvisited,
        }
        for i, v in enumerate(values)
    ]


def _frame(preset_values, starved=0):
    rows = []
    for a, value in preset_values.items():
        rows += _rows("map_b", "gbla", "preset=beyond", a, [value] * 3, starved)
        rows += _rows("map_b", "sc", "", a, [4.0])
        rows += _rows("map_b", "hc", "", a, [4.6] * 2)
        rows += _rows("map_b", "cr", "", a, [7.0] * 2)
    return pd.DataFrame(rows)


def test_goal_passes_only_within_ten_percent_of_sc_and_below_hc():
    _, ok = beyond.goal_table(_frame({2: 4.3, 10: 4.39}))
    assert ok == {"sc": True, "hc": True, "starved": True}
    lines, ok = beyond.goal_table(_frame({2: 4.3, 10: 4.5}))  # 4.5 / 4.0 = 1.125
    assert ok == {"sc": False, "hc": True, "starved": True}
    assert "| map_b | 10 | 3 | 4.500 [4.500, 4.500] | 4.000 | 4.600 | 7.000 | 1.125 |" in "\n".join(
        lines
    )
    _, ok = beyond.goal_table(_frame({2: 4.7}))
    assert ok == {"sc": False, "hc": False, "starved": True}
    _, ok = beyond.goal_table(_frame({2: 4.1}, starved=1))
    assert ok == {"sc": True, "hc": True, "starved": False}


def test_maps_table_names_where_the_preset_loses():
    df = _frame({2: 4.3, 5: 5.0})
    df.loc[df["strategy"] == "hc", "normalized_average_idleness"] = [4.6, 4.6, 4.8, 4.8]
    _, losses = beyond.maps_table(df)
    assert losses == ["map_b at 5 agents (to hc)"]
    lines = beyond.ratio_table(_frame({2: 4.4}, starved=2))
    assert lines[2] == "| `gbla[preset=beyond]` | 1.10 (3 starved) |"
