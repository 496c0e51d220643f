r"""Dynamic Task Assignment, greedy (``dtag``; patrolling_sim's ``DTAG``).

Farinelli, Iocchi & Nardi, "Distributed on-line dynamic task assignment for
multi-robot patrolling", *Autonomous Robots* 41(6), 2017 (DTA-Greedy). Every vertex
is a task; a robot that reaches its goal picks the next one greedily, the vertex
v ≠ its current one of highest utility

    U(v) = θ_idl · Î_v + θ_nav · d(current, v) + θ_odist · o(v),

with Î_v the robot's estimate of v's idleness, d the travel cost of the shortest
path to v and o the distance of v from the robot's starting position; it then walks
the shortest path to v. Robots broadcast their idleness estimates (merged by
minimum) with their new goal, whose idleness they send as 0, and a robot that hears
another announce its own goal stops and picks again. Weights: patrolling_sim's
``params/DTA/DTAGreedy.params`` default profile, θ_idl = 1, θ_nav = −0.75,
θ_odist = −5 (its per-map profiles differ; all are parameters here).

Units. The source weighs quantities of three units against each other
(``DTAGreedy_Agent.cpp``, patrolling_sim ``davidbsp/patrolling_sim`` read at HEAD
``560839a``): the idleness in seconds of simulated time (``ros::Time``, lines 146-157;
advanced by elapsed time, merged by minimum from the peers' tables, 254-255), the path's
cost as the sum of the ``.graph`` file's integer costs, pixels (Dijkstra, 111-128), and
the distance from the start in metres (the vertices' coordinates converted by the map's
resolution, ``getgraph.cpp:103-108``; 131-134). The parameter ``units``:

* ``source`` (the default): the same three. The idleness is counted in cycles and
  multiplied by the seconds a cycle lasts for a robot of the sources
  (``g.motion[SECONDS]``, :mod:`patrol_cli.sim.world`: 0.075 s on cumberland in the
  ideal world, 0.2 s in ``world: robots``); d is the shortest path's length in the
  map's units (a patrolling_sim map's lengths are its pixel costs); o is the Euclidean
  distance in the map's coordinates (patrolling_sim maps: metres), or the shortest
  path's length from the start on maps without coordinates. So the weights have the
  source's relative strength in every world.
* ``cycles``: every term in cycles where it can be (Î in cycles,
  d the shortest travel time in cycles, o as above but the travel time without
  coordinates). Against the same θ the idleness then weighs 1 / SECONDS times more
  than in the source: 13× on cumberland and grid, 6.7× on example, 20× on the
  0.05 m/px maps, in the ideal world at 1 m/s.

The discrete-cycle version:

* Every estimate is the shared idleness (an agent's own view of it in a world with
  communication) with every announced goal reset: ``Î_v = t − max(last_visit[v],
  claimed_at[v])``, ``claimed_at[v]`` the last cycle any agent chose v as its goal
  (announcements reach everyone at once).
  The source starts every estimate at 100 s (line 90); here they start at 0.
* Every vertex an agent passes counts as a visit (resets ``last_visit``); in the
  source only a robot's own goals and the goals its peers announce reset the estimate.
* An agent whose goal is announced by another stops at its next node (it cannot
  turn inside an edge) and picks again there; the source re-plans at once, as if
  its goal had been reached (264-273).
* Ties go uniformly at random with the run's generator (the source takes the
  lowest vertex index, 169-175).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from patrol_cli.sim.kernel import argmax_random_tie
from patrol_cli.sim.state import SECONDS
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import Setup, SquareTables, Strategy
from patrol_cli.strategies import paths


class DtagParams(BaseModel):
    """The utility's weights (patrolling_sim's DTAGreedy default profile) and their units."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    theta_idl: float = Field(1.0, description="Weight of the estimated idleness.")
    theta_nav: float = Field(-0.75, description="Weight of the path's cost.")
    theta_odist: float = Field(
        -5.0, description="Weight of the distance from the agent's start (map coordinates)."
    )
    units: Literal["source", "cycles"] = Field(
        "source",
        description="source: idleness in seconds, path cost in map units (pixels), as "
        "patrolling_sim; cycles: idleness and path cost in cycles.",
    )


class DtagState(NamedTuple):
    """Announced goals, every agent's path, the cost tables and work space."""

    weights: np.ndarray  # float64[3]: theta_idl (times seconds a cycle), theta_nav, theta_odist
    cost: np.ndarray  # float64[n, n]: shortest path cost (map units, or cycles)
    first: np.ndarray  # int64[n, n]: first CSR edge of a shortest path
    odist: np.ndarray  # float64[r, n]: distance of every node from the agent's start
    claimed_at: np.ndarray  # int64[n]: last cycle a node was announced as a goal
    goal: np.ndarray  # int64[r]: current goal (-1 before the first)
    path: np.ndarray  # int64[r, n]: CSR edges to the goal
    path_len: np.ndarray  # int64[r]
    cursor: np.ndarray  # int64[r]: next edge of path to take
    scratch: np.ndarray  # float64[n]: utilities


