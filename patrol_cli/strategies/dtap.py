r"""Dynamic Task Assignment with partitions (``dtap``; patrolling_sim's ``DTAP``, ``DTASSIPart``).

Farinelli, Iocchi & Nardi, "Distributed on-line dynamic task assignment for
multi-robot patrolling", *Autonomous Robots* 41(6), 2017 (DTA-SSI with dynamic
partitions). Every vertex is a task, and the team keeps a partition of the tasks
by sequential single-item auctions: a robot that reaches its goal ranks the other
vertices v by the utility

    U(v) = θ_idl · Î_v + θ_hop · hops(current, v) · |V|,

Î_v its estimate of v's idleness and hops the number of edges of the shortest
path to v, and auctions them one at a time in that order. Every robot b bids for
the auctioned task v

    bid_b(v) = c(v, centre_b) · (|tasks_b| + 1),

c the shortest-path cost, ``centre_b`` the centre of b's partition (the task of b
from which the summed path cost to b's other tasks is least) and ``tasks_b`` the
tasks b holds; a robot already heading for v bids 0. The lowest bid wins v, which
moves into the winner's partition (the winner's and the loser's centres are
recomputed). The auctioneer goes to the first task it wins, along the shortest
path, and announces it (its idleness is reset to 0 for all). It also goes to an
auctioned task it lost when that task is adjacent, its idleness exceeds the mean
by two standard deviations and nobody is heading there (the source's
``greedy_best_bid``; ``greedy: false`` turns this off). Weights: patrolling_sim's
``params/DTA/DTASSI.params``, θ_idl = 1, θ_hop = −2 (another version of that file
has −50; both are parameters here), θ_navigation = 0 (unused), hysteresis 0.

The discrete-cycle version:

* **Communication is instantaneous and lossless**, so there is one table of bids
  and owners for the team, and every auction is settled at once, within the
  decision of the auctioneer: every robot bids afresh and the lowest bid wins. The
  source's robots exchange task requests and bids by messages and wait a timeout
  for them; their tables can disagree while messages are in flight.
* Ties: the source lets a later equal bid replace the current best (``>=`` with
  hysteresis 0). Here the auctioneer's bid comes first and the other robots' follow
  in robot order, each replacing the best when not larger; so a tie goes against
  the auctioneer, to the last tied robot. Ties in the utility ranking go uniformly
  at random with the run's generator (the source takes the lowest index).
* Î_v = t − max(last_visit[v], claimed_at[v]), ``claimed_at[v]`` the last cycle any
  agent chose v as its goal (the source resets a goal's idleness to 0 when a robot
  leaves for it and merges the robots' tables by minimum). The source starts every
  estimate at 2|V| s (``SSIPatrolAgent.cpp:162``); here they start at 0. Every vertex
  an agent passes counts as a visit; in the source only goals do.
* Units (``units``). The source's idleness is in seconds of simulated time
  (``ros::Time``, ``SSIPatrolAgent.cpp:295-309``; the utility at 283), so a hop
  weighs θ_hop · |V| seconds (−80 s on cumberland). ``units: source`` (the default)
  multiplies the idleness in cycles by the seconds a cycle lasts for a robot of the
  sources (``g.motion[SECONDS]``, :mod:`patrol_cli.sim.world`: 0.075 s on cumberland
  in the ideal world, 0.2 s in ``world: robots``), which gives the weights the
  source's relative strength. ``units: cycles`` counts the idleness in cycles:
  against the same θ_hop it then weighs 1 / SECONDS times more (13× on
  cumberland in the ideal world). The greedy exception's test (above the mean by two
  standard deviations) does not depend on the unit, and bids are compared only with
  each other (the source's are pixels, ours cycles: the same in the ideal world on a
  patrolling_sim map).
* A robot decides its next goal when it reaches the current one; the source keeps
  one more goal in reserve (``next_next_vertex``, chosen when it leaves for the
  current goal, to hide the auction's waiting time) and bids 0 for both. With
  instantaneous auctions there is no waiting to hide.
* The centre is the task minimizing the summed path cost to the robot's tasks (the
  paper's definition), the robot's last goal while it holds no task; the source
  compares the robot's current vertex and every task except the previous centre.
* The source restarts the ranking when it has auctioned every vertex without
  winning one (its state changes meanwhile through messages); here nothing changes
  within a decision, so after every vertex has been auctioned once the robot goes to
  the first-ranked one (counted in ``dtap_fallbacks``).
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


class DtapParams(BaseModel):
    """The utility's weights (patrolling_sim's DTASSI.params) and the greedy exception."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    theta_idl: float = Field(1.0, description="Weight of the estimated idleness.")
    theta_hop: float = Field(
        -2.0, description="Weight of the hop count times the number of vertices."
    )
    units: Literal["source", "cycles"] = Field(
        "source",
        description="source: the idleness in seconds, as patrolling_sim; cycles: in cycles.",
    )
    greedy: bool = Field(
        True, description="Take a lost adjacent task whose idleness is 2 std above the mean."
    )


