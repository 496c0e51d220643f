"""Benchmark the compiled loop: agent-decisions/s and cycles/s, one core.

Prints one JSON object per case (machine-readable) and a table. The first call of
each case warms numba's cache and is not timed. Run with ``make bench``.
"""

from __future__ import annotations

import json
import resource
import sys
import time

import numpy as np

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation

#: (label, map, weights, strategy, agents, cycles)
CASES = [
    ("cr", "map_b", "real", "cr", 25, 1_000_000),
    ("random", "grid:10x10", "real", "random", 25, 1_000_000),
]
EXTRA = [
    c
    for name in ("hc", "sc")
    if name in strategies.REGISTRY
    for c in [(name, "map_b", "real", name, 25, 1_000_000)]
]


def run_case(map_name: str, weights: str, strategy: str, agents: int, cycles: int) -> dict:
    graph = load_map(map_name)
    s = strategies.get(strategy)
    Simulation(graph, s, agents, np.random.default_rng(0), weights=weights).run(1000)  # warm
    wall = float("inf")
    for _ in range(3):  # best of three: the machine is shared
        sim = Simulation(graph, s, agents, np.random.default_rng(1), weights=weights)
        t0 = time.perf_counter()
        m = sim.run(cycles)
        wall = min(wall, time.perf_counter() - t0)
    return {
        "map": map_name,
        "weights": weights,
        "strategy": strategy,
        "agents": agents,
        "cycles": cycles,
        "wall_s": round(wall, 4),
        "decisions": m.decisions,
        "decisions_per_s": round(m.decisions / wall),
        "cycles_per_s": round(cycles / wall),
        "normalized_average_idleness": round(m.normalized_average_idleness, 4),
    }


def main() -> None:
    rows = []
    for label, *case in CASES + EXTRA:
        row = {"case": label, **run_case(*case)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(
        f"\n{'case':8} {'map':11} {'agents':>6} {'cycles':>9} {'wall s':>7} "
        f"{'Mdecisions/s':>12} {'Mcycles/s':>9}"
    )
    for r in rows:
        print(
            f"{r['case']:8} {r['map']:11} {r['agents']:6d} {r['cycles']:9d} {r['wall_s']:7.3f} "
            f"{r['decisions_per_s'] / 1e6:12.2f} {r['cycles_per_s'] / 1e6:9.2f}"
        )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {rss:.0f} MB", file=sys.stderr)


if __name__ == "__main__":
    main()
