r"""Gravitational strategy (``grav``; SimPatrol's ``gravitational`` client).

Sampaio, Ramalho & Tedesco, "The gravitational strategy for the timed patrolling
problem", *ICTAI* 2010 (the variants ``grav(propagation, mass, exponent,
combination)`` of SimPatrol's experiment generator). Every node o that no agent is
heading for has a mass growing with its idleness I_o,

    arithmetic: m_o = I_o,    geometric: m_o = 1.05^(I_o − 1),    none: m_o = 1,

and a node some agent is heading for (or standing on, undecided) has mass 0. The
mass attracts agents from every other node with a force falling with the
shortest-path distance d, ``m_o / d^e``. An agent on node u moves to the neighbour
with the strongest pull, where the pull of the forces of all nodes is combined by
their sum or their maximum:

* **edge** propagation (SimPatrol's ``GravityManager``): the force of o acts on u
  along the first edge of the shortest path from u to o, so the pull of the
  neighbour k is the combination of ``m_o / d(u, o)^e`` over the nodes o whose
  shortest path from u starts with the edge to k;
* **node** propagation (``VGravityManager``): the pull of the neighbour k is the
  combination over all nodes o of ``m_o / d(k, o)^e`` (``m_k`` itself with factor 1).

Defaults: edge propagation, arithmetic mass, exponent 2, sum (the first value of each
of SimPatrol's ``MassGrowth`` and ``GravitiesCombinator``, with the inverse-square law);
the paper compares the variants, and its text was not read for this module, so the
default is not its recommendation. The leaderboard also runs the node-propagation and
the max-combination variants. With edge propagation and the sum, the pull of a large
region behind the node an agent just left can send it straight back: on maps with long
corridors and branches (broughton) agents oscillate and leave nodes unvisited.

The discrete-cycle version:

* The masses and forces are recomputed for every decision from the shared idleness
  (the source's blackboard recomputes them every cycle from the perceived graph and
  zeroes a node's mass when an agent chooses it; a node standing agents have not
  left yet counts as chosen, as on the blackboard). Idleness is in cycles.
* Shortest paths are the project's (travel times, deterministic ties); the source
  takes the predecessor of u on the path from o to u, the same edge on symmetric
  maps when shortest paths are unique (it assumes symmetric maps). On a directed map
  the path from u to o is used.
* Geometric masses are computed relative to the largest idleness among the massive
  nodes, ``1.05^(I_o − I_max)`` (a factor common to every pull, so no decision
  changes), which keeps them finite over long runs.
* Ties go uniformly at random with the run's generator (the source takes the first
  successor).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from patrol_cli.sim.kernel import argmax_random_tie
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import Setup, SquareTables, Strategy
from patrol_cli.strategies import paths

MASSES = ("arithmetic", "geometric", "none")
#: Growth rate of the geometric mass (SimPatrol's ``MassGrowth.GROWTH_RATE``).
GROWTH_RATE = 0.05


class GravParams(BaseModel):
    """The variant: propagation, mass growth, distance exponent and combination."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    propagation: Literal["edge", "node"] = Field(
        "edge", description="edge: forces act along the first edge of the path; node: on nodes."
    )
    mass: Literal["arithmetic", "geometric", "none"] = Field(
        "arithmetic", description="Mass of an unclaimed node: I, 1.05^(I-1) or 1."
    )
    exponent: float = Field(2.0, ge=0, description="Force = mass / distance^exponent.")
    combine: Literal["sum", "max"] = Field(
        "sum", description="How the forces pulling one way are combined."
    )


class GravState(NamedTuple):
    """The variant's codes, the distance tables and work space."""

    consts: np.ndarray  # float64[4]: propagation (0 edge, 1 node), mass code, exponent, max (0/1)
    dist: np.ndarray  # int64[n, n]: shortest travel times
    first: np.ndarray  # int64[n, n]: first CSR edge of a shortest path
    scratch_m: np.ndarray  # float64[n]: masses
    scratch_p: np.ndarray  # float64[max degree]: pulls


def prepare(setup: Setup) -> GravState:
    """The APSP tables and the variant's codes."""
    p = setup.params
    g = setup.g
    dist, first = paths.all_pairs(g.offsets, g.neighbors, g.travel)
    consts = np.array(
        [
            float(p.propagation == "node"),
            float(MASSES.index(p.mass)),
            p.exponent,
            float(p.combine == "max"),
        ],
        np.float64,
    )
    return GravState(
        consts=consts,
        dist=dist,
        first=first,
        scratch_m=np.zeros(setup.graph.n_nodes, np.float64),
        scratch_p=np.zeros(setup.graph.max_degree, np.float64),
    )