class DtapState(NamedTuple):
    """The shared bid table, every agent's partition, its path and the cost tables."""

    weights: np.ndarray  # float64[3]: theta_idl (times seconds a cycle), theta_hop, greedy (0/1)
    dist: np.ndarray  # int64[n, n]: shortest travel times
    first: np.ndarray  # int64[n, n]: first CSR edge of a shortest path
    hops: np.ndarray  # int64[n, n]: edges of that shortest path
    claimed_at: np.ndarray  # int64[n]: last cycle a node was chosen as a goal
    owner: np.ndarray  # int64[n]: agent holding the best bid for a node (-1: none yet)
    bid: np.ndarray  # float64[n]: that bid
    n_tasks: np.ndarray  # int64[r]: nodes each agent holds
    centre: np.ndarray  # int64[r]: centre of each agent's partition
    home: np.ndarray  # int64[r]: each agent's last goal (its start before the first)
    goal: np.ndarray  # int64[r]: current goal (-1 before the first)
    path: np.ndarray  # int64[r, n]: CSR edges to the goal
    path_len: np.ndarray  # int64[r]
    cursor: np.ndarray  # int64[r]: next edge of path to take
    scratch_u: np.ndarray  # float64[n]: utilities (kernel work space)
    scratch_e: np.ndarray  # float64[n]: idleness estimates (kernel work space)
    counts: np.ndarray  # int64[3]: auctions, greedy moves, fallbacks


def hop_table(dist: np.ndarray, first: np.ndarray, neighbors: np.ndarray) -> np.ndarray:
    """``hops[u, v]``: edges on the shortest path ``first`` walks from u to v."""
    n = dist.shape[0]
    hops = np.zeros((n, n), np.int64)
    for v in range(n):
        # Nearer sources first: the next node on a path is strictly nearer (travel >= 1).
        for u in np.argsort(dist[:, v], kind="stable"):
            if u != v:
                hops[u, v] = hops[neighbors[first[u, v]], v] + 1
    return hops


def prepare(setup: Setup) -> DtapState:
    """APSP and hop tables; nobody holds a task, every centre is the agent's start."""
    p = setup.params
    n, r = setup.graph.n_nodes, setup.n_agents
    g = setup.g
    dist, first = paths.all_pairs(g.offsets, g.neighbors, g.travel)
    starts = setup.sim.position.astype(np.int64)
    # units: source: the idleness in seconds (its estimates, for the greedy test, stay cycles).
    theta_idl = p.theta_idl * float(g.motion[SECONDS]) if p.units == "source" else p.theta_idl
    return DtapState(
        weights=np.array([theta_idl, p.theta_hop, 1.0 if p.greedy else 0.0], np.float64),
        dist=dist,
        first=first,
        hops=hop_table(dist, first, g.neighbors),
        claimed_at=np.zeros(n, np.int64),
        owner=np.full(n, -1, np.int64),
        bid=np.full(n, np.inf, np.float64),
        n_tasks=np.zeros(r, np.int64),
        centre=starts.copy(),
        home=starts.copy(),
        goal=np.full(r, -1, np.int64),
        path=np.zeros((r, n), np.int64),
        path_len=np.zeros(r, np.int64),
        cursor=np.zeros(r, np.int64),
        scratch_u=np.zeros(n, np.float64),
        scratch_e=np.zeros(n, np.float64),
        counts=np.zeros(3, np.int64),
    )


