"""The compiled hooks of BBLA and GBLA: decide, on_visit and the event loops that inline them.

One decision: the state (§4.4), the SMDP Q-update of the action just ended (Santana
et al. 2004, eq. 3; SMART's R-learning with ``objective: average``), the
epsilon-greedy choice (§5.2) and the announcement of the target. The plain-Python
twins are in :mod:`.reference`; the model is ``docs/learners.md``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from patrol_cli.sim.kernel import calendar, event_loop
from patrol_cli.sim.pcg64 import STATE, set_generator, to_row, uniform
from patrol_cli.sim.prefetch import prefetch
from patrol_cli.sim.state import PARKED
from patrol_cli.strategies.learners.layout import (
    ADJACENT,
    AGENTS,
    ALPHA_OFFSET,
    ALPHA_SCALE,
    AT_NODE,
    AVERAGE,
    BITS,
    CAME,
    CAME_INDEX,
    CFG,
    COMPACT,
    COORDINATION,
    COUNT_MAX,
    DEPART,
    DISCOUNT,
    ENTRIES,
    ENTRY_BYTES,
    EPSILON,
    EXTRA,
    IN_NEIGHBORS,
    IN_OFFSETS,
    INTENT,
    LEARNING,
    LEVEL_RATE,
    LEVELS,
    LOOK_AHEAD_ABOVE,
    MESSAGES,
    NEIGHBORS,
    NODE,
    OBJECTIVE,
    OFFSETS,
    ONE_BITS,
    POOL_ROW,
    POOL_SHIFT,
    PREV,
    Q_OFFSET,
    RETURN,
    REWARD,
    RHO_KEEP,
    S_OFFSET,
    USED,
    WLU_KEEP,
    WLU_SAME_CYCLE,
    X_AGENTS,
    blocked_at,
    edge_open_at,
    priority_at,
)
from patrol_cli.strategies.learners.params import TEAM, WONDERFUL_LIFE


@njit(cache=True, _nrt=False)
def on_visit(g, sim, ss, agent, node, phi, t):
    """Withdraw the agent's announcement; credit the visit's reward (SU, WLU or TG)."""
    _on_visit(g, sim, ss, agent, node, phi, t)


@njit(cache=True, inline="always")
def _on_visit(g, sim, ss, agent, node, phi, t):
    ints = ss.ints
    floats = ss.floats
    if ints[ints[PREV] + agent] >= 0:
        ints[ints[INTENT] + node] -= 1
    if phi == 0:
        return
    cfg = ints[CFG]
    model = ints[cfg + REWARD]
    depart = ints[DEPART]
    discount = ints[DISCOUNT]
    # The visit's reward is priority x idleness (priority 1: the paper's).
    weight = floats[priority_at(ints) + node]
    if model == TEAM:
        # TG: every agent's action in progress gets the visit, discounted from its start;
        # a parked slot (removed, or not yet added) has no action in progress.
        arrive_at = sim.arrive_at
        for b in range(ints[cfg + AGENTS]):
            if arrive_at[b] < PARKED:
                floats[RETURN + b] += floats[discount + t - ints[depart + b]] * phi * weight
        return
    keep = 1.0
    if model == WONDERFUL_LIFE:
        if ints[cfg + WLU_SAME_CYCLE] != 0:
            # Competitors are the other agents arriving at this node in this cycle.
            arrive_at = sim.arrive_at
            position = sim.position
            for b in range(arrive_at.size):
                if b != agent and arrive_at[b] == t and position[b] == node:
                    keep = floats[WLU_KEEP]
        elif ints[ints[INTENT] + node] > 0:
            keep = floats[WLU_KEEP]
    floats[RETURN + agent] += floats[discount + t - ints[depart + agent]] * phi * keep * weight


@njit(cache=True, inline="always")
def _store(q, visits, slots, ints, agent, state, k, r, bits, row, one, a):
    """Compact tables: store action ``a``'s entry of a state that does not hold it yet.

    The flat pool index of the entry. A state not stored (``one < 0``) gets one entry,
    ``a``'s alone (a one-action slot), when one-action slots are used (``bits``);
    otherwise, or for a second action, the pool's next ``k`` free entries (from the
    next pool row if they would straddle two), and the one-action entry at ``row``
    moves into them (its old place is zeroed: it is no longer stored).
    """
    used = ints[USED]
    fill = ints[used + r]
    if one < 0 and bits != 0:
        ints[used + r] = fill + 1
        ints[used + agent] += 1
        slots[agent, state] = -((fill << bits) | a) - 1
        return fill
    if (fill & (POOL_ROW - 1)) + k > POOL_ROW:
        fill = (fill | (POOL_ROW - 1)) + 1
    ints[used + r] = fill + k
    ints[used + agent] += k
    slots[agent, state] = fill + 1
    if one >= 0:
        src_a, src_i = row >> POOL_SHIFT, row & (POOL_ROW - 1)
        dst = fill + one
        q[dst >> POOL_SHIFT, dst & (POOL_ROW - 1)] = q[src_a, src_i]
        visits[dst >> POOL_SHIFT, dst & (POOL_ROW - 1)] = visits[src_a, src_i]
        q[src_a, src_i] = 0.0
        visits[src_a, src_i] = 0
    return fill + a


@njit(cache=True, inline="always")
def _best_of_one(x_one, one, k, avail):
    """:func:`_best_of_row` of a state whose Q is ``x_one`` at action ``one``, 0 elsewhere."""
    best = -np.inf
    count = 0
    first = 0
    for i in range(k):
        x = x_one if i == one else 0.0
        ok = (avail >> i) & 1 != 0
        better = ok & (x > best)
        same = ok & (x == best)
        first = i if better else first
        count = 1 if better else (count + 1 if same else count)
        best = x if better else best
    return best, count, first


@njit(cache=True, inline="always")
def _best_of_row(q, qa, qi, k, avail):
    """``(best, count, first)`` of the available actions of the state at ``q[qa, qi]``.

    The largest Q, how many available actions tie with it, and the first of them.
    """
    best = -np.inf
    count = 0
    first = 0
    for i in range(k):
        x = q[qa, qi + i]
        ok = (avail >> i) & 1 != 0
        better = ok & (x > best)
        same = ok & (x == best)
        first = i if better else first
        count = 1 if better else (count + 1 if same else count)
        best = x if better else best
    return best, count, first


@njit(cache=True, inline="always")
def _guess_local(last_visit, ints, intent, first, k, came, intentions):
    """The paper's state (§4.4) of an agent at a node whose neighbours start at ``first``.

    What :func:`_decide` computes for ``state: paper``, but for the announcements of
    the cycle's earlier deciders, which are not made yet: a guess, for a prefetch.
    """
    hi = 0
    lo = 0
    oldest = last_visit[ints[first]]
    newest = oldest
    for i in range(1, k):
        x = last_visit[ints[first + i]]
        older = x < oldest
        newer = x > newest
        hi = i if older else hi
        oldest = x if older else oldest
        lo = i if newer else lo
        newest = x if newer else newest
    local = (came * k + hi) * k + lo
    if intentions:
        announced = 0
        for i in range(k):
            if ints[intent + ints[first + i]] > 0:
                announced |= 1 << i
        local = (local << k) | announced
    return local


@njit(cache=True, inline="always")
def _look_ahead(sim, ss, intentions):
    """Ask for the table lines every agent deciding in this cycle will read, at once.

    The cycle's deciders are known before the first decides (``sim.order``): their
    entries to update, and the rows of the states they are in (guessed: an earlier
    decider's announcement may change a GBLA state), are asked for together, so the
    cache misses overlap instead of coming one decision after another. Compact tables
    take two rounds: every state's slot, then the rows they point to. Prefetches are
    hints: a wrong guess fetches a line for nothing and changes no value.
    """
    order = sim.order
    m = sim.n_order[0]
    last_visit = sim.last_visit
    q = ss.q
    visits = ss.visits
    slots = ss.slots
    ints = ss.ints
    offsets = ints[OFFSETS]
    neighbors = ints[NEIGHBORS]
    intent = ints[INTENT]
    node_at = ints[NODE]
    came_at = ints[CAME]
    slot_at = ints[PREV]
    cfg = ints[CFG]
    compact = ints[cfg + COMPACT] != 0
    paper = ints[cfg + LEVELS] == 0
    bits = ints[cfg + ONE_BITS]
    s_offset = ints[S_OFFSET]
    q_offset = ints[Q_OFFSET]
    for i in range(m):
        b = order[i]
        p = ints[slot_at + b]
        if p >= 0:
            pa = p >> POOL_SHIFT if compact else b
            pi = p & (POOL_ROW - 1) if compact else p
            prefetch(q, pa, pi)
            prefetch(visits, pa, pi)
        if paper:
            v = ints[node_at + b]
            base = ints[offsets + v]
            k = ints[offsets + v + 1] - base
            local = _guess_local(
                last_visit, ints, intent, neighbors + base, k, ints[came_at + b], intentions
            )
            if compact:
                prefetch(slots, b, ints[s_offset + v] + local)
            else:
                prefetch(q, b, ints[q_offset + v] + local * k)
    if not (compact and paper):
        return
    for i in range(m):
        b = order[i]
        v = ints[node_at + b]
        base = ints[offsets + v]
        k = ints[offsets + v + 1] - base
        local = _guess_local(
            last_visit, ints, intent, neighbors + base, k, ints[came_at + b], intentions
        )
        at = np.int64(slots[b, ints[s_offset + v] + local])
        if at != 0:
            row = at - 1 if at > 0 else (-at - 1) >> bits
            prefetch(q, row >> POOL_SHIFT, row & (POOL_ROW - 1))


@njit(cache=True, inline="always")
def _decide(sim, ss, rng, agent, t, intentions):
    # Both draws first: an rng call after the arrays are read stops numba pruning
    # their reference counts (measured: ~20 ns of ~100 ns a decision).
    u = uniform(rng)
    v_draw = uniform(rng)
    last_visit = sim.last_visit
    q = ss.q
    visits = ss.visits
    ints = ss.ints
    floats = ss.floats
    # Every segment start and setting is read once, before anything is written: a
    # read after a store to any array is reloaded (numba cannot tell arrays apart).
    offsets = ints[OFFSETS]
    neighbors = ints[NEIGHBORS]
    intent = ints[INTENT]
    cfg = ints[CFG]
    node_at = ints[NODE] + agent
    came_at = ints[CAME] + agent
    depart_at = ints[DEPART] + agent
    slot = ints[PREV] + agent
    came_index = ints[CAME_INDEX]
    discount = ints[DISCOUNT]
    levels = ints[cfg + LEVELS]
    coordinate = ints[cfg + COORDINATION] != 0
    extra_at = ints[cfg + EXTRA]
    learning = ints[cfg + LEARNING] != 0
    average = ints[cfg + OBJECTIVE] == AVERAGE
    compact = ints[cfg + COMPACT] != 0
    bits = ints[cfg + ONE_BITS]
    r = ints[cfg + AGENTS]
    if agent == sim.order[0] and r * ints[cfg + ENTRIES] * ENTRY_BYTES > LOOK_AHEAD_ABOVE:
        _look_ahead(sim, ss, intentions)  # the cycle's first decision, in a large table
    v = ints[node_at]
    base = ints[offsets + v]
    k = ints[offsets + v + 1] - base
    first = neighbors + base
    came = ints[came_at]
    p = ints[slot]
    # The entry to update, read first: its line is fetched while the state is worked
    # out and its row read (in a large table each is a cache miss; nothing writes it
    # before the update below).
    pa = p >> POOL_SHIFT if compact else agent
    pi = p & (POOL_ROW - 1) if compact else p
    n = visits[pa, pi] if p >= 0 else np.uint32(0)
    q_p = q[pa, pi] if p >= 0 else 0.0
    announced = 0
    if intentions or coordinate:
        for i in range(k):
            if ints[intent + ints[first + i]] > 0:
                announced |= 1 << i
    full = (1 << k) - 1
    # Blocked edges are masked (no choice, no max Q(s')); the state keeps its layout.
    open_at = edge_open_at(ints, last_visit.size)
    if floats[blocked_at(ints, last_visit.size)] != 0.0:
        full = 0
        for i in range(k):
            if floats[open_at + base + i] != 0.0:
                full |= 1 << i
    avail = full
    if coordinate:
        # avoid_announced: the greedy choice (and max Q(s')) skips announced neighbours,
        # unless every neighbour is announced.
        avail = full & ~announced
        if avail == 0:
            avail = full
    if levels == 0:
        # (iii), (iv): highest / lowest idleness = oldest / newest flag, ties to the lowest index.
        # Written as selects, not branches: the comparisons depend on the data, and a
        # mispredicted branch costs more than the whole scan (x < oldest and x > newest
        # exclude each other, so two independent selects equal the if/elif).
        hi = 0
        lo = 0
        oldest = last_visit[ints[first]]
        newest = oldest
        for i in range(1, k):
            x = last_visit[ints[first + i]]
            older = x < oldest
            newer = x > newest
            hi = i if older else hi
            oldest = x if older else oldest
            lo = i if newer else lo
            newest = x if newer else newest
        local = (came * k + hi) * k + lo
        if intentions:
            local = (local << k) | announced
    else:
        # state: levels: neighbour i's digit is its idleness level, or L when announced (GBLA).
        rate = floats[extra_at + LEVEL_RATE]
        radix = levels + 1 if intentions else levels
        code = 0
        weight = 1
        for i in range(k):
            if intentions and (announced >> i) & 1:
                digit = levels
            else:
                digit = min(levels - 1, np.int64((t - last_visit[ints[first + i]]) * rate))
            code += digit * weight
            weight *= radix
        local = came * weight + code
    # row: the flat index of the state's first entry (compact: in the pool, at pool row
    # qa, column qi; full layout: in the agent's row qa = agent), if the state is stored
    # whole. Compact tables also store a state one action of which was tried as that
    # entry alone (at row; the action: one), and a state never met not at all (row and
    # one -1): their other Q are 0.
    one = -1
    whole = True
    state = 0
    if compact:
        state = ints[ints[S_OFFSET] + v] + local
        at = np.int64(ss.slots[agent, state])
        whole = at > 0
        row = at - 1
        if at < 0:
            code = -at - 1
            row = code >> bits
            one = code & ((1 << bits) - 1)
        qa = row >> POOL_SHIFT
        qi = row & (POOL_ROW - 1)
    else:
        row = ints[ints[Q_OFFSET] + v] + local * k
        qa = agent
        qi = row
    # One pass over the state's actions: the best Q among the available ones, how many
    # tie with it and the first of them. The update needs the best (max Q(s', .)), the
    # greedy choice all three; the update changes them only if it writes into this
    # very state (the agent is back in the state it left), and then the pass is redone.
    x_one = 0.0
    if whole:
        best, count, first_best = _best_of_row(q, qa, qi, k, avail)
    else:
        x_one = q[qa, qi] if one >= 0 else 0.0
        best, count, first_best = _best_of_one(x_one, one, k, avail)
    if learning and p >= 0:
        # eq. (3), SMDP form: R + gamma^d max_a' Q(s', a'), d = the action's travel time.
        d = t - ints[depart_at]
        reward = floats[RETURN + agent]
        target = reward + floats[discount + d] * best
        rho_at = extra_at + X_AGENTS + agent
        if average:
            # SMDP R-learning (SMART): R - rho·tau + max Q(s'), undiscounted.
            target -= floats[rho_at] * d
        alpha = 1.0 / (floats[ALPHA_OFFSET] + np.float64(n) / floats[ALPHA_SCALE])
        q[pa, pi] = q_p + alpha * (target - q_p)
        visits[pa, pi] = n + np.uint32(1) if n < COUNT_MAX else n
        if whole:
            if row <= p < row + k:
                best, count, first_best = _best_of_row(q, qa, qi, k, avail)
        elif one >= 0 and p == row:
            x_one = q[qa, qi]
            best, count, first_best = _best_of_one(x_one, one, k, avail)
        if average:
            if floats[rho_at + 3 * r] != 0.0:
                # rho over greedy actions only: (discounted) reward sum / time sum.
                keep = floats[extra_at + RHO_KEEP]
                total_r = floats[rho_at + r] * keep + reward
                total_t = floats[rho_at + 2 * r] * keep + d
                floats[rho_at + r] = total_r
                floats[rho_at + 2 * r] = total_t
                floats[rho_at] = total_r / total_t
    # Epsilon-greedy (§5.2): explore with probability epsilon, else the best action,
    # ties uniformly at random; u and v were drawn first, before any array was read.
    explore = u < floats[EPSILON]
    if explore:
        count = 0
        for i in range(k):
            count += (full >> i) & 1  # k when no edge is blocked
    j = min(np.int64(v_draw * count), count - 1)  # randint's rule, with the drawn v
    if explore:
        if count == k:
            a = j  # the j-th of all actions
        else:
            # The j-th of the open actions.
            a = 0
            for i in range(k):
                hit = (full >> i) & 1 != 0
                a = i if hit and j == 0 else a
                j -= 1 if hit else 0
    elif count == 1:
        a = first_best
    else:
        # The j-th of the tied best.
        a = 0
        for i in range(first_best, k):
            x = q[qa, qi + i] if whole else (x_one if i == one else 0.0)
            hit = ((avail >> i) & 1 != 0) & (x == best)
            a = i if hit and j == 0 else a
            j -= 1 if hit else 0
    e = base + a
    w = ints[neighbors + e]
    if whole:
        ints[slot] = row + a
        prefetch(visits, qa, qi + a)  # read back when this action ends (the update above)
    elif a == one:
        ints[slot] = row
    else:
        ints[slot] = _store(q, visits, ss.slots, ints, agent, state, k, r, bits, row, one, a)
    ints[depart_at] = t
    ints[came_at] = ints[came_index + e]
    ints[node_at] = w
    floats[RETURN + agent] = 0.0
    if average:
        floats[extra_at + X_AGENTS + 3 * r + agent] = 0.0 if explore else 1.0
    ints[intent + w] += 1
    if intentions or coordinate:
        # Announce the target (§4.4): count the messages.
        if ints[cfg + ADJACENT] != 0:
            at_node = ints[AT_NODE]
            in_offsets = ints[IN_OFFSETS]
            in_neighbors = ints[IN_NEIGHBORS]
            ints[at_node + v] -= 1
            ints[at_node + w] += 1
            heard = 0
            for j in range(ints[in_offsets + w], ints[in_offsets + w + 1]):
                heard += ints[at_node + ints[in_neighbors + j]]
            ints[cfg + MESSAGES] += heard
        else:
            ints[cfg + MESSAGES] += r - 1
    return e


@njit(cache=True, error_model="numpy", _nrt=False)  # no ZeroDivisionError paths: they block pruning
def decide_bbla(g, sim, ss, rng, agent, t):
    """Update Q for the action just ended, then choose epsilon-greedily (BBLA state)."""
    return _decide(sim, ss, rng, agent, t, False)


@njit(cache=True, error_model="numpy", _nrt=False)
def decide_gbla(g, sim, ss, rng, agent, t):
    """Update Q for the action just ended, then choose epsilon-greedily (GBLA state)."""
    return _decide_gbla(g, sim, ss, rng, agent, t)


@njit(cache=True, inline="always")
def _decide_bbla(g, sim, ss, rng, agent, t):
    return _decide(sim, ss, rng, agent, t, False)


@njit(cache=True, inline="always")
def _decide_gbla(g, sim, ss, rng, agent, t):
    if ss.ints[ss.ints[CFG] + BITS] != 0:
        return _decide(sim, ss, rng, agent, t, True)
    return _decide(sim, ss, rng, agent, t, False)  # intention_bits: false


# The event loop with the hooks inlined (Strategy.run_segment): the hooks are too large
# for LLVM to inline into kernel.run_segment, and a call costs more than a decision. The
# loop is compiled without reference counting (it allocates nothing; the calendar is
# made by the wrapper), so the record fields the hooks read cost no atomic updates.
def run_bbla(g, sim, ss, rng, acc, t_end, measure_from, nacc):
    """:func:`patrol_cli.sim.kernel.event_loop` with BBLA's hooks inlined."""
    _on_row(_segment_bbla, g, sim, ss, rng, acc, t_end, measure_from, nacc)


def run_gbla(g, sim, ss, rng, acc, t_end, measure_from, nacc):
    """:func:`patrol_cli.sim.kernel.event_loop` with GBLA's hooks inlined."""
    _on_row(_segment_gbla, g, sim, ss, rng, acc, t_end, measure_from, nacc)


def _on_row(segment, g, sim, ss, rng, acc, t_end, measure_from, nacc):
    """Run ``segment`` drawing from ``rng``'s PCG64 state as a row, then hand the state back.

    The same draws as ``rng.random()`` (:mod:`patrol_cli.sim.pcg64`), inlined into the
    loop: a numpy Generator's draw is a call through a pointer (measured: 6.8 ns a draw
    against 2.1, and a decision draws twice; the cycle's shuffle once an agent).
    Another bit generator is drawn from as it is.
    """
    if type(rng.bit_generator) is not np.random.PCG64:
        segment(g, sim, ss, rng, acc, t_end, measure_from, nacc)
        return
    row = np.empty(STATE, np.uint64)
    to_row(rng, row)
    try:
        segment(g, sim, ss, row, acc, t_end, measure_from, nacc)
    finally:
        set_generator(rng, row)


@njit(cache=True)
def _segment_bbla(g, sim, ss, rng, acc, t_end, measure_from, nacc):
    mask, cal = calendar(sim.arrive_at, g.longest[0])
    _run_bbla(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(cache=True)
def _segment_gbla(g, sim, ss, rng, acc, t_end, measure_from, nacc):
    mask, cal = calendar(sim.arrive_at, g.longest[0])
    _run_gbla(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(cache=True, error_model="numpy", _nrt=False)
def _run_bbla(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal):
    event_loop(_on_visit, _decide_bbla, g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(cache=True, error_model="numpy", _nrt=False)
def _run_gbla(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal):
    event_loop(_on_visit, _decide_gbla, g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)
