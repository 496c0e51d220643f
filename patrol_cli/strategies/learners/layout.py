"""The learners' state layout: the one module that knows where everything is stored.

:class:`LearnerState` packs the Q-tables, visit counts, actions in progress,
announcements, map and settings into a few arrays (the compiled hooks read them by
the slot constants below, which numba folds in); every other reader uses its named
views. Also here: the size of the state space (§4.4's features, Santana et al. 2004),
building the state for a run (``prepare_*``) and updating it after an event
(``on_change``). The model: ``docs/learners.md``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from patrol_cli.errors import PatrolError
from patrol_cli.maps.graph import Graph
from patrol_cli.sim.strategy import Change, Setup
from patrol_cli.strategies.learners.params import (
    REWARD_PRESETS,
    REWARDS,
    LearnerParams,
    cycle_gamma,
    discount_table,
    level_scale_cycles,
)

#: Neighbours a node may have under intention bits or coordination (bits of an int64).
MAX_MASK_DEGREE = 62

# Segments of LearnerState.ints: slot i of the header holds where segment i starts.
PREV, DEPART, CAME, NODE, INTENT, AT_NODE, Q_OFFSET, OFFSETS, NEIGHBORS, CAME_INDEX = range(10)
IN_OFFSETS, IN_NEIGHBORS, CFG, DISCOUNT = range(10, 14)
S_OFFSET, USED = range(14, 16)  # compact tables: first state of each node; pool entries in use
_HEADER = 16
# Slots of the CFG segment.
LEARNING, REWARD, ADJACENT, MESSAGES, STATES, AGENTS, WLU_SAME_CYCLE = range(7)
OBJECTIVE, LEVELS, COORDINATION, EXTRA, BITS, COMPACT, CAME_ON, ENTRIES = range(7, 15)
ONE_BITS = 15  # compact tables: bits of the action in a one-action slot (0: none are used)
_CFG_SLOTS = 16
#: Bytes of one (state, action) entry: Q as float64, n(s, a) as uint32.
ENTRY_BYTES = 12
#: Tables larger than this (bytes, all agents) are stored compact: only visited states.
#: GBLA on Map B at 25 agents (28 MB) runs faster direct; GBLA on Map A at 2 agents
#: (41 MB) is as fast compact and 50 MB smaller (measured, docs/performance.md).
COMPACT_ABOVE = 36 * 2**20
#: ... unless every agent's table is at most this (bytes) and all of them at most
#: :data:`DIRECT_MAX`: an agent then meets a large part of its small table, which
#: compact storage barely shrinks, and pays its slot read at every decision (GBLA on a
#: 5x10 grid at 25 agents, 41 MB: 1.6 MB an agent, 1.4x faster direct, 20 MB more).
DIRECT_AGENT_MAX = 2 * 2**20
DIRECT_MAX = 64 * 2**20
#: Tables larger than this (bytes, all agents in the state layout; the L3 cache of the
#: machine measured, 32 MB) are read ahead: at a cycle's first decision the lines every
#: decider of the cycle will read are asked for together (``kernel._look_ahead``). In
#: smaller tables the lines are in the caches and the look-ahead only costs (BBLA -5 %).
LOOK_AHEAD_ABOVE = 32 * 2**20
#: A compact pool row holds ``2**POOL_SHIFT`` entries (8 MB of Q, 4 MB of n).
POOL_SHIFT = 20
POOL_ROW = 1 << POOL_SHIFT
#: n(s, a) is uint32 and stops at this count (4.3e9 updates of one entry: an agent decides
#: at most once a cycle, so only a learner trained that many cycles over its phases gets
#: there; alpha's schedule then stays at its value, which is below 1e-9 by then).
COUNT_MAX = 2**32 - 1
AVERAGE = 1  # cfg[OBJECTIVE]: 0 discounted, 1 average (SMDP R-learning)
AVOID_ANNOUNCED = 1  # cfg[COORDINATION]: 0 none, 1 avoid_announced
# Slots of the EXTRA block of LearnerState.floats (at cfg[EXTRA]): the level rate, the
# rho memory, then per agent rho, its reward and time sums, and the greedy flag.
LEVEL_RATE, RHO_KEEP, X_AGENTS = range(3)
# Fixed slots of LearnerState.floats; the agents' returns follow, then the discount table.
EPSILON, ALPHA_OFFSET, ALPHA_SCALE, WLU_KEEP, RETURN = range(5)


# Where the events block of ``floats`` lies (it follows the EXTRA block): every node's
# priority, every CSR edge's open flag, the number of blocked edges. The compiled hooks
# and LearnerState's views both ask these, so each position is computed one way.


@njit(cache=True, inline="always")
def priority_at(ints):
    """Index in ``floats`` of node 0's priority: the events block's first slot."""
    cfg = ints[CFG]
    return ints[cfg + EXTRA] + X_AGENTS + 4 * ints[cfg + AGENTS]


@njit(cache=True, inline="always")
def edge_open_at(ints, n):
    """Index in ``floats`` of CSR edge 0's open flag (after the ``n`` nodes' priorities)."""
    return priority_at(ints) + n


@njit(cache=True, inline="always")
def blocked_at(ints, n):
    """Index in ``floats`` of the blocked-edge count: after the ``offsets[n]`` edges' flags."""
    return edge_open_at(ints, n) + ints[ints[OFFSETS] + n]


