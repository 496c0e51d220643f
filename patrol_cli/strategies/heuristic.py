r"""Heuristic Conscientious Reactive (``hcr``) and Heuristic Pathfinder Conscientious Cognitive.

Both are distributed: each agent uses only its *individual* idleness (cycles since
*this* agent visited a node; never visited: since t = 0) and the travel times.
Both score a candidate node v, at travel time d from the agent, by

    u(v) = w_i · I_v / I_max + w_d · (d_max − d) / d_max,

the idleness term dropped when ``I_max = 0``; the maxima are taken over the
candidates. Ties go uniformly at random with the run's generator.

* ``hcr`` (Almeida et al. 2004, "Recent Advances on Multi-Agent Patrolling",
  SBIA LNAI 3171): the candidates are the neighbours, d the edge's travel time.
  This is patrolling_sim's ``heuristic_conscientious_reactive`` (Portugal & Rocha),
  which fixes ``w_i = w_d = 1`` and whose robots exchange their visits; here both
  weights are parameters (default ``w_i = 1, w_d = 0.5``, tuned, docs/baselines.md)
  and the idleness is the agent's own. With ``w_d > w_i`` an agent can shuttle
  for ever along the shortest edge of its neighbourhood (``w_d = 2`` leaves nodes
  unvisited on Maps A and B).
* ``hpcc``: the candidates are every node but the current one, d the shortest-path
  travel time; a goal is chosen only when the previous one is reached, and the
  agent walks to it along the heuristic pathfinder's path
  (:func:`patrol_cli.strategies.paths.heuristic_path_edges`): Dijkstra with the
  cost ``d · (1 + λ · (1 − I_w / I_max))`` of entering w over an edge of travel
  time d (λ = 0: the plain shortest path). Defaults ``w_i = 1, w_d = 0.25,
  λ = 0.5`` (tuned). This follows patrolling_sim's
  ``heuristic_pathfinder_conscientious_cognitive``, which differs in three ways:
  its pathfinder cost is *additive*, ``(I_max − I_w)/I_max + (d − d_min)/(d_max −
  d_min)`` with edge-length bounds over the whole graph (so it can prefer many
  short hops over one long edge of the same length), its weights are fixed at 1,
  and its idleness is shared between robots. In the Almeida et al. taxonomy (and in
  SimPatrol / YAPS) HPCC is the *coordinated* "Heuristic Pathfinder Cognitive
  Coordinated" agent, whose coordinator excludes other agents' goals; that is
  :mod:`patrol_cli.strategies.coordinated`'s ``hc`` here, and ``hpcc`` is the
  uncoordinated, individual-idleness variant.

Presets ``almeida2004`` (before this project's tuning): ``w_i = w_d = 1``, the fixed
weights of patrolling_sim's reimplementations of Almeida et al.'s heuristic agents
(the SBIA 2004 text gives no number); ``hpcc`` also ``lambda = 1`` (chosen as for
``hc``'s preset, see :mod:`patrol_cli.strategies.coordinated`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from patrol_cli.sim.kernel import argmax_random_tie
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import Setup, SquareTables, Strategy, keep_state
from patrol_cli.strategies import paths


class HcrParams(BaseModel):
    """Weights of the idleness/distance utility (defaults from configs/tune-heuristics.yaml)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    w_i: float = Field(1.0, ge=0, description="Weight of the normalized idleness I / I_max.")
    w_d: float = Field(0.5, ge=0, description="Weight of the nearness (d_max - d) / d_max.")


class HpccParams(BaseModel):
    """Utility weights and the pathfinder's idleness discount (defaults from the tuning sweep)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    w_i: float = Field(1.0, ge=0, description="Weight of the normalized idleness I / I_max.")
    w_d: float = Field(0.25, ge=0, description="Weight of the nearness (d_max - d) / d_max.")
    lambda_: float = Field(
        0.5,
        ge=0,
        alias="lambda",
        description="Pathfinder: entering w costs d (1 + lambda (1 - I_w / I_max)); 0: shortest.",
    )


def utility_py(w_i: float, w_d: float, idleness: int, i_max: int, d: int, d_max: int) -> float:
    """The idleness/distance utility, as both loops compute it (reference form)."""
    u = w_d * ((d_max - d) / d_max)
    if i_max > 0:
        u = u + w_i * (idleness / i_max)
    return u


@njit(cache=True, inline="always")
def utility(w_i, w_d, idleness, i_max, d, d_max):
    """Compiled :func:`utility_py` (same operations in the same order: identical floats)."""
    u = w_d * ((d_max - d) / d_max)
    if i_max > 0:
        u = u + w_i * (idleness / i_max)
    return u


# --- hcr ---------------------------------------------------------------------------------------


class HcrState(NamedTuple):
    """Per-agent memory of its own visits and the utility weights."""

    my_last_visit: np.ndarray  # int64[r, n]
    weights: np.ndarray  # float64[2]: w_i, w_d
    scratch: np.ndarray  # float64[max degree]


def hcr_prepare(setup: Setup) -> HcrState:
    """Every agent's memory starts at t = 0."""
    p = setup.params
    return HcrState(
        my_last_visit=np.zeros((setup.n_agents, setup.graph.n_nodes), np.int64),
        weights=np.array([p.w_i, p.w_d], np.float64),
        scratch=np.zeros(setup.graph.max_degree, np.float64),
    )


