r"""Multilevel Subgraph Patrolling (``msp``): one connected region per agent, each cycled.

Portugal & Rocha, "MSP algorithm: multi-robot patrolling based on territory
allocation using balanced graph partitioning", ACM SAC 2010 (evaluated in Portugal &
Rocha, SSRR 2011 and *Advanced Robotics* 27(5), 2013): the graph is cut by METIS's
multilevel k-way partitioner into r balanced regions, one per robot, and every
robot cycles a route through its own region for ever.

Here the partition is METIS's (through ``pymetis``), k-way with ``contig=1`` (every
region connected), balanced in number of nodes, unit edge weights (the cut counts
edges, as in the paper's balanced partitioning), fixed seed: it is a property of
the map and the team size, not of a run. Each region's route is Single Cycle's TSP
(:func:`patrol_cli.strategies.paths.tsp_tour`) over the region's shortest-path
metric, each leg expanded into its shortest path *inside the region* (the whole
graph's, if the region is not strongly connected on its own, e.g. on a directed
map); a region of one node is the walk to its nearest neighbour and back (agents
never wait).

Differences from patrolling_sim, which reads precomputed route files per map and
team size and sends robot i to route i: the agents keep the spec's start nodes and
are matched to regions greedily by travel time (the closest (agent, region) pair
first, ties to the lower indices), walk the shortest path to the nearest node of
their route, and then cycle it. METIS may leave parts empty when r is close to the
number of nodes (on the shipped maps: below about 4 nodes per agent, e.g. 14 of 25
parts on Map A with 25 agents; ``msp_regions`` in a run's metrics counts the parts
made); an agent without a part then shares the route of the region with the most
nodes per agent (it joins that region's walk like any other agent).
Directed maps are partitioned on their undirected version.

Events: after every structural event (an edge blocked or reopened, agents
removed or added) the open graph is partitioned again among the agents patrolling
now, exactly as at t = 0 (r the number of active agents, their nodes as the starts):
each agent finishes the edge it is on and then approaches its new region. The cost
of the re-partitioning runs between two segments of the loop, inside the run's timed
wall time.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pymetis
from numba import njit

from patrol_cli.errors import PatrolError
from patrol_cli.sim.strategy import Change, NoParams, Setup, SquareTables, Strategy
from patrol_cli.strategies import paths

#: Fixed METIS seed: the partition is a property of (map, team size).
METIS_SEED = 2010


class MspState(NamedTuple):
    """Every agent's plan: an approach to its route, then the route for ever."""

    plan: np.ndarray  # int64[r, L]: CSR edges: approach, then the closed route
    prefix_len: np.ndarray  # int64[r]: edges of the approach
    plan_len: np.ndarray  # int64[r]: approach + route
    cursor: np.ndarray  # int64[r]: next entry of plan
    region: np.ndarray  # int64[n]: the METIS part of every node
    agent_region: np.ndarray  # int64[r]


def partition(offsets: np.ndarray, neighbors: np.ndarray, parts: int) -> np.ndarray:
    """METIS k-way partition into ``parts`` connected, node-balanced regions (part per node)."""
    n = offsets.size - 1
    if parts <= 1:
        return np.zeros(n, np.int64)
    adj: list[set[int]] = [set() for _ in range(n)]
    for u in range(n):
        for k in range(offsets[u], offsets[u + 1]):
            v = int(neighbors[k])
            if v != u:
                adj[u].add(v)
                adj[v].add(u)
    opts = pymetis.Options(contig=1, seed=METIS_SEED)
    _, part = pymetis.part_graph(
        parts, adjacency=[sorted(a) for a in adj], options=opts, recursive=False
    )  # contig is a k-way option
    return np.asarray(part, np.int64)


def _subgraph(offsets, neighbors, travel, nodes):
    """The CSR of the subgraph induced by ``nodes`` and each of its edges' global index."""
    local = {int(v): i for i, v in enumerate(nodes)}
    sub_off, sub_nb, sub_tr, glob = [0], [], [], []
    for v in nodes:
        for k in range(offsets[v], offsets[v + 1]):
            w = int(neighbors[k])
            if w in local:
                sub_nb.append(local[w])
                sub_tr.append(int(travel[k]))
                glob.append(k)
        sub_off.append(len(sub_nb))
    as64 = np.asarray
    return as64(sub_off, np.int64), as64(sub_nb, np.int64), as64(sub_tr, np.int64), as64(glob)


def region_route(offsets, neighbors, travel, dist, first, nodes) -> list[int]:
    """A closed walk through ``nodes`` as global CSR edges (see the module docstring)."""
    if nodes.size == 1:
        v = int(nodes[0])
        out = dist[v].copy()
        out[v] = paths.UNREACHABLE
        order = [v, int(np.argmin(out))]
        sub_first, to_global, index = first, None, {x: x for x in order}
    else:
        s_off, s_nb, s_tr, glob = _subgraph(offsets, neighbors, travel, nodes)
        s_dist, s_first = paths.all_pairs(s_off, s_nb, s_tr)
        if (s_dist >= paths.UNREACHABLE).any():  # not strongly connected on its own
            sub = dist[np.ix_(nodes, nodes)]
            sub_first, to_global = first, None
            index = {i: int(v) for i, v in enumerate(nodes)}
        else:
            sub, sub_first, to_global = s_dist, s_first, glob
            index = {i: i for i in range(nodes.size)}
        order = paths.tsp_tour(sub, bool(np.array_equal(sub, sub.T))).tolist()
        order = [index[i] for i in order]
    nb = neighbors if to_global is None else s_nb
    edges = []
    for i in range(len(order)):
        u, goal = order[i], order[(i + 1) % len(order)]
        while u != goal:
            k = int(sub_first[u, goal])
            edges.append(k if to_global is None else int(to_global[k]))
            u = int(nb[k])
    return edges