class LearnerState(NamedTuple):
    """Q-tables, visit counts, the actions in progress and the announced intentions.

    Packed into three arrays because every record field a compiled hook reads
    costs numba an atomic reference-count update that it cannot always prune
    (measured: ~10 ns a field, against a ~100 ns budget per decision). The compiled
    hooks read the arrays by this module's slot constants; everything else reads
    the named views below. The layout:

    * ``q``: ``float64[r, n_q]``, ``Q(s,a)`` for entry ``i = q_offset[v] + local·k + a``
      of each agent (the state layout), and ``visits``: ``uint32[r, n_q]``, ``n(s,a)``
      (the updates so far; whole numbers, exact as float64 when read). A table of
      more than :data:`COMPACT_ABOVE` bytes is stored *compact* instead
      (``cfg[COMPACT]``): one *pool* of entries, ``q`` and ``visits`` of shape
      ``[rows, POOL_ROW]``, shared by the agents, filled in the order of first use.
      The first action an agent takes in a state gets the pool's next entry alone, a
      *one-action slot*: ``slots[agent, s_offset[v] + local]`` is ``-(i << b | a) - 1``
      for entry ``i`` and action ``a`` (``b = cfg[ONE_BITS]`` bits; the state's other
      Q and n are 0). A second action gets the state the next ``k`` free entries (a
      whole row, never straddling two pool rows; the one entry moves into it, its
      old place zeroed), and ``slots`` is then the flat index of the row's first
      entry + 1; 0 is a state never stored, all its Q and n 0. (Most states an agent
      meets on Map A have only one action tried in a training.) A pool too large
      for one-action slots in an ``int32`` (``cfg[ONE_BITS] = 0``) gives whole rows
      at the first action. The arrays
      are reserved at full size but only the entries in use are ever touched, so
      the memory in use grows with the states visited (numpy's zeroed allocation
      maps untouched pages to nothing), from one fill front rather than one per
      agent (each front rounds up to a 2 MB huge page);
      :func:`~patrol_cli.strategies.learners.tables.dense_tables` gives either
      storage in the state layout;
    * ``ints``: a header of segment starts, then the segments ``prev`` (entry of the
      action in progress, -1 before the first decision), ``depart`` (its start
      cycle), ``came`` (the came-from index at the node it is heading for),
      ``node`` (its node or target; these four mirror the simulator state so the
      hooks read no other record), ``intent`` (agents announcing each node),
      ``at_node`` (agents on or heading for each node), ``q_offset``, the CSR
      ``offsets``/``neighbors``, ``came_index`` (for CSR edge ``u->v``, ``u``'s index
      in ``v``'s row, or ``deg v``), the reverse CSR, and ``cfg`` (learning on/off,
      reward model, adjacent broadcast, messages sent, states, agents, WLU reading,
      objective, levels, coordination, EXTRA, intention bits, compact storage,
      came-from feature, the entries of one agent's layout, one-action bits), then
      ``s_offset`` (first state of each node) and ``used`` (entries of each agent's
      states in the compact pool, then the pool's fill: its next free flat index);
    * ``floats``: epsilon, alpha_offset, alpha_scale, ``1 - wlu_penalty``, the
      agents' discounted returns ``R`` so far, then the discount table
      (``gamma^d``, or ``gamma`` for ``discount: mdp``), then the EXTRA block (level
      rate, rho memory, 4 per-agent blocks), then the events block: every node's
      priority, every CSR edge's open flag (1.0 open, 0.0 blocked) and the number of
      blocked edges;
    * ``slots``: ``int32[r, states]`` for compact tables (above), ``int32[r, 0]`` otherwise.
    """

    q: np.ndarray
    visits: np.ndarray
    ints: np.ndarray
    floats: np.ndarray
    slots: np.ndarray

    def segment(self, which: int, size: int) -> np.ndarray:
        """A view of one ``ints`` segment (``PREV``, ``INTENT``, ...: this module's slots)."""
        start = int(self.ints[which])
        return self.ints[start : start + size]

    # --- sizes and settings (the cfg segment) ---

    @property
    def cfg(self) -> np.ndarray:
        """The settings segment (``LEARNING``, ``REWARD``, ...: this module's slots)."""
        return self.segment(CFG, _CFG_SLOTS)

    @property
    def n_agents(self) -> int:
        """Population size."""
        return int(self.cfg[AGENTS])

    @property
    def n_nodes(self) -> int:
        """Nodes of the map."""
        return int(self.ints[OFFSETS]) - int(self.ints[Q_OFFSET])  # Q_OFFSET has n entries

    @property
    def n_edges(self) -> int:
        """CSR edges of the map (directed), ``offsets[n]``."""
        return int(self.offsets[-1])

    @property
    def n_states(self) -> int:
        """States of one agent's table."""
        return int(self.cfg[STATES])

    @property
    def layout(self) -> tuple[int, int]:
        """``(r, n_q)``: the shape of every agent's table in the state layout."""
        return self.n_agents, int(self.cfg[ENTRIES])

    @property
    def compact(self) -> bool:
        """True when only visited states are stored (``q``, ``visits``: the shared pool)."""
        return bool(self.cfg[COMPACT])

    @property
    def one_bits(self) -> int:
        """Compact tables: bits of the action in a one-action slot (0: none are used)."""
        return int(self.cfg[ONE_BITS])

    @property
    def learning(self) -> bool:
        """True when the hooks update Q and n(s, a) (training; off for evaluation)."""
        return bool(self.cfg[LEARNING])

    def set_learning(self, on: bool) -> None:
        """Turn the Q and n(s, a) updates on (training) or off (evaluation)."""
        self.cfg[LEARNING] = int(on)

    @property
    def reward_model(self) -> int:
        """The reward model, an index of :data:`~.params.REWARDS`."""
        return int(self.cfg[REWARD])

    @property
    def wlu_same_cycle(self) -> bool:
        """WLU's competitors: the same cycle's arrivals (``wlu: same_cycle``), else announced."""
        return bool(self.cfg[WLU_SAME_CYCLE])

    @property
    def adjacent(self) -> bool:
        """Announcements go only to adjacent agents (``broadcast: adjacent``)."""
        return bool(self.cfg[ADJACENT])

    @property
    def messages(self) -> int:
        """Announcements heard so far (``messages``)."""
        return int(self.cfg[MESSAGES])

    def add_messages(self, count: int) -> None:
        """Count ``count`` more announcements heard."""
        self.cfg[MESSAGES] += count

    @property
    def average(self) -> bool:
        """``objective: average`` (SMDP R-learning) rather than discounted."""
        return int(self.cfg[OBJECTIVE]) == AVERAGE

    @property
    def levels(self) -> int:
        """``state: levels``: idleness levels per neighbour; 0 for the paper's state."""
        return int(self.cfg[LEVELS])

    @property
    def coordinate(self) -> bool:
        """``coordination: avoid_announced``."""
        return int(self.cfg[COORDINATION]) == AVOID_ANNOUNCED

    @property
    def intentions(self) -> bool:
        """The announced-neighbour bits are part of the state (GBLA's feature (v))."""
        return bool(self.cfg[BITS])

    @property
    def came_on(self) -> bool:
        """Feature (ii), the came-from edge, is part of the state (``came: true``)."""
        return bool(self.cfg[CAME_ON])

    # --- the agents' actions, the announcements and the map (ints segments) ---

    @property
    def prev(self) -> np.ndarray:
        """``int64[r]``: each agent's entry of its action in progress (-1: none yet).

        Full tables: the entry in the agent's state layout; compact: the pool's flat index.
        """
        return self.segment(PREV, self.n_agents)

    @property
    def depart(self) -> np.ndarray:
        """``int64[r]``: the cycle each agent's action in progress started."""
        return self.segment(DEPART, self.n_agents)

    @property
    def came(self) -> np.ndarray:
        """``int64[r]``: each agent's came-from index at the node it is heading for."""
        return self.segment(CAME, self.n_agents)

    @property
    def node(self) -> np.ndarray:
        """``int64[r]``: each agent's node, or the target it is heading for."""
        return self.segment(NODE, self.n_agents)

    @property
    def intent(self) -> np.ndarray:
        """``int64[n]``: how many agents have announced each node as their target."""
        return self.segment(INTENT, self.n_nodes)

    @property
    def at_node(self) -> np.ndarray:
        """``int64[n]``: how many agents stand on, or head for, each node."""
        return self.segment(AT_NODE, self.n_nodes)

    @property
    def q_offset(self) -> np.ndarray:
        """``int64[n]``: each node's first entry in the state layout."""
        return self.segment(Q_OFFSET, self.n_nodes)

    @property
    def s_offset(self) -> np.ndarray:
        """``int64[n + 1]``: each node's first state (compact tables' ``slots`` columns)."""
        return self.segment(S_OFFSET, self.n_nodes + 1)

    @property
    def offsets(self) -> np.ndarray:
        """``int64[n + 1]``: the map's CSR row offsets."""
        return self.segment(OFFSETS, self.n_nodes + 1)

    @property
    def degree(self) -> np.ndarray:
        """``int64[n]``: each node's neighbours, i.e. its actions (a new array)."""
        return np.diff(self.offsets)

    @property
    def came_index(self) -> np.ndarray:
        """``int64[m]``: for CSR edge ``u->v``, ``u``'s index in ``v``'s row (none: ``deg v``)."""
        return self.segment(CAME_INDEX, self.n_edges)

    @property
    def in_offsets(self) -> np.ndarray:
        """``int64[n + 1]``: the reverse CSR's row offsets (the edges into each node)."""
        return self.segment(IN_OFFSETS, self.n_nodes + 1)

    @property
    def in_neighbors(self) -> np.ndarray:
        """``int64[m]``: the reverse CSR's sources."""
        return self.segment(IN_NEIGHBORS, self.n_edges)

    @property
    def used(self) -> np.ndarray:
        """``int64[r + 1]``: compact tables: each agent's entries in the pool, then its fill."""
        return self.segment(USED, self.n_agents + 1)

    # --- the learning schedule, returns and estimates (floats) ---

    @property
    def epsilon(self) -> float:
        """The exploration probability of epsilon-greedy (0 in evaluation)."""
        return float(self.floats[EPSILON])

    def set_epsilon(self, epsilon: float) -> None:
        """Explore with probability ``epsilon`` from now on."""
        self.floats[EPSILON] = epsilon

    @property
    def alpha_offset(self) -> float:
        """Table 1's ``alpha = 1 / (alpha_offset + n / alpha_scale)``."""
        return float(self.floats[ALPHA_OFFSET])

    @property
    def alpha_scale(self) -> float:
        """Table 1's ``alpha = 1 / (alpha_offset + n / alpha_scale)``."""
        return float(self.floats[ALPHA_SCALE])

    @property
    def wlu_keep(self) -> float:
        """``1 - wlu_penalty``: what WLU keeps of a contested reward."""
        return float(self.floats[WLU_KEEP])

    @property
    def returns(self) -> np.ndarray:
        """``float64[r]``: the discounted return of each agent's action in progress."""
        return self.floats[RETURN : RETURN + self.n_agents]

    @property
    def discount(self) -> np.ndarray:
        """The discount of a reward ``d`` cycles after the decision, by ``d``."""
        return self.floats[int(self.ints[DISCOUNT]) : int(self.cfg[EXTRA])]  # EXTRA follows

    @property
    def level_rate(self) -> float:
        """``state: levels``: ``(L - 1) / S``, levels per cycle of idleness."""
        return float(self.floats[int(self.cfg[EXTRA]) + LEVEL_RATE])

    @property
    def rho_keep(self) -> float:
        """``1 - rho_forget``: what rho's reward and time sums keep at each greedy step."""
        return float(self.floats[int(self.cfg[EXTRA]) + RHO_KEEP])

    def _per_agent(self, block: int) -> np.ndarray:
        x = int(self.cfg[EXTRA]) + X_AGENTS + block * self.n_agents
        return self.floats[x : x + self.n_agents]

    @property
    def rho(self) -> np.ndarray:
        """``float64[r]``: each agent's reward-rate estimate (``objective: average``)."""
        return self._per_agent(0)

    @property
    def reward_sums(self) -> np.ndarray:
        """``float64[r]``: each agent's (forgetting) sum of its greedy actions' returns."""
        return self._per_agent(1)

    @property
    def time_sums(self) -> np.ndarray:
        """``float64[r]``: each agent's (forgetting) sum of greedy actions' durations."""
        return self._per_agent(2)

    @property
    def greedy(self) -> np.ndarray:
        """``float64[r]``: 1.0 when the agent's action in progress was greedy, 0.0 explored."""
        return self._per_agent(3)

    # --- events: priorities and blocked edges (floats) ---

    @property
    def events(self) -> np.ndarray:
        """``float64[n + m + 1]``: :attr:`priority`, :attr:`edge_open`, then :attr:`blocked`."""
        return self.floats[priority_at(self.ints) : blocked_at(self.ints, self.n_nodes) + 1]

    @property
    def priority(self) -> np.ndarray:
        """``float64[n]``: the node priorities the reward is weighted by."""
        x = priority_at(self.ints)
        return self.floats[x : x + self.n_nodes]

    @property
    def edge_open(self) -> np.ndarray:
        """``float64[m]``: each CSR edge's open flag (1.0 open, 0.0 blocked)."""
        n = self.n_nodes
        return self.floats[edge_open_at(self.ints, n) : blocked_at(self.ints, n)]

    @property
    def blocked(self) -> np.ndarray:
        """``float64[1]`` view: how many CSR edges are blocked (0: no mask is computed)."""
        x = blocked_at(self.ints, self.n_nodes)
        return self.floats[x : x + 1]

    def flat(self) -> tuple[np.ndarray, np.ndarray]:
        """``q``, ``visits`` as 1-D views, in one index space.

        Compact: the pool's, that of ``prev`` and of ``slots - 1``; full layout:
        ``agent·n_q + entry``.
        """
        return self.q.reshape(-1), self.visits.reshape(-1)


