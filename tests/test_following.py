"""The follow share: hand-worked moves, and the moves recorded are the run's decisions."""

from __future__ import annotations

import numpy as np
import pytest

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.world import IDEAL, parse_world
from patrol_cli.studies import following


def test_a_move_follows_another_agents_move_on_the_same_edge_within_the_window():
    recorded = [(10, 0, 1, 2), (15, 1, 1, 2), (100, 2, 1, 2), (12, 1, 3, 4)]
    # Only agent 1's move at 15 has another agent's (agent 0 at 10) within 10 cycles.
    assert following.follow_share(recorded, 10) == pytest.approx(1 / 4)
    assert following.follow_share(recorded, 4) == 0.0
    together = [(5, 0, 1, 2), (5, 1, 1, 2)]  # leaving together: both follow
    assert following.follow_share(together, 0) == 1.0
    assert following.follow_share([(5, 0, 1, 2), (9, 0, 1, 2)], 10) == 0.0  # itself


@pytest.mark.parametrize("world", [None, "robots"])
def test_the_moves_recorded_are_the_runs_decisions(world):
    w = parse_world(world)
    rec = following.moves("map_a", "gbs", 4, w, seed=3, cycles=3000, warmup=500)
    run = Simulation(
        load_map("map_a"), strategies.get("gbs"), 4, np.random.default_rng(3), world=w
    ).run(3000, warmup=500)
    assert len(rec) == run.decisions > 0


def test_the_window_is_the_same_seconds_in_every_world():
    # cumberland: 0.075 m per pixel; the ideal world's 60 cycles are 60 px at 1 m/s, 4.5 s:
    # 22.5 cycles of world: robots (5 per second), rounded to 22.
    g = load_map("cumberland")
    assert following.window_cycles(IDEAL, g) == 60
    assert following.window_cycles(parse_world("robots"), g) == round(60 * 0.075 * 5)
