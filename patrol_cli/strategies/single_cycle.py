r"""Single Cycle (``sc``, Chevaleyre 2004): every agent on one closed walk, evenly spaced.

The walk is :func:`patrol_cli.strategies.paths.single_cycle_walk`: a TSP tour of the
shortest-path metric closure, each leg expanded into its shortest path, so it may
pass a node more than once. Its length C (cycles) is fixed per (map, weights, speed) and
the open graph: a blocked or reopened edge re-plans it (below).

Placement. With a phase φ drawn once from the run's generator (``randint(C)``),
agent a's place on the walk at t = 0 is ``p_a = (φ + ⌊a·C/r⌋) mod C`` cycles from
the walk's start. Where ``p_a`` falls inside an edge (or between nodes), the agent
starts at the nearest walk node ahead of it, at walk time ``q_a ≥ p_a``, and waits
there ``w_a = q_a − p_a`` cycles before the run starts: its first arrival (the visit
of its start node) is at cycle ``w_a`` instead of 0 (``sim.arrive_at[a] = w_a``).
From then on each agent moves along the walk, always in the same direction, exactly
as if it had been at ``p_a`` at t = 0, so the spacing ⌊C/r⌋ or ⌈C/r⌉ is kept for
ever. Between events agents never wait after their first arrival.

Re-spacing after an event. After every structural event (an edge blocked
or reopened, agents removed or added) the r agents patrolling now are spaced evenly
again, for the new r (and the new walk), with the same device as at t = 0: waits.

1. *Join.* On a blocked or reopened edge the walk is recomputed on the open graph
   (length C) and every active agent a joins it at the first pass ``j_a`` of its
   node ``v_a = sim.position[a]`` (the node it is heading for); an added agent joins
   at the first pass of its node; after agents are removed or added, the others keep
   their next step ``j_a`` (which may be a later pass of ``v_a``). The agent reaches
   ``v_a`` at its pending arrival ``T_a = sim.arrive_at[a]`` (``> t``, the event's
   cycle). Its next step is then ``j_a``. With ``s_j`` the walk
   time of step j, the agent moves exactly as if it had been at walk place
   ``x_a = (s_{j_a} − T_a) mod C`` at cycle 0 (its *virtual place*).
2. *Slots.* Even spacing is virtual places ``(λ + o_i) mod C`` for slots
   ``i = 0 … r−1``, ``o_i = ⌊i·C/r⌋`` (the gaps of the t = 0 placement), and some λ.
3. *Waits.* An agent can only be held back: waiting w cycles (its arrival at
   ``v_a`` moved from ``T_a`` to ``T_a + w``, it finishes its edge later; the visit is
   made on arrival, as always) moves its virtual place to ``x_a − w``. Agent a on slot
   i waits ``w_a = (x_a − λ − o_i) mod C``, in ``[0, C)``.
4. *Rule.* λ and the assignment of agents to slots minimise the total wait ``Σ w_a``;
   among the minima, the smallest largest wait, then the lowest leader id, then the
   lowest leader slot. The minimum is found among the *order-keeping* assignments: the
   agents sorted by virtual place (ties by id), a leader ℓ on slot s waits 0
   (``λ = x_ℓ − o_s``), and the agents after it in that order take slots s+1, s+2, …
   (mod r). Some agent of a minimum waits 0 (otherwise moving λ up by one lowers every
   wait), so λ is one of these ``x_ℓ − o_s``; that an order-keeping assignment is among
   the minima is checked by the tests against a brute force over every λ and every
   permutation on small cases. Several structural events in one cycle re-space one after
   the other, each on top of the previous one's waits: the spacing at the end is even,
   but its total wait is not the least for the combined change.

After the longest wait (< C cycles) the agents are ⌊C/r⌋ or ⌈C/r⌉ apart along the walk
for ever, exactly as after the t = 0 placement; on a ring of n unit edges every node's
visit interval is then ⌈n/r⌉ at most. The re-planning (walk, join, waits) runs in
Python between two segments of the loop, inside the run's timed wall time. ``wait``
adds up every agent's waits (at t = 0 and at every re-spacing).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from patrol_cli.sim.state import randint
from patrol_cli.sim.strategy import Change, NoParams, Setup, Strategy
from patrol_cli.strategies import paths


class SingleCycleState(NamedTuple):
    """The walk and every agent's place on it."""

    walk_nodes: np.ndarray  # int64[L]: step i leaves walk_nodes[i] ...
    walk_edges: np.ndarray  # int64[L]: ... by CSR edge walk_edges[i]
    cursor: np.ndarray  # int64[r]: the agent's next step
    wait: np.ndarray  # int64[r]: cycles waited (before the first arrival, at re-spacings)
    tour_cycles: np.ndarray  # int64[1]: C


def walk_times(g, edges) -> np.ndarray:
    """``s_j``: the walk time of step j (``s_0 = 0``; the last entry is the length C)."""
    return np.concatenate([[0], np.cumsum(g.travel[edges])])


