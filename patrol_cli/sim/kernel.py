"""The compiled event loop (numba), implementing :mod:`patrol_cli.sim.semantics`.

A strategy is two compiled functions handed to :func:`run_segment`:

* ``on_visit(g, sim, ss, agent, node, phi, t)`` — called for every visit of the
  visit phase, in the cycle's seeded order (``phi`` is the idleness found);
* ``decide(g, sim, ss, rng, agent, t) -> k`` — called in the decision phase;
  returns the CSR index ``k`` of the out-edge to take (``offsets[v] <= k < offsets[v+1]``).

``ss`` is the strategy's own NamedTuple of arrays. Numba compiles one
specialization of the loop per strategy. The hooks and helpers are cached on
disk; the loop itself is not: a cached function that takes compiled functions
as arguments gets a new cache key in every process (numba issues #2956, #6284),
so its cache only grows, and stale entries end in "underlying object has
vanished". The loop is compiled once per process instead (about a second).
A strategy may instead give its own ``run_segment`` (``Strategy.run_segment``):
:func:`event_loop` with its hooks inlined, which takes no function arguments and is
cached like any other function (the learners, hc and cc do; see there why).
A helper called with a type from outside the package (the state of a user's own
strategy) is compiled in the process but never written to the shared cache index,
which would otherwise import that module in every later run
(:func:`patrol_cli._numba_cache.guard_package_caches`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.cpython.unsafe.numbers import trailing_zeros

from patrol_cli.sim.pcg64 import random as pcg_random
from patrol_cli.sim.pcg64 import uniform
from patrol_cli.sim.state import (
    ACTIVE,
    COMM,
    DELAY,
    DWELL,
    LOSS,
    NEAR,
    NO_NOISE,
    NOISE,
    NOISE_A,
    NOISE_B,
    PARKED,
    REFRACTORY,
    STOP,
    UNIFORM,
    Z_CLIP,
)


@njit(cache=True, inline="always")
def randint(rng, k):
    """Uniform integer in ``[0, k)`` from one ``random()`` draw (a Generator or a PCG64 row)."""
    j = np.int64(uniform(rng) * k)
    return j if j < k else k - 1


@njit(cache=True)
def noop_visit(g, sim, ss, agent, node, phi, t):
    """An ``on_visit`` for strategies that keep no memory of visits."""
    return


@njit(cache=True, inline="always")
def series(a, b, last):
    """``sum_{c=a}^{b} (c - last)``, 0 when ``b < a`` (idleness of one node over cycles)."""
    if b < a:
        return np.int64(0)
    return (b - a + 1) * (a + b - 2 * last) // 2


@njit(cache=True)
def close_window(sim, acc, t_end, measure_from):
    """Add every node's open idleness tail up to ``t_end`` (the window's last cycle)."""
    if t_end <= measure_from:
        return
    last_visit = sim.last_visit
    node_integral = acc.node_integral
    worst = acc.worst[0]
    for v in range(last_visit.size):
        last = last_visit[v]
        lo = last if last > measure_from else measure_from
        node_integral[v] += series(lo + 1, t_end, last)
        if t_end - last > worst:
            worst = t_end - last
    acc.worst[0] = worst


@njit(cache=True, inline="always")
def noisy(base, kind, p1, p2, row):
    """A noisy duration ``max(1, round(base · X))``, X drawn from the state row ``row``.

    ``kind`` UNIFORM: ``X = 1 + p1 (2u - 1)``; LOGNORMAL: ``X = exp(p1 + p2 z)``, z a
    Box-Muller normal of two draws clipped to ``±Z_CLIP`` (:mod:`patrol_cli.sim.world`).
    """
    if kind == UNIFORM:
        x = 1.0 + p1 * (2.0 * pcg_random(row) - 1.0)
    else:
        u1 = pcg_random(row)
        u2 = pcg_random(row)
        z = np.sqrt(-2.0 * np.log(1.0 - u1)) * np.cos(2.0 * np.pi * u2)
        z = min(max(z, -Z_CLIP), Z_CLIP)
        x = np.exp(p1 + p2 * z)
    d = np.int64(np.floor(base * x + 0.5))
    return d if d > 1 else np.int64(1)


@njit(cache=True, inline="always")
def interferes(arrive_at, position, origin, leave_at, a, u, t, near, dwell):
    """Whether agent ``a`` leaving node ``u`` at ``t`` is near a lower-indexed agent.

    Near: heading to ``u`` and reaching it within ``near`` cycles or standing there
    (its dwell), or gone from ``u`` at most ``near`` cycles ago or still there
    (patrolling_sim's rule on the graph; :mod:`patrol_cli.sim.world`).
    """
    for b in range(a):
        if arrive_at[b] >= PARKED:
            continue
        if position[b] == u and t >= arrive_at[b] - dwell - near:
            return True
        if origin[b] == u and t <= leave_at[b] + near:
            return True
    return False


@njit(cache=True, inline="always")
def arrival(
    arrive_at, position, origin, leave_at, calm_until, agent_travel, noise_rng,
    noise, p1, p2, dwell, stop, refractory, near, a, k, t,
):  # fmt: skip
    """Cycle at which agent ``a`` taking CSR edge ``k`` (decided at ``t``) arrives.

    An interference stop delays its leave (kept in ``leave_at``), its own travel time
    (with noise) and the dwell at the goal make the arrival (:mod:`patrol_cli.sim.world`).
    The world's arrays and settings come as arguments, out of their records.
    """
    start = t
    if near >= 0 and t >= calm_until[a]:
        if interferes(arrive_at, position, origin, leave_at, a, position[a], t, near, dwell):
            start += stop
            calm_until[a] = t + refractory
    d = agent_travel[a, k]
    if noise != NO_NOISE:
        d = noisy(d, noise, p1, p2, noise_rng)
    leave_at[a] = start
    return start + d + dwell


@njit(cache=True, inline="always")
def leave(g, sim, a, k, t):
    """Arrival cycle of agent ``a`` taking CSR edge ``k``, decided at ``t`` (ideal: + travel)."""
    w = g.motion
    if w[ACTIVE] == 0.0:
        return t + g.travel[k]
    return arrival(
        sim.arrive_at, sim.position, sim.origin, sim.leave_at, sim.calm_until, g.agent_travel,
        sim.noise_rng, np.int64(w[NOISE]), w[NOISE_A], w[NOISE_B], np.int64(w[DWELL]),
        np.int64(w[STOP]), np.int64(w[REFRACTORY]), np.int64(w[NEAR]), a, k, t,
    )  # fmt: skip


@njit(cache=True, inline="always")
def send(
    arrive_at, position, origin, belief, mail, ends, reach, comm_rng, delay, loss, dwell, a, v, t
):
    """Agent ``a``'s visit of ``v`` at ``t`` as a message to every other agent.

    A receiver out of ``reach`` of ``v`` (where it stands, at its goal once it reached
    it, ``dwell`` cycles before its arrival, or else the node it left) gets
    nothing; each message is lost with probability ``loss`` (one draw from
    ``comm_rng`` per receiver in range, in index order); the rest update the
    receiver's belief now, or wait in the mailbox, one entry per visit
    ``(due, node, visited at, receivers' bits...)``, for ``delay`` cycles.
    """
    ranged = reach.shape[0] > 1
    later = delay > 0
    i = ends[1]
    if later:
        mail[i, 0] = t + delay
        mail[i, 1] = v
        mail[i, 2] = t
        for c in range(3, mail.shape[1]):
            mail[i, c] = 0
    for b in range(arrive_at.size):
        if b == a or arrive_at[b] >= PARKED:
            continue
        if ranged:
            at = position[b] if arrive_at[b] - dwell <= t else origin[b]
            if not reach[v, at]:
                continue
        if loss > 0.0 and pcg_random(comm_rng) < loss:
            continue
        if later:
            mail[i, 3 + (b >> 6)] |= np.int64(1) << np.int64(b & 63)
        elif belief[b, v] < t:
            belief[b, v] = t
    if later:
        ends[1] = (i + 1) & (mail.shape[0] - 1)


@njit(cache=True, inline="always")
def deliver(mail, ends, belief, t):
    """Every message due by cycle ``t`` into its receivers' beliefs (the mailbox is FIFO)."""
    r = belief.shape[0]
    i = ends[0]
    while i != ends[1] and mail[i, 0] <= t:
        v, tv = mail[i, 1], mail[i, 2]
        for b in range(r):
            if (mail[i, 3 + (b >> 6)] >> np.int64(b & 63)) & 1 and belief[b, v] < tv:
                belief[b, v] = tv
        i = (i + 1) & (mail.shape[0] - 1)
    ends[0] = i


@njit(cache=True, inline="always")
def swap_belief(last_visit, belief, a):
    """Exchange ``last_visit`` and agent ``a``'s belief: a strategy deciding reads its own."""
    for v in range(last_visit.size):
        x = last_visit[v]
        last_visit[v] = belief[a, v]
        belief[a, v] = x


@njit(cache=True)
def calendar(arrive_at, longest):
    """``(mask, uint64[mask + 1, words])``: every agent's bit in the bucket of its arrival.

    The bucket of cycle c is ``c & mask``: the number of buckets is a power of two
    (a modulo by any other number is an integer division, ~20 ns, at every decision).
    A parked agent (``arrive_at >= PARKED``: not in the patrol) gets no bit:
    it never arrives.
    """
    lo = PARKED
    hi = -PARKED
    for a in range(arrive_at.size):
        x = arrive_at[a]
        if x < PARKED:
            lo = min(lo, x)
            hi = max(hi, x)
    span = max(longest, hi - lo) + 1
    size = 1
    while size < span:
        size *= 2
    words = (arrive_at.size + 63) >> 6
    cal = np.zeros((size, words), np.uint64)
    for a in range(arrive_at.size):
        if arrive_at[a] < PARKED:
            cal[arrive_at[a] & (size - 1), a >> 6] |= np.uint64(1) << np.uint64(a & 63)
    return size - 1, cal


@njit(cache=True, inline="always")
def _empty(cal, b, words):
    for w in range(words):
        if cal[b, w] != 0:
            return False
    return True


@njit(cache=True)
def close_nodes(sim, nacc, t_end, measure_from):
    """Every node's open tail up to ``t_end`` into its own worst idleness (``NodeAcc``)."""
    if t_end <= measure_from:
        return
    last_visit = sim.last_visit
    node_worst = nacc.node_worst
    for v in range(last_visit.size):
        if t_end - last_visit[v] > node_worst[v]:
            node_worst[v] = t_end - last_visit[v]


@njit  # not cache=True: see the module docstring
def run_segment(on_visit, decide, g, sim, ss, rng, acc, t_end, measure_from, nacc):
    """Process every event in ``(sim.t, t_end]``; measure the cycles ``(measure_from, t_end]``.

    The loop itself is :func:`event_loop`, inlined here with the hooks passed in;
    numba calls them as functions (LLVM inlines a small hook, not a large one).
    """
    mask, cal = calendar(sim.arrive_at, g.longest[0])
    event_loop(on_visit, decide, g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(inline="always")
def event_loop(on_visit, decide, g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal):
    """The event loop of :func:`run_segment`, inlined into its callers.

    A strategy whose hooks are too large for LLVM to inline has the loop compiled
    with them inlined instead (``Strategy.run_segment``, the learners): a call
    passes every array of the four records as separate arguments (~120 words), which
    measured ~100 ns of a ~250 ns learner decision. Called with hooks that are
    global ``inline="always"`` functions, numba inlines them into the loop, and a
    caller compiled without reference counting (``_nrt=False``) also drops the atomic
    count updates of every record field the inlined hooks read. It allocates
    nothing: ``mask, cal`` is the caller's :func:`calendar` of the pending arrivals.

    ``nacc`` (a :class:`~patrol_cli.sim.state.NodeAcc`) gets each node's own worst
    idleness and visit intervals, from which the priority-weighted metrics are taken.

    The arrays are taken out of their records once, here: a record field read
    inside the loop costs numba an atomic reference-count update. The visit and
    arrival logic is written out here, with the tallies in local variables (in
    registers) rather than in an array: the loop runs up to 4x faster (measured:
    random on grid:10x10, 12 -> 51 M decisions/s). :mod:`patrol_cli.sim.stepping`
    (the environments) repeats it, over either kind of generator.
    """
    arrive_at = sim.arrive_at
    order = sim.order
    position = sim.position
    origin = sim.origin
    edge = sim.edge
    depart_at = sim.depart_at
    last_visit = sim.last_visit
    neighbors = g.neighbors
    travel = g.travel
    node_integral = acc.node_integral
    node_visits = acc.node_visits
    agent_node_visits = acc.agent_node_visits
    worst = acc.worst[0]
    n_intervals = acc.interval_count[0]
    interval_sum = acc.interval_sum[0]
    interval_sq = acc.interval_sq[0]
    interval_max = acc.interval_max[0]
    decisions = acc.decisions[0]
    n_order = sim.n_order
    sim_t = sim.t
    node_worst = nacc.node_worst
    node_interval_sum = nacc.node_interval_sum
    node_interval_sq = nacc.node_interval_sq
    node_interval_max = nacc.node_interval_max
    r = arrive_at.size
    # The world (patrol_cli.sim.world): its arrays and settings, out of their records.
    motion = g.motion
    ideal = motion[ACTIVE] == 0.0
    comm = motion[COMM] != 0.0
    agent_travel, reach = g.agent_travel, g.reach
    leave_at, calm_until, noise_rng = sim.leave_at, sim.calm_until, sim.noise_rng
    belief, mail, mail_ends, comm_rng = sim.belief, sim.mail, sim.mail_ends, sim.comm_rng
    noise, p1, p2 = np.int64(motion[NOISE]), motion[NOISE_A], motion[NOISE_B]
    dwell, stop = np.int64(motion[DWELL]), np.int64(motion[STOP])
    refractory, near = np.int64(motion[REFRACTORY]), np.int64(motion[NEAR])
    delay, loss = np.int64(motion[DELAY]), motion[LOSS]
    # The pending arrivals as a calendar: bucket ``c & mask`` holds, one bit per agent,
    # the agents arriving at cycle c. Every pending arrival is less than ``mask + 1``
    # cycles ahead (an action takes at most g.longest cycles), so no two cycles
    # share a bucket; the bits give the arriving agents in index order, as a scan of
    # ``arrive_at`` would, without the scan (and its mispredicted branches) per event.
    words = cal.shape[1]
    tn = arrive_at[0]
    for a in range(1, r):
        tn = min(tn, arrive_at[a])
    while True:
        # The next cycle with arrivals (the current one again if an action took 0 cycles).
        b = tn & mask
        while _empty(cal, b, words):
            tn += 1
            b = tn & mask
        if tn > t_end:
            break
        m = 0
        for w in range(words):
            bits = cal[b, w]
            cal[b, w] = 0
            while bits != 0:
                order[m] = w * 64 + np.int64(trailing_zeros(bits))
                m += 1
                bits &= bits - np.uint64(1)
        # Fisher-Yates: the cycle's seeded random order of arriving agents.
        for i in range(m - 1, 0, -1):
            j = randint(rng, i + 1)
            tmp = order[i]
            order[i] = order[j]
            order[j] = tmp
        n_order[0] = m
        measured = tn > measure_from
        if comm:
            deliver(mail, mail_ends, belief, tn)
        # Phase 1: visits.
        for i in range(m):
            a = order[i]
            v = position[a]
            last = last_visit[v]
            phi = tn - last
            if measured:
                lo = last if last > measure_from else measure_from
                node_integral[v] += series(lo + 1, tn - 1, last)
                if phi > 0:
                    if tn - 1 > measure_from:
                        if tn - 1 - last > worst:
                            worst = tn - 1 - last
                        if tn - 1 - last > node_worst[v]:
                            node_worst[v] = tn - 1 - last
                    n_intervals += 1
                    interval_sum += phi
                    interval_sq += float(phi) * float(phi)
                    if phi > interval_max:
                        interval_max = phi
                    node_interval_sum[v] += phi
                    node_interval_sq[v] += float(phi) * float(phi)
                    if phi > node_interval_max[v]:
                        node_interval_max[v] = phi
                node_visits[v] += 1
                agent_node_visits[a, v] += 1
            last_visit[v] = tn
            if comm:  # the idleness the agent believes it finds, then its news to the others
                seen = tn - belief[a, v]
                belief[a, v] = tn
                send(arrive_at, position, origin, belief, mail, mail_ends, reach, comm_rng,
                     delay, loss, dwell, a, v, tn)  # fmt: skip
                on_visit(g, sim, ss, a, v, seen, tn)
            else:
                on_visit(g, sim, ss, a, v, phi, tn)
        sim_t[0] = tn
        # Phase 2: decisions, in the same order.
        for i in range(m):
            a = order[i]
            if comm:
                swap_belief(last_visit, belief, a)
                k = decide(g, sim, ss, rng, a, tn)
                swap_belief(last_visit, belief, a)
            else:
                k = decide(g, sim, ss, rng, a, tn)
            if ideal:
                x = tn + travel[k]
            else:
                x = arrival(
                    arrive_at, position, origin, leave_at, calm_until, agent_travel, noise_rng,
                    noise, p1, p2, dwell, stop, refractory, near, a, k, tn,
                )  # fmt: skip
            origin[a] = position[a]
            edge[a] = k
            position[a] = neighbors[k]
            depart_at[a] = tn
            arrive_at[a] = x
            cal[x & mask, a >> 6] |= np.uint64(1) << np.uint64(a & 63)
        if measured:
            decisions += m
    sim_t[0] = t_end
    if comm:
        deliver(mail, mail_ends, belief, t_end)
    acc.worst[0] = worst
    acc.interval_count[0] = n_intervals
    acc.interval_sum[0] = interval_sum
    acc.interval_sq[0] = interval_sq
    acc.interval_max[0] = interval_max
    acc.decisions[0] = decisions
    close_window(sim, acc, t_end, measure_from)
    close_nodes(sim, nacc, t_end, measure_from)


@njit(cache=True)
def argmax_random_tie(values, n, rng):
    """Index of the largest of ``values[:n]``, ties broken uniformly with one draw.

    Draws from ``rng`` only when there is a tie, so a strategy without ties
    consumes no randomness.
    """
    best = values[0]
    count = 1
    first = 0
    for i in range(1, n):
        x = values[i]
        if x > best:
            best = x
            count = 1
            first = i
        elif x == best:
            count += 1
    if count == 1:
        return first
    j = randint(rng, count)
    for i in range(first, n):
        if values[i] == best:
            if j == 0:
                return i
            j -= 1
    return first
