r"""Flexible Bidder Agents (``fba``; SimPatrol's ``FBA`` client, closed society).

Menezes, Tedesco & Ramalho, "Negotiator Agents for the Patrolling Task", *SBIA*
2006 (LNAI 4140, pp. 48–57). The paper's text was not reachable for this port
(only its abstract: the agents split the graph's nodes by auctions, bidding by
their utility, so that each patrols fewer nodes along a shorter path); the rule
below is the one of SimPatrol's source, read for this module, not copied: package
``FBA`` of ``mothguib/simpatrol`` (``SimPatrol Clients/.../src/FBA/``),
``FlexibleBidderAgent`` with ``FlexibleBidderClient``, ``CommunicatorAgent``
(tour ordering, costs, idleness memory), ``ComplexBid`` and ``TransactionNodes``.
Its README calls it "the flexible bidder agent as described by Machado, Almeida &
Menezes in 2006 and transcribed from their C++ code", made asynchronous for
SimPatrol. ``FlexibleBidder2Agent`` and the open-society variants are not ported.

**Ownership.** Every node belongs to exactly one agent. The client deals the nodes
out at random, balanced: ⌈n/r⌉ to the first ``n mod r`` agents, ⌊n/r⌋ to the
others (here one permutation drawn from the run's generator, dealt in agent
order). An agent never holds fewer than ``nb_min = min(2, ⌈k₀/2⌉)`` nodes, k₀ its
initial count. An agent's nodes are kept as a closed tour T (an order of its
nodes); its *tour cost* C is the travel time round it, ``Σ d(T_i, T_{i+1})`` with
the return to the first node, d the shortest-path travel time.

**Patrolling.** An agent walks the shortest path to a goal, one of its own nodes;
reaching it, it picks the next goal x ≠ v among its nodes (v where it stands) by

    value(x) = p · (Ī_x − Ī_min) / (Ī_max − Ī_min)
             + (1 − p) · (D_max − d(v, x)) / (D_max − D_min),

p = ``idleness_rate_path``, Ī_x the agent's average of its last ``idleness_window``
readings of x's idleness, taken at every node it reaches (a node it has just
acquired has no readings, Ī = 0), Ī_max/Ī_min over its nodes, D_max/D_min the
longest and shortest legs ``d(T_i, T_{i+1})`` of its tour (the source's
``calculeHighestDistance`` / ``calculeMinorDistance``); a term whose max equals its
min is 0. An agent with one node goes to it.

**Auctions.** Every time an agent holding more than nb_min nodes reaches a node, it
auctions up to two of them: the one of highest positive score

    score(x) = (1 − a) · (C − C_{−x}) / C + a · (Ī_max − Ī_x) / (Ī_max − Ī_min),

a = ``idleness_rate_auction`` and C_{−x} the tour cost without x (so: nodes whose
removal shortens the tour most and that were seen recently), then the next
highest positive one; nodes of score <= 0 are never offered, and with no such node
there is no auction. Only one node is offered when the agent holds nb_min + 1.
After ``max_visits_without_exchange`` auctions without an exchange the next one is a
*random* auction: it offers the next two nodes of the agent's *priority queue* (its nodes in
the order a greedy removal takes them: repeatedly the one whose removal leaves the
cheapest tour, the last two left at the end), cycling through the queue; the
count restarts then and after every exchange. Every other agent B answers with
its *flexible* bid (the source's ``ComplexBid``), the exchanges that shorten B's
own tour, each giving back one or two of B's nodes:

* for the first offered node, each node x of B such that swapping x for it
  shortens B's tour; the same for the second;
* for both offered nodes, each single node x of B that it would give for the pair;
* two nodes x, y of B for the offered node(s) (the "double bids": only the first
  three found, in B's tour order, as the source keeps).

B offers swaps only while it holds more than nb_min nodes and double bids only
with more than nb_min + 1. The auctioneer costs every offer of every bidder by its
own new tour and takes the cheapest, if it is strictly cheaper than its tour now;
the nodes change hands (both tours are shorter), and the others' bids lapse.

**Tour cost.** The source orders a node set by ``OrderNodes`` (start at the node
with the least summed distance to the others, then nearest neighbour) for every
set it costs. Here the initial tours are built that way (ties to the lower node
index), and a changed set is costed by editing the agent's tour: the nodes given
away are deleted from it, the nodes received are inserted, one after the other,
where they lengthen it least (first such place on ties); an accepted exchange keeps
exactly the tours it was costed by. (Rebuilding every candidate from scratch costs
O(k²) per candidate and O(k⁴) per bid, too slow for the leaderboard's 10,000 runs
on 163-node maps; the edit also guarantees that every exchange shortens both
tours, which a rebuilt nearest-neighbour tour does not.) Removal costs (the score
and the priority queue) delete the node from the current tour. Costs are integer
cycles, so comparisons are exact.

Parameters: the client reads p and a from its command line and ships no values.
The defaults here, p = 0.75 and a = 0.5, were chosen on Maps A and B (2, 5 and 10
agents, 2 seeds, 8,000 cycles; p in {0.25, 0.5, 0.75, 1}, a in {0, 0.25, ..., 1}):
every p >= 0.75 is within 7 % of the best, every p <= 0.5 is 2-50 times worse.
The distance term is normalized by the spread of the tour's legs, not of the
candidates' distances, so a node farther than the longest leg scores below 0 by
(d − D_max)/(D_max − D_min), unboundedly when the legs are alike, while the
idleness term is at most p: with small p an agent can neglect its far nodes for
long. ``max_visits_without_exchange = 10`` and ``idleness_window = 10`` are the
source's MAX_VISITS_WITHOUT_EXCHANGE and IDLENESS_PAST_SIZE.

The discrete-cycle version:

* **Communication is instantaneous and lossless**, so every auction settles within
  the decision of the auctioneer, as in ``dtap``: all bidders answer at once and the
  exchange is applied before the auctioneer picks its next step. The source's
  agents talk through asynchronous messages; nodes in an unfinished transaction are
  "engaged" (``TransactionNodes``) and neither offered nor bid meanwhile, which its
  README says makes the auctions suboptimal. There are no engaged nodes here.
* The source opens a new auction as soon as its last one closes, independently of
  its walk; here an agent holds one auction each time it reaches a node (each
  visit), and counts MAX in auctions (the source counts auctions too, under the
  name ``MAX_VISITS_WITHOUT_EXCHANGE``). The auction comes first, then the idleness
  readings, then the goal choice, the source's order within a step.
* Idleness and distances are in cycles (travel times), not length units.
* The walk to the goal is the plain shortest path (the one tour costs assume); the
  source walks SimPatrol's ``getIdlenessedDijkstraPath``, a Dijkstra whose heap order
  weighs the nodes' idleness besides the distance (not ported).
* Ī_x is the plain mean of the last ``idleness_window`` readings (zeros included);
  the source sums the positive readings and divides by the index of the last one
  (one less than their number, and 0 after the first reading).
* Ties: between goals of equal value and between offers of equal cost to the
  auctioneer, uniformly at random with the run's generator (the source: random
  goal within 1e-8, and the offer that arrived first). Between auction scores, the
  first in tour order (the source's list order); in the priority queue, the last
  (the source's ``<=``).
* Tours are costed by editing, not rebuilt (above); the source reorders an agent's
  nodes from scratch after every exchange.
* A walk already under way continues to its goal even if the goal was traded away
  (as the source's plan does). An agent whose only node is the one it stands on
  steps out along its shortest out-edge (ties at random) and comes back; the source
  has no move for that case. With one agent there are no auctions (as the source).
* Structural events (blocked edges, agents added or removed) are not supported;
  priorities are ignored.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from patrol_cli.sim.kernel import argmax_random_tie, randint
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import Setup, SquareTables, Strategy
from patrol_cli.strategies import paths

# Offer kinds: what the auctioneer gives / the bidder gives.
FIRST, SECOND, BOTH, DOUBLE = 1, 2, 3, 4


class FbaParams(BaseModel):
    """The two idleness rates of the client's command line and the source's two constants."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    idleness_rate_path: float = Field(
        0.75,
        ge=0,
        le=1,
        description="p: weight of the idleness (vs the distance) in choosing the next own node.",
    )
    idleness_rate_auction: float = Field(
        0.5,
        ge=0,
        le=1,
        description="a: weight of the idleness (vs the tour gain) in choosing nodes to auction.",
    )
    max_visits_without_exchange: int = Field(
        10,
        ge=1,
        description="Auctions without an exchange before a random one (priority-queue nodes).",
    )
    idleness_window: int = Field(
        10, ge=1, description="Idleness readings of a node averaged (IDLENESS_PAST_SIZE)."
    )