def prepare(setup: Setup) -> SingleCycleState:
    """Place the agents evenly on the walk (overrides the spec's start positions)."""
    g, sim = setup.g, setup.sim
    nodes, edges = paths.single_cycle_walk(g.offsets, g.neighbors, g.travel)
    at = walk_times(g, edges)
    c = int(at[-1])
    r = setup.n_active  # slots of agents added later by events are not placed
    phase = randint(setup.rng, c)
    cursor = np.zeros(setup.n_agents, np.int64)
    wait = np.zeros(setup.n_agents, np.int64)
    for a in range(r):
        p = (phase + a * c // r) % c
        j = int(np.searchsorted(at[:-1], p, side="left"))  # first step at or after p
        q = int(at[j])
        if j == edges.size:  # past the last node: the walk's start, one lap on
            j = 0
        cursor[a] = j
        wait[a] = q - p
        sim.position[a] = sim.origin[a] = nodes[j]
        sim.arrive_at[a] = q - p
    return SingleCycleState(
        walk_nodes=np.array(nodes),
        walk_edges=np.array(edges),
        cursor=cursor,
        wait=wait,
        tour_cycles=np.array([c], np.int64),
    )


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """The walk's next edge."""
    cursor = ss.cursor
    edges = ss.walk_edges
    j = cursor[agent]
    cursor[agent] = j + 1 if j + 1 < edges.size else 0
    return edges[j]


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    j = int(ss.cursor[agent])
    ss.cursor[agent] = (j + 1) % len(ss.walk_edges)
    return int(ss.walk_edges[j])


def join(ss: SingleCycleState, sim, agents) -> None:
    """Each of ``agents`` takes its next step from the walk's first pass through its node."""
    first_pass = {}
    for j in range(ss.walk_nodes.size - 1, -1, -1):  # backwards: the first pass wins
        first_pass[int(ss.walk_nodes[j])] = j
    for a in agents:
        ss.cursor[a] = first_pass[int(sim.position[a])]


def respace_waits(x: np.ndarray, ids: np.ndarray, c: int) -> np.ndarray:
    """The waits of the re-spacing rule (module docstring, step 4), one per agent.

    Args:
        x: ``int64[r]``: every agent's virtual place on the walk, in ``[0, c)``.
        ids: ``int64[r]``: the agents' ids (ties of places and of leaders).
        c: The walk's length C in cycles.

    Returns:
        ``int64[r]``: agent k waits ``w[k]`` cycles, in ``[0, c)``; afterwards the virtual
        places ``x − w`` are ``(λ + ⌊i·c/r⌋) mod c`` for the slots i, one agent each.
    """
    r = x.size
    order = np.lexsort((ids, x))  # by place, ties by id
    xs = x[order].astype(np.int64)
    slot_place = np.arange(r, dtype=np.int64) * c // r
    i = np.arange(r)
    best = None
    for k0 in range(r):  # the leader: the k0-th agent by place
        follower = xs[(k0 + i) % r] - xs[k0]  # int64[r]
        for s in range(r):  # the leader's slot
            w = (follower - (slot_place[(s + i) % r] - slot_place[s])) % c
            key = (int(w.sum()), int(w.max()), int(ids[order[k0]]), s)
            if best is None or key < best[0]:
                best = (key, k0, w)
    assert best is not None  # r >= 1: the loops ran
    _, k0, w = best
    out = np.empty(r, np.int64)
    out[order[(k0 + i) % r]] = w
    return out


def respace(ss: SingleCycleState, g, sim, active: np.ndarray) -> None:
    """Hold the active agents back so they are evenly spaced on the walk (module docstring).

    Every active agent must have joined the walk (``cursor`` at its node's pass; ``g``
    the graph whose CSR edges the walk lists); its pending arrival moves later by its
    wait.
    """
    ids = np.flatnonzero(active).astype(np.int64)
    c = int(ss.tour_cycles[0])
    at = walk_times(g, ss.walk_edges)
    x = (at[ss.cursor[ids]] - sim.arrive_at[ids]) % c
    w = respace_waits(x, ids, c)
    sim.arrive_at[ids] += w
    ss.wait[ids] += w


def replan(change: Change) -> SingleCycleState:
    """After an event: re-plan on the open graph and re-space (module docstring).

    On a blocked or reopened edge, the walk of the open graph, which every active agent
    joins; an added agent joins the walk; then, after every structural event, the active
    agents are held back until they are evenly spaced for their new number. A
    ``priority`` event changes nothing.
    """
    ss: SingleCycleState = change.ss  # type: ignore[assignment]
    if change.kind == "priority":
        return ss
    ss = rejoin(change)
    respace(ss, change.g, change.sim, change.active)
    return ss


def rejoin(change: Change) -> SingleCycleState:
    """The re-planning alone (``cgg``'s ``on_change``): the new walk, joined, no re-spacing.

    On a blocked or reopened edge every active agent joins the walk of the open graph
    at its node; an added agent joins the walk at its node; a removal changes nothing.
    """
    ss: SingleCycleState = change.ss  # type: ignore[assignment]
    if change.kind in ("block_edge", "open_edge"):
        g = change.g
        nodes, edges = paths.single_cycle_walk(g.offsets, g.neighbors, g.travel)
        ss = ss._replace(
            walk_nodes=np.array(nodes),
            walk_edges=np.array(edges),
            tour_cycles=np.array([int(np.sum(g.travel[edges]))], np.int64),
        )
        join(ss, change.sim, np.flatnonzero(change.active))
    elif change.kind == "add_agents":
        join(ss, change.sim, change.agents)
    return ss


def extra(ss: SingleCycleState) -> dict:
    """The walk's length in cycles and in steps."""
    return {"sc_tour_cycles": int(ss.tour_cycles[0]), "sc_tour_steps": int(ss.walk_edges.size)}


STRATEGY = Strategy(
    name="sc",
    messages=(),
    summary="Single Cycle: agents evenly spaced on one TSP closed walk",
    params=NoParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
    extra=extra,
    on_change=replan,
)
