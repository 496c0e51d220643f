"""The learners' tables in the state layout, whatever the storage (full or compact).

Q and n(s, a) read and written by entry ``q_offset[v] + local·k + a`` of each agent
(:class:`~.layout.LearnerState`): dense copies, sparse rows for the policy and
checkpoint files, the greedy ranks a saved policy holds, loading and copying tables,
and the run's extra columns.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from patrol_cli.errors import PatrolError
from patrol_cli.strategies.learners.layout import COUNT_MAX, POOL_ROW, LearnerState
from patrol_cli.strategies.learners.reference import state_entries_py


def stored_entries(ss: LearnerState, agent: int) -> tuple[np.ndarray, np.ndarray]:
    """``(entries, stored)``: the agent's entries in the state layout, and where they are stored.

    ``stored`` is a flat index of :meth:`LearnerState.flat`: ``agent·n_q + entry`` for a
    full table (every entry), the pool's for a compact one (the stored states' entries).
    """
    r, n_q = ss.layout
    if not ss.compact:
        every = np.arange(n_q, dtype=np.int64)
        return every, every + agent * n_q
    state, at, one, first, k = _stored_states(ss, agent)
    # A whole row's k entries; a one-action slot's one.
    size = np.where(one < 0, k, 1)
    which = np.repeat(np.arange(state.size), size)
    step = np.arange(which.size) - np.repeat(np.cumsum(size) - size, size)
    step = np.where(one[which] < 0, step, one[which])
    return first[which] + step, np.where(one[which] < 0, at[which] + step, at[which])


def _stored_states(ss: LearnerState, agent: int) -> tuple[np.ndarray, ...]:
    """A compact table's stored states of the agent: ``(state, at, one, first, k)``.

    ``at``: the flat pool index of the state's first entry (whole row, ``one`` -1) or
    of its one stored entry, action ``one`` (a one-action slot); ``first``: the state's
    first entry in the state layout; ``k``: its actions.
    """
    s_offset, q_offset, degree = ss.s_offset, ss.q_offset, ss.degree
    state = np.flatnonzero(ss.slots[agent]).astype(np.int64)
    slot = ss.slots[agent, state].astype(np.int64)
    bits = ss.one_bits
    code = -slot - 1
    at = np.where(slot > 0, slot - 1, code >> bits)
    one = np.where(slot > 0, -1, code & ((1 << bits) - 1))
    v = np.searchsorted(s_offset, state, side="right") - 1
    k = degree[v].astype(np.int64)
    return state, at, one, q_offset[v] + (state - s_offset[v]) * k, k


def state_q(ss: LearnerState, agent: int, v: int, local: int) -> np.ndarray:
    """The agent's Q of node ``v``'s state ``local`` (its ``k`` actions), whatever the storage."""
    offsets = ss.offsets
    k = int(offsets[v + 1] - offsets[v])
    row = int(ss.q_offset[v]) + local * k
    flat_q = ss.flat()[0]
    return np.array(
        [
            0.0 if e is None else float(flat_q[e])
            for e in state_entries_py(ss, agent, v, local, row, k)
        ]
    )


def dense_tables(ss: LearnerState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Copies of Q, n(s, a) (``float64[r, n_q]``) and ``prev``, in the state layout.

    ``prev``: the entries of the actions in progress. Whole tables: for tests and
    small runs.
    """
    r = ss.n_agents
    prev = ss.prev.copy()
    if not ss.compact:
        return ss.q.copy(), ss.visits.astype(np.float64), prev
    q, visits = np.zeros(ss.layout), np.zeros(ss.layout)
    flat_q, flat_n = ss.flat()
    for a in range(r):
        entries, stored = stored_entries(ss, a)
        q[a, entries] = flat_q[stored]
        visits[a, entries] = flat_n[stored]
        if prev[a] >= 0:
            prev[a] = entries[np.flatnonzero(stored == prev[a])[0]]
    return q, visits, prev