@njit(cache=True)
def remember_visit(g, sim, ss, agent, node, phi, t):
    """Remember this agent's own visit (hcr and hpcc)."""
    ss.my_last_visit[agent, node] = t


def remember_visit_py(g, sim, ss, agent, node, phi, t) -> None:
    """Reference twin of :func:`remember_visit`."""
    ss.my_last_visit[agent, node] = t


@njit(cache=True)
def hcr_decide(g, sim, ss, rng, agent, t):
    """The out-edge of highest utility over the neighbours."""
    offsets = g.offsets
    neighbors = g.neighbors
    travel = g.travel
    mine = ss.my_last_visit
    scratch = ss.scratch
    w_i = ss.weights[0]
    w_d = ss.weights[1]
    v = sim.position[agent]
    lo = offsets[v]
    n = offsets[v + 1] - lo
    i_max = 0
    d_max = 0
    for i in range(n):
        idle = t - mine[agent, neighbors[lo + i]]
        if idle > i_max:
            i_max = idle
        if travel[lo + i] > d_max:
            d_max = travel[lo + i]
    for i in range(n):
        idle = t - mine[agent, neighbors[lo + i]]
        scratch[i] = utility(w_i, w_d, idle, i_max, travel[lo + i], d_max)
    return lo + argmax_random_tie(scratch, n, rng)


def _argmax_py(values: list[float], rng) -> int:
    """Index of the largest value; ties uniformly with one draw (as ``argmax_random_tie``)."""
    best = max(values)
    tied = [i for i, x in enumerate(values) if x == best]
    return tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0]


def hcr_decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`hcr_decide`."""
    v = int(sim.position[agent])
    edges = range(int(g.offsets[v]), int(g.offsets[v + 1]))
    idle = [t - int(ss.my_last_visit[agent, g.neighbors[k]]) for k in edges]
    d = [int(g.travel[k]) for k in edges]
    w_i, w_d = float(ss.weights[0]), float(ss.weights[1])
    values = [utility_py(w_i, w_d, x, max(idle), dk, max(d)) for x, dk in zip(idle, d, strict=True)]
    return edges[_argmax_py(values, rng)]


HCR = Strategy(
    name="hcr",
    messages=(),
    summary="Heuristic Conscientious Reactive: neighbour of best individual idleness/distance",
    params=HcrParams,
    prepare=hcr_prepare,
    decide=hcr_decide,
    decide_py=hcr_decide_py,
    on_visit=remember_visit,
    on_visit_py=remember_visit_py,
    presets={"almeida2004": {"w_i": 1.0, "w_d": 1.0}},
    on_change=keep_state,  # reactive: reads the open graph's neighbours and travel times
)


# --- the goal choice shared by hpcc and the coordinators ------------------------------------


def nearness_table(dist: np.ndarray) -> np.ndarray:
    """``near[v, x] = (d_max(v) - dist[v, x]) / d_max(v)``, d_max(v) the largest ``dist[v, :]``."""
    d_max = dist.max(axis=1, keepdims=True)
    # In place on one float64 table (no n x n temporaries: a 10 000-node map's table
    # is 0.8 GB); exact, since every distance is an integer below 2**53.
    near = dist.astype(np.float64)
    np.subtract(d_max, near, out=near)
    near /= np.maximum(d_max, 1)
    near[d_max[:, 0] <= 0] = 0.0
    return near


@njit(cache=True, inline="always")
def best_goal(heuristic, v, agent, t, last, i_max, goals, near, w_i, w_d, values, rng):
    """The goal of highest value among the nodes but ``v`` and the other agents' goals.

    The value of x is ``w_d · near[v, x] + (t − last[x]) · w_i / I_max`` (heuristic;
    ``i_max = t − min(last)`` from :func:`paths.largest_idleness`, the term dropped
    when it is 0) or its idleness
    ``t − last[x]`` (not heuristic); both are >= 0, so -1 marks an excluded node.
    ``goals`` are the other agents' reserved goals (-1: none); when they leave no
    node, they are ignored. Ties as ``argmax_random_tie``: one draw, only when tied.
    ``values`` (float64[n]) is work space.
    """
    n = last.size
    scale = w_i / i_max if i_max > 0 else 0.0
    for attempt in range(2):
        if heuristic:
            for x in range(n):
                values[x] = w_d * near[v, x] + (t - last[x]) * scale
        else:
            for x in range(n):
                values[x] = float(t - last[x])
        values[v] = -1.0
        if attempt == 0:
            for b in range(goals.size):
                if b != agent and goals[b] >= 0:
                    values[goals[b]] = -1.0
        for x in range(n):
            if values[x] >= 0.0:
                return argmax_random_tie(values, n, rng)
        # Every node is someone's goal: ignore the reservations.
    return argmax_random_tie(values, n, rng)


def best_goal_py(
    heuristic: bool, v: int, agent: int, t: int, last, goals, near, w_i: float, w_d: float, rng
) -> int:
    """Reference twin of :func:`best_goal`."""
    n = len(last)
    i_max = t - min(int(x) for x in last)
    scale = w_i / i_max if i_max > 0 else 0.0
    taken = {int(goals[b]) for b in range(len(goals)) if b != agent and goals[b] >= 0}
    candidates = [x for x in range(n) if x != v and x not in taken]
    if not candidates:
        candidates = [x for x in range(n) if x != v]
    if heuristic:
        values = [w_d * float(near[v, x]) + (t - int(last[x])) * scale for x in candidates]
    else:
        values = [float(t - int(last[x])) for x in candidates]
    return candidates[_argmax_py(values, rng)]


# --- hpcc --------------------------------------------------------------------------------------


class HpccState(NamedTuple):
    """Individual memories, each agent's goal and path, the APSP tables and work space."""

    my_last_visit: np.ndarray  # int64[r, n]
    weights: np.ndarray  # float64[3]: w_i, w_d, lambda
    near: np.ndarray  # float64[n, n]: (d_max - d) / d_max from every node
    first: np.ndarray  # int64[n, n]: first CSR edge of a shortest path
    goal: np.ndarray  # int64[r]: current goal (-1 before the first)
    path: np.ndarray  # int64[r, n]: CSR edges to the goal
    path_len: np.ndarray  # int64[r]
    cursor: np.ndarray  # int64[r]: next edge of path to take
    no_goals: np.ndarray  # int64[0]: hpcc reserves nothing
    scratch: np.ndarray  # float64[n]: goal values
    scratch_f: np.ndarray  # float64[n + m + 1]: pathfinder work space
    scratch_i: np.ndarray  # int64[2n + m + 2]