def origin_distances(graph, cost: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Euclidean distance from each start node (the path cost without coordinates)."""
    if graph.coords is None:
        return cost[starts].astype(np.float64)
    xy = np.asarray(graph.coords, np.float64)
    return np.sqrt(((xy[None, :, :] - xy[starts][:, None, :]) ** 2).sum(axis=2))


def path_lengths(offsets: np.ndarray, neighbors: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """``out[u, v]``: the length of a shortest path from u to v (unreachable: ``UNREACHABLE``)."""
    return _path_lengths(offsets, neighbors, lengths, float(paths.UNREACHABLE))


@njit(cache=True)
def _path_lengths(offsets, neighbors, lengths, far):
    # Floyd–Warshall as paths.all_pairs, on the lengths; a finite "unreachable" keeps
    # theta_nav = 0 from making 0 * inf = nan.
    n = offsets.size - 1
    out = np.full((n, n), far)
    for u in range(n):
        out[u, u] = 0.0
        for k in range(offsets[u], offsets[u + 1]):
            v = neighbors[k]
            if v != u and lengths[k] < out[u, v]:
                out[u, v] = lengths[k]
    for m in range(n):
        for u in range(n):
            dum = out[u, m]
            if dum >= far:
                continue
            for v in range(n):
                if dum + out[m, v] < out[u, v]:
                    out[u, v] = dum + out[m, v]
    return out


def prepare(setup: Setup) -> DtagState:
    """APSP tables and the distances from every agent's start; no goals yet."""
    p = setup.params
    n, r = setup.graph.n_nodes, setup.n_agents
    g = setup.g
    dist, first = paths.all_pairs(g.offsets, g.neighbors, g.travel)
    if p.units == "source":
        theta_idl = p.theta_idl * float(g.motion[SECONDS])  # idleness in seconds
        lengths = np.asarray(setup.graph.lengths, np.float64)
        cost = path_lengths(g.offsets, g.neighbors, lengths)
    else:
        theta_idl = p.theta_idl
        cost = dist.astype(np.float64)
    return DtagState(
        weights=np.array([theta_idl, p.theta_nav, p.theta_odist], np.float64),
        cost=cost,
        first=first,
        odist=origin_distances(setup.graph, cost, setup.sim.position),
        claimed_at=np.zeros(n, np.int64),
        goal=np.full(r, -1, np.int64),
        path=np.zeros((r, n), np.int64),
        path_len=np.zeros(r, np.int64),
        cursor=np.zeros(r, np.int64),
        scratch=np.zeros(n, np.float64),
    )


@njit(cache=True, inline="always")
def _new_path(g, sim, ss, rng, agent, t):
    """The vertex of highest utility, announced, and the shortest path to it (its edges)."""
    last_visit = sim.last_visit
    claimed_at = ss.claimed_at
    cost = ss.cost
    odist = ss.odist
    goals = ss.goal
    path_len = ss.path_len
    cursor = ss.cursor
    values = ss.scratch
    w = ss.weights
    th_i = w[0]
    th_n = w[1]
    th_o = w[2]
    v = sim.position[agent]
    n = last_visit.size
    for x in range(n):
        seen = last_visit[x] if last_visit[x] > claimed_at[x] else claimed_at[x]
        values[x] = th_i * (t - seen) + th_n * cost[v, x] + th_o * odist[agent, x]
    values[v] = -np.inf
    goal = argmax_random_tie(values, n, rng)
    # Announce: the goal looks freshly visited to all; a robot heading there re-plans.
    claimed_at[goal] = t
    for b in range(goals.size):
        if b != agent and goals[b] == goal:
            path_len[b] = cursor[b]
    goals[agent] = goal
    return paths.shortest_path_edges(g.neighbors, ss.first, v, goal, ss.path, agent)


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """Next edge to the goal; at the goal, the vertex of highest utility (announced)."""
    return paths.follow_path(_new_path, g, sim, ss, rng, agent, t)


def utilities_py(sim, ss, agent: int, t: int) -> list[float]:
    """Every vertex's utility for this agent now (the current vertex: -inf); reference form."""
    th_i, th_n, th_o = (float(x) for x in ss.weights)
    v = int(sim.position[agent])
    out = []
    for x in range(len(sim.last_visit)):
        seen = max(int(sim.last_visit[x]), int(ss.claimed_at[x]))
        out.append(
            th_i * (t - seen) + th_n * float(ss.cost[v, x]) + th_o * float(ss.odist[agent, x])
        )
    out[v] = -np.inf
    return out


def _new_path_py(g, sim, ss, rng, agent: int, t: int) -> int:
    """Reference twin of the goal choice, its announcement and the path."""
    values = utilities_py(sim, ss, agent, t)
    best = max(values)
    tied = [x for x, u in enumerate(values) if u == best]
    goal = tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0]
    ss.claimed_at[goal] = t
    for b in range(len(ss.goal)):
        if b != agent and ss.goal[b] == goal:
            ss.path_len[b] = ss.cursor[b]
    ss.goal[agent] = goal
    v = int(sim.position[agent])
    return paths.shortest_path_edges_py(g.neighbors, ss.first, v, goal, ss.path[agent])


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    return paths.follow_path_py(_new_path_py, g, sim, ss, rng, agent, t)


STRATEGY = Strategy(
    name="dtag",
    memory=SquareTables(3),
    messages=("idleness",),
    summary="DTA-Greedy: next goal of highest idleness - path cost - distance from start",
    params=DtagParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
)