class FbaState(NamedTuple):
    """The partition (owners, tours, costs), idleness readings, walks and work space."""

    weights: np.ndarray  # float64[2]: p, a
    limits: np.ndarray  # int64[2]: max auctions without exchange, idleness window
    dist: np.ndarray  # int64[n, n]: shortest travel times
    first: np.ndarray  # int64[n, n]: first CSR edge of a shortest path
    owner: np.ndarray  # int64[n]: the agent holding each node
    order: np.ndarray  # int64[r, n]: each agent's tour (first size[b] entries)
    size: np.ndarray  # int64[r]: nodes held
    cost: np.ndarray  # int64[r]: tour cost (cycles)
    nb_min: np.ndarray  # int64[r]: fewest nodes an agent keeps
    queue: np.ndarray  # int64[r, n]: priority queue (first size[b] entries)
    qidx: np.ndarray  # int64[r]: next queue entry of a random auction
    no_exchange: np.ndarray  # int64[r]: auctions since the last exchange (or random auction)
    hist: np.ndarray  # int64[n, window]: the owner's last idleness readings (ring)
    hpos: np.ndarray  # int64[n]: next ring slot
    hcount: np.ndarray  # int64[n]: readings held (<= window)
    hsum: np.ndarray  # int64[n]: their sum
    goal: np.ndarray  # int64[r]: current goal (-1: none)
    path: np.ndarray  # int64[r, n]: CSR edges to the goal
    path_len: np.ndarray  # int64[r]
    cursor: np.ndarray  # int64[r]: next edge of path to take
    counts: np.ndarray  # int64[4]: auctions, random auctions, exchanges, nodes moved
    scratch_v: np.ndarray  # float64[max(n, degree)]: goal values (kernel work space)
    scratch_a: np.ndarray  # int64[n + 2]: an edited tour
    scratch_b: np.ndarray  # int64[n + 2]: another
    scratch_c: np.ndarray  # int64[3n + 3r + 3, 4]: tied best offers (kind, bidder, x, y)
    scratch_fail: np.ndarray  # int64[n, n + 1]: exchanges + 1 when the offer (o1, o2) last failed


