"""The plain-Python reference loop: the same semantics, stepped cycle by cycle.

Slow and obviously correct: every cycle it handles that cycle's arrivals (visits,
then decisions, in the seeded order) and then sums every node's idleness
explicitly. It draws from the generator exactly as :mod:`patrol_cli.sim.kernel`
does, so on the same seed both must give identical states and metrics.
Strategies are given as their plain-Python ``on_visit_py`` and ``decide_py``.
"""

from __future__ import annotations

from collections.abc import Callable

from patrol_cli.sim.state import COMM, Acc, KGraph, NodeAcc, SimState, randint
from patrol_cli.sim.world import deliver_py, leave_py, send_py, swap_belief_py


def run_segment(
    on_visit: Callable,
    decide: Callable,
    g: KGraph,
    sim: SimState,
    ss: tuple,
    rng,
    acc: Acc,
    t_end: int,
    measure_from: int,
    nacc: NodeAcc,
) -> None:
    """Step every cycle in ``(sim.t, t_end]``; measure the cycles ``(measure_from, t_end]``."""
    n_agents = sim.position.size
    n_nodes = sim.last_visit.size
    comm = g.motion[COMM] != 0
    for c in range(int(sim.t[0]) + 1, t_end + 1):
        if comm:
            deliver_py(sim, c)
        order = [a for a in range(n_agents) if sim.arrive_at[a] == c]
        for i in range(len(order) - 1, 0, -1):
            j = randint(rng, i + 1)
            order[i], order[j] = order[j], order[i]
        if order:  # order/n_order describe the last cycle that had arrivals
            sim.order[: len(order)] = order
            sim.n_order[0] = len(order)
        measured = c > measure_from
        for a in order:
            v = int(sim.position[a])
            phi = c - int(sim.last_visit[v])
            if measured:
                acc.node_visits[v] += 1
                acc.agent_node_visits[a, v] += 1
                if phi > 0:
                    acc.interval_count[0] += 1
                    acc.interval_sum[0] += phi
                    acc.interval_sq[0] += float(phi) ** 2
                    acc.interval_max[0] = max(acc.interval_max[0], phi)
                    nacc.node_interval_sum[v] += phi
                    nacc.node_interval_sq[v] += float(phi) ** 2
                    nacc.node_interval_max[v] = max(nacc.node_interval_max[v], phi)
            sim.last_visit[v] = c
            if comm:
                seen = c - int(sim.belief[a, v])
                sim.belief[a, v] = c
                send_py(g, sim, a, v, c)
                on_visit(g, sim, ss, a, v, seen, c)
            else:
                on_visit(g, sim, ss, a, v, phi, c)
        sim.t[0] = c
        for a in order:
            if comm:
                swap_belief_py(sim, a)
            k = int(decide(g, sim, ss, rng, a, c))
            if comm:
                swap_belief_py(sim, a)
            assert g.offsets[sim.position[a]] <= k < g.offsets[sim.position[a] + 1]
            _, arrive = leave_py(g, sim, a, k, c)
            sim.origin[a] = sim.position[a]
            sim.edge[a] = k
            sim.position[a] = g.neighbors[k]
            sim.depart_at[a] = c
            sim.arrive_at[a] = arrive
        if measured:
            acc.decisions[0] += len(order)
            # The definition itself: each node's idleness at the end of cycle c.
            for v in range(n_nodes):
                idleness = c - int(sim.last_visit[v])
                acc.node_integral[v] += idleness
                acc.worst[0] = max(acc.worst[0], idleness)
                nacc.node_worst[v] = max(nacc.node_worst[v], idleness)
    sim.t[0] = t_end
