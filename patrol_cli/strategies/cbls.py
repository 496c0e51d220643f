r"""Concurrent Bayesian Learning Strategy (``cbls``; patrolling_sim's ``CBLS``).

Portugal & Rocha, "Cooperative multi-robot patrol with Bayesian learning",
*Autonomous Robots* 40(5), 2016 (after Portugal, Couceiro & Rocha, IEEE SSRR 2013).
Every robot decides, on each vertex, by Bayes' rule over the neighbours no other
robot has announced as its next vertex:

* prior: a neighbour's *current average idleness* (the mean of the idleness found at
  its past visits, with the present idleness as one more sample) with a one-step
  lookahead, ``0.75 · Ī_i + 0.25 · max_j Ī_j`` over i's own neighbours j that no one
  else targets (just ``Ī_i`` for a dead end, or when that maximum is 0), normalized
  over the candidates (uniform while all are 0);
* likelihood: the robot's own histogram over the arcs (initially flat), learned
  online;
* decision: the argmax of prior × likelihood, ties to the shortest edge.

Learning: on reaching the chosen vertex, the robot revisits its last decision's
candidates i (only when there were at least two). By default (the source as compiled,
below) the arc to the candidate that is now idlest is rewarded and the arc to the least
idle one, the vertex just reached, punished; with ``reward_rule: counts`` the visit
counts normalized by degree, ``n_i / deg(i)``, decide: the arc to the least-visited
candidate is rewarded, the arc to the most-visited punished (ties within either set
settled by the present idleness: the idlest of the least visited rewarded, the least
idle of the most visited punished). A punishment overrides a reward; each step is
``1 − H``, H the normalized entropy of that decision's posterior (a confident decision
learns more), and every histogram entry is clipped to [0.5, 2].

Sources and where they disagree: the paper's full text was not accessible while
this was written, so the rule above is read from the reference implementation
(patrolling_sim ``src/algorithms.cpp``: ``learning_algorithm`` and
``update_likelihood_new``; weights 0.75/0.25 and the [0.5, 2] clip are the source's).
There the test that collects the least- and most-visited candidates is written with
``||`` and is always true, so every candidate lands in both sets and the count rule
never acts: the source rewards the idlest candidates and punishes the least idle
ones (after the visit, the one just taken). That source produced the paper's figures,
so its rule as compiled is the default (``reward_rule: source``); the count rule, what
the code's structure, comments and the paper's description of a visit-count based
reward intend, is ``reward_rule: counts``. The source's division of the histogram by its total
is a factor common to all candidates and is left out (it changes no decision).

The discrete-cycle version: visits, counts and idleness are shared (patrolling_sim
broadcasts every arrival); announcements are those of agents in transit and of
agents that decided earlier in the same cycle (as for ``sebs`` and GBLA); when every
neighbour is targeted by someone, all neighbours stay candidates, as in the source since
December 2015 (before, it waited a turn; agents here never wait), though the lookahead
still skips targeted vertices where the source then uses the neighbour's own value alone.
Ties among the shortest edges go uniformly at random (the source takes the last of them).
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from patrol_cli.sim.kernel import randint
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import Setup, Strategy


class CblsParams(BaseModel):
    """The source's constants, as parameters."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    w_first: float = Field(0.75, ge=0, le=1, description="Prior: weight of the neighbour itself.")
    h_min: float = Field(0.5, gt=0, description="Smallest histogram entry.")
    h_max: float = Field(2.0, gt=0, description="Largest histogram entry.")
    reward_rule: Literal["counts", "source"] = Field(
        "source",
        description="counts: the least / most visited candidates (per degree) are rewarded / "
        "punished; source: patrolling_sim as compiled (every candidate in both sets, so the "
        "idlest are rewarded and the least idle punished).",
    )


