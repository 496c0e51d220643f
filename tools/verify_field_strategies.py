"""Why gbs and cbls rank low on the leaderboard: their rule's parts, arm by arm.

Design (fixed before the first run): maps 1r5, grid, cumberland, example, map_a, map_b;
team sizes 1, 2, 4, 8; seeds 0, 1, 2; 23,000 measured cycles after 2,000 of warm-up,
real weights, random distinct starts (the leaderboard's scale). Arms:

* gbs and sebs with the derived G2 = (C/r)/c_min (``g2: derived``, their default when
  this was run), with 4 x that G2, and with G2 = 1e12 (the likelihood never saturates:
  gbs is then the argmax of I/c); cr for reference;
* cbls with the count rule (``reward_rule: counts``), with the source's rule as compiled
  (``reward_rule: source``, the default) and without learning (histogram fixed at 1: the
  prior alone).

Printed: the median over seeds of the normalized average idleness per arm, map and team
size, and for gbs with the default G2 the share of decisions taken among two or more
saturated neighbours (P = 1, a random tie), from 5,000 cycles of the reference loop.

Run: ``python tools/verify_field_strategies.py`` (about a minute on one core).
"""

from __future__ import annotations

import sys

import numpy as np

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.strategy import Strategy
from patrol_cli.strategies import bayesian

MAPS = ("1r5", "grid", "cumberland", "example", "map_a", "map_b")
AGENTS = (1, 2, 4, 8)
SEEDS = (0, 1, 2)
CYCLES, WARMUP = 23_000, 2_000


def run(
    graph,
    name,
    agents,
    seed,
    params=None,
    strategy=None,
    backend="kernel",
    cycles=CYCLES,
    warmup=WARMUP,
):
    """One run: the simulation and its window's metrics."""
    s = strategy or strategies.get(name)
    sim = Simulation(
        graph, s, agents, np.random.default_rng(seed), params=s.make_params(params), backend=backend
    )
    return sim, sim.run(cycles=cycles, warmup=warmup)


DERIVED = {"g2": "derived"}


def default_g2(graph, agents):
    """The G2 gbs and sebs derive for this map and team size."""
    s = strategies.get("gbs")
    sim = Simulation(graph, s, agents, np.random.default_rng(0), params=s.make_params(DERIVED))
    return float(sim.ss.consts[1])


def arms(graph, agents):
    """The design's arms: (label, strategy, parameters)."""
    g2 = default_g2(graph, agents)
    return [
        ("cr", "cr", None),
        ("gbs", "gbs", DERIVED),
        ("gbs G2x4", "gbs", {"g2": 4 * g2}),
        ("gbs G2=1e12", "gbs", {"g2": 1e12}),
        ("sebs", "sebs", DERIVED),
        ("sebs G2x4", "sebs", {"g2": 4 * g2}),
        ("sebs G2=1e12", "sebs", {"g2": 1e12}),
        ("cbls count rule", "cbls", {"reward_rule": "counts"}),
        ("cbls source rule", "cbls", None),  # the default
        ("cbls no learning", "cbls", {"h_min": 1.0, "h_max": 1.0}),
    ]


def saturated_share(graph, agents):
    """Share of gbs decisions taken at random among >= 2 neighbours with P = 1."""
    base = strategies.get("gbs")
    tally = [0, 0]

    def counting_decide(g, sim, ss, rng, agent, t):
        values = bayesian.values_py(False, g, sim, ss, agent, t)
        tally[0] += 1
        tally[1] += sum(1 for x in values if x == 1.0) >= 2
        return bayesian.gbs_decide_py(g, sim, ss, rng, agent, t)

    counting = Strategy(
        name="gbs",
        summary=base.summary,
        params=base.params,
        prepare=base.prepare,
        decide=base.decide,
        decide_py=counting_decide,
        extra=base.extra,
    )
    run(graph, "gbs", agents, 0, DERIVED, counting, backend="reference", cycles=5000, warmup=WARMUP)
    return tally[1] / max(tally[0], 1)


def main() -> int:
    """Print one table per map."""
    for map_name in MAPS:
        graph = load_map(map_name)
        table: dict[str, list[float]] = {}
        for agents in AGENTS:
            for label, name, params in arms(graph, agents):
                vals = [
                    run(graph, name, agents, seed, params)[1].normalized_average_idleness
                    for seed in SEEDS
                ]
                table.setdefault(label, []).append(float(np.median(vals)))
        share = [saturated_share(graph, a) for a in AGENTS]
        g2s = [default_g2(graph, a) for a in AGENTS]
        print(f"\n## {map_name}\n")
        print("| arm | " + " | ".join(f"r={a}" for a in AGENTS) + " |")
        print("|---|" + "---|" * len(AGENTS))
        for label, row in table.items():
            print(f"| {label} | " + " | ".join(f"{x:.2f}" for x in row) + " |")
        print("| *default G2* | " + " | ".join(f"{x:.2f}" for x in g2s) + " |")
        print(
            "| *gbs: share of saturated random ties* | "
            + " | ".join(f"{x:.2f}" for x in share)
            + " |"
        )
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
