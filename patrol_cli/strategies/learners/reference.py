"""Plain-Python twins of the compiled hooks: the reference loop, slow and obviously correct.

Each twin computes what its kernel in :mod:`.kernel` computes, draw for draw, on the
same :class:`~.layout.LearnerState` (the tests run both and compare every array).
The equations: ``docs/learners.md``.
"""

from __future__ import annotations

from patrol_cli.sim.state import PARKED
from patrol_cli.strategies.learners.layout import (
    ADJACENT,
    ALPHA_OFFSET,
    ALPHA_SCALE,
    AT_NODE,
    AVERAGE,
    BITS,
    CAME,
    CAME_INDEX,
    CAME_ON,
    COORDINATION,
    COUNT_MAX,
    DEPART,
    EPSILON,
    EXTRA,
    IN_NEIGHBORS,
    IN_OFFSETS,
    INTENT,
    LEARNING,
    LEVEL_RATE,
    LEVELS,
    MESSAGES,
    NODE,
    OBJECTIVE,
    ONE_BITS,
    POOL_ROW,
    PREV,
    Q_OFFSET,
    REWARD,
    RHO_KEEP,
    S_OFFSET,
    USED,
    WLU_KEEP,
    WLU_SAME_CYCLE,
    X_AGENTS,
    level_base,
)
from patrol_cli.strategies.learners.params import TEAM, WONDERFUL_LIFE, learning_rate

# --- plain-Python twins (the reference loop) ---------------------------------------------


def on_visit_py(g, sim, ss, agent, node, phi, t) -> None:
    """Reference twin of :func:`on_visit`."""
    r = ss.n_agents
    intent = ss.segment(INTENT, sim.last_visit.size)
    if sim.edge[agent] >= 0:
        intent[node] -= 1
    if phi == 0:
        return
    model = int(ss.cfg[REWARD])
    returns, discount = ss.returns, ss.discount
    weight = float(ss.priority[node])
    if model == TEAM:
        for b in range(r):
            if sim.arrive_at[b] < PARKED:  # parked slots (issue #13) are not in the team
                returns[b] += discount[t - sim.depart_at[b]] * phi * weight
        return
    keep = 1.0
    if model == WONDERFUL_LIFE:
        if ss.cfg[WLU_SAME_CYCLE]:
            rivals = [b for b in range(r) if b != agent and sim.arrive_at[b] == t
                      and sim.position[b] == node]
        else:
            rivals = [1] if intent[node] > 0 else []
        if rivals:
            keep = float(ss.floats[WLU_KEEP])
    returns[agent] += discount[t - sim.depart_at[agent]] * phi * keep * weight


def _announced_py(g, ss, row_nodes: list[int]) -> int:
    intent = ss.segment(INTENT, g.offsets.size - 1)
    return sum(1 << i for i, u in enumerate(row_nodes) if intent[u] > 0)


def observe_py(g, sim, ss, agent: int, t: int, intentions: bool) -> tuple[int, int]:
    """The agent's state at its node: ``(node-local state index, first Q entry of the state)``."""
    v = int(sim.position[agent])
    row_nodes = [int(x) for x in g.neighbors[g.offsets[v] : g.offsets[v + 1]]]
    k = len(row_nodes)
    e = int(sim.edge[agent])
    origin = int(sim.origin[agent])
    came = row_nodes.index(origin) if e >= 0 and origin in row_nodes else k  # k: "none"
    if not ss.cfg[CAME_ON]:
        came = 0  # came: false, the feature is dropped
    idleness = [t - int(sim.last_visit[u]) for u in row_nodes]
    levels = int(ss.cfg[LEVELS])
    announced = _announced_py(g, ss, row_nodes)
    if levels:
        rate = float(ss.floats[int(ss.cfg[EXTRA]) + LEVEL_RATE])
        radix = level_base(levels, intentions)
        digits = [levels if intentions and announced >> i & 1
                  else idleness_level(x, rate, levels) for i, x in enumerate(idleness)]
        local = came * radix**k + sum(dg * radix**i for i, dg in enumerate(digits))
    else:
        hi = idleness.index(max(idleness))  # first index on ties
        lo = idleness.index(min(idleness))
        local = (came * k + hi) * k + lo
        if intentions:
            local = local * 2**k + announced
    q_offset = ss.segment(Q_OFFSET, sim.last_visit.size)
    return local, int(q_offset[v]) + local * k


def state_entries_py(ss, agent: int, v: int, local: int, row: int, k: int) -> list:
    """Where each of the state's ``k`` entries is stored (flat indices, or ``None``).

    :meth:`LearnerState.flat`'s indices; ``None`` for an entry a compact table does
    not store (its Q and n are 0). Full layout: ``agent·n_q + row + i``. Compact: a
    whole row's, a one-action slot's one entry, or none.
    """
    r, n_q = ss.layout
    if not ss.compact:
        return [agent * n_q + row + i for i in range(k)]
    at = int(ss.slots[agent, int(ss.segment(S_OFFSET, v + 1)[v]) + local])
    if at > 0:
        return [at - 1 + i for i in range(k)]
    if at < 0:
        bits = int(ss.cfg[ONE_BITS])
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
    state = int(ss.segment(S_OFFSET, v + 1)[v]) + local
    used = ss.segment(USED, r + 1)
    bits = int(ss.cfg[ONE_BITS])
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
    p = int(ss.segment(PREV, ss.n_agents)[agent])
    return p if ss.compact else agent * ss.layout[1] + p