class CblsState(NamedTuple):
    """Shared visit statistics, every agent's histogram and its last decision."""

    consts: np.ndarray  # float64[4]: w_first, h_min, h_max, reward rule (0 counts, 1 source)
    degree: np.ndarray  # int64[n]
    node_count: np.ndarray  # int64[n]: visits of every node (shared)
    avg_idle: np.ndarray  # float64[n]: mean idleness found at those visits
    hist: np.ndarray  # float64[r, m]: each agent's arc histogram (CSR edges)
    prev_node: np.ndarray  # int64[r]: node of the last learning decision (-1: none)
    cand: np.ndarray  # int64[r, max degree]: its candidates' CSR edges
    n_cand: np.ndarray  # int64[r]
    entropy: np.ndarray  # float64[r]: its normalized posterior entropy
    scratch_f: np.ndarray  # float64[2 * max degree]
    scratch_i: np.ndarray  # int64[max degree]


def prepare(setup: Setup) -> CblsState:
    """Flat histograms, no visits yet (the start arrivals at cycle 0 are the first)."""
    p = setup.params
    g = setup.g
    n, r, d = setup.graph.n_nodes, setup.n_agents, setup.graph.max_degree
    return CblsState(
        consts=np.array(
            [p.w_first, p.h_min, p.h_max, float(p.reward_rule == "source")], np.float64
        ),
        degree=np.diff(g.offsets).astype(np.int64),
        node_count=np.zeros(n, np.int64),
        avg_idle=np.zeros(n, np.float64),
        hist=np.ones((r, g.neighbors.size), np.float64),
        prev_node=np.full(r, -1, np.int64),
        cand=np.zeros((r, d), np.int64),
        n_cand=np.zeros(r, np.int64),
        entropy=np.zeros(r, np.float64),
        scratch_f=np.zeros(2 * d, np.float64),
        scratch_i=np.zeros(d, np.int64),
    )


@njit(cache=True)
def on_visit(g, sim, ss, agent, node, phi, t):
    """Count the visit and fold the idleness it found into the node's average."""
    c = ss.node_count[node] + 1
    ss.node_count[node] = c
    ss.avg_idle[node] = (ss.avg_idle[node] * (c - 1) + phi) / c


def on_visit_py(g, sim, ss, agent, node, phi, t) -> None:
    """Reference twin of :func:`on_visit`."""
    c = int(ss.node_count[node]) + 1
    ss.node_count[node] = c
    ss.avg_idle[node] = (float(ss.avg_idle[node]) * (c - 1) + phi) / c


@njit(cache=True, inline="always")
def _cur_avg(ss, last_visit, t, x):
    c = ss.node_count[x]
    return (ss.avg_idle[x] * c + (t - last_visit[x])) / (c + 1)


@njit(cache=True, inline="always")
def _targeted(sim, agent, t, w):
    position = sim.position
    arrive_at = sim.arrive_at
    for b in range(position.size):
        if b != agent and arrive_at[b] > t and position[b] == w:
            return True
    return False


