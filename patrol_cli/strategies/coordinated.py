r"""Cognitive Coordinated (``cc``) and the Heuristic Coordinator (``hc``).

A central coordinator sees the *shared* idleness (cycles since any agent visited a
node — what the flags of Santana et al. 2004 §4.3 show) and the goal of every agent.
It runs inside the compiled loop: it is the ``decide`` of an agent that has reached
its goal (or has none yet), so it acts at decision events, in the cycle's seeded
order. The chosen goal is never the agent's current node nor another agent's goal;
only when that leaves no node at all (agents >= nodes) are other agents' goals
allowed again. Ties go uniformly at random with the run's generator.

* ``cc`` (Machado et al. 2002, "Multi-Agent Patrolling: an Empirical Analysis of
  Alternative Architectures", MABS): the goal is the node of highest shared
  idleness; the agent walks the shortest path to it.
* ``hc`` (Almeida et al. 2004's Heuristic Pathfinder Cognitive Coordinated — the
  "Heuristic Coordinator" of Santana et al. 2004 [2]): the goal maximises
  ``w_i · I_v / I_max + w_d · (d_max − d_v) / d_max`` with shared idleness I and
  shortest-path travel time d_v from the agent (maxima over all nodes), and the
  path is the heuristic pathfinder's (see :mod:`patrol_cli.strategies.heuristic`
  and :func:`patrol_cli.strategies.paths.heuristic_path_edges`). Differences from
  the published coordinator (SimPatrol's ``HpccCoordinatorAgent``, YAPS's
  ``HpccStrategy``): those use the convex combination ``0.2 · idleness + 0.8 ·
  distance`` with both terms min-max normalized, and a pathfinder cost that is the
  same additive combination per edge; here the weights are free parameters, the
  normalization is by the maximum (as in patrolling_sim's HPCC), and the pathfinder
  scales each edge's travel time, so λ = 0 is exactly the shortest path. Their
  0.2/0.8 split is ``w_d / w_i = 4`` up to the normalization; the tuning sweep
  (docs/baselines.md) chose ``w_i = 1, w_d = 2, λ = 0.5``, since ``w_d >= 3`` starves
  nodes (far nodes never win against near ones) on the 1r5 map and Map B.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from patrol_cli.errors import PatrolError
from patrol_cli.sim.kernel import calendar, event_loop, noop_visit
from patrol_cli.sim.strategy import Change, NoParams, Setup, SquareTables, Strategy
from patrol_cli.strategies import paths
from patrol_cli.strategies.heuristic import best_goal, best_goal_py, nearness_table


class HcParams(BaseModel):
    """The coordinator's utility weights and pathfinder discount (defaults: the tuning sweep)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    w_i: float = Field(1.0, ge=0, description="Weight of the normalized shared idleness I / I_max.")
    w_d: float = Field(2.0, ge=0, description="Weight of the nearness (d_max - d) / d_max.")
    lambda_: float = Field(
        0.5,
        ge=0,
        alias="lambda",
        description="Pathfinder: entering w costs d (1 + lambda (1 - I_w / I_max)); 0: shortest.",
    )


class CoordinatorState(NamedTuple):
    """The coordinator's view: every agent's goal and path, the APSP tables, work space."""

    weights: np.ndarray  # float64[3]: w_i, w_d, lambda (unused by cc)
    near: np.ndarray  # float64[n, n]: (d_max - d) / d_max from every node
    first: np.ndarray  # int64[n, n]: first CSR edge of a shortest path
    goal: np.ndarray  # int64[r]: current goal (-1 before the first)
    path: np.ndarray  # int64[r, n]: CSR edges to the goal
    path_len: np.ndarray  # int64[r]
    cursor: np.ndarray  # int64[r]: next edge of path to take
    scratch: np.ndarray  # float64[n]: goal values
    scratch_f: np.ndarray  # float64[n + m + 1]: pathfinder work space
    scratch_i: np.ndarray  # int64[2n + m + 2]


def prepare(setup: Setup) -> CoordinatorState:
    """APSP tables once; no goals yet."""
    p = setup.params
    n, r = setup.graph.n_nodes, setup.n_agents
    dist, first = paths.all_pairs(setup.g.offsets, setup.g.neighbors, setup.g.travel)
    work_f, work_i = paths.pathfinder_work(n, setup.g.neighbors.size)
    weights = [p.w_i, p.w_d, p.lambda_] if isinstance(p, HcParams) else [0.0, 0.0, 0.0]
    return CoordinatorState(
        weights=np.array(weights, np.float64),
        near=nearness_table(dist),
        first=first,
        goal=np.full(r, -1, np.int64),
        path=np.zeros((r, n), np.int64),
        path_len=np.zeros(r, np.int64),
        cursor=np.zeros(r, np.int64),
        scratch=np.zeros(n, np.float64),
        scratch_f=work_f,
        scratch_i=work_i,
    )


@njit(cache=True, inline="always")
def _new_path(heuristic, g, sim, ss, rng, agent, t):
    """The coordinator's next goal for the agent and the path to it (its number of edges)."""
    lam = ss.weights[2]
    v = sim.position[agent]
    last_visit = sim.last_visit
    i_max = paths.largest_idleness(last_visit, t)
    goal = best_goal(
        heuristic,
        v,
        agent,
        t,
        last_visit,
        i_max,
        ss.goal,
        ss.near,
        ss.weights[0],
        ss.weights[1],
        ss.scratch,
        rng,
    )
    ss.goal[agent] = goal
    return paths.plan_path(
        g.offsets,
        g.neighbors,
        ss.first,
        g.travel,
        last_visit,
        t,
        i_max,
        lam,
        v,
        goal,
        ss.scratch_f,
        ss.scratch_i,
        ss.path,
        agent,
    )


