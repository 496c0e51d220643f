r"""Greedy Bayesian (``gbs``) and State-Exchange Bayesian (``sebs``) strategies.

Portugal & Rocha, "Distributed multi-robot patrol: a scalable and fault-tolerant
framework", *Robotics and Autonomous Systems* 61(12), 2013 (GBS), and "Multi-robot
patrolling algorithms: examining performance and scalability", *Advanced Robotics*
27(5), 2013 (both; SEBS introduced in Portugal & Rocha, IEEE SSRR 2013). A robot on a
vertex scores every neighbour i by the posterior of moving there given its gain

    g_i = I_i / max(c_i, edge_min),    P(move | g) = G1 · exp(ln(1/G1) / G2 · g) for g < G2, else 1,

with I_i the neighbour's (shared) idleness, c_i the edge's cost and G1 = 0.1, and
goes to the argmax (ties uniformly at random, with the run's generator). SEBS
multiplies each neighbour's value by the state term ``2^(r−k_i) / (2^r − 1)``, k_i the
number of other robots whose announced next vertex is i, so a neighbour another
robot is heading for is about half as attractive per such robot.

The discrete-cycle version:

* Idleness is the shared one (``t − last_visit``), as in patrolling_sim where the
  robots broadcast every arrival; c_i is the edge's travel time in cycles and
  ``edge_min`` is in cycles (default 1, which no edge undercuts, so it is inactive).
* ``G2`` is the gain beyond which a neighbour counts as certainly worth visiting
  (P = 1). The papers take it per map and team size from preliminary runs (the
  source tabulates values in seconds for three maps, 100 elsewhere); here, unless
  ``g2`` is given, it is derived from the map: ``G2 = (C / r) / max(c_min, edge_min)``,
  C the Single-Cycle walk in cycles (:func:`patrol_cli.strategies.paths.single_cycle_walk`)
  and c_min the shortest travel time, i.e. the gain of a neighbour behind the
  shortest edge that has waited a whole Single-Cycle revisit period C/r. Beyond
  G2 every such neighbour is equally overdue and the tie goes at random.
* Announcements (SEBS) are those of the agents in transit (their target) and of the
  agents that decided earlier in the same cycle, as for GBLA's intentions; an agent
  that arrived this cycle and has not decided yet announces nothing.
* The state term multiplies only the neighbours some other robot announced (k_i > 0),
  as the reference implementation does (patrolling_sim ``src/algorithms.cpp``, the
  ``if (count>0)`` branch); that source produced the published figures, so it is the
  default (``state_factor: announced``). ``state_factor: all`` multiplies every
  neighbour, k_i = 0 included, as the formula is usually written. A neighbour with k
  announcements against one with none then weighs 2^−k in both, apart from the source's
  factor 2^r / (2^r − 1): at r = 2 a neighbour with k = 1 and P = 1 beats any
  unannounced one with P < 2/3 (1/2 with ``all``). With one robot SEBS is GBS.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from patrol_cli.sim.kernel import argmax_random_tie
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import Setup, Strategy
from patrol_cli.strategies import paths


class BayesParams(BaseModel):
    """The likelihood's constants (paper: G1 = 0.1; G2 per map and team size)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    g1: float = Field(0.1, gt=0, lt=1, description="G1: the likelihood at zero gain.")
    g2: float | None = Field(
        None,
        gt=0,
        description="G2: gain where the likelihood reaches 1; default (C/r)/max(c_min, edge_min).",
    )
    edge_min: float = Field(1.0, gt=0, description="Edge costs below this (cycles) count as this.")


class SebsParams(BayesParams):
    """GBS's constants and which neighbours SEBS's state term multiplies."""

    state_factor: Literal["announced", "all"] = Field(
        "announced",
        description="announced: only neighbours another robot announced (k > 0), as "
        "patrolling_sim; all: every neighbour (k = 0 included).",
    )


class BayesState(NamedTuple):
    """The constants and work space (both strategies are memoryless)."""

    consts: np.ndarray  # float64[4]: G1, G2, edge_min, state term for k > 0 only (1) or all (0)
    scratch: np.ndarray  # float64[max degree]


def default_g2(travel_cycles: int, shortest_edge: int, agents: int, edge_min: float) -> float:
    """``(C / r) / max(c_min, edge_min)`` (see the module docstring)."""
    return travel_cycles / agents / max(float(shortest_edge), edge_min)


def prepare(setup: Setup) -> BayesState:
    """Fix G2 for this map and team size."""
    p = setup.params
    g = setup.g
    g2 = p.g2
    if g2 is None:
        _, edges = paths.single_cycle_walk(g.offsets, g.neighbors, g.travel)
        g2 = default_g2(int(g.travel[edges].sum()), int(g.travel.min()), setup.n_agents, p.edge_min)
    return BayesState(
        consts=np.array(
            [p.g1, g2, p.edge_min, float(getattr(p, "state_factor", "all") == "announced")],
            np.float64,
        ),
        scratch=np.zeros(setup.graph.max_degree, np.float64),
    )


