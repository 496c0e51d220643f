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

G2 and ``edge_min``, as the sources run them. patrolling_sim (``davidbsp/patrolling_sim``,
read at HEAD ``560839a``) sets G1 = 0.1 and, in ``src/GBS_Agent.cpp:82-112``, G2 = 100
and ``edge_min`` = 1 except on three of its maps, recognised there by the graph file and
here by the map's name (``graph.name``):

    ==========  ======  ======  ======  ======  ======  ======  ========
    map         r = 1   2       4       6       8       12      edge_min
    ==========  ======  ======  ======  ======  ======  ======  ========
    grid        20.54   17.70   11.15   10.71   10.29   9.13    1
    example     220.0   180.5   159.3   137.15  126.1   126.1   20
    cumberland  152.0   100.4   80.74   77.0    63.5    63.5    50
    ==========  ======  ======  ======  ======  ======  ======  ========

(100 at any other team size; ``edge_min`` per map whatever the team). Its gain is the
idleness in seconds of simulated time over the edge's cost in pixels, the ``.graph``
file's integer cost (``src/algorithms.cpp:246-250``). SEBS at HEAD has the same table
under ``#if 0`` (``src/SEBS_Agent.cpp:92-117``, since commit ``0b6a4e1`` of 2016-01-21)
and runs G2 = 100, ``edge_min`` = 1 on every map (``SEBS_Agent.cpp:86-90``); every
earlier version in the public history (from 2014-04-29) ran the table, and so, most
likely, did the code of the 2013 figures. The parameter ``g2``:

* ``source`` (the default of both): the table, G2 = 100 off it. The gain here is the
  idleness in cycles over the edge's length in the map's units (a patrolling_sim map's
  length *is* its pixel cost), so the table's value is divided by the seconds a cycle
  lasts for a robot of the sources (``g.motion[SECONDS]``, :mod:`patrol_cli.sim.world`):
  on cumberland at 4 robots G2 = 80.74 / 0.075 = 1076.5 in the ideal world (a pixel a
  cycle at 1 m/s, 0.075 m/px) and 80.74 × 5 = 403.7 in ``world: robots`` (5 cycles a
  second); ``edge_min`` is the table's, in the map's units. The likelihood is then the
  source's, whatever the world (up to rounding). The table was fitted to one speed in one world,
  which the code does not record (the 2013 runs most likely at 0.2 m/s, HEAD at 1 m/s;
  ``SECONDS`` takes 1 m/s), and covers three maps: elsewhere its 100 is a default,
  not a fit.
* ``head`` (SEBS only): G2 = 100 and ``edge_min`` = 1 on every map, converted the same
  way: SEBS at patrolling_sim HEAD.
* ``derived``: G2 derived from the map and the team rather than read from the source,
  ``G2 = (C / r) / max(c_min, edge_min)`` with C the Single-Cycle walk in cycles
  (:func:`patrol_cli.strategies.paths.single_cycle_walk`) and c_min the shortest travel
  time: the gain of a neighbour behind the shortest edge that has waited a whole
  Single-Cycle revisit period C/r. Here the gain is idleness over the edge's travel
  time, both in cycles, and ``edge_min`` (default 1) is in cycles. It is far below the
  converted table (cumberland, 4 agents: 58.6 against 1076.5, so GBS saturates and ties
  at random much sooner) and falls as 1/r where the table falls by about half from 1 to
  8 robots.
* a number: G2 in the units of ``derived`` (idleness and travel time in cycles).

The discrete-cycle version:

