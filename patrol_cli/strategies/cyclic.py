r"""Cyclic (``cgg``, patrolling_sim's ``CYC``): every agent on one closed walk, from its own start.

CGG, the Cyclic Algorithm for Generic Graphs (Portugal & Rocha, "MSP algorithm:
multi-robot patrolling based on territory allocation using balanced graph
partitioning", ACM SAC 2010, where it builds MSP's routes; evaluated as a team
strategy in Portugal & Rocha, "Multi-robot patrolling algorithms: examining
performance and scalability", *Advanced Robotics* 27(5), 2013, after Chevaleyre
2004's single-cycle strategy): a closed walk visiting every vertex is
computed once, and every robot follows it in the same direction, each starting at
the point of the walk where it happens to stand. Unlike :mod:`single_cycle` (``sc``),
the robots are *not* placed evenly: they keep the spec's start nodes, so the gaps
between them are whatever the starts make them, and stay so for ever.

The walk is Single Cycle's (:func:`patrol_cli.strategies.paths.single_cycle_walk`,
a TSP tour of the shortest-path metric closure, each leg expanded into its shortest
path), so ``cgg`` and ``sc`` patrol the same walk and differ only in the spacing.
Differences from patrolling_sim: its walk comes from a Hamiltonian-cycle search
(falling back to a longest path with detours when the graph has no Hamiltonian
cycle); here it is the shorter TSP walk of the metric closure, which exists on every
connected map. An agent whose start node the walk passes more than once starts from
the first pass (the walk's order from node 0). Agents start moving at cycle 0 (no
waits, unlike ``sc``).

Events: on a blocked or reopened edge the walk is recomputed on the open
graph and every agent joins it at the first pass through its node (the one it stands
on or is heading for); an added agent joins the walk at its node; removed agents
leave gaps. The agents are re-planned, never re-spaced (no waits): the gaps stay
whatever the events make them, as the starts make them at t = 0
(:func:`patrol_cli.strategies.single_cycle.rejoin`; ``sc`` re-spaces as well).
"""

from __future__ import annotations

import numpy as np

from patrol_cli.sim.strategy import NoParams, Setup, Strategy
from patrol_cli.strategies import paths, single_cycle


def prepare(setup: Setup) -> single_cycle.SingleCycleState:
    """Every agent joins the walk at the first pass through its own start node."""
    g, sim = setup.g, setup.sim
    nodes, edges = paths.single_cycle_walk(g.offsets, g.neighbors, g.travel)
    first_pass = np.full(setup.graph.n_nodes, -1, np.int64)
    for j in range(nodes.size - 1, -1, -1):  # backwards: the first pass wins
        first_pass[nodes[j]] = j
    cursor = first_pass[sim.position].astype(np.int64)
    return single_cycle.SingleCycleState(
        walk_nodes=np.array(nodes),
        walk_edges=np.array(edges),
        cursor=cursor,
        wait=np.zeros(setup.n_agents, np.int64),
        tour_cycles=np.array([int(g.travel[edges].sum())], np.int64),
    )


STRATEGY = Strategy(
    name="cgg",
    messages=(),
    summary="Cyclic: every agent on Single Cycle's walk from its own start (not spaced)",
    params=NoParams,
    prepare=prepare,
    decide=single_cycle.decide,
    decide_py=single_cycle.decide_py,
    extra=single_cycle.extra,
    on_change=single_cycle.rejoin,
)