@njit(cache=True, inline="always")
def likelihood(idleness, cost, g1, g2, edge_min):
    """``P(move | g)`` for a neighbour of this idleness behind an edge of this cost."""
    c = cost if cost > edge_min else edge_min
    gain = idleness / c
    if gain < g2:
        return g1 * math.exp(math.log(1.0 / g1) / g2 * gain)
    return 1.0


def likelihood_py(idleness: int, cost: int, g1: float, g2: float, edge_min: float) -> float:
    """Reference twin of :func:`likelihood` (same operations in the same order)."""
    c = float(cost) if cost > edge_min else edge_min
    gain = idleness / c
    if gain < g2:
        return g1 * math.exp(math.log(1.0 / g1) / g2 * gain)
    return 1.0


@njit(cache=True, inline="always")
def _decide(state_exchange, g, sim, ss, rng, agent, t):
    offsets = g.offsets
    neighbors = g.neighbors
    travel = g.travel
    last_visit = sim.last_visit
    position = sim.position
    arrive_at = sim.arrive_at
    consts = ss.consts
    values = ss.scratch
    g1 = consts[0]
    g2 = consts[1]
    edge_min = consts[2]
    announced_only = consts[3] != 0.0
    v = position[agent]
    lo = offsets[v]
    n = offsets[v + 1] - lo
    r = position.size
    for i in range(n):
        w = neighbors[lo + i]
        p = likelihood(t - last_visit[w], travel[lo + i], g1, g2, edge_min)
        if state_exchange:
            k = 0
            for b in range(r):
                if b != agent and arrive_at[b] > t and position[b] == w:
                    k += 1
            if k > 0 or not announced_only:
                p = p * (2.0 ** (r - k) / (2.0**r - 1.0))
        values[i] = p
    return lo + argmax_random_tie(values, n, rng)


@njit(cache=True)
def gbs_decide(g, sim, ss, rng, agent, t):
    """The neighbour of highest ``P(move | gain)``."""
    return _decide(False, g, sim, ss, rng, agent, t)


@njit(cache=True)
def sebs_decide(g, sim, ss, rng, agent, t):
    """The neighbour of highest ``P(move | gain) · 2^(r−k) / (2^r − 1)``."""
    return _decide(True, g, sim, ss, rng, agent, t)


def values_py(state_exchange: bool, g, sim, ss, agent: int, t: int) -> list[float]:
    """Every neighbour's value, in CSR order (reference form; tests read it)."""
    g1, g2, edge_min, announced_only = (float(x) for x in ss.consts)
    v = int(sim.position[agent])
    r = int(sim.position.size)
    out = []
    for k in range(int(g.offsets[v]), int(g.offsets[v + 1])):
        w = int(g.neighbors[k])
        p = likelihood_py(t - int(sim.last_visit[w]), int(g.travel[k]), g1, g2, edge_min)
        if state_exchange:
            n_int = sum(
                1 for b in range(r) if b != agent and sim.arrive_at[b] > t and sim.position[b] == w
            )
            if n_int > 0 or not announced_only:
                p = p * (2.0 ** (r - n_int) / (2.0**r - 1.0))
        out.append(p)
    return out


def _decide_py(state_exchange: bool, g, sim, ss, rng, agent: int, t: int) -> int:
    values = values_py(state_exchange, g, sim, ss, agent, t)
    lo = int(g.offsets[int(sim.position[agent])])
    best = max(values)
    tied = [i for i, x in enumerate(values) if x == best]
    return lo + (tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0])


def gbs_decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`gbs_decide`."""
    return _decide_py(False, g, sim, ss, rng, agent, t)


def sebs_decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`sebs_decide`."""
    return _decide_py(True, g, sim, ss, rng, agent, t)


def extra(ss: BayesState) -> dict:
    """The G2 the run used."""
    return {"bayes_g2": float(ss.consts[1])}


GBS = Strategy(
    name="gbs",
    messages=("idleness",),
    summary="Greedy Bayesian: neighbour of highest P(move | idleness / cost)",
    params=BayesParams,
    prepare=prepare,
    decide=gbs_decide,
    decide_py=gbs_decide_py,
    extra=extra,
)

SEBS = Strategy(
    name="sebs",
    messages=("idleness", "intentions"),
    summary="State-Exchange Bayesian: GBS times 2^(r-k)/(2^r-1) where k > 0 robots announced it",
    params=SebsParams,
    prepare=prepare,
    decide=sebs_decide,
    decide_py=sebs_decide_py,
    extra=extra,
)