def hpcc_prepare(setup: Setup) -> HpccState:
    """APSP tables once; no goals yet."""
    p = setup.params
    n, r = setup.graph.n_nodes, setup.n_agents
    dist, first = paths.all_pairs(setup.g.offsets, setup.g.neighbors, setup.g.travel)
    work_f, work_i = paths.pathfinder_work(n, setup.g.neighbors.size)
    return HpccState(
        my_last_visit=np.zeros((r, n), np.int64),
        weights=np.array([p.w_i, p.w_d, p.lambda_], np.float64),
        near=nearness_table(dist),
        first=first,
        goal=np.full(r, -1, np.int64),
        path=np.zeros((r, n), np.int64),
        path_len=np.zeros(r, np.int64),
        cursor=np.zeros(r, np.int64),
        no_goals=np.zeros(0, np.int64),
        scratch=np.zeros(n, np.float64),
        scratch_f=work_f,
        scratch_i=work_i,
    )


@njit(cache=True, inline="always")
def _new_path(g, sim, ss, rng, agent, t):
    """The agent's next goal by its own idleness and the pathfinder's path to it (its edges)."""
    weights = ss.weights
    v = sim.position[agent]
    mine = ss.my_last_visit[agent]
    i_max = paths.largest_idleness(mine, t)
    goal = best_goal(
        True,
        v,
        agent,
        t,
        mine,
        i_max,
        ss.no_goals,
        ss.near,
        weights[0],
        weights[1],
        ss.scratch,
        rng,
    )
    ss.goal[agent] = goal
    return paths.plan_path(
        g.offsets,
        g.neighbors,
        ss.first,
        g.travel,
        mine,
        t,
        i_max,
        weights[2],
        v,
        goal,
        ss.scratch_f,
        ss.scratch_i,
        ss.path,
        agent,
    )


@njit(cache=True, _nrt=False)
def hpcc_decide(g, sim, ss, rng, agent, t):
    """Next edge of the path to the goal; at the goal, a new goal and path first."""
    return paths.follow_path(_new_path, g, sim, ss, rng, agent, t)


def _new_path_py(g, sim, ss, rng, agent: int, t: int) -> int:
    """Reference twin of hpcc's goal choice and path."""
    v = int(sim.position[agent])
    w_i, w_d, lam = (float(x) for x in ss.weights)
    mine = ss.my_last_visit[agent]
    goal = best_goal_py(True, v, agent, t, mine, [], ss.near, w_i, w_d, rng)
    ss.goal[agent] = goal
    return paths.plan_path_py(
        g.offsets, g.neighbors, ss.first, g.travel, mine, t, lam, v, goal, ss.path[agent]
    )


def hpcc_decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`hpcc_decide`."""
    return paths.follow_path_py(_new_path_py, g, sim, ss, rng, agent, t)


HPCC = Strategy(
    name="hpcc",
    memory=SquareTables(3),
    messages=(),
    summary="Heuristic Pathfinder Conscientious Cognitive: best idleness/distance goal anywhere",
    params=HpccParams,
    prepare=hpcc_prepare,
    decide=hpcc_decide,
    decide_py=hpcc_decide_py,
    on_visit=remember_visit,
    on_visit_py=remember_visit_py,
    presets={"almeida2004": {"w_i": 1.0, "w_d": 1.0, "lambda": 1.0}},
)