@njit(cache=True)
def _learn(g, sim, ss, agent, t):
    """Reward / punish the arcs of the agent's last decision (see the module docstring)."""
    k = ss.n_cand[agent]
    if ss.prev_node[agent] < 0 or k < 2:
        return
    neighbors = g.neighbors
    last_visit = sim.last_visit
    cand = ss.cand
    norm = ss.scratch_f
    sign = ss.scratch_i
    lo = 0.0
    hi = 0.0
    source_rule = ss.consts[3] > 0.0
    for i in range(k):
        w = neighbors[cand[agent, i]]
        # The source's test (always true) puts every candidate in both sets.
        x = 0.0 if source_rule else ss.node_count[w] / ss.degree[w]
        norm[i] = x
        sign[i] = 0
        if i == 0 or x < lo:
            lo = x
        if i == 0 or x > hi:
            hi = x
    # The least visited: the idlest of them rewarded.
    best = -1
    for i in range(k):
        if norm[i] == lo:
            idl = t - last_visit[neighbors[cand[agent, i]]]
            if idl > best:
                best = idl
    for i in range(k):
        if norm[i] == lo and t - last_visit[neighbors[cand[agent, i]]] == best:
            sign[i] = 1
    # The most visited: the least idle of them punished.
    least = -1
    for i in range(k):
        if norm[i] == hi:
            idl = t - last_visit[neighbors[cand[agent, i]]]
            if least < 0 or idl < least:
                least = idl
    for i in range(k):
        if norm[i] == hi and t - last_visit[neighbors[cand[agent, i]]] == least:
            sign[i] = -1
    step = 1.0 - ss.entropy[agent]
    h_min = ss.consts[1]
    h_max = ss.consts[2]
    for i in range(k):
        e = cand[agent, i]
        h = ss.hist[agent, e] + sign[i] * step
        if h < h_min:
            h = h_min
        if h > h_max:
            h = h_max
        ss.hist[agent, e] = h


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """Learn from the last decision, then the argmax of prior × likelihood."""
    _learn(g, sim, ss, agent, t)
    offsets = g.offsets
    neighbors = g.neighbors
    travel = g.travel
    last_visit = sim.last_visit
    cand = ss.cand
    post = ss.scratch_f
    v = sim.position[agent]
    lo = offsets[v]
    deg = offsets[v + 1] - lo
    k = 0
    for e in range(lo, lo + deg):
        if not _targeted(sim, agent, t, neighbors[e]):
            cand[agent, k] = e
            k += 1
    if k == 0:  # everyone's target: all neighbours stay candidates (no waiting)
        for e in range(lo, lo + deg):
            cand[agent, k] = e
            k += 1
    ss.n_cand[agent] = k
    if k == 1:
        ss.prev_node[agent] = -1  # a forced move teaches nothing
        return cand[agent, 0]
    w_first = ss.consts[0]
    total = 0.0
    for i in range(k):
        w = neighbors[cand[agent, i]]
        own = _cur_avg(ss, last_visit, t, w)
        prior = own
        if ss.degree[w] > 1:
            m = 0.0
            for f in range(offsets[w], offsets[w + 1]):
                x = neighbors[f]
                if not _targeted(sim, agent, t, x):
                    y = _cur_avg(ss, last_visit, t, x)
                    if y > m:
                        m = y
            if m > 0.001:
                prior = w_first * own + (1.0 - w_first) * m
        post[i] = prior
        total += prior
    z = 0.0
    for i in range(k):
        prior = post[i] / total if total > 0.001 else 1.0 / k
        post[i] = prior * ss.hist[agent, cand[agent, i]]
        z += post[i]
    h = 0.0
    for i in range(k):
        p = post[i] / z
        if p > 0.0:
            h -= p * math.log2(p)
    h = h / math.log2(k)
    ss.entropy[agent] = h if h < 1.0 else 1.0
    ss.prev_node[agent] = v
    # Argmax; ties to the shortest edge, then uniformly at random.
    best = post[0]
    for i in range(1, k):
        if post[i] > best:
            best = post[i]
    short = -1
    count = 0
    for i in range(k):
        if post[i] == best:
            c = travel[cand[agent, i]]
            if short < 0 or c < short:
                short = c
                count = 1
            elif c == short:
                count += 1
    j = randint(rng, count) if count > 1 else 0
    for i in range(k):
        if post[i] == best and travel[cand[agent, i]] == short:
            if j == 0:
                return cand[agent, i]
            j -= 1
    return cand[agent, 0]


# --- reference twin ----------------------------------------------------------------------------


def _cur_avg_py(ss, last_visit, t: int, x: int) -> float:
    c = int(ss.node_count[x])
    return (float(ss.avg_idle[x]) * c + (t - int(last_visit[x]))) / (c + 1)