_PLANS: dict[bytes, tuple] = {}


def regions_and_routes(offsets, neighbors, travel, parts: int):
    """The partition and every region's route (cached per CSR, travel times and team size)."""
    key = (
        b"|".join(np.ascontiguousarray(a, np.int64).tobytes() for a in (offsets, neighbors, travel))
        + b"|%d" % parts
    )
    if key not in _PLANS:
        dist, first = paths.all_pairs(offsets, neighbors, travel)
        if (dist >= paths.UNREACHABLE).any():  # e.g. an open graph cut by allow_disconnect
            raise PatrolError(
                "the graph is not strongly connected: msp's approaches and "
                "routes need every node reachable from every other"
            )
        region = partition(offsets, neighbors, parts)
        routes = []
        for p in range(parts):
            nodes = np.flatnonzero(region == p)
            if nodes.size == region.size:  # one region: Single Cycle's walk (cached, shared)
                routes.append(paths.single_cycle_walk(offsets, neighbors, travel)[1].tolist())
            else:
                routes.append(
                    region_route(offsets, neighbors, travel, dist, first, nodes)
                    if nodes.size
                    else []
                )
        _PLANS[key] = (region, routes, dist, first)
    return _PLANS[key]


def plan(g, position: np.ndarray, active: np.ndarray) -> MspState:
    """Partition ``g`` among the active agents, route every region, match, plan approaches.

    ``position``: every slot's node (where an active agent's plan starts); ``active``:
    ``bool[slots]``. A parked slot gets an empty plan (it never decides).
    """
    slots = position.size
    ids = np.flatnonzero(active)
    r = ids.size
    region, routes, dist, first = regions_and_routes(g.offsets, g.neighbors, g.travel, r)
    route_nodes = [[int(g.offsets.searchsorted(k, side="right") - 1) for k in e] for e in routes]
    starts = position.copy()
    # Greedy matching: closest (agent, region) pair first, ties to the lower indices.
    pairs = sorted(
        (int(dist[starts[a]][route_nodes[p]].min()), int(a), p)
        for a in ids
        for p in range(r)
        if routes[p]
    )
    agent_region = np.full(slots, -1, np.int64)
    taken = set()
    for _, a, p in pairs:
        if agent_region[a] < 0 and p not in taken:
            agent_region[a] = p
            taken.add(p)
    sizes = np.bincount(region, minlength=r)
    for a in ids.tolist():  # agents left without a part (METIS left it empty)
        if agent_region[a] < 0:
            crowd = np.bincount(agent_region[agent_region >= 0], minlength=r)
            share = np.where(sizes > 0, sizes / np.maximum(crowd + 1, 1), -1.0)
            agent_region[a] = int(np.argmax(share))
    plans: list[list[int]] = [[] for _ in range(slots)]
    prefix = np.zeros(slots, np.int64)
    for a in ids.tolist():
        p = int(agent_region[a])
        nodes = route_nodes[p]
        j = int(np.argmin(dist[starts[a]][nodes]))  # nearest node of the route, first pass
        approach = []
        u, goal = int(starts[a]), nodes[j]
        while u != goal:
            k = int(first[u, goal])
            approach.append(k)
            u = int(g.neighbors[k])
        prefix[a] = len(approach)
        plans[a] = approach + routes[p][j:] + routes[p][:j]
    width = max(len(x) for x in plans)
    table = np.zeros((slots, width), np.int64)
    for a, x in enumerate(plans):
        table[a, : len(x)] = x
    return MspState(
        plan=table,
        prefix_len=prefix,
        plan_len=np.array([len(x) for x in plans], np.int64),
        cursor=np.zeros(slots, np.int64),
        region=region.copy(),
        agent_region=agent_region,
    )


def prepare(setup: Setup) -> MspState:
    """Partition among the agents patrolling at t = 0 and plan from their start nodes."""
    active = np.zeros(setup.n_agents, bool)
    active[: setup.n_active] = True  # slots of agents added later by events get no plan
    return plan(setup.g, setup.sim.position, active)


def replan(change: Change) -> MspState:
    """After a structural event: re-partition the open graph among the agents now.

    Every active agent's new plan starts at its node (the one it stands on or is
    heading for), so it finishes its current edge and then approaches its new region.
    A ``priority`` event changes nothing.
    """
    if change.kind == "priority":
        return change.ss  # type: ignore[return-value]
    return plan(change.g, change.sim.position, change.active)


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """The plan's next edge; after the route's last edge, its first again."""
    cursor = ss.cursor
    j = cursor[agent]
    k = ss.plan[agent, j]
    j += 1
    cursor[agent] = ss.prefix_len[agent] if j == ss.plan_len[agent] else j
    return k


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    j = int(ss.cursor[agent])
    k = int(ss.plan[agent, j])
    ss.cursor[agent] = int(ss.prefix_len[agent]) if j + 1 == ss.plan_len[agent] else j + 1
    return k


def extra(ss: MspState) -> dict:
    """How many regions METIS made non-empty."""
    return {"msp_regions": int(np.unique(ss.region).size)}


STRATEGY = Strategy(
    name="msp",
    memory=SquareTables(2),
    messages=(),
    summary="MSP: METIS partition, one connected region per agent, each cycling its route",
    params=NoParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
    extra=extra,
    on_change=replan,
)