# --- tours (shared by prepare, the kernel and the twin's tests) --------------------------------


def order_nodes(nodes: list[int], dist: np.ndarray) -> list[int]:
    """The source's ``OrderNodes``: the node of least summed distance first, then nearest neighbour.

    Ties go to the lower node index (the source's to the earlier list position).
    """
    nodes = sorted(nodes)
    if len(nodes) < 2:
        return nodes
    sums = [sum(int(dist[x, y]) for y in nodes if y != x) for x in nodes]
    start = nodes[sums.index(min(sums))]
    tour, left = [start], [x for x in nodes if x != start]
    while left:
        u = tour[-1]
        ds = [int(dist[u, x]) for x in left]
        tour.append(left.pop(ds.index(min(ds))))
    return tour


def tour_cost_py(tour: list[int], dist: np.ndarray) -> int:
    """Closed tour cost ``Σ d(T_i, T_{i+1})`` with the return to the first node (0 for one node)."""
    m = len(tour)
    return sum(int(dist[tour[i], tour[(i + 1) % m]]) for i in range(m))


def edit_tour_py(
    tour: list[int], dist: np.ndarray, remove: tuple[int, ...], add: tuple[int, ...]
) -> tuple[list[int], int]:
    """The tour without ``remove``, with each of ``add`` inserted where it costs least; its cost."""
    out = [x for x in tour if x not in remove]
    c = tour_cost_py(out, dist)
    for y in add:
        if not out:
            out, c = [y], 0
            continue
        m = len(out)
        deltas = [
            int(dist[out[i], y])
            + int(dist[y, out[(i + 1) % m]])
            - int(dist[out[i], out[(i + 1) % m]])
            for i in range(m)
        ]
        i = deltas.index(min(deltas))
        out.insert(i + 1, y)
        c += deltas[i]
    return out, c


def priority_queue_py(tour: list[int], dist: np.ndarray) -> list[int]:
    """The source's ``mountPriorityQueue``: greedy removals, cheapest remaining tour first.

    Repeatedly the node whose removal leaves the cheapest tour (the last such in tour
    order on ties, the source's ``<=``), until two are left, which end the queue.
    """
    aux, queue = list(tour), []
    while len(aux) > 2:
        costs = [tour_cost_py(aux[:i] + aux[i + 1 :], dist) for i in range(len(aux))]
        best = min(costs)
        i = len(costs) - 1 - costs[::-1].index(best)
        queue.append(aux.pop(i))
    return queue + aux