def open_actions_py(g, ss, agent_node: int) -> list[int]:
    """The actions whose edge is not blocked (issue #13)."""
    lo, hi = int(g.offsets[agent_node]), int(g.offsets[agent_node + 1])
    return [i for i in range(hi - lo) if ss.edge_open[lo + i] != 0.0]


def available_py(g, ss, agent_node: int) -> list[int]:
    """The actions the greedy choice may take.

    The open ones, or (avoid_announced) the open unannounced ones (all open ones when
    every one is announced).
    """
    row_nodes = [int(x) for x in g.neighbors[g.offsets[agent_node] : g.offsets[agent_node + 1]]]
    opened = open_actions_py(g, ss, agent_node)
    if not ss.cfg[COORDINATION]:
        return opened
    announced = _announced_py(g, ss, row_nodes)
    free = [i for i in opened if not announced >> i & 1]
    return free or opened


def _decide_py(g, sim, ss, rng, agent, t, intentions: bool) -> int:
    u, v_draw = rng.random(), rng.random()
    n, r = sim.last_visit.size, ss.n_agents
    v = int(sim.position[agent])
    base = int(g.offsets[v])
    k = int(g.offsets[v + 1]) - base
    local, row = observe_py(g, sim, ss, agent, t, intentions)
    entries = state_entries_py(ss, agent, v, local, row, k)
    avail = available_py(g, ss, v)
    (q, visits), cfg = ss.flat(), ss.cfg

    def value(i: int) -> float:
        return 0.0 if entries[i] is None else float(q[entries[i]])

    prev = ss.segment(PREV, r)
    p = prev_flat_py(ss, agent) if prev[agent] >= 0 else -1
    x = int(cfg[EXTRA])
    average = int(cfg[OBJECTIVE]) == AVERAGE
    if cfg[LEARNING] and p >= 0:
        d = t - int(sim.depart_at[agent])
        best = max(value(i) for i in avail)
        reward = float(ss.returns[agent])
        target = reward + float(ss.discount[d]) * best
        if average:
            target -= float(ss.rho[agent]) * d
        nv = int(visits[p])
        alpha = learning_rate(float(nv), float(ss.floats[ALPHA_OFFSET]),
                              float(ss.floats[ALPHA_SCALE]))
        q[p] = q_update(float(q[p]), target, alpha)
        visits[p] = min(nv + 1, COUNT_MAX)
        if average and ss.floats[x + X_AGENTS + 3 * r + agent] != 0.0:
            keep = float(ss.floats[x + RHO_KEEP])
            sums = x + X_AGENTS + agent + r, x + X_AGENTS + agent + 2 * r
            ss.floats[sums[0]] = float(ss.floats[sums[0]]) * keep + reward
            ss.floats[sums[1]] = float(ss.floats[sums[1]]) * keep + d
            ss.rho[agent] = ss.floats[sums[0]] / ss.floats[sums[1]]
    explore = float(u) < float(ss.floats[EPSILON])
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
    ss.segment(DEPART, r)[agent] = t
    ss.segment(CAME, r)[agent] = ss.segment(CAME_INDEX, g.neighbors.size)[e]
    ss.segment(NODE, r)[agent] = w
    ss.returns[agent] = 0.0
    if average:
        ss.floats[x + X_AGENTS + 3 * r + agent] = 0.0 if explore else 1.0
    ss.segment(INTENT, n)[w] += 1
    if intentions or cfg[COORDINATION]:
        if cfg[ADJACENT]:
            at_node = ss.segment(AT_NODE, n)
            at_node[v] -= 1
            at_node[w] += 1
            sources = ss.segment(IN_NEIGHBORS, g.neighbors.size)[
                ss.segment(IN_OFFSETS, n + 1)[w] : ss.segment(IN_OFFSETS, n + 1)[w + 1]]
            cfg[MESSAGES] += int(at_node[sources].sum())
        else:
            cfg[MESSAGES] += r - 1
    return e


def decide_bbla_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide_bbla`."""
    return _decide_py(g, sim, ss, rng, agent, t, False)


def decide_gbla_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide_gbla`."""
    return _decide_py(g, sim, ss, rng, agent, t, bool(ss.cfg[BITS]))


def idleness_level(idleness: int, rate: float, levels: int) -> int:
    """``min(L - 1, floor(idleness · (L - 1) / S))``: ``L - 1`` levels below ``S``, then overdue."""
    return min(levels - 1, int(idleness * rate))


def q_update(q: float, target: float, alpha: float) -> float:
    """Eq. (3): ``Q + alpha (target - Q)``, ``target = R + gamma^d max Q(s', .)``."""
    return q + alpha * (target - q)

