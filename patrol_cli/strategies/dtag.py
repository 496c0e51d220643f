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

The discrete-cycle version:

* Communication is instantaneous and lossless, so every estimate is the shared
  idleness with every announced goal reset: ``Î_v = t − max(last_visit[v],
  claimed_at[v])``, ``claimed_at[v]`` the last cycle any agent chose v as its goal.
* d is in cycles (shortest-path travel time); o is the Euclidean distance in the
  map's coordinates (patrolling_sim: metres) from the agent's start node, or the
  shortest-path travel time from it on maps without coordinates. patrolling_sim
  measures idleness in seconds; here it is in cycles, so with the same θ the
  idleness weighs more against the two distances on maps whose edges take many
  cycles.
* An agent whose goal is announced by another stops at its next node (it cannot
  turn inside an edge) and picks again there; the source re-plans at once, as if
  its goal had been reached.
* Ties go uniformly at random with the run's generator (the source takes the
  lowest vertex index).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from patrol_cli.sim.kernel import argmax_random_tie
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import Setup, Strategy
from patrol_cli.strategies import paths


class DtagParams(BaseModel):
    """The utility's weights (patrolling_sim's DTAGreedy default profile)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    theta_idl: float = Field(1.0, description="Weight of the estimated idleness (cycles).")
    theta_nav: float = Field(-0.75, description="Weight of the path's travel time (cycles).")
    theta_odist: float = Field(
        -5.0, description="Weight of the distance from the agent's start (map coordinates)."
    )


class DtagState(NamedTuple):
    """Announced goals, every agent's path, the cost tables and work space."""

    weights: np.ndarray  # float64[3]: theta_idl, theta_nav, theta_odist
    dist: np.ndarray  # int64[n, n]: shortest travel times
    first: np.ndarray  # int64[n, n]: first CSR edge of a shortest path
    odist: np.ndarray  # float64[r, n]: distance of every node from the agent's start
    claimed_at: np.ndarray  # int64[n]: last cycle a node was announced as a goal
    goal: np.ndarray  # int64[r]: current goal (-1 before the first)
    path: np.ndarray  # int64[r, n]: CSR edges to the goal
    path_len: np.ndarray  # int64[r]
    cursor: np.ndarray  # int64[r]: next edge of path to take
    scratch: np.ndarray  # float64[n]: utilities


def origin_distances(graph, dist: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Euclidean distance from each start node (shortest travel time without coordinates)."""
    if graph.coords is None:
        return dist[starts].astype(np.float64)
    xy = np.asarray(graph.coords, np.float64)
    return np.sqrt(((xy[None, :, :] - xy[starts][:, None, :]) ** 2).sum(axis=2))


def prepare(setup: Setup) -> DtagState:
    """APSP tables and the distances from every agent's start; no goals yet."""
    p = setup.params
    n, r = setup.graph.n_nodes, setup.n_agents
    dist, first = paths.all_pairs(setup.g.offsets, setup.g.neighbors, setup.g.travel)
    return DtagState(
        weights=np.array([p.theta_idl, p.theta_nav, p.theta_odist], np.float64),
        dist=dist,
        first=first,
        odist=origin_distances(setup.graph, dist, setup.sim.position),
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
    dist = ss.dist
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
        values[x] = th_i * (t - seen) + th_n * dist[v, x] + th_o * odist[agent, x]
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
        out.append(th_i * (t - seen) + th_n * int(ss.dist[v, x]) + th_o * float(ss.odist[agent, x]))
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
    messages=("idleness",),
    summary="DTA-Greedy: next goal of highest idleness - path cost - distance from start",
    params=DtagParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
)