def prepare(setup: Setup) -> FbaState:
    """Deal the nodes out (a drawn permutation, balanced), order every agent's tour, APSP."""
    p = setup.params
    n, r = setup.graph.n_nodes, setup.n_agents
    g = setup.g
    dist, first = paths.all_pairs(g.offsets, g.neighbors, g.travel)
    perm = setup.rng.permutation(n).tolist()
    active = min(setup.n_active, r)
    base, extra = divmod(n, active)
    owner = np.full(n, -1, np.int64)
    order = np.zeros((r, n), np.int64)
    queue = np.zeros((r, n), np.int64)
    size = np.zeros(r, np.int64)
    cost = np.zeros(r, np.int64)
    nb_min = np.zeros(r, np.int64)
    at = 0
    for b in range(active):
        k = base + (1 if b < extra else 0)
        mine = perm[at : at + k]
        at += k
        tour = order_nodes(mine, dist)
        owner[tour] = b
        order[b, :k] = tour
        _mount_queue(dist, order, queue, b, k, np.zeros(n + 2, np.int64))  # compiled: O(k²)
        size[b] = k
        cost[b] = tour_cost_py(tour, dist)
        nb_min[b] = min(2, -(-k // 2))
    w = p.idleness_window
    return FbaState(
        weights=np.array([p.idleness_rate_path, p.idleness_rate_auction], np.float64),
        limits=np.array([p.max_visits_without_exchange, w], np.int64),
        dist=dist,
        first=first,
        owner=owner,
        order=order,
        size=size,
        cost=cost,
        nb_min=nb_min,
        queue=queue,
        qidx=np.zeros(r, np.int64),
        no_exchange=np.zeros(r, np.int64),
        hist=np.zeros((n, w), np.int64),
        hpos=np.zeros(n, np.int64),
        hcount=np.zeros(n, np.int64),
        hsum=np.zeros(n, np.int64),
        goal=np.full(r, -1, np.int64),
        path=np.zeros((r, n), np.int64),
        path_len=np.zeros(r, np.int64),
        cursor=np.zeros(r, np.int64),
        counts=np.zeros(4, np.int64),
        scratch_v=np.zeros(max(n, setup.graph.max_degree), np.float64),
        scratch_a=np.zeros(n + 2, np.int64),
        scratch_b=np.zeros(n + 2, np.int64),
        scratch_c=np.zeros((3 * n + 3 * r + 3, 4), np.int64),
        scratch_fail=np.zeros((n, n + 1), np.int64),
    )


# --- the compiled hooks ------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _insert(dist, out, m, c, y):
    """Insert y into the closed tour ``out[:m]`` (cost c) where it costs least; the new cost."""
    if m == 0:
        out[0] = y
        return 0
    best_i = 0
    best = 0
    for i in range(m):
        a = out[i]
        b = out[(i + 1) % m]
        delta = dist[a, y] + dist[y, b] - dist[a, b]
        if i == 0 or delta < best:
            best = delta
            best_i = i
    for j in range(m, best_i + 1, -1):
        out[j] = out[j - 1]
    out[best_i + 1] = y
    return c + best


@njit(cache=True)
def _edit(dist, order, b, k, rm1, rm2, add1, add2, out):
    """Agent b's tour ``order[b, :k]`` without rm1, rm2, with add1 then add2 inserted (-1: none).

    The tour goes into ``out``; returns its cost and length.
    """
    m = 0
    for i in range(k):
        x = order[b, i]
        if x != rm1 and x != rm2:
            out[m] = x
            m += 1
    c = 0
    for i in range(m):
        c += dist[out[i], out[(i + 1) % m]]
    if add1 >= 0:
        c = _insert(dist, out, m, c, add1)
        m += 1
    if add2 >= 0:
        c = _insert(dist, out, m, c, add2)
        m += 1
    return c, m


@njit(cache=True)
def _mount_queue(dist, order, queue, b, k, work):
    """Agent b's priority queue (greedy removals, ties to the last) into ``queue[b]``."""
    for i in range(k):
        work[i] = order[b, i]
    m = k
    q = 0
    while m > 2:
        best_i = 0
        best = 0
        for i in range(m):
            p = work[(i - 1 + m) % m]
            x = work[i]
            nx = work[(i + 1) % m]
            delta = dist[p, nx] - dist[p, x] - dist[x, nx]
            if i == 0 or delta <= best:
                best = delta
                best_i = i
        queue[b, q] = work[best_i]
        q += 1
        for j in range(best_i, m - 1):
            work[j] = work[j + 1]
        m -= 1
    for i in range(m):
        queue[b, q + i] = work[i]


@njit(cache=True, inline="always")
def _mean_idleness(hsum, hcount, x):
    c = hcount[x]
    return hsum[x] / c if c > 0 else 0.0


@njit(cache=True)
def _choose_offers(ss, agent):
    """The nodes agent auctions (-1: none): highest positive scores, or the queue's next two."""
    order = ss.order
    dist = ss.dist
    k = ss.size[agent]
    if ss.no_exchange[agent] >= ss.limits[0]:
        ss.no_exchange[agent] = 0
        ss.counts[1] += 1
        qi = ss.qidx[agent]
        o1 = ss.queue[agent, qi]
        qi = 0 if qi == k - 1 else qi + 1
        o2 = ss.queue[agent, qi]
        qi = 0 if qi == k - 1 else qi + 1
        ss.qidx[agent] = qi
        return o1, o2
    hsum = ss.hsum
    hcount = ss.hcount
    i_max = _mean_idleness(hsum, hcount, order[agent, 0])
    i_min = i_max
    for j in range(1, k):
        x = _mean_idleness(hsum, hcount, order[agent, j])
        if x > i_max:
            i_max = x
        if x < i_min:
            i_min = x
    spread = i_max - i_min
    a = ss.weights[1]
    c = ss.cost[agent]
    chosen1 = -1
    chosen2 = -1
    for step in range(2):
        best = 0.0
        answer = -1
        for j in range(k):
            x = order[agent, j]
            if x == chosen1:
                continue
            idl = (i_max - _mean_idleness(hsum, hcount, x)) / spread if spread > 0 else 0.0
            p = order[agent, (j - 1 + k) % k]
            nx = order[agent, (j + 1) % k]
            without = c - dist[p, x] - dist[x, nx] + dist[p, nx]
            gain = (c - without) / c
            score = (1.0 - a) * gain + a * idl
            if score > best:
                best = score
                answer = x
        if step == 0:
            chosen1 = answer
        else:
            chosen2 = answer
        if answer < 0:
            break
    return chosen1, chosen2


@njit(cache=True, inline="always")
def _offer(cand, nc, best, ca, c_a, kind, b, x, y):
    """Keep an offer costing the auctioneer ca if it beats its tour c_a and ties the best so far."""
    if ca >= c_a:
        return nc, best
    if nc == 0 or ca < best:
        best = ca
        nc = 0
    if ca == best:
        cand[nc, 0] = kind
        cand[nc, 1] = b
        cand[nc, 2] = x
        cand[nc, 3] = y
        nc += 1
    return nc, best


@njit(cache=True, inline="always")
def _ins(dist, a, o, b):
    """Cost of inserting o between a and b (>= 0: d satisfies the triangle inequality)."""
    return dist[a, o] + dist[o, b] - dist[a, b]


@njit(cache=True)
def _least_insertions(dist, order, b, k, o1, o2):
    """The least cost of inserting o1 (o2) into a leg of agent b's tour (o2 < 0: 0)."""
    m1 = _ins(dist, order[b, 0], o1, order[b, 1 % k])
    m2 = 0
    if o2 >= 0:
        m2 = _ins(dist, order[b, 0], o2, order[b, 1 % k])
    for i in range(1, k):
        u = order[b, i]
        w = order[b, (i + 1) % k]
        c = _ins(dist, u, o1, w)
        if c < m1:
            m1 = c
        if o2 >= 0:
            c = _ins(dist, u, o2, w)
            if c < m2:
                m2 = c
    return m1, m2


@njit(cache=True)
def _cannot_gain(dist, order, b, k, i, j, o1, o2, m1, m2):
    """True when giving tour positions i < j and taking o1 (o2) cannot shorten b's tour.

    A pruning of the double bids that changes no answer: the edited tour costs the tour
    without the two nodes, C - save, plus the insertions, each at least the least
    insertion into a leg left (an old leg, m1 / m2, or a leg closing a gap) -- and the
    final tour is no cheaper than the gap-closed tour with either node inserted alone.
    """
    x = order[b, i]
    y = order[b, j]
    if j == i + 1 or (i == 0 and j == k - 1):  # adjacent: one gap p .. n
        if j == i + 1:
            p = order[b, (i - 1 + k) % k]
            n = order[b, (j + 1) % k]
            save = dist[p, x] + dist[x, y] + dist[y, n] - dist[p, n]
        else:  # y (last) precedes x (first)
            p = order[b, k - 2]
            n = order[b, 1 % k]
            save = dist[p, y] + dist[y, x] + dist[x, n] - dist[p, n]
        l1 = min(m1, _ins(dist, p, o1, n))
        l2 = min(m2, _ins(dist, p, o2, n)) if o2 >= 0 else 0
    else:
        px = order[b, (i - 1 + k) % k]
        nx = order[b, (i + 1) % k]
        py = order[b, (j - 1 + k) % k]
        ny = order[b, (j + 1) % k]
        save = dist[px, x] + dist[x, nx] - dist[px, nx] + dist[py, y] + dist[y, ny] - dist[py, ny]
        l1 = min(m1, _ins(dist, px, o1, nx), _ins(dist, py, o1, ny))
        l2 = min(m2, _ins(dist, px, o2, nx), _ins(dist, py, o2, ny)) if o2 >= 0 else 0
    return max(l1, l2) >= save


@njit(cache=True)
def _auction(ss, rng, agent):
    """Agent's auction, settled at once: the best offer it takes, if any (True: exchanged)."""
    size = ss.size
    k = size[agent]
    if k <= ss.nb_min[agent]:
        return False
    o1, o2 = _choose_offers(ss, agent)
    if o1 < 0:
        return False
    if o2 >= 0 and (o2 == o1 or k == ss.nb_min[agent] + 1):
        o2 = -1
    ss.counts[0] += 1
    # The outcome depends only on the offers and the tours, which change only by an
    # exchange: an auction that failed since the last exchange fails again (exact cache).
    stamp = ss.counts[2] + 1
    if ss.scratch_fail[o1, o2 + 1] == stamp:
        ss.no_exchange[agent] += 1
        return False
    dist = ss.dist
    order = ss.order
    cost = ss.cost
    nb_min = ss.nb_min
    work = ss.scratch_a
    cand = ss.scratch_c
    c_a = cost[agent]
    best = c_a  # the cheapest offer so far (it must be strictly cheaper than c_a)
    nc = 0
    for b in range(size.size):
        if b == agent:
            continue
        kb = size[b]
        cb = cost[b]
        if kb > nb_min[b]:
            for j in range(kb):  # swaps for the first offered node
                x = order[b, j]
                if _edit(dist, order, b, kb, x, -1, o1, -1, work)[0] < cb:
                    ca = _edit(dist, order, agent, k, o1, -1, x, -1, work)[0]
                    nc, best = _offer(cand, nc, best, ca, c_a, FIRST, b, x, -1)
            if o2 >= 0:
                for j in range(kb):  # swaps for the second
                    x = order[b, j]
                    if _edit(dist, order, b, kb, x, -1, o2, -1, work)[0] < cb:
                        ca = _edit(dist, order, agent, k, o2, -1, x, -1, work)[0]
                        nc, best = _offer(cand, nc, best, ca, c_a, SECOND, b, x, -1)
                for j in range(kb):  # one node for both
                    x = order[b, j]
                    if _edit(dist, order, b, kb, x, -1, o1, o2, work)[0] < cb:
                        if k > nb_min[agent]:
                            ca = _edit(dist, order, agent, k, o1, o2, x, -1, work)[0]
                            nc, best = _offer(cand, nc, best, ca, c_a, BOTH, b, x, -1)
        if kb > nb_min[b] + 1:
            m1, m2 = _least_insertions(dist, order, b, kb, o1, o2)
            found = 0
            for i in range(kb):  # two nodes for the offered one(s): the first three found
                if found == 3:
                    break
                x = order[b, i]
                for j in range(i + 1, kb):
                    y = order[b, j]
                    if _cannot_gain(dist, order, b, kb, i, j, o1, o2, m1, m2):
                        continue
                    if _edit(dist, order, b, kb, x, y, o1, o2, work)[0] < cb:
                        found += 1
                        ca = _edit(dist, order, agent, k, o1, o2, x, y, work)[0]
                        nc, best = _offer(cand, nc, best, ca, c_a, DOUBLE, b, x, y)
                        if found == 3:
                            break
    if nc == 0:
        ss.scratch_fail[o1, o2 + 1] = stamp
        ss.no_exchange[agent] += 1
        return False
    w = randint(rng, nc) if nc > 1 else 0
    kind = cand[w, 0]
    b = cand[w, 1]
    x = cand[w, 2]
    y = cand[w, 3]
    give1 = o2 if kind == SECOND else o1  # the auctioneer's nodes
    give2 = o2 if kind == BOTH or kind == DOUBLE else -1
    _exchange(ss, agent, b, give1, give2, x, y)
    ss.no_exchange[agent] = 0
    return True


@njit(cache=True, inline="always")
def _hand_over(ss, x, to):
    """Node x (-1: none) now belongs to ``to``, which has no readings of it; 1 if moved."""
    if x < 0:
        return 0
    ss.owner[x] = to
    ss.hcount[x] = 0
    ss.hsum[x] = 0
    ss.hpos[x] = 0
    return 1


@njit(cache=True)
def _exchange(ss, a, b, a1, a2, b1, b2):
    """Agent a gives a1 (and a2) to b, b gives b1 (and b2) to a: new tours, queues, readings."""
    dist = ss.dist
    order = ss.order
    size = ss.size
    work_a = ss.scratch_a
    work_b = ss.scratch_b
    ca, ma = _edit(dist, order, a, size[a], a1, a2, b1, b2, work_a)
    cb, mb = _edit(dist, order, b, size[b], b1, b2, a1, a2, work_b)
    for i in range(ma):
        order[a, i] = work_a[i]
    for i in range(mb):
        order[b, i] = work_b[i]
    size[a] = ma
    size[b] = mb
    ss.cost[a] = ca
    ss.cost[b] = cb
    moved = _hand_over(ss, a1, b) + _hand_over(ss, a2, b) + _hand_over(ss, b1, a)
    moved += _hand_over(ss, b2, a)
    _mount_queue(dist, order, ss.queue, a, ma, work_a)
    _mount_queue(dist, order, ss.queue, b, mb, work_b)
    ss.qidx[a] = 0
    ss.qidx[b] = 0
    ss.counts[2] += 1
    ss.counts[3] += moved


@njit(cache=True)
def _read_idleness(sim, ss, agent, t):
    """Record the idleness of every node of agent (its ring of the last ``window`` readings)."""
    last = sim.last_visit
    hist = ss.hist
    hpos = ss.hpos
    hcount = ss.hcount
    hsum = ss.hsum
    w = ss.limits[1]
    for j in range(ss.size[agent]):
        x = ss.order[agent, j]
        val = t - last[x]
        p = hpos[x]
        if hcount[x] == w:
            hsum[x] -= hist[x, p]
        else:
            hcount[x] += 1
        hist[x, p] = val
        hsum[x] += val
        hpos[x] = 0 if p == w - 1 else p + 1


@njit(cache=True)
def _next_node(ss, rng, agent, v):
    """The own node of highest idleness/distance value (random ties); -1: none but v."""
    k = ss.size[agent]
    if k == 0:
        return -1
    order = ss.order
    if k == 1:
        x = order[agent, 0]
        return -1 if x == v else x
    dist = ss.dist
    hsum = ss.hsum
    hcount = ss.hcount
    i_max = _mean_idleness(hsum, hcount, order[agent, 0])
    i_min = i_max
    d_max = dist[order[agent, 0], order[agent, 1]]
    d_min = d_max
    for j in range(k):
        x = order[agent, j]
        ix = _mean_idleness(hsum, hcount, x)
        if ix > i_max:
            i_max = ix
        if ix < i_min:
            i_min = ix
        d = dist[x, order[agent, (j + 1) % k]]
        if d > d_max:
            d_max = d
        if d < d_min:
            d_min = d
    p = ss.weights[0]
    values = ss.scratch_v
    n = ss.owner.size
    for x in range(n):
        values[x] = -np.inf
    for j in range(k):
        x = order[agent, j]
        if x == v:
            continue
        iw = (_mean_idleness(hsum, hcount, x) - i_min) / (i_max - i_min) if i_max != i_min else 0.0
        dw = (d_max - dist[v, x]) / (d_max - d_min) if d_max != d_min else 0.0
        values[x] = p * iw + (1.0 - p) * dw
    return argmax_random_tie(values, n, rng)


@njit(cache=True, inline="always")
def _new_path(g, sim, ss, rng, agent, t):
    """The path to the next own node (its edges); one edge out when the only one is here."""
    v = sim.position[agent]
    goal = _next_node(ss, rng, agent, v)
    if goal < 0:  # the only own node is here: step out along the shortest edge and back
        lo = g.offsets[v]
        deg = g.offsets[v + 1] - lo
        values = ss.scratch_v
        for i in range(deg):
            values[i] = -float(g.travel[lo + i])
        ss.goal[agent] = v
        ss.path[agent, 0] = lo + argmax_random_tie(values, deg, rng)
        return 1
    ss.goal[agent] = goal
    return paths.shortest_path_edges(g.neighbors, ss.first, v, goal, ss.path, agent)


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """Auction (instantly settled), read the idleness of own nodes, then walk to the next goal."""
    if ss.size.size > 1:
        _auction(ss, rng, agent)
    _read_idleness(sim, ss, agent, t)
    return paths.follow_path(_new_path, g, sim, ss, rng, agent, t)


# --- reference twin ----------------------------------------------------------------------------


def _tour_py(ss, b: int) -> list[int]:
    return [int(x) for x in ss.order[b, : int(ss.size[b])]]


def mean_idleness_py(ss, x: int) -> float:
    """Ī_x: the mean of the owner's readings of x (0.0 without readings)."""
    c = int(ss.hcount[x])
    return int(ss.hsum[x]) / c if c > 0 else 0.0


def offers_py(ss, agent: int) -> tuple[int, int]:
    """The nodes agent would auction now (-1: none); a random auction advances its queue."""
    tour = _tour_py(ss, agent)
    k = len(tour)
    if int(ss.no_exchange[agent]) >= int(ss.limits[0]):
        ss.no_exchange[agent] = 0
        ss.counts[1] += 1
        qi = int(ss.qidx[agent])
        o1 = int(ss.queue[agent, qi])
        qi = (qi + 1) % k
        o2 = int(ss.queue[agent, qi])
        ss.qidx[agent] = (qi + 1) % k
        return o1, o2
    ids = [mean_idleness_py(ss, x) for x in tour]
    i_max, i_min = max(ids), min(ids)
    spread = i_max - i_min
    a = float(ss.weights[1])
    c = int(ss.cost[agent])
    chosen: list[int] = []
    for _ in range(2):
        best, answer = 0.0, -1
        for x, ix in zip(tour, ids, strict=True):
            if x in chosen:
                continue
            idl = (i_max - ix) / spread if spread > 0 else 0.0
            without = tour_cost_py([y for y in tour if y != x], ss.dist)
            score = (1.0 - a) * ((c - without) / c) + a * idl
            if score > best:
                best, answer = score, x
        if answer < 0:
            break
        chosen.append(answer)
    chosen += [-1, -1]
    return chosen[0], chosen[1]


def bids_py(ss, agent: int, b: int, o1: int, o2: int) -> list[tuple[int, int, int]]:
    """Bidder b's flexible bid for the offered o1 (and o2): (kind, x, y) in the source's order."""
    tour = _tour_py(ss, b)
    kb, cb = len(tour), int(ss.cost[b])
    nb = int(ss.nb_min[b])
    offered = (o1,) if o2 < 0 else (o1, o2)
    out = []

    def cheaper(remove, add):
        return edit_tour_py(tour, ss.dist, remove, add)[1] < cb

    if kb > nb:
        out += [(FIRST, x, -1) for x in tour if cheaper((x,), (o1,))]
        if o2 >= 0:
            out += [(SECOND, x, -1) for x in tour if cheaper((x,), (o2,))]
            out += [(BOTH, x, -1) for x in tour if cheaper((x,), (o1, o2))]
    if kb > nb + 1:
        doubles = [
            (DOUBLE, tour[i], tour[j])
            for i in range(kb)
            for j in range(i + 1, kb)
            if cheaper((tour[i], tour[j]), offered)
        ]
        out += doubles[:3]
    return out


def auction_py(ss, rng, agent: int) -> bool:
    """Reference twin of the auction: True when an exchange was made (state updated in place)."""
    k = int(ss.size[agent])
    if k <= int(ss.nb_min[agent]):
        return False
    o1, o2 = offers_py(ss, agent)
    if o1 < 0:
        return False
    if o2 >= 0 and (o2 == o1 or k == int(ss.nb_min[agent]) + 1):
        o2 = -1
    ss.counts[0] += 1
    tour = _tour_py(ss, agent)
    offers = []  # (cost to the auctioneer, kind, bidder, x, y)
    for b in range(len(ss.size)):
        if b == agent:
            continue
        for kind, x, y in bids_py(ss, agent, b, o1, o2):
            gives: tuple[int, ...]
            gets: tuple[int, ...]
            if kind == FIRST:
                gives, gets = (o1,), (x,)
            elif kind == SECOND:
                gives, gets = (o2,), (x,)
            elif kind == BOTH:
                if k <= int(ss.nb_min[agent]):
                    continue
                gives, gets = (o1, o2), (x,)
            else:
                gives, gets = ((o1,) if o2 < 0 else (o1, o2)), (x, y)
            offers.append((edit_tour_py(tour, ss.dist, gives, gets)[1], kind, b, x, y))
    best = min((o[0] for o in offers), default=None)
    if best is None or best >= int(ss.cost[agent]):
        ss.no_exchange[agent] += 1
        return False
    tied = [o for o in offers if o[0] == best]
    _, kind, b, x, y = tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0]
    gives = (o2,) if kind == SECOND else (o1, o2) if kind in (BOTH, DOUBLE) else (o1,)
    exchange_py(ss, agent, b, tuple(z for z in gives if z >= 0), (x,) if y < 0 else (x, y))
    ss.no_exchange[agent] = 0
    return True


def exchange_py(ss, a: int, b: int, a_gives: tuple[int, ...], b_gives: tuple[int, ...]) -> None:
    """Reference twin of the exchange: edited tours, owners, queues, readings forgotten."""
    for me, gives, gets in ((a, a_gives, b_gives), (b, b_gives, a_gives)):
        tour, c = edit_tour_py(_tour_py(ss, me), ss.dist, gives, gets)
        ss.order[me, : len(tour)] = tour
        ss.size[me] = len(tour)
        ss.cost[me] = c
        ss.queue[me, : len(tour)] = priority_queue_py(tour, ss.dist)
        ss.qidx[me] = 0
    for gives, to in ((a_gives, b), (b_gives, a)):
        for x in gives:
            ss.owner[x] = to
            ss.hcount[x] = 0
            ss.hsum[x] = 0
            ss.hpos[x] = 0
    ss.counts[2] += 1
    ss.counts[3] += len(a_gives) + len(b_gives)


def read_idleness_py(sim, ss, agent: int, t: int) -> None:
    """Reference twin of the readings: push t - last_visit of every own node into its ring."""
    w = int(ss.limits[1])
    for x in _tour_py(ss, agent):
        val = t - int(sim.last_visit[x])
        p = int(ss.hpos[x])
        if int(ss.hcount[x]) == w:
            ss.hsum[x] -= ss.hist[x, p]
        else:
            ss.hcount[x] += 1
        ss.hist[x, p] = val
        ss.hsum[x] += val
        ss.hpos[x] = (p + 1) % w


def goal_values_py(ss, agent: int, v: int) -> dict[int, float]:
    """value(x) of every own node x != v for an agent at v (tests read it)."""
    tour = _tour_py(ss, agent)
    k = len(tour)
    ids = {x: mean_idleness_py(ss, x) for x in tour}
    i_max, i_min = max(ids.values()), min(ids.values())
    legs = [int(ss.dist[tour[j], tour[(j + 1) % k]]) for j in range(k)]
    d_max, d_min = max(legs), min(legs)
    p = float(ss.weights[0])
    values = {}
    for x in tour:
        if x == v:
            continue
        iw = (ids[x] - i_min) / (i_max - i_min) if i_max != i_min else 0.0
        dw = (d_max - int(ss.dist[v, x])) / (d_max - d_min) if d_max != d_min else 0.0
        values[x] = p * iw + (1.0 - p) * dw
    return values


def next_node_py(ss, rng, agent: int, v: int) -> int:
    """Reference twin of the goal choice (-1: the only own node is v)."""
    k = int(ss.size[agent])
    if k == 0:
        return -1
    if k == 1:
        x = int(ss.order[agent, 0])
        return -1 if x == v else x
    values = goal_values_py(ss, agent, v)
    best = max(values.values())
    tied = sorted(x for x, val in values.items() if val == best)
    return tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0]