@njit(cache=True)
def _recentre(ss, b):
    """The task of agent b with the least summed path cost to its tasks (lowest index on ties)."""
    owner = ss.owner
    dist = ss.dist
    n = owner.size
    best = -1
    best_sum = 0
    for x in range(n):
        if owner[x] != b:
            continue
        s = 0
        for i in range(n):
            if owner[i] == b:
                s += dist[x, i]
        if best < 0 or s < best_sum:
            best = x
            best_sum = s
    ss.centre[b] = best if best >= 0 else ss.home[b]


@njit(cache=True, inline="always")
def _heading_for(sim, ss, b, v, t):
    """Agent b has the goal v and has not reached it yet."""
    return ss.goal[b] == v and (sim.arrive_at[b] > t or sim.position[b] != v)


@njit(cache=True, inline="always")
def _bid(sim, ss, b, v, t):
    if _heading_for(sim, ss, b, v, t):
        return 0.0
    return float(ss.dist[v, ss.centre[b]]) * (ss.n_tasks[b] + 1)


@njit(cache=True)
def _auction(sim, ss, agent, v, t):
    """Settle the auction of v that ``agent`` opens; the winning bid."""
    best = _bid(sim, ss, agent, v, t)
    win = agent
    for b in range(ss.n_tasks.size):
        if b != agent:
            x = _bid(sim, ss, b, v, t)
            if x <= best:
                best = x
                win = b
    old = ss.owner[v]
    ss.owner[v] = win
    ss.bid[v] = best
    if old != win:
        if old >= 0:
            ss.n_tasks[old] -= 1
            _recentre(ss, old)
        ss.n_tasks[win] += 1
        _recentre(ss, win)
    return best


@njit(cache=True)
def _choose_goal(sim, ss, rng, agent, v, t):
    last_visit = sim.last_visit
    claimed_at = ss.claimed_at
    hops = ss.hops
    values = ss.scratch_u
    est = ss.scratch_e
    th_i = ss.weights[0]
    th_h = ss.weights[1]
    greedy = ss.weights[2] > 0.0
    n = last_visit.size
    mean = 0.0
    for x in range(n):
        seen = last_visit[x] if last_visit[x] > claimed_at[x] else claimed_at[x]
        est[x] = t - seen
        mean += est[x]
        values[x] = th_i * est[x] + th_h * hops[v, x] * n
    mean /= n
    var = 0.0
    for x in range(n):
        var += (est[x] - mean) * (est[x] - mean)
    high = mean + 2.0 * np.sqrt(var / n)
    values[v] = -np.inf
    first_ranked = -1
    for _ in range(n - 1):
        m = argmax_random_tie(values, n, rng)
        if first_ranked < 0:
            first_ranked = m
        ss.counts[0] += 1
        won = _auction(sim, ss, agent, m, t)
        if ss.owner[m] == agent:
            return m
        if greedy and hops[v, m] <= 1 and est[m] > high and won != 0.0:
            ss.counts[1] += 1
            return m
        values[m] = -np.inf
    ss.counts[2] += 1
    return first_ranked


@njit(cache=True, inline="always")
def _new_path(g, sim, ss, rng, agent, t):
    """The first task won at auction, announced, and the shortest path to it (its edges)."""
    v = sim.position[agent]
    ss.home[agent] = v
    goal = _choose_goal(sim, ss, rng, agent, v, t)
    ss.claimed_at[goal] = t
    ss.goal[agent] = goal
    return paths.shortest_path_edges(g.neighbors, ss.first, v, goal, ss.path, agent)


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """Next edge to the goal; at the goal, auction tasks until one is won (announced)."""
    return paths.follow_path(_new_path, g, sim, ss, rng, agent, t)


# --- reference twin ----------------------------------------------------------------------------


