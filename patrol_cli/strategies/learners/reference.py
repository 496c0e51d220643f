"""Plain-Python twins of the compiled hooks: the reference loop, slow and obviously correct.

Each twin computes what its kernel in :mod:`.kernel` computes, draw for draw, on the
same :class:`~.layout.LearnerState` (the tests run both and compare every array).
The equations: ``docs/learners.md``.
"""

from __future__ import annotations

from patrol_cli.sim.state import PARKED
from patrol_cli.strategies.learners.layout import COUNT_MAX, POOL_ROW, level_base
from patrol_cli.strategies.learners.params import TEAM, WONDERFUL_LIFE, learning_rate


def on_visit_py(g, sim, ss, agent, node, phi, t) -> None:
    """Reference twin of :func:`.kernel.on_visit`."""
    r = ss.n_agents
    intent = ss.intent
    if sim.edge[agent] >= 0:
        intent[node] -= 1
    if phi == 0:
        return
    model = ss.reward_model
    returns, discount = ss.returns, ss.discount
    weight = float(ss.priority[node])
    if model == TEAM:
        for b in range(r):
            if sim.arrive_at[b] < PARKED:  # parked slots (removed agents) are not in the team
                returns[b] += discount[t - sim.depart_at[b]] * phi * weight
        return
    keep = 1.0
    if model == WONDERFUL_LIFE:
        if ss.wlu_same_cycle:
            rivals = [
                b
                for b in range(r)
                if b != agent and sim.arrive_at[b] == t and sim.position[b] == node
            ]
        else:
            rivals = [1] if intent[node] > 0 else []
        if rivals:
            keep = ss.wlu_keep
    returns[agent] += discount[t - sim.depart_at[agent]] * phi * keep * weight


def _announced_py(g, ss, row_nodes: list[int]) -> int:
    intent = ss.intent
    return sum(1 << i for i, u in enumerate(row_nodes) if intent[u] > 0)


def observe_py(g, sim, ss, agent: int, t: int, intentions: bool) -> tuple[int, int]:
    """The agent's state at its node: ``(node-local state index, first Q entry of the state)``."""
    v = int(sim.position[agent])
    row_nodes = [int(x) for x in g.neighbors[g.offsets[v] : g.offsets[v + 1]]]
    k = len(row_nodes)
    e = int(sim.edge[agent])
    origin = int(sim.origin[agent])
    came = row_nodes.index(origin) if e >= 0 and origin in row_nodes else k  # k: "none"
    if not ss.came_on:
        came = 0  # came: false, the feature is dropped
    idleness = [t - int(sim.last_visit[u]) for u in row_nodes]
    levels = ss.levels
    announced = _announced_py(g, ss, row_nodes)
    if levels:
        rate = ss.level_rate
        radix = level_base(levels, intentions)
        digits = [
            levels if intentions and announced >> i & 1 else idleness_level(x, rate, levels)
            for i, x in enumerate(idleness)
        ]
        local = came * radix**k + sum(dg * radix**i for i, dg in enumerate(digits))
    else:
        hi = idleness.index(max(idleness))  # first index on ties
        lo = idleness.index(min(idleness))
        local = (came * k + hi) * k + lo
        if intentions:
            local = local * 2**k + announced
    return local, int(ss.q_offset[v]) + local * k


def state_entries_py(ss, agent: int, v: int, local: int, row: int, k: int) -> list:
    """Where each of the state's ``k`` entries is stored (flat indices, or ``None``).

    :meth:`LearnerState.flat`'s indices; ``None`` for an entry a compact table does
    not store (its Q and n are 0). Full layout: ``agent·n_q + row + i``. Compact: a
    whole row's, a one-action slot's one entry, or none.
    """
    r, n_q = ss.layout
    if not ss.compact:
        return [agent * n_q + row + i for i in range(k)]
    at = int(ss.slots[agent, int(ss.s_offset[v]) + local])
    if at > 0:
        return [at - 1 + i for i in range(k)]
    if at < 0:
        bits = ss.one_bits
        code = -at - 1
        return [code >> bits if i == code % (1 << bits) else None for i in range(k)]
    return [None] * k


def store_py(ss, agent: int, v: int, local: int, k: int, entries: list, a: int) -> int:
    """The flat index of action ``a``'s entry, stored now if it was not (kernel: ``_store``).

    A state not stored gets ``a``'s entry alone (a one-action slot, when they are used);
    a second action, or any without one-action slots, gets the pool's next ``k`` free
    entries (not straddling two pool rows), the one-action entry moved into them.
    """
    if entries[a] is not None:
        return entries[a]
    r = ss.n_agents
    state = int(ss.s_offset[v]) + local
    used = ss.used
    bits = ss.one_bits
    fill = int(used[r])
    stored = [i for i, e in enumerate(entries) if e is not None]
    if not stored and bits:
        ss.slots[agent, state] = -((fill << bits) | a) - 1
        used[r] = fill + 1
        used[agent] += 1
        return fill
    if fill % POOL_ROW + k > POOL_ROW:  # the state would straddle two pool rows
        fill += POOL_ROW - fill % POOL_ROW
    ss.slots[agent, state] = fill + 1
    used[r] = fill + k
    used[agent] += k
    q, visits = ss.flat()
    for i in stored:  # the one-action entry, moved
        q[fill + i], visits[fill + i] = q[entries[i]], visits[entries[i]]
        q[entries[i]], visits[entries[i]] = 0.0, 0
    return fill + a