def _targeted_py(sim, agent: int, t: int, w: int) -> bool:
    return any(
        b != agent and sim.arrive_at[b] > t and sim.position[b] == w
        for b in range(sim.position.size)
    )


def _learn_py(g, sim, ss, agent: int, t: int) -> None:
    k = int(ss.n_cand[agent])
    if ss.prev_node[agent] < 0 or k < 2:
        return
    arcs = [int(e) for e in ss.cand[agent, :k]]
    nodes = [int(g.neighbors[e]) for e in arcs]
    if float(ss.consts[3]) > 0.0:  # the source's always-true test: every candidate in both sets
        norm = [0.0] * k
    else:
        norm = [int(ss.node_count[w]) / int(ss.degree[w]) for w in nodes]
    idl = [t - int(sim.last_visit[w]) for w in nodes]
    least_set = [i for i in range(k) if norm[i] == min(norm)]
    most_set = [i for i in range(k) if norm[i] == max(norm)]
    sign = [0] * k
    top = max(idl[i] for i in least_set)
    for i in least_set:
        if idl[i] == top:
            sign[i] = 1
    bottom = min(idl[i] for i in most_set)
    for i in most_set:
        if idl[i] == bottom:
            sign[i] = -1
    step = 1.0 - float(ss.entropy[agent])
    h_min, h_max = float(ss.consts[1]), float(ss.consts[2])
    for i, e in enumerate(arcs):
        ss.hist[agent, e] = min(max(float(ss.hist[agent, e]) + sign[i] * step, h_min), h_max)


def posterior_py(g, sim, ss, agent: int, t: int) -> tuple[list[int], list[float]]:
    """The candidates (CSR edges) and their unnormalized posteriors now (reference form)."""
    v = int(sim.position[agent])
    arcs = list(range(int(g.offsets[v]), int(g.offsets[v + 1])))
    cands = [e for e in arcs if not _targeted_py(sim, agent, t, int(g.neighbors[e]))] or arcs
    w_first = float(ss.consts[0])
    priors = []
    for e in cands:
        w = int(g.neighbors[e])
        own = _cur_avg_py(ss, sim.last_visit, t, w)
        prior = own
        if ss.degree[w] > 1:
            m = 0.0
            for f in range(int(g.offsets[w]), int(g.offsets[w + 1])):
                x = int(g.neighbors[f])
                if not _targeted_py(sim, agent, t, x):
                    m = max(m, _cur_avg_py(ss, sim.last_visit, t, x))
            if m > 0.001:
                prior = w_first * own + (1.0 - w_first) * m
        priors.append(prior)
    total = 0.0
    for value in priors:
        total += value
    k = len(cands)
    post = [
        (x / total if total > 0.001 else 1.0 / k) * float(ss.hist[agent, e])
        for x, e in zip(priors, cands, strict=True)
    ]
    return cands, post


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    _learn_py(g, sim, ss, agent, t)
    cands, post = posterior_py(g, sim, ss, agent, t)
    k = len(cands)
    ss.n_cand[agent] = k
    ss.cand[agent, :k] = cands
    if k == 1:
        ss.prev_node[agent] = -1
        return cands[0]
    z = 0.0
    for x in post:
        z += x
    h = 0.0
    for x in post:
        p = x / z
        if p > 0.0:
            h -= p * math.log2(p)
    h = h / math.log2(k)
    ss.entropy[agent] = min(h, 1.0)
    ss.prev_node[agent] = int(sim.position[agent])
    best = max(post)
    tied = [e for e, x in zip(cands, post, strict=True) if x == best]
    short = min(int(g.travel[e]) for e in tied)
    tied = [e for e in tied if int(g.travel[e]) == short]
    return tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0]


STRATEGY = Strategy(
    name="cbls",
    messages=("idleness",),
    summary="CBLS: Bayesian prior (lookahead idleness) x learned arc likelihood, untargeted",
    params=CblsParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
    on_visit=on_visit,
    on_visit_py=on_visit_py,
)