def stored_compact(agent_bytes: int, agents: int) -> bool:
    """Whether tables of ``agent_bytes`` an agent, for ``agents`` agents, are stored compact."""
    total = agent_bytes * agents
    if total <= COMPACT_ABOVE:
        return False
    return agent_bytes > DIRECT_AGENT_MAX or total > DIRECT_MAX


def level_base(levels: int, intentions: bool) -> int:
    """Values of one neighbour's feature under ``state: levels``: ``L``, or ``L + 1`` for GBLA."""
    return levels + 1 if intentions else levels


def states_per_node(
    degree: np.ndarray, intentions: bool, levels: int = 0, came: bool = True
) -> np.ndarray:
    """States of each node.

    ``state: paper`` (``levels = 0``): ``(k+1)·k·k`` (BBLA), times ``2^k`` with
    intentions (GBLA). ``state: levels``: ``(k+1)·B^k`` with ``B = L`` (BBLA) or
    ``L + 1`` (GBLA, the extra value meaning "announced"). ``came = False`` drops the
    ``k + 1`` values of the came-from feature.
    """
    k = np.asarray(degree, dtype=np.int64)
    came_values = k + 1 if came else np.ones_like(k)
    if levels:
        return came_values * level_base(levels, intentions) ** k
    n = came_values * k * k
    return n << k if intentions else n