* Idleness is the shared one (``t − last_visit``), as in patrolling_sim where the
  robots broadcast every arrival (a world's communication gives each agent its own).
* Beyond G2 every neighbour is equally certain and the tie goes uniformly at random
  with the run's generator (the source reseeds ``rand()`` from the wall clock).
* Announcements (SEBS) are those of the agents in transit (their target) and of the
  agents that decided earlier in the same cycle, as for GBLA's intentions; an agent
  that arrived this cycle and has not decided yet announces nothing (the source keeps
  an intention until its robot announces again, so it counts during a goal wait too).
* The state term multiplies only the neighbours some other robot announced (k_i > 0),
  as the reference implementation does (patrolling_sim ``src/algorithms.cpp:369-379``,
  the ``if (count>0)`` branch); that source produced the published figures, so it is the
  default (``state_factor: announced``). ``state_factor: all`` multiplies every
  neighbour, k_i = 0 included, as the formula is usually written. A neighbour with k
  announcements against one with none then weighs 2^−k in both, apart from the source's
  factor 2^r / (2^r − 1): at r = 2 a neighbour with k = 1 and P = 1 beats any
  unannounced one with P < 2/3 (1/2 with ``all``). With one robot SEBS is GBS.
* ``weights: unit`` makes every travel time one cycle but leaves the map's lengths:
  use ``g2: derived`` there, the table is for the map's real costs.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field, field_validator

from patrol_cli.sim.kernel import argmax_random_tie
from patrol_cli.sim.state import SECONDS
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import Setup, Strategy
from patrol_cli.strategies import paths

#: patrolling_sim's G2 per map and team size (``src/GBS_Agent.cpp:88-110``) and each map's
#: ``edge_min`` in pixels (lines 101, 109); G2 = 100 and ``edge_min`` = 1 off the table.
SOURCE_G2: dict[str, dict[int, float]] = {
    "grid": {1: 20.54, 2: 17.70, 4: 11.15, 6: 10.71, 8: 10.29, 12: 9.13},
    "example": {1: 220.0, 2: 180.5, 4: 159.3, 6: 137.15, 8: 126.1, 12: 126.1},
    "cumberland": {1: 152.0, 2: 100.4, 4: 80.74, 6: 77.0, 8: 63.5, 12: 63.5},
}
SOURCE_EDGE_MIN: dict[str, float] = {"example": 20.0, "cumberland": 50.0}
SOURCE_DEFAULT_G2 = 100.0

PositiveFloat = Annotated[float, Field(gt=0)]


def _check_g2(v: Any, names: tuple[str, ...]) -> Any:
    """One error naming the choices, rather than one per member of the union."""
    if isinstance(v, str) and v in names:
        return v
    if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0:
        return v
    raise ValueError(f"expected {', '.join(names)} or a positive number, not {v!r}")


def _edge_min() -> Any:
    return Field(
        None,
        description="Edge costs below this count as this; default the source's (map units: "
        "50 on cumberland, 20 on example, else 1) or 1 cycle for derived or a number.",
    )


class _Constants(BaseModel):
    """G1, which GBS and SEBS share."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    g1: float = Field(0.1, gt=0, lt=1, description="G1: the likelihood at zero gain.")


class BayesParams(_Constants):
    """GBS's constants (G1 = 0.1; G2 per map and team size, as patrolling_sim)."""

    g2: Literal["source", "derived"] | PositiveFloat = Field(
        "source",
        description="G2: source (patrolling_sim's table per map and team, 100 elsewhere, in "
        "cycles), derived ((C/r)/max(c_min, edge_min)) or a number (as derived's units).",
    )
    edge_min: PositiveFloat | None = _edge_min()

    @field_validator("g2", mode="before")
    @classmethod
    def _g2(cls, v: Any) -> Any:
        return _check_g2(v, ("source", "derived"))


class SebsParams(_Constants):
    """SEBS's constants (GBS's, or its G2 at patrolling_sim HEAD) and its state term."""

    g2: Literal["source", "head", "derived"] | PositiveFloat = Field(
        "source",
        description="G2: source (GBS's table, as SEBS before 2016), head (100 everywhere, "
        "edge_min 1: SEBS at patrolling_sim HEAD), derived, or a number (derived's units).",
    )
    edge_min: PositiveFloat | None = _edge_min()

    @field_validator("g2", mode="before")
    @classmethod
    def _g2(cls, v: Any) -> Any:
        return _check_g2(v, ("source", "head", "derived"))

    state_factor: Literal["announced", "all"] = Field(
        "announced",
        description="announced: only neighbours another robot announced (k > 0), as "
        "patrolling_sim; all: every neighbour (k = 0 included).",
    )


class BayesState(NamedTuple):
    """The constants, every edge's cost and work space (both strategies are memoryless)."""

    consts: np.ndarray  # float64[4]: G1, G2, edge_min, state term for k > 0 only (1) or all (0)
    cost: (
        np.ndarray
    )  # float64[m]: each CSR edge's cost (map units for the source's G2, else cycles)
    scratch: np.ndarray  # float64[max degree]


def default_g2(travel_cycles: int, shortest_edge: int, agents: int, edge_min: float) -> float:
    """``(C / r) / max(c_min, edge_min)`` (see the module docstring)."""
    return travel_cycles / agents / max(float(shortest_edge), edge_min)


def source_g2(map_name: str, agents: int, table: bool = True) -> tuple[float, float]:
    """patrolling_sim's ``(G2, edge_min)`` on this map for this team, in seconds and pixels.

    ``table=False``: SEBS at HEAD, 100 and 1 everywhere.
    """
    if not table:
        return SOURCE_DEFAULT_G2, 1.0
    g2 = SOURCE_G2.get(map_name, {}).get(agents, SOURCE_DEFAULT_G2)
    return g2, SOURCE_EDGE_MIN.get(map_name, 1.0)


def prepare(setup: Setup) -> BayesState:
    """Fix G2, ``edge_min`` and the edges' costs for this map, team size and world."""
    p = setup.params
    g = setup.g
    if p.g2 in ("source", "head"):
        g2_s, edge_min = source_g2(setup.graph.name, setup.n_agents, table=p.g2 == "source")
        # The source's gain is seconds per pixel, ours cycles per map unit (= pixel).
        g2 = g2_s / float(g.motion[SECONDS])
        cost = np.asarray(setup.graph.lengths, np.float64).copy()
    else:
        edge_min = 1.0
        cost = g.travel.astype(np.float64)
    if p.edge_min is not None:
        edge_min = p.edge_min
    if p.g2 == "derived":
        _, edges = paths.single_cycle_walk(g.offsets, g.neighbors, g.travel)
        g2 = default_g2(int(g.travel[edges].sum()), int(g.travel.min()), setup.n_agents, edge_min)
    elif not isinstance(p.g2, str):
        g2 = float(p.g2)
    return BayesState(
        consts=np.array(
            [p.g1, g2, edge_min, float(getattr(p, "state_factor", "all") == "announced")],
            np.float64,
        ),
        cost=cost,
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


def likelihood_py(idleness: int, cost: float, g1: float, g2: float, edge_min: float) -> float:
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
    cost = ss.cost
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
        p = likelihood(t - last_visit[w], cost[lo + i], g1, g2, edge_min)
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
        p = likelihood_py(t - int(sim.last_visit[w]), float(ss.cost[k]), g1, g2, edge_min)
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
