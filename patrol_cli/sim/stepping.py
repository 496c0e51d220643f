"""The compiled loop cut open at its decision points, for callers that decide outside it.

:func:`patrol_cli.sim.kernel.run_segment` runs a whole segment with the strategy's
``decide`` inside. The PettingZoo environment cannot: its agents decide between
two calls. So the same loop is split in two here, over the same arrays and the
same rules (:mod:`patrol_cli.sim.semantics`):

* :func:`next_cycle` -- go to the next arrival cycle, shuffle its agents with the
  run's generator, make their visits (metrics accounted exactly as in
  ``run_segment``) and leave the deciding agents in ``sim.order[:sim.n_order]``;
* :func:`depart` -- send one deciding agent along a CSR edge.

Calling ``next_cycle``, then ``decide`` + ``depart`` for every deciding agent in
``sim.order``, then ``next_cycle`` again ... draws from the generator in the order
``run_segment`` does and leaves the same state and accumulators behind, so an
environment driven by a strategy reproduces ``patrol eval`` exactly (tested in
``tests/test_env.py``). Each function's plain-Python twin is its ``.py_func``.

``next_cycle`` also accrues the environment's rewards (Santana et al. 2004 §3.4,
§4.3), discounted from each agent's last decision, ``gamma ** (t_k - t0)``:

* ``SELFISH``: the idleness ``phi`` the agent finds at the node it reaches (eq. 9);
* ``WONDERFUL_LIFE``: the same times ``1 - wlu_penalty`` when another agent also
  arrives there in the same cycle or has it as its announced target;
* ``TEAM``: every visit's ``phi``, by any agent, during the agent's action.

Each visit's ``phi`` counts times the node's priority in force, as in the
learners' reward; with every priority 1 (the default) that is the paper's reward.

One environment step, compiled (the PettingZoo environment and every environment
of a :mod:`patrol_cli.env.vector` batch run these same functions):
:func:`env_step` = :func:`illegal_action` check, :func:`depart_all`, :func:`advance`
(``next_cycle`` without a strategy, then the episode's end) and :func:`observe`
(observations, masks, rewards and info figures into the caller's arrays);
:func:`env_start` is cycle 0 of an episode. The generator may be a
``numpy.random.Generator`` or a PCG64 state row (:mod:`patrol_cli.sim.pcg64`):
the draws are the same.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from patrol_cli.sim.kernel import close_nodes, close_window, deliver, leave, send, series
from patrol_cli.sim.pcg64 import randint
from patrol_cli.sim.state import COMM, DELAY, DWELL, LOSS, PARKED

SELFISH, WONDERFUL_LIFE, TEAM = 0, 1, 2


@njit(cache=True, inline="always")
def arrivals(arrive_at, order, rng, t_end):
    """The next arrival cycle ``<= t_end`` and how many agents arrive then.

    Its agents go to ``order[:m]`` in the cycle's seeded random order: the
    Fisher-Yates of :func:`patrol_cli.sim.kernel.run_segment` over the same draws;
    ``rng`` is a ``Generator`` or a PCG64 state row
    (:func:`patrol_cli.sim.pcg64.uniform`). Returns ``(-1, 0)`` when nobody
    arrives by ``t_end``.
    """
    r = arrive_at.size
    tn = arrive_at[0]
    for a in range(1, r):
        if arrive_at[a] < tn:
            tn = arrive_at[a]
    if tn > t_end:
        return np.int64(-1), 0
    m = 0
    for a in range(r):
        if arrive_at[a] == tn:
            order[m] = a
            m += 1
    for i in range(m - 1, 0, -1):
        j = randint(rng, i + 1)
        tmp = order[i]
        order[i] = order[j]
        order[j] = tmp
    return tn, m


@njit(inline="always")  # takes a compiled hook: not cacheable (see patrol_cli.sim.kernel)
def next_cycle(
    on_visit,
    g,
    sim,
    ss,
    rng,
    acc,
    measure_from,
    t_end,
    reward_model,
    gamma,
    wlu_penalty,
    pending,
    found,
    priority,
):
    """Process the next arrival cycle at or before ``t_end``: its order and visits.

    Args:
        on_visit: A strategy's compiled ``on_visit`` hook, or None (then ``next_cycle``
            can be called from a cached function: a hook passed as a value cannot).
        g: The kernel graph.
        sim: The simulator state; on return ``sim.t`` is the processed cycle and
            ``sim.order[:sim.n_order]`` its agents in their seeded order.
        ss: The strategy state handed to ``on_visit``.
        rng: The run's generator: a ``numpy.random.Generator`` or a PCG64 state row
            (:mod:`patrol_cli.sim.pcg64`), drawn from identically.
        acc: Accumulators of the window ``(measure_from, ...]``.
        measure_from: Cycles after this one are measured.
        t_end: The last cycle that may be processed.
        reward_model: ``SELFISH``, ``WONDERFUL_LIFE`` or ``TEAM``.
        gamma: Discount per cycle of the rewards (1.0 = undiscounted).
        wlu_penalty: Wonderful-life penalty lambda.
        pending: ``float64[r]``, every agent's reward accrued since its last decision.
        found: ``int64[r]``, set to the idleness each arriving agent finds (its ``phi``).
        priority: ``float64[nodes]``, the node priorities in force: a visit's reward is
            ``priority[v] * phi`` (the learners' form, priority 1: the paper's).

    Returns:
        How many agents arrived (and must decide); 0 when no arrival is due by
        ``t_end`` (then nothing changed).
    """
    # Arrays out of their records once: a field read in a loop costs a reference count.
    position, order, depart_at, last_visit = sim.position, sim.order, sim.depart_at, sim.last_visit
    node_integral, node_visits = acc.node_integral, acc.node_visits
    agent_node_visits, interval_sq = acc.agent_node_visits, acc.interval_sq
    r = position.size
    tn, m = arrivals(sim.arrive_at, order, rng, t_end)
    if m == 0:
        return 0
    sim.n_order[0] = m
    measured = tn > measure_from
    # A world with messages (patrol_cli.sim.world): the mail due, then each visit's news.
    comm = g.motion[COMM] != 0.0
    belief, mail, mail_ends = sim.belief, sim.mail, sim.mail_ends
    if comm:
        deliver(mail, mail_ends, belief, tn)
    cycle_phi = 0.0
    # The tallies in registers (as in kernel.run_segment): an int64[4]
    # array for them costs an allocation per cycle, the batch's largest overhead.
    worst, n_intervals = acc.worst[0], acc.interval_count[0]
    interval_sum, interval_max = acc.interval_sum[0], acc.interval_max[0]
    for i in range(m):
        a = order[i]
        v = position[a]
        last = last_visit[v]
        phi = tn - last
        if measured:
            lo = last if last > measure_from else measure_from
            node_integral[v] += series(lo + 1, tn - 1, last)
            if phi > 0:
                if tn - 1 > measure_from and tn - 1 - last > worst:
                    worst = tn - 1 - last
                n_intervals += 1
                interval_sum += phi
                interval_sq[0] += float(phi) * float(phi)
                if phi > interval_max:
                    interval_max = phi
            node_visits[v] += 1
            agent_node_visits[a, v] += 1
        last_visit[v] = tn
        if comm:  # the idleness the agent believes it finds, then its news to the others
            phi = tn - belief[a, v]
            belief[a, v] = tn
            send(sim.arrive_at, position, sim.origin, belief, mail, mail_ends, g.reach,
                 sim.comm_rng, np.int64(g.motion[DELAY]), g.motion[LOSS],
                 np.int64(g.motion[DWELL]), a, v, tn)  # fmt: skip
        if on_visit is not None:  # pruned when compiled for None
            on_visit(g, sim, ss, a, v, phi, tn)
        found[a] = phi
        reward = priority[v] * phi
        if reward_model == WONDERFUL_LIFE and phi > 0:
            # Every other agent is arriving now or in transit (position is its target), or
            # parked (out of the patrol).
            for b in range(r):
                if b != a and position[b] == v and sim.arrive_at[b] != PARKED:
                    reward *= 1.0 - wlu_penalty
                    break
        if reward_model == TEAM:
            cycle_phi += reward
        elif gamma == 1.0:  # 1.0 ** k == 1.0: spare the power
            pending[a] += reward
        else:
            pending[a] += gamma ** (tn - depart_at[a]) * reward
    if reward_model == TEAM and cycle_phi > 0:
        for b in range(r):
            pending[b] += cycle_phi if gamma == 1.0 else gamma ** (tn - depart_at[b]) * cycle_phi
    acc.worst[0], acc.interval_count[0] = worst, n_intervals
    acc.interval_sum[0], acc.interval_max[0] = interval_sum, interval_max
    sim.t[0] = tn
    if measured:
        acc.decisions[0] += m
    return m


@njit(cache=True, inline="always")
def depart_one(g, sim, agent, k, t):
    """Send ``agent`` along CSR edge ``k``, decided at cycle ``t`` (``run_segment``'s departure)."""
    arrive = leave(g, sim, agent, k, t)
    sim.origin[agent] = sim.position[agent]
    sim.edge[agent] = k
    sim.position[agent] = g.neighbors[k]
    sim.depart_at[agent] = t
    sim.arrive_at[agent] = arrive


@njit(cache=True)
def depart(g, sim, agent, k):
    """Send ``agent`` along CSR edge ``k`` at the current cycle (``run_segment``'s departure)."""
    depart_one(g, sim, agent, k, sim.t[0])


@njit(cache=True)
def open_totals(sim, acc, t, measure_from):
    """The window's idleness integral and worst idleness as if it were closed at cycle ``t``.

    Same sums as :func:`patrol_cli.sim.kernel.close_window`, without touching ``acc``.
    """
    integral = np.int64(0)
    for v in range(acc.node_integral.size):
        integral += acc.node_integral[v]
    worst = acc.worst[0]
    if t <= measure_from:
        return integral, worst
    last_visit = sim.last_visit
    for v in range(last_visit.size):
        last = last_visit[v]
        lo = last if last > measure_from else measure_from
        integral += series(lo + 1, t, last)
        if t - last > worst:
            worst = t - last
    return integral, worst


# -- one environment step, compiled: the PettingZoo env and the batch share these ----------

BBLA, GBLA, FULL = 0, 1, 2


@njit(cache=True, inline="always")
def illegal_action(g, sim, actions):
    """The first deciding agent whose ``actions[agent]`` is no out-edge index of its node, or -1."""
    order, position, offsets = sim.order, sim.position, g.offsets
    for i in range(sim.n_order[0]):
        a = order[i]
        v = position[a]
        if actions[a] < 0 or actions[a] >= offsets[v + 1] - offsets[v]:
            return a
    return -1


@njit(cache=True, inline="always")
def depart_all(g, sim, actions, pending):
    """Send every deciding agent along out-edge ``actions[agent]`` of its node (legal ones)."""
    order, position, offsets, t = sim.order, sim.position, g.offsets, sim.t[0]
    for i in range(sim.n_order[0]):
        a = order[i]
        depart_one(g, sim, a, offsets[position[a]] + actions[a], t)
        pending[a] = 0.0


@njit(cache=True, inline="always")
def advance(
    g, sim, rng, acc, t_end, reward_model, gamma, wlu_penalty, pending, found, deciding, priority
):
    """:func:`next_cycle` without a strategy, then the episode's end: True once it is over.

    On return ``deciding`` marks the agents that must decide now; at the end the
    clock stands at ``t_end`` and the window is closed.
    """
    m = next_cycle(
        None,
        g,
        sim,
        None,
        rng,
        acc,
        0,
        t_end,
        reward_model,
        gamma,
        wlu_penalty,
        pending,
        found,
        priority,
    )
    for a in range(deciding.size):
        deciding[a] = False
    if m == 0:
        sim.n_order[0] = 0  # nobody visited: sim.order[:n_order] lists this cycle's visitors
    if m == 0 or sim.t[0] >= t_end:
        sim.t[0] = t_end
        close_window(sim, acc, t_end, 0)
        return True
    order = sim.order
    for i in range(m):
        deciding[order[i]] = True
    return False


@njit(cache=True, inline="always")
def paper_features(offsets, neighbors, position, origin, edge, arrive_at, known, t, d, out):
    """Santana et al. §4.4 features (i)-(v) of every agent, relative to ``position``.

    ``out`` is ``int64[r, 4]`` (BBLA, (i)-(iv)) or ``int64[r, 5]`` (GBLA, with (v)
    the bitmask of neighbours another agent in transit is heading to). ``known`` is
    the last visits the agents know: ``int64[1, n]``, the shared ones, or ``int64[r,
    n]``, each agent's own belief (a world with messages, :mod:`patrol_cli.sim.world`).
    """
    r = position.size
    with_intentions = out.shape[1] > 4
    own = known.shape[0] > 1
    heading = np.zeros(known.shape[1], np.int64)  # agents in transit to each node
    if with_intentions:
        for b in range(r):
            if t < arrive_at[b] < PARKED:  # a parked agent is heading nowhere
                heading[position[b]] += 1
    for a in range(r):
        v = position[a]
        lo = offsets[v]
        deg = offsets[v + 1] - lo
        came_from = d  # (ii) "none" before the first move
        if edge[a] >= 0:
            for i in range(deg):
                if neighbors[lo + i] == origin[a]:
                    came_from = i
                    break
        best = 0
        worst = 0
        # Idleness t - last_visit is highest where last_visit is lowest.
        row = a if own else 0
        best_last = worst_last = known[row, neighbors[lo]]
        for i in range(1, deg):
            last = known[row, neighbors[lo + i]]
            if last < best_last:
                best, best_last = i, last
            if last > worst_last:
                worst, worst_last = i, last
        out[a, 0] = v
        out[a, 1] = came_from
        out[a, 2] = best
        out[a, 3] = worst
        if with_intentions:
            intentions = 0
            mine = position[a] if arrive_at[a] > t else -1  # a's own target is not "other"
            for i in range(deg):
                u = neighbors[lo + i]
                if heading[u] - (1 if u == mine else 0) > 0:
                    intentions |= 1 << i
            out[a, 4] = intentions


@njit(cache=True, inline="always")
def full_observation(sim, t, scale, high, out):
    """Every agent's ``full`` observation: idleness x ``scale`` (capped), positions, targets.

    Row ``a``: every node's ``min((t - last_visit) * scale, high)`` (of its own belief
    in a world with messages), then every agent's node (where it stands, or the node
    it left) and target, from ``a`` on.
    """
    n = sim.last_visit.size
    r = sim.position.size
    known = sim.belief if sim.belief.shape[0] > 1 else sim.last_visit.reshape(1, n)
    for a in range(r):
        row = a if known.shape[0] > 1 else 0
        for v in range(n):
            x = (t - known[row, v]) * scale
            out[a, v] = np.float32(x if x < high else high)
        for j in range(r):
            b = (a + j) % r
            out[a, n + j] = sim.origin[b] if sim.arrive_at[b] > t else sim.position[b]
            out[a, n + r + j] = sim.position[b]


@njit(cache=True, inline="always")
def observe(
    g,
    sim,
    acc,
    closed,
    mode,
    d,
    scale,
    high,
    pending,
    deciding,
    features,
    full,
    mask,
    rewards,
    duration,
    average,
    worst_out,
    graph,
):
    """Fill one environment's step outputs in place (the arrays of the caller).

    Args:
        g: The kernel graph.
        sim: The simulator state.
        acc: The episode's accumulators.
        closed: The episode is over: every reward accrued is paid, the window is closed.
        mode: ``BBLA``, ``GBLA`` (into ``features``) or ``FULL`` (into ``full``).
        d: The map's maximum degree (the no-op action).
        scale: ``full``: the idleness normalisation (eq. 1).
        high: ``full``: the cap of a normalised idleness.
        pending: Every agent's reward accrued since its last decision.
        deciding: The agents that must decide now.
        features: ``int64[r, 4 or 5]``, the BBLA / GBLA observations.
        full: ``float32[r, nodes + 2 r]``, the ``full`` observations.
        mask: ``int8[r, d + 1]``: legal out-edges of deciding agents, else the no-op.
        rewards: ``float64[r]``: what each deciding agent accrued since its decision.
        duration: ``int64[r]``: cycles since each agent's last decision.
        average: ``float64[1]``: the average idleness of the elapsed cycles;
        worst_out: ``int64[1]``: their worst idleness;
        graph: ``float64[1]``: the current mean node idleness.
    """
    t = sim.t[0]
    if mode == FULL:
        full_observation(sim, t, scale, high, full)
    else:
        n = sim.last_visit.size
        paper_features(
            g.offsets,
            g.neighbors,
            sim.position,
            sim.origin,
            sim.edge,
            sim.arrive_at,
            sim.belief if sim.belief.shape[0] > 1 else sim.last_visit.reshape(1, n),
            t,
            d,
            features,
        )
    # Arrays out of their records once: a field read in a loop costs a reference count.
    position, depart_at, last_visit = sim.position, sim.depart_at, sim.last_visit
    offsets, node_integral = g.offsets, acc.node_integral
    r = position.size
    for a in range(r):
        if deciding[a]:
            v = position[a]
            degree = offsets[v + 1] - offsets[v]
            for i in range(d + 1):
                mask[a, i] = 1 if i < degree else 0
        else:
            for i in range(d):
                mask[a, i] = 0
            mask[a, d] = 1
        rewards[a] = pending[a] if deciding[a] or closed else 0.0
        duration[a] = t - depart_at[a]
    # The window's integral and worst idleness as if closed now (open_totals), and
    # the current idleness, in one pass over the nodes.
    n = last_visit.size
    integral = np.int64(0)
    idle = np.int64(0)
    worst = acc.worst[0]
    for v in range(n):
        integral += node_integral[v]
        last = last_visit[v]
        idle += t - last
        if not closed and t > 0:
            integral += series(last + 1, t, last)
            if t - last > worst:
                worst = t - last
    average[0] = integral / (n * t) if t > 0 else 0.0
    worst_out[0] = worst
    graph[0] = idle / n


@njit(cache=True)
def env_step(
    g,
    sim,
    rng,
    acc,
    actions,
    t_end,
    reward_model,
    gamma,
    wlu_penalty,
    pending,
    found,
    deciding,
    mode,
    d,
    scale,
    high,
    features,
    full,
    mask,
    rewards,
    duration,
    average,
    worst,
    graph,
    priority,
):
    """One semi-Markov step of one environment: departures, the next arrival cycle, outputs.

    Returns:
        ``-1`` when some deciding agent's action is illegal (nothing changed; see
        :func:`illegal_action`), else 1 when the episode is over, 0 when not.
    """
    if illegal_action(g, sim, actions) >= 0:
        return -1
    depart_all(g, sim, actions, pending)
    over = advance(
        g,
        sim,
        rng,
        acc,
        t_end,
        reward_model,
        gamma,
        wlu_penalty,
        pending,
        found,
        deciding,
        priority,
    )
    observe(
        g,
        sim,
        acc,
        over,
        mode,
        d,
        scale,
        high,
        pending,
        deciding,
        features,
        full,
        mask,
        rewards,
        duration,
        average,
        worst,
        graph,
    )
    return 1 if over else 0


@njit(cache=True)
def env_start(
    g,
    sim,
    rng,
    acc,
    t_end,
    reward_model,
    gamma,
    wlu_penalty,
    pending,
    found,
    deciding,
    mode,
    d,
    scale,
    high,
    features,
    full,
    mask,
    rewards,
    duration,
    average,
    worst,
    graph,
    priority,
):
    """The next arrival cycle, then the outputs.

    Cycle 0 of an episode whose start is set, or the rest of a step whose departures
    (and events) were made outside.

    Returns 1 when the episode is over (nobody arrives by ``t_end``), else 0.
    """
    over = advance(
        g,
        sim,
        rng,
        acc,
        t_end,
        reward_model,
        gamma,
        wlu_penalty,
        pending,
        found,
        deciding,
        priority,
    )
    observe(
        g,
        sim,
        acc,
        over,
        mode,
        d,
        scale,
        high,
        pending,
        deciding,
        features,
        full,
        mask,
        rewards,
        duration,
        average,
        worst,
        graph,
    )
    return 1 if over else 0


# -- a segment decided outside the loop, with the runner's accumulators ----------------------


@njit(cache=True)
def visit_phase(g, sim, rng, acc, nacc, t_end, measure_from, found):
    """The next arrival cycle at or before ``t_end`` of :func:`kernel.event_loop`, its visits.

    The cycle's agents go to ``sim.order[:m]`` in its seeded order, their visits are
    accounted into ``acc`` and ``nacc`` exactly as the event loop does, and
    ``found[a]`` gets the idleness each arriving agent finds (its belief of it in a
    world with messages). The caller decides for ``sim.order[:m]`` and sends them
    with :func:`depart_order`; at the segment's end it calls :func:`end_segment`.
    Returns ``m``; 0 when no arrival is due by ``t_end`` (nothing changed).
    """
    position, order, last_visit = sim.position, sim.order, sim.last_visit
    tn, m = arrivals(sim.arrive_at, order, rng, t_end)
    if m == 0:
        return 0
    sim.n_order[0] = m
    measured = tn > measure_from
    comm = g.motion[COMM] != 0.0
    if comm:
        deliver(sim.mail, sim.mail_ends, sim.belief, tn)
    for i in range(m):
        a = order[i]
        v = position[a]
        last = last_visit[v]
        phi = tn - last
        if measured:
            lo = last if last > measure_from else measure_from
            acc.node_integral[v] += series(lo + 1, tn - 1, last)
            if phi > 0:
                if tn - 1 > measure_from:
                    if tn - 1 - last > acc.worst[0]:
                        acc.worst[0] = tn - 1 - last
                    if tn - 1 - last > nacc.node_worst[v]:
                        nacc.node_worst[v] = tn - 1 - last
                acc.interval_count[0] += 1
                acc.interval_sum[0] += phi
                acc.interval_sq[0] += float(phi) * float(phi)
                if phi > acc.interval_max[0]:
                    acc.interval_max[0] = phi
                nacc.node_interval_sum[v] += phi
                nacc.node_interval_sq[v] += float(phi) * float(phi)
                if phi > nacc.node_interval_max[v]:
                    nacc.node_interval_max[v] = phi
            acc.node_visits[v] += 1
            acc.agent_node_visits[a, v] += 1
        last_visit[v] = tn
        if comm:
            phi = tn - sim.belief[a, v]
            sim.belief[a, v] = tn
            send(sim.arrive_at, position, sim.origin, sim.belief, sim.mail, sim.mail_ends,
                 g.reach, sim.comm_rng, np.int64(g.motion[DELAY]), g.motion[LOSS],
                 np.int64(g.motion[DWELL]), a, v, tn)  # fmt: skip
        found[a] = phi
    sim.t[0] = tn
    if measured:
        acc.decisions[0] += m
    return m


@njit(cache=True)
def depart_order(g, sim, ks):
    """Send the cycle's deciding agents ``sim.order[i]`` along CSR edge ``ks[i]``, in order."""
    t = sim.t[0]
    for i in range(sim.n_order[0]):
        depart_one(g, sim, sim.order[i], ks[i], t)


@njit(cache=True)
def end_segment(g, sim, acc, nacc, t_end, measure_from):
    """The segment's end as the event loop ends it: the clock, the mail, the open tails."""
    sim.t[0] = t_end
    if g.motion[COMM] != 0.0:
        deliver(sim.mail, sim.mail_ends, sim.belief, t_end)
    close_window(sim, acc, t_end, measure_from)
    close_nodes(sim, nacc, t_end, measure_from)