def _recentre_py(ss, b: int) -> None:
    tasks = [x for x in range(len(ss.owner)) if int(ss.owner[x]) == b]
    if not tasks:
        ss.centre[b] = ss.home[b]
        return
    sums = [sum(int(ss.dist[x, i]) for i in tasks) for x in tasks]
    ss.centre[b] = tasks[sums.index(min(sums))]


def bid_py(sim, ss, b: int, v: int, t: int) -> float:
    """Agent b's bid for node v now (reference form; tests read it)."""
    heading = int(ss.goal[b]) == v and (int(sim.arrive_at[b]) > t or int(sim.position[b]) != v)
    if heading:
        return 0.0
    return float(ss.dist[v, int(ss.centre[b])]) * (int(ss.n_tasks[b]) + 1)


def auction_py(sim, ss, agent: int, v: int, t: int) -> float:
    """Reference twin of the auction: the winning bid (the table is updated in place)."""
    best, win = bid_py(sim, ss, agent, v, t), agent
    for b in range(len(ss.n_tasks)):
        if b != agent:
            x = bid_py(sim, ss, b, v, t)
            if x <= best:
                best, win = x, b
    old = int(ss.owner[v])
    ss.owner[v] = win
    ss.bid[v] = best
    if old != win:
        if old >= 0:
            ss.n_tasks[old] -= 1
            _recentre_py(ss, old)
        ss.n_tasks[win] += 1
        _recentre_py(ss, win)
    return best


def utilities_py(sim, ss, agent: int, t: int) -> tuple[list[float], list[float]]:
    """Every node's idleness estimate and utility for this agent now (its own node: -inf)."""
    th_i, th_h = float(ss.weights[0]), float(ss.weights[1])
    v = int(sim.position[agent])
    n = len(sim.last_visit)
    est = [float(t - max(int(sim.last_visit[x]), int(ss.claimed_at[x]))) for x in range(n)]
    values = [th_i * est[x] + th_h * int(ss.hops[v, x]) * n for x in range(n)]
    values[v] = -np.inf
    return est, values


def _choose_goal_py(sim, ss, rng, agent: int, v: int, t: int) -> int:
    est, values = utilities_py(sim, ss, agent, t)
    n = len(est)
    mean = 0.0
    for x in est:
        mean += x
    mean /= n
    var = 0.0
    for x in est:
        var += (x - mean) * (x - mean)
    high = mean + 2.0 * np.sqrt(var / n)
    greedy = float(ss.weights[2]) > 0.0
    first_ranked = -1
    for _ in range(n - 1):
        best = max(values)
        tied = [x for x, u in enumerate(values) if u == best]
        m = tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0]
        if first_ranked < 0:
            first_ranked = m
        ss.counts[0] += 1
        won = auction_py(sim, ss, agent, m, t)
        if int(ss.owner[m]) == agent:
            return m
        if greedy and int(ss.hops[v, m]) <= 1 and est[m] > high and won != 0.0:
            ss.counts[1] += 1
            return m
        values[m] = -np.inf
    ss.counts[2] += 1
    return first_ranked


def _new_path_py(g, sim, ss, rng, agent: int, t: int) -> int:
    """Reference twin of the auctions, the announcement and the path."""
    v = int(sim.position[agent])
    ss.home[agent] = v
    goal = _choose_goal_py(sim, ss, rng, agent, v, t)
    ss.claimed_at[goal] = t
    ss.goal[agent] = goal
    return paths.shortest_path_edges_py(g.neighbors, ss.first, v, goal, ss.path[agent])


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    return paths.follow_path_py(_new_path_py, g, sim, ss, rng, agent, t)


def extra(ss: DtapState) -> dict:
    """How the goals were found: auctions held, greedy moves, fallbacks."""
    return {
        "dtap_auctions": int(ss.counts[0]),
        "dtap_greedy": int(ss.counts[1]),
        "dtap_fallbacks": int(ss.counts[2]),
    }


STRATEGY = Strategy(
    name="dtap",
    memory=SquareTables(3),
    messages=("idleness", "bids"),
    summary="DTA with partitions: sequential single-item auctions, bids from partition centres",
    params=DtapParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
    extra=extra,
)
