r"""Single Cycle (``sc``, Chevaleyre 2004): every agent on one closed walk, evenly spaced.

The walk is :func:`patrol_cli.strategies.paths.single_cycle_walk`: a TSP tour of the
shortest-path metric closure, each leg expanded into its shortest path, so it may
pass a node more than once. Its length C (cycles) is fixed per (map, weights, speed).

Placement. With a phase φ drawn once from the run's generator (``randint(C)``),
agent a's place on the walk at t = 0 is ``p_a = (φ + ⌊a·C/r⌋) mod C`` cycles from
the walk's start. Where ``p_a`` falls inside an edge (or between nodes), the agent
starts at the nearest walk node ahead of it, at walk time ``q_a ≥ p_a``, and waits
there ``w_a = q_a − p_a`` cycles before the run starts: its first arrival (the visit
of its start node) is at cycle ``w_a`` instead of 0 (``sim.arrive_at[a] = w_a``).
From then on each agent moves along the walk, always in the same direction, exactly
as if it had been at ``p_a`` at t = 0, so the spacing ⌊C/r⌋ or ⌈C/r⌉ is kept for
ever. Agents never wait after their first arrival.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from patrol_cli.sim.state import randint
from patrol_cli.strategies import paths
from patrol_cli.strategies.base import Change, NoParams, Setup, Strategy


class SingleCycleState(NamedTuple):
    """The walk and every agent's place on it."""

    walk_nodes: np.ndarray  # int64[L]: step i leaves walk_nodes[i] ...
    walk_edges: np.ndarray  # int64[L]: ... by CSR edge walk_edges[i]
    cursor: np.ndarray  # int64[r]: the agent's next step
    wait: np.ndarray  # int64[r]: cycles waited before the first arrival
    tour_cycles: np.ndarray  # int64[1]: C


def prepare(setup: Setup) -> SingleCycleState:
    """Place the agents evenly on the walk (overrides the spec's start positions)."""
    g, sim = setup.g, setup.sim
    nodes, edges = paths.single_cycle_walk(g.offsets, g.neighbors, g.travel)
    at = np.concatenate([[0], np.cumsum(g.travel[edges])])  # walk time of every step
    c = int(at[-1])
    r = setup.n_active  # slots of agents added later by events are not placed
    phase = randint(setup.rng, c)
    cursor = np.zeros(setup.n_agents, np.int64)
    wait = np.zeros(setup.n_agents, np.int64)
    for a in range(r):
        p = (phase + a * c // r) % c
        j = int(np.searchsorted(at[:-1], p, side="left"))  # first step at or after p
        q = int(at[j])
        if j == edges.size:  # past the last node: the walk's start, one lap on
            j = 0
        cursor[a] = j
        wait[a] = q - p
        sim.position[a] = sim.origin[a] = nodes[j]
        sim.arrive_at[a] = q - p
    return SingleCycleState(
        walk_nodes=np.array(nodes), walk_edges=np.array(edges), cursor=cursor, wait=wait,
        tour_cycles=np.array([c], np.int64),
    )


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """The walk's next edge."""
    cursor = ss.cursor
    edges = ss.walk_edges
    j = cursor[agent]
    cursor[agent] = j + 1 if j + 1 < edges.size else 0
    return edges[j]


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    j = int(ss.cursor[agent])
    ss.cursor[agent] = (j + 1) % len(ss.walk_edges)
    return int(ss.walk_edges[j])


def replan(change: Change) -> SingleCycleState:
    """After an event (issue #13): on a blocked or reopened edge, the walk of the open graph.

    Each agent joins the new walk where it passes the agent's node (the one it stands
    on or is heading for) first, and follows it from its next decision. An added agent
    joins the same way. The agents are not re-spaced: agents never wait after their
    first arrival, so the spacing after a change is wherever they are.
    """
    ss: SingleCycleState = change.ss  # type: ignore[assignment]
    if change.kind in ("block_edge", "open_edge"):
        g = change.g
        nodes, edges = paths.single_cycle_walk(g.offsets, g.neighbors, g.travel)
        ss = ss._replace(
            walk_nodes=np.array(nodes), walk_edges=np.array(edges),
            tour_cycles=np.array([int(np.sum(g.travel[edges]))], np.int64),
        )
        joining = np.flatnonzero(change.active)
    elif change.kind == "add_agents":
        joining = np.array(change.agents, np.int64)
    else:
        return ss
    for a in joining:
        hit = np.flatnonzero(ss.walk_nodes == change.sim.position[a])
        ss.cursor[a] = int(hit[0])
    return ss


def extra(ss: SingleCycleState) -> dict:
    """The walk's length in cycles and in steps."""
    return {"sc_tour_cycles": int(ss.tour_cycles[0]), "sc_tour_steps": int(ss.walk_edges.size)}


STRATEGY = Strategy(
    name="sc",
    summary="Single Cycle: agents evenly spaced on one TSP closed walk",
    params=NoParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
    extra=extra,
    on_change=replan,
)