def _new_path_py(g, sim, ss, rng, agent: int, t: int) -> int:
    """Reference twin of the path to the next own node (or the one edge out)."""
    v = int(sim.position[agent])
    goal = next_node_py(ss, rng, agent, v)
    if goal < 0:
        edges = list(range(int(g.offsets[v]), int(g.offsets[v + 1])))
        shortest = min(int(g.travel[e]) for e in edges)
        tied = [e for e in edges if int(g.travel[e]) == shortest]
        ss.goal[agent] = v
        ss.path[agent, 0] = tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0]
        return 1
    ss.goal[agent] = goal
    return paths.shortest_path_edges_py(g.neighbors, ss.first, v, goal, ss.path[agent])


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    if len(ss.size) > 1:
        auction_py(ss, rng, agent)
    read_idleness_py(sim, ss, agent, t)
    return paths.follow_path_py(_new_path_py, g, sim, ss, rng, agent, t)


def extra(ss: FbaState) -> dict:
    """How the partition moved: auctions held (random ones among them), exchanges, nodes moved."""
    return {
        "fba_auctions": int(ss.counts[0]),
        "fba_random_auctions": int(ss.counts[1]),
        "fba_exchanges": int(ss.counts[2]),
        "fba_nodes_moved": int(ss.counts[3]),
    }


STRATEGY = Strategy(
    name="fba",
    memory=SquareTables(3),
    messages=("idleness", "bids"),
    summary="Flexible Bidder: patrol own nodes, swap them in auctions that shorten both tours",
    params=FbaParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
    extra=extra,
)