@njit(cache=True)
def _masses(sim, ss, t, out):
    """Every node's mass now (0 where an agent is heading or stands undecided)."""
    position = sim.position
    arrive_at = sim.arrive_at
    last_visit = sim.last_visit
    code = ss.consts[1]
    n = out.size
    for o in range(n):
        out[o] = 1.0
    for b in range(position.size):
        if arrive_at[b] >= t:
            out[position[b]] = 0.0
    if code == 1.0:  # geometric, relative to the largest idleness
        i_max = -1
        for o in range(n):
            if out[o] > 0.0 and t - last_visit[o] > i_max:
                i_max = t - last_visit[o]
        for o in range(n):
            if out[o] > 0.0:
                out[o] = (1.0 + GROWTH_RATE) ** float(t - last_visit[o] - i_max)
    elif code == 0.0:  # arithmetic
        for o in range(n):
            if out[o] > 0.0:
                out[o] = float(t - last_visit[o])


@njit(cache=True, inline="always")
def _force(mass, d, exponent):
    return mass if d == 0 else mass / float(d) ** exponent


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """The out-edge of the strongest pull."""
    offsets = g.offsets
    neighbors = g.neighbors
    dist = ss.dist
    first = ss.first
    mass = ss.scratch_m
    pull = ss.scratch_p
    node_wise = ss.consts[0] > 0.0
    exponent = ss.consts[2]
    use_max = ss.consts[3] > 0.0
    _masses(sim, ss, t, mass)
    u = sim.position[agent]
    lo = offsets[u]
    deg = offsets[u + 1] - lo
    n = mass.size
    for i in range(deg):
        pull[i] = 0.0
    if node_wise:
        for i in range(deg):
            k = neighbors[lo + i]
            acc = 0.0
            for o in range(n):
                if mass[o] > 0.0:
                    f = _force(mass[o], dist[k, o], exponent)
                    if use_max:
                        if f > acc:
                            acc = f
                    else:
                        acc += f
            pull[i] = acc
    else:
        for o in range(n):
            if o != u and mass[o] > 0.0 and dist[u, o] < paths.UNREACHABLE:
                i = first[u, o] - lo
                f = _force(mass[o], dist[u, o], exponent)
                if use_max:
                    if f > pull[i]:
                        pull[i] = f
                else:
                    pull[i] += f
    return lo + argmax_random_tie(pull, deg, rng)


# --- reference twin ----------------------------------------------------------------------------


def masses_py(sim, ss, t: int) -> list[float]:
    """Reference twin of the masses (tests read it)."""
    n = len(sim.last_visit)
    claimed = {int(sim.position[b]) for b in range(len(sim.position)) if sim.arrive_at[b] >= t}
    idle = [t - int(sim.last_visit[o]) for o in range(n)]
    code = int(ss.consts[1])
    if code == 1:
        free = [idle[o] for o in range(n) if o not in claimed]
        i_max = max(free) if free else -1
        return [
            0.0 if o in claimed else (1.0 + GROWTH_RATE) ** float(idle[o] - i_max) for o in range(n)
        ]
    if code == 0:
        return [0.0 if o in claimed else float(idle[o]) for o in range(n)]
    return [0.0 if o in claimed else 1.0 for o in range(n)]


def _force_py(mass: float, d: int, exponent: float) -> float:
    return mass if d == 0 else mass / float(d) ** exponent


def pulls_py(g, sim, ss, agent: int, t: int) -> list[float]:
    """Every out-edge's pull for this agent now, in CSR order (reference form)."""
    mass = masses_py(sim, ss, t)
    node_wise = float(ss.consts[0]) > 0.0
    exponent = float(ss.consts[2])
    use_max = float(ss.consts[3]) > 0.0
    u = int(sim.position[agent])
    lo, hi = int(g.offsets[u]), int(g.offsets[u + 1])
    pull = [0.0] * (hi - lo)
    if node_wise:
        for i in range(hi - lo):
            k = int(g.neighbors[lo + i])
            acc = 0.0
            for o, m in enumerate(mass):
                if m > 0.0:
                    f = _force_py(m, int(ss.dist[k, o]), exponent)
                    acc = max(acc, f) if use_max else acc + f
            pull[i] = acc
    else:
        for o, m in enumerate(mass):
            if o != u and m > 0.0 and ss.dist[u, o] < paths.UNREACHABLE:
                i = int(ss.first[u, o]) - lo
                f = _force_py(m, int(ss.dist[u, o]), exponent)
                pull[i] = max(pull[i], f) if use_max else pull[i] + f
    return pull


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    pull = pulls_py(g, sim, ss, agent, t)
    lo = int(g.offsets[int(sim.position[agent])])
    best = max(pull)
    tied = [i for i, x in enumerate(pull) if x == best]
    return lo + (tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0])


STRATEGY = Strategy(
    name="grav",
    memory=SquareTables(2),
    messages=("idleness", "targets"),
    summary="Gravitational: unclaimed nodes pull with mass(idleness) / distance^e",
    params=GravParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
)