def prev_flat_py(ss, agent: int) -> int:
    """The flat index (:meth:`LearnerState.flat`) of the agent's action in progress."""
    p = int(ss.prev[agent])
    return p if ss.compact else agent * ss.layout[1] + p


def open_actions_py(g, ss, agent_node: int) -> list[int]:
    """The actions whose edge is not blocked."""
    lo, hi = int(g.offsets[agent_node]), int(g.offsets[agent_node + 1])
    return [i for i in range(hi - lo) if ss.edge_open[lo + i] != 0.0]


def available_py(g, ss, agent_node: int) -> list[int]:
    """The actions the greedy choice may take.

    The open ones, or (avoid_announced) the open unannounced ones (all open ones when
    every one is announced).
    """
    row_nodes = [int(x) for x in g.neighbors[g.offsets[agent_node] : g.offsets[agent_node + 1]]]
    opened = open_actions_py(g, ss, agent_node)
    if not ss.coordinate:
        return opened
    announced = _announced_py(g, ss, row_nodes)
    free = [i for i in opened if not announced >> i & 1]
    return free or opened


def _decide_py(g, sim, ss, rng, agent, t, intentions: bool) -> int:
    u, v_draw = rng.random(), rng.random()
    r = ss.n_agents
    v = int(sim.position[agent])
    base = int(g.offsets[v])
    k = int(g.offsets[v + 1]) - base
    local, row = observe_py(g, sim, ss, agent, t, intentions)
    entries = state_entries_py(ss, agent, v, local, row, k)
    avail = available_py(g, ss, v)
    q, visits = ss.flat()

    def value(i: int) -> float:
        return 0.0 if entries[i] is None else float(q[entries[i]])

    prev = ss.prev
    p = prev_flat_py(ss, agent) if prev[agent] >= 0 else -1
    average = ss.average
    if ss.learning and p >= 0:
        d = t - int(sim.depart_at[agent])
        best = max(value(i) for i in avail)
        reward = float(ss.returns[agent])
        target = reward + float(ss.discount[d]) * best
        if average:
            target -= float(ss.rho[agent]) * d
        nv = int(visits[p])
        alpha = learning_rate(float(nv), ss.alpha_offset, ss.alpha_scale)
        q[p] = q_update(float(q[p]), target, alpha)
        visits[p] = min(nv + 1, COUNT_MAX)
        if average and ss.greedy[agent] != 0.0:
            # rho over greedy actions only (SMART): reward sum / time sum.
            keep = ss.rho_keep
            reward_sums, time_sums = ss.reward_sums, ss.time_sums
            reward_sums[agent] = float(reward_sums[agent]) * keep + reward
            time_sums[agent] = float(time_sums[agent]) * keep + d
            ss.rho[agent] = reward_sums[agent] / time_sums[agent]
    explore = float(u) < ss.epsilon
    if explore:
        candidates = open_actions_py(g, ss, v)
    else:
        top = max(value(i) for i in avail)
        candidates = [i for i in avail if value(i) == top]
    a = candidates[min(int(v_draw * len(candidates)), len(candidates) - 1)]
    e = base + a
    w = int(g.neighbors[e])
    stored = store_py(ss, agent, v, local, k, entries, a)
    prev[agent] = stored - (0 if ss.compact else agent * ss.layout[1])
    ss.depart[agent] = t
    ss.came[agent] = ss.came_index[e]
    ss.node[agent] = w
    ss.returns[agent] = 0.0
    if average:
        ss.greedy[agent] = 0.0 if explore else 1.0
    ss.intent[w] += 1
    if intentions or ss.coordinate:
        if ss.adjacent:
            at_node, in_offsets = ss.at_node, ss.in_offsets
            at_node[v] -= 1
            at_node[w] += 1
            sources = ss.in_neighbors[in_offsets[w] : in_offsets[w + 1]]
            ss.add_messages(int(at_node[sources].sum()))
        else:
            ss.add_messages(r - 1)
    return e


def decide_bbla_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`.kernel.decide_bbla`."""
    return _decide_py(g, sim, ss, rng, agent, t, False)


def decide_gbla_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`.kernel.decide_gbla`."""
    return _decide_py(g, sim, ss, rng, agent, t, ss.intentions)


def idleness_level(idleness: int, rate: float, levels: int) -> int:
    """``min(L - 1, floor(idleness · (L - 1) / S))``: ``L - 1`` levels below ``S``, then overdue."""
    return min(levels - 1, int(idleness * rate))


def q_update(q: float, target: float, alpha: float) -> float:
    """Eq. (3): ``Q + alpha (target - Q)``, ``target = R + gamma^d max Q(s', .)``."""
    return q + alpha * (target - q)