@njit(cache=True, inline="always")
def _cc_new_path(g, sim, ss, rng, agent, t):
    return _new_path(False, g, sim, ss, rng, agent, t)


@njit(cache=True, inline="always")
def _hc_new_path(g, sim, ss, rng, agent, t):
    return _new_path(True, g, sim, ss, rng, agent, t)


@njit(cache=True, _nrt=False)
def cc_decide(g, sim, ss, rng, agent, t):
    """Next edge to the goal; at the goal, the coordinator's highest-idleness free node."""
    return paths.follow_path(_cc_new_path, g, sim, ss, rng, agent, t)


@njit(cache=True, _nrt=False)
def hc_decide(g, sim, ss, rng, agent, t):
    """Next edge to the goal; at the goal, the coordinator's best-utility free node."""
    return paths.follow_path(_hc_new_path, g, sim, ss, rng, agent, t)


@njit(cache=True, inline="always")
def _cc_decide(g, sim, ss, rng, agent, t):
    return paths.follow_path(_cc_new_path, g, sim, ss, rng, agent, t)


@njit(cache=True, inline="always")
def _hc_decide(g, sim, ss, rng, agent, t):
    return paths.follow_path(_hc_new_path, g, sim, ss, rng, agent, t)


# The event loop with the coordinator inlined (Strategy.run_segment, as the learners):
# LLVM does not inline the goal choice into kernel.run_segment, and the call passed every
# field of the records as an argument at each decision.
@njit(cache=True)
def run_cc(g, sim, ss, rng, acc, t_end, measure_from, nacc):
    """:func:`patrol_cli.sim.kernel.event_loop` with cc's decision inlined."""
    mask, cal = calendar(sim.arrive_at, g.longest[0])
    _run_cc(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(cache=True)
def run_hc(g, sim, ss, rng, acc, t_end, measure_from, nacc):
    """:func:`patrol_cli.sim.kernel.event_loop` with hc's decision inlined."""
    mask, cal = calendar(sim.arrive_at, g.longest[0])
    _run_hc(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(cache=True, _nrt=False)
def _run_cc(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal):
    event_loop(noop_visit, _cc_decide, g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(cache=True, _nrt=False)
def _run_hc(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal):
    event_loop(noop_visit, _hc_decide, g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


def _new_path_py(heuristic: bool, g, sim, ss, rng, agent: int, t: int) -> int:
    """Reference twin of the coordinator's goal choice and path."""
    v = int(sim.position[agent])
    w_i, w_d, lam = (float(x) for x in ss.weights)
    goal = best_goal_py(heuristic, v, agent, t, sim.last_visit, ss.goal, ss.near, w_i, w_d, rng)
    ss.goal[agent] = goal
    return paths.plan_path_py(
        g.offsets, g.neighbors, ss.first, g.travel, sim.last_visit, t, lam, v, goal, ss.path[agent]
    )


def _cc_new_path_py(g, sim, ss, rng, agent: int, t: int) -> int:
    return _new_path_py(False, g, sim, ss, rng, agent, t)


def _hc_new_path_py(g, sim, ss, rng, agent: int, t: int) -> int:
    return _new_path_py(True, g, sim, ss, rng, agent, t)


def cc_decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`cc_decide`."""
    return paths.follow_path_py(_cc_new_path_py, g, sim, ss, rng, agent, t)


def hc_decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`hc_decide`."""
    return paths.follow_path_py(_hc_new_path_py, g, sim, ss, rng, agent, t)


def replan(change: Change) -> CoordinatorState:
    """After an event: shortest-path tables of the open graph, and new plans.

    On a blocked or reopened edge every agent's path (CSR edges of the old graph) is
    dropped, so each agent takes a new goal and path at its next decision; goals stay
    reserved meanwhile. A removed agent's goal is released.
    """
    ss: CoordinatorState = change.ss  # type: ignore[assignment]
    if change.kind in ("block_edge", "open_edge"):
        g = change.g
        dist, first = paths.all_pairs(g.offsets, g.neighbors, g.travel)
        if (dist >= paths.UNREACHABLE).any():
            raise PatrolError("the coordinator cannot plan on a disconnected open graph")
        ss.near[...] = nearness_table(dist)
        ss.first[...] = first
        ss.path_len[:] = 0
        ss.cursor[:] = 0
    elif change.kind == "remove_agents":
        for a in change.agents:
            ss.goal[a] = -1
    return ss


CC = Strategy(
    name="cc",
    memory=SquareTables(3),
    messages=("idleness", "plans"),
    summary="Cognitive Coordinated: coordinator sends each agent to the idlest free node",
    params=NoParams,
    prepare=prepare,
    decide=cc_decide,
    decide_py=cc_decide_py,
    presets={"machado2002": {}},
    run_segment=run_cc,
    on_change=replan,
)

HC = Strategy(
    name="hc",
    memory=SquareTables(3),
    messages=("idleness", "plans"),
    summary="Heuristic Coordinator: coordinator's best idleness/distance free node, pathfinder",
    params=HcParams,
    prepare=prepare,
    decide=hc_decide,
    decide_py=hc_decide_py,
    presets={"almeida2004": {"w_i": 0.2, "w_d": 0.8, "lambda": 1.0}},
    run_segment=run_hc,
    on_change=replan,
)