def sparse_row(ss: LearnerState, agent: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(entries, values)``: the agent's non-zero ``q`` or ``visits``, in the state layout.

    ``entries`` ascending (what ``np.flatnonzero`` of the agent's row of a full
    table would give), without a dense copy; ``values`` of the table's type.
    """
    table = ss.flat()[0 if name == "q" else 1]
    if not ss.compact:
        n_q = ss.layout[1]
        values = table[agent * n_q : (agent + 1) * n_q]
        keep = np.flatnonzero(values)
        return keep, values[keep]
    entries, stored = stored_entries(ss, agent)
    order = np.argsort(entries, kind="stable")
    entries, stored = entries[order], stored[order]
    values = table[stored]
    keep = np.flatnonzero(values)
    return entries[keep], values[keep]


def _ranks_of_states(x: np.ndarray) -> np.ndarray:
    """``x``: ``(states, k)`` Q values; each action's rank in its state (smaller Q: lower)."""
    return (x[:, None, :] < x[:, :, None]).sum(axis=2)


def rank_rows(ss: LearnerState) -> Callable[[int], tuple[np.ndarray, np.ndarray]]:
    """``row(agent) -> (entries, ranks)``: the agent's non-zero ranks, in the state layout.

    ``rank(s, a)`` is the number of actions of ``s`` whose Q is smaller than
    ``Q(s, a)``: within a state it is a strictly increasing function of Q (a smaller
    Q, a smaller rank; equal Q, equal rank). A greedy choice reads nothing else of Q
    than which available action is largest and which tie with it — over every action,
    over the open ones (blocked edges) or over the unannounced ones
    (``avoid_announced``) — so a table of ranks in place of Q makes the same choices,
    the same ties and therefore the same seeded tie-breaks. It cannot learn on: the
    update reads Q's values. ``entries`` ascending; ranks as ``uint8`` (``uint16`` when
    a node has more than 256 neighbours). One agent at a time: a compact table's
    ranks are taken over its stored states only (an unstored state's are all 0).
    """
    r, n_q = ss.layout
    q_offset = ss.q_offset.astype(np.int64)
    degree = ss.degree
    dtype = np.uint8 if degree.max(initial=0) <= 256 else np.uint16
    ends = np.append(q_offset[1:], n_q)
    flat_q = ss.flat()[0]
    # Full tables: the entries of every node with k actions, one state a row.
    groups = (
        []
        if ss.compact
        else [
            np.concatenate(
                [np.arange(q_offset[v], ends[v]) for v in np.flatnonzero(degree == k)]
            ).reshape(-1, int(k))
            for k in np.unique(degree[degree > 0])
        ]
    )

    def row(agent: int) -> tuple[np.ndarray, np.ndarray]:
        if not ss.compact:
            q = ss.q[agent]
            rank = np.zeros(n_q, dtype)
            for idx in groups:
                rank[idx] = _ranks_of_states(q[idx])
            keep = np.flatnonzero(rank)
            return keep, rank[keep]
        # Compact: a whole row's k entries are consecutive in the pool, from slots - 1;
        # a one-action slot's state is 0 but at its one action.
        state, at, one, first, k = _stored_states(ss, agent)
        entries, ranks = [], []
        for kk in np.unique(k):
            sel = k == kk
            step = np.arange(int(kk))
            whole = one[sel] < 0
            x = np.zeros((int(sel.sum()), int(kk)))
            x[whole] = flat_q[at[sel][whole][:, None] + step]
            x[~whole, one[sel][~whole]] = flat_q[at[sel][~whole]]
            ranks.append(_ranks_of_states(x).astype(dtype).reshape(-1))
            entries.append((first[sel][:, None] + step).reshape(-1))
        e = np.concatenate(entries) if entries else np.zeros(0, np.int64)
        rk = np.concatenate(ranks) if ranks else np.zeros(0, dtype)
        order = np.argsort(e, kind="stable")
        e, rk = e[order], rk[order]
        keep = np.flatnonzero(rk)
        return e[keep], rk[keep]

    return row


def rank_tables(ss: LearnerState) -> tuple[np.ndarray, np.ndarray]:
    """``(flat, ranks)`` of every agent (:func:`rank_rows`), ``flat = agent·n_q + entry``."""
    n_q = ss.layout[1]
    row = rank_rows(ss)
    parts = [row(a) for a in range(ss.n_agents)]
    return (
        np.concatenate([e + a * n_q for a, (e, _) in enumerate(parts)]).astype(np.int64),
        np.concatenate([rk for _, rk in parts]),
    )


def load_sparse_tables(
    ss: LearnerState,
    q_row: Callable[[int], tuple[np.ndarray, np.ndarray]],
    visits_row: Callable[[int], tuple[np.ndarray, np.ndarray]],
) -> None:
    """Replace every agent's Q and n(s, a) with the non-zero entries given, agent by agent.

    ``q_row(agent)``, ``visits_row(agent)``: ``(entries, values)`` in the agent's state
    layout (:func:`sparse_row`'s form); the visit counts are whole numbers.
    """
    r, n_q = ss.layout
    flat_q, flat_n = ss.flat()
    if not ss.compact:
        ss.q[...] = 0.0
        ss.visits[...] = 0
        for a in range(r):
            for table, (e, values) in ((flat_q, q_row(a)), (flat_n, visits_row(a))):
                table[a * n_q + np.asarray(e, np.int64)] = _checked(values, table.dtype)
        return
    s_offset, q_offset, degree = ss.s_offset, ss.q_offset, ss.degree
    used = ss.used
    bits = ss.one_bits
    _clear_compact(ss)

    def locate(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The state and the action of each entry ``e`` of the state layout."""
        v = np.searchsorted(q_offset, e, side="right") - 1
        local, action = np.divmod(e - q_offset[v], degree[v])
        return s_offset[v] + local, action

    for a in range(r):
        (eq, values_q), (ev, values_v) = q_row(a), visits_row(a)
        eq, ev = np.asarray(eq, np.int64), np.asarray(ev, np.int64)
        # A state one entry of which is given is stored as that entry alone (a
        # one-action slot, when they are used), as the kernel stores one action tried.
        state_g, action_g = locate(np.union1d(eq, ev))
        states = np.unique(state_g)  # ascending: stored in state order
        k = degree[np.searchsorted(s_offset, states, side="right") - 1].astype(np.int64)
        which = np.searchsorted(states, state_g)
        one = (np.bincount(which, minlength=states.size) == 1) & (bits != 0)
        action_one = np.zeros(states.size, np.int64)
        action_one[which] = action_g
        size = np.where(one, 1, k)
        places = np.zeros(0, np.int64)
        if states.size:
            places = _pool_places(int(used[r]), size)
            ss.slots[a, states] = np.where(one, -((places << bits) | action_one) - 1, places + 1)
            used[a] = int(size.sum())
            used[r] = int(places[-1] + size[-1])
        for e, values, table in ((eq, values_q, flat_q), (ev, values_v, flat_n)):
            st, action = locate(e)
            i = np.searchsorted(states, st)
            table[np.where(one[i], places[i], places[i] + action)] = _checked(values, table.dtype)


def _checked(values: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """``values`` as ``dtype``; visit counts must be whole numbers in uint32's range."""
    if dtype == np.float64:
        return values
    values = np.asarray(values)
    counts = values.astype(dtype)
    if not np.array_equal(counts, values):
        raise PatrolError(f"visit counts must be whole numbers from 0 to {COUNT_MAX}")
    return counts


def _pool_places(fill: int, k: np.ndarray) -> np.ndarray:
    """Pool indices of states of ``k`` entries each, given in order from ``fill``.

    The kernel's rule (:func:`.kernel._store`): a state that would straddle two pool rows
    starts the next row instead.
    """
    k = np.asarray(k, np.int64)
    start = fill + np.cumsum(k) - k
    i = 0
    while True:  # once per pool row at most
        cross = np.flatnonzero(start[i:] // POOL_ROW != (start[i:] + k[i:] - 1) // POOL_ROW)
        if not cross.size:
            return start
        j = i + int(cross[0])
        start[j:] += POOL_ROW - start[j] % POOL_ROW
        i = j + 1


def _clear_compact(ss: LearnerState) -> None:
    """Zero a compact table without touching the pages never used.

    Writing zeros would make them resident.
    """
    r = ss.n_agents
    used = ss.used
    flat_q, flat_n = ss.flat()
    flat_q[: int(used[r])] = 0.0
    flat_n[: int(used[r])] = 0
    for a in range(r):
        ss.slots[a, np.flatnonzero(ss.slots[a])] = 0
    used[...] = 0


def copy_tables(src: LearnerState, dst: LearnerState) -> None:
    """``dst``'s Q and n(s, a) become ``src``'s (same map, population and storage)."""
    if src.q.shape != dst.q.shape or src.slots.shape != dst.slots.shape:
        raise PatrolError(f"tables {src.q.shape} and {dst.q.shape} differ")
    r = src.n_agents
    if not src.compact:
        dst.q[...] = src.q
        dst.visits[...] = src.visits
        return
    _clear_compact(dst)
    used = src.used
    top = int(used[r])  # the pool's entries in use: the rest is zeros on both sides
    for s_flat, d_flat in zip(src.flat(), dst.flat(), strict=True):
        d_flat[:top] = s_flat[:top]
    for a in range(r):
        stored = np.flatnonzero(src.slots[a])
        dst.slots[a, stored] = src.slots[a, stored]
    dst.used[...] = used


def extra(ss: LearnerState) -> dict:
    """Table sizes, how much of them was reached, and the messages sent."""
    r, n_q = ss.layout
    visits = ss.flat()[1]
    top = int(ss.used[r]) if ss.compact else visits.size
    out = {
        "states": ss.n_states,
        "state_actions": int(n_q),
        "state_actions_visited": round(float(np.count_nonzero(visits[:top])) / r, 1),
        "messages": ss.messages,
    }
    if ss.average:
        out["rho_mean"] = round(float(np.mean(ss.rho)), 6)  # the agents' reward-rate estimates
    return out
