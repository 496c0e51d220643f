"""Benchmark the world's cost: time per decision in each world, side by side, one core.

For each strategy the ideal, ``noisy`` and ``robots`` worlds run the same map and
population, interleaved (best of three rounds, so machine drift hits every world
alike), for about the same number of decisions: ``robots`` has five cycles per time
unit, so it runs five times the cycles. Prints one JSON object per case and a table
with each world's time per decision relative to the ideal one's. Run with ``make bench``.
"""

from __future__ import annotations

import json
import time

import numpy as np

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.world import parse_world

#: (strategy, map, agents, cycles in the ideal world)
CASES = [
    ("cr", "map_b", 25, 400_000),
    ("sebs", "map_b", 25, 200_000),
    ("hc", "map_b", 25, 200_000),
    ("bbla", "map_b", 25, 400_000),
    ("gbs", "cumberland", 8, 400_000),
]
WORLDS = ["ideal", "noisy", "robots"]


def _run(strategy: str, graph, agents: int, cycles: int, world) -> tuple[float, int]:
    s = strategies.get(strategy)
    sim = Simulation(graph, s, agents, np.random.default_rng(1), world=world)
    t0 = time.perf_counter()
    m = sim.run(cycles)
    return time.perf_counter() - t0, m.decisions


def main() -> None:
    rows = []
    for strategy, map_name, agents, cycles in CASES:
        graph = load_map(map_name)
        worlds = {w: parse_world(w) for w in WORLDS}
        scaled = {w: int(cycles * worlds[w].resolution) for w in WORLDS}
        for w in WORLDS:  # warm numba's caches, untimed
            _run(strategy, graph, agents, 2000, worlds[w])
        best = dict.fromkeys(WORLDS, float("inf"))
        decisions = dict.fromkeys(WORLDS, 0)
        for _ in range(3):
            for w in WORLDS:
                wall, n = _run(strategy, graph, agents, scaled[w], worlds[w])
                if wall / n < best[w]:
                    best[w], decisions[w] = wall / n, n
        for w in WORLDS:
            row = {
                "strategy": strategy,
                "map": map_name,
                "agents": agents,
                "world": w,
                "cycles": scaled[w],
                "decisions": decisions[w],
                "ns_per_decision": round(best[w] * 1e9, 1),
                "relative_to_ideal": round(best[w] / best["ideal"], 3),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    head = f"{'strategy':8} {'map':11} {'agents':>6} {'world':7} {'ns/decision':>11} {'x ideal':>8}"
    print("\n" + head)
    for r in rows:
        print(
            f"{r['strategy']:8} {r['map']:11} {r['agents']:6d} {r['world']:7} "
            f"{r['ns_per_decision']:11.1f} {r['relative_to_ideal']:8.3f}"
        )


if __name__ == "__main__":
    main()