def state_counts(graph: Graph, levels: int = 0, came: bool = True) -> dict[str, int]:
    """Size of one agent's table on ``graph``: states and (state, action) entries."""
    k = graph.degree.astype(np.int64)
    b, gb = states_per_node(k, False, levels, came), states_per_node(k, True, levels, came)
    return {
        "bbla_states": int(b.sum()),
        "gbla_states": int(gb.sum()),
        "bbla_entries": int((b * k).sum()),
        "gbla_entries": int((gb * k).sum()),
    }


def _came_index(offsets: np.ndarray, neighbors: np.ndarray) -> np.ndarray:
    n = offsets.size - 1
    out = np.empty(neighbors.size, np.int64)
    for u in range(n):
        for e in range(offsets[u], offsets[u + 1]):
            v = neighbors[e]
            row = neighbors[offsets[v] : offsets[v + 1]]
            hit = np.flatnonzero(row == u)
            out[e] = hit[0] if hit.size else row.size
    return out


def _reverse_csr(offsets: np.ndarray, neighbors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = offsets.size - 1
    sources = np.repeat(np.arange(n, dtype=np.int64), np.diff(offsets))
    order = np.lexsort((sources, neighbors))
    counts = np.bincount(neighbors, minlength=n)
    in_offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return in_offsets, sources[order].astype(np.int64)


def _prepare(setup: Setup, intentions: bool) -> LearnerState:
    p: LearnerParams = setup.params
    g = setup.g
    offsets, neighbors = np.asarray(g.offsets), np.asarray(g.neighbors)
    n, r = setup.graph.n_nodes, setup.n_agents
    degree = np.diff(offsets)
    if (intentions or p.coordination != "none") and degree.max() > MAX_MASK_DEGREE:
        # The compiled code keeps one bit per neighbour in a 64-bit word.
        raise PatrolError(
            f"{setup.graph.name}: a node has {int(degree.max())} neighbours; intention bits "
            f"and coordination support at most {MAX_MASK_DEGREE}"
        )
    in_offsets, in_neighbors = _reverse_csr(offsets, neighbors)
    starts = np.asarray(setup.sim.position, np.int64)
    levels = int(p.levels or 0) if p.state == "levels" else 0
    model: str = p.reward
    wlu_keep = 1.0 - p.wlu_penalty
    if model in REWARD_PRESETS:
        model, penalty = REWARD_PRESETS[model]
        wlu_keep = 1.0 - penalty
    n_states = states_per_node(degree, intentions, levels, p.came)
    entries = n_states * degree
    q_offset = np.concatenate([[0], np.cumsum(entries)[:-1]])
    cfg = [
        1,
        REWARDS.index(model),
        int(p.broadcast == "adjacent"),
        0,
        n_states.sum(),
        r,
        int(p.wlu == "same_cycle"),
        int(p.objective == "average"),
        levels,
        int(p.coordination == "avoid_announced"),
        0,  # EXTRA: filled below
        int(intentions),
        int(stored_compact(ENTRY_BYTES * int(entries.sum()), r)),
        int(p.came),
        int(entries.sum()),
        0,
    ]  # ONE_BITS: filled below
    segments = [
        np.full(r, -1),  # PREV
        np.zeros(r),  # DEPART
        # CAME: "none" at the start; with came: false always 0 (the kernel reads it as is).
        degree[starts] if p.came else np.zeros(r),
        starts,  # NODE
        np.zeros(n),  # INTENT
        np.bincount(starts[: setup.n_active], minlength=n),  # AT_NODE (slots of later agents: none)
        q_offset,
        offsets,
        neighbors,
        _came_index(offsets, neighbors) if p.came else np.zeros(neighbors.size),
        in_offsets,
        in_neighbors,
        np.array(cfg),
        np.concatenate([[0], np.cumsum(n_states)]),  # S_OFFSET
        np.zeros(r + 1),  # USED: each agent's entries in the pool, then the pool's fill
    ]
    sizes = [s.size for s in segments]
    starts_at = _HEADER + np.concatenate([[0], np.cumsum(sizes)[:-1]])
    gamma = cycle_gamma(p.gamma, p.gamma_per, np.asarray(g.travel))
    # An action lasts from the decision to the next one: in a world with waits, noise or
    # slower agents up to g.longest cycles, beyond the longest nominal edge.
    longest = max(int(np.max(g.travel)), int(g.longest[0]))
    discount = discount_table(gamma, p.discount, longest)
    if p.objective == "average":
        discount = np.ones_like(discount)  # R-learning: undiscounted returns and max Q(s')
    # DISCOUNT (where the table starts in floats) sits between the segments' starts.
    header = np.concatenate([starts_at[:DISCOUNT], [RETURN + r], starts_at[DISCOUNT:]])
    ints = np.concatenate([header, *segments]).astype(np.int64)
    ints[ints[CFG] + EXTRA] = RETURN + r + discount.size
    rate = 0.0
    if levels:
        top = level_scale_cycles(n, np.asarray(g.travel), r, p.level_scale or 1.0)
        rate = (levels - 1) / top
    extra_block = np.zeros(X_AGENTS + 4 * r)
    extra_block[LEVEL_RATE] = rate
    extra_block[RHO_KEEP] = 1.0 - (p.rho_forget or 0.0)
    # Events: the reward is priority x idleness; blocked actions are masked.
    events_block = np.concatenate([setup.graph.priorities, np.ones(neighbors.size), [0.0]])
    floats = np.concatenate(
        [
            [p.epsilon, p.alpha_offset, p.alpha_scale, wlu_keep],
            np.zeros(r),
            discount,
            extra_block,
            events_block,
        ]
    )
    compact = cfg[COMPACT] != 0
    shape = (r, int(entries.sum()))
    if compact:
        # The pool: room for every agent's whole layout, less what a state that would
        # straddle two rows leaves unused at a row's end (under max degree entries),
        # and for the one-action entry each state may have held before its whole row.
        rows = r * int(entries.sum()) // (POOL_ROW - int(degree.max()) + 1) + 1
        if rows * POOL_ROW >= 2**31 - 1:  # slots are int32
            raise PatrolError(
                f"{setup.graph.name}: {r * int(entries.sum())} table entries "
                f"in all; compact tables support at most {2**31 - 2}"
            )
        bits = max(1, int(degree.max() - 1).bit_length())
        with_ones = rows + r * int(n_states.sum()) // POOL_ROW + 1
        if (with_ones * POOL_ROW) << bits < 2**31 - 1:  # a one-action slot fits an int32
            rows = with_ones
            ints[ints[CFG] + ONE_BITS] = bits
        shape = (rows, POOL_ROW)
    # np.zeros reserves a compact pool at full size; its pages are touched as used.
    slots = np.zeros((r, int(n_states.sum()) if compact else 0), np.int32)
    return LearnerState(
        np.zeros(shape, np.float64), np.zeros(shape, np.uint32), ints, floats, slots
    )


def prepare_bbla(setup: Setup) -> LearnerState:
    """Zeroed tables of the BBLA state space, one per agent."""
    return _prepare(setup, intentions=False)


def prepare_gbla(setup: Setup) -> LearnerState:
    """Zeroed tables of the GBLA state space, one per agent."""
    return _prepare(setup, intentions=bool(getattr(setup.params, "intention_bits", True)))


def on_change(change: Change) -> LearnerState:
    """After an event: what the hooks read of priorities, open edges and agents.

    A removed agent's announcement of its target is withdrawn (it will never arrive);
    an added agent starts as every agent starts at t = 0: no action in progress, "came
    from none", its slot's table (zero unless it learned in an earlier phase).
    """
    ss: LearnerState = change.ss  # type: ignore[assignment]
    ss.priority[:] = change.priority
    ss.edge_open[:] = change.edge_open
    ss.blocked[0] = float(np.count_nonzero(~change.edge_open))
    prev, node, intent, at_node = ss.prev, ss.node, ss.intent, ss.at_node
    if change.kind == "remove_agents":
        for a in change.agents:
            if prev[a] >= 0:
                intent[node[a]] -= 1
            at_node[node[a]] -= 1
            prev[a] = -1
    elif change.kind == "add_agents":
        degree = np.diff(change.graph.offsets)
        for a in change.agents:
            v = int(change.sim.position[a])
            prev[a] = -1
            ss.depart[a] = int(change.sim.depart_at[a])
            ss.came[a] = degree[v]
            node[a] = v
            at_node[v] += 1
            ss.returns[a] = 0.0
    return ss
