r"""How often an agent repeats another agent's move: the measure of a platoon.

Robots that share idleness and announce nothing can fall into platoons: one walks the
edge another walked a moment before, and the pair revisits what was just visited. The
*follow share* of a run is the share of its moves ``u -> v`` that another agent made,
``u -> v`` too, within a window before it: :data:`WINDOW` cycles of the ideal world, and
in a world in seconds the same seconds (:func:`window_cycles`). Measured from the moves the
strategy decides, recorded through the reference loop (the same run as the compiled
one, tested equal), over the evaluation window after warm-up.
"""

from __future__ import annotations

import bisect
from collections import defaultdict
from dataclasses import replace
from typing import Any

import numpy as np

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.world import WorldSpec

#: The window of a follow, in cycles of the ideal world; another world takes the same
#: seconds (:func:`window_cycles`).
WINDOW = 60


def moves(
    map_name: str, strategy: str, agents: int, world: WorldSpec, seed: int, cycles: int,
    warmup: int,
) -> list[tuple[int, int, int, int]]:  # fmt: skip
    """Every move ``(cycle, agent, u, v)`` decided in the window after ``warmup`` cycles."""
    s = strategies.get(strategy)
    out: list[tuple[int, int, int, int]] = []

    def decide(g: Any, sim: Any, ss: Any, rng: Any, a: int, t: int) -> int:
        k = int(s.decide_py(g, sim, ss, rng, a, t))
        if t > warmup:
            out.append((t, a, int(sim.position[a]), int(g.neighbors[k])))
        return k

    recording = replace(s, decide_py=decide, run_segment=None)
    graph = load_map(map_name)
    sim = Simulation(
        graph, recording, agents, np.random.default_rng(seed), world=world, backend="reference"
    )
    sim.run(cycles, warmup=warmup)
    return out


def follow_share(recorded: list[tuple[int, int, int, int]], window: int) -> float:
    """Share of the moves another agent made on the same edge within ``window`` cycles before.

    A move at cycle ``t`` follows one at ``t'`` when ``t - window <= t' <= t`` (the same
    cycle counts: two agents leaving together along one edge are a platoon of two).
    """
    if not recorded:
        return float("nan")
    times: dict[tuple[int, int], list[int]] = defaultdict(list)
    who: dict[tuple[int, int], list[int]] = defaultdict(list)
    for t, a, u, v in sorted(recorded):
        times[(u, v)].append(t)
        who[(u, v)].append(a)
    follows = 0
    for t, a, u, v in recorded:
        ts, agents = times[(u, v)], who[(u, v)]
        lo = bisect.bisect_left(ts, t - window)
        hi = bisect.bisect_right(ts, t)
        if any(b != a for b in agents[lo:hi]):
            follows += 1
    return follows / len(recorded)


#: (map, agents) of the measure: the cells the ideal board's platoons were found in.
CELLS = (("cumberland", 4), ("cumberland", 8), ("1r5", 4), ("1r5", 8))
STRATEGIES = ("gbs", "sebs", "cr")
SEEDS = (0, 1)


def window_cycles(world: WorldSpec, graph: Any) -> int:
    """:data:`WINDOW` cycles of the ideal world, as the same seconds in ``world``'s cycles."""
    from patrol_cli.sim.world import IDEAL, seconds_per_cycle

    ideal = seconds_per_cycle(IDEAL, graph, 1.0)
    return max(1, round(WINDOW * ideal / seconds_per_cycle(world, graph, 1.0)))


def measure(worlds: dict[str, tuple[WorldSpec, int, int]]) -> list[dict]:
    """The follow share of :data:`STRATEGIES` in :data:`CELLS` in each world.

    ``worlds``: name -> (world, measured cycles, warm-up cycles). One row per world,
    map, agents, strategy and seed.
    """
    rows = []
    for name, (world, cycles, warmup) in worlds.items():
        for map_name, agents in CELLS:
            window = window_cycles(world, load_map(map_name))
            for strategy in STRATEGIES:
                for seed in SEEDS:
                    rec = moves(map_name, strategy, agents, world, seed, cycles, warmup)
                    rows.append(
                        {
                            "world": name,
                            "map": map_name,
                            "agents": agents,
                            "strategy": strategy,
                            "seed": seed,
                            "window_cycles": window,
                            "moves": len(rec),
                            "follow_share": follow_share(rec, window),
                        }  # fmt: skip
                    )
    return rows


__all__ = ["CELLS", "WINDOW", "follow_share", "measure", "moves", "window_cycles"]
