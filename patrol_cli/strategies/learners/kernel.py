r"""Learning patrollers: BBLA and GBLA, tabular SMDP Q-learning (Santana et al. 2004, §3–§5).

Every agent is an independent learner (§4.3) with its own Q-table and visit-count
table (§5.2: "each Q-Table learned individually"); Q starts at 0.

Actions (§4.1)
    The neighbours of the current node: action ``i`` is the ``i``-th entry of the
    node's (sorted) neighbour list. Agents never wait.

BBLA state (§4.4, i–iv)
    (i) the current node ``v``; (ii) ``came``: the index, in ``v``'s neighbour
    list, of the node the agent came from, or ``k`` ("none") at the start or when
    the origin is not an out-neighbour of ``v`` (directed graphs); (iii) ``hi``:
    the index of the neighbour of highest idleness; (iv) ``lo``: the neighbour of
    lowest idleness. Idleness is the shared one the flags show (cycles since any
    agent last visited the node, ``t - last_visit``); ties in (iii) and (iv) go to
    the lowest index.

GBLA state (§4.4, v)
    BBLA's plus ``mask``: bit ``i`` is set when another agent intends to visit
    neighbour ``i``. After every decision an agent announces its target; the
    announced targets are those of the agents in transit and of the agents that
    decided earlier in the same cycle (an announcement is withdrawn when its
    agent arrives). ``broadcast: all`` sends each announcement to the other
    ``r - 1`` agents; ``adjacent`` only to the agents standing on, or heading
    for, a node with an edge to the target. The state is the same either way;
    only the message count (reported as ``messages``) differs.

State encoding
    Per-node offsets into one flat table: a node of degree ``k`` owns
    ``(k+1)·k·k`` BBLA states, ``local = (came·k + hi)·k + lo``, or
    ``(k+1)·k·k·2^k`` GBLA states, ``local = ((came·k + hi)·k + lo)·2^k + mask``,
    each with ``k`` actions. No node is padded to the maximum degree. (The paper
    quotes about 6,250 and 200,000 states for Maps A and B, i.e. ``n·m³`` and
    ``n·m³·2^m`` with ``n = 50`` and a padded ``m = 5``; see :func:`state_counts`.)
    A table too large to reserve whole (GBLA on Map A: 28 MB an agent) is stored
    *compact*: only the states the agents have decided in are stored (a state of
    which one action was tried, that entry alone), in one pool shared by the
    agents, in the order they were first met (:class:`LearnerState`);
    every run, policy and checkpoint is the same as with the full layout (tested),
    only the memory in use differs.

Rewards (§3.4, §4.3, §5.1; ``reward:``)
    * ``selfish`` (SU): at arrival, the idleness ``Phi`` of the node reached — the
      ``Phi(Pos(t), t)`` of eq. (9), 0 for a second arrival in the same cycle.
    * ``wonderful_life`` (WLU): SU, times ``1 - lambda`` (``lambda = wlu_penalty``)
      when, as the agent arrives, another agent has that node as its announced
      target or arrives there in the same cycle. This is the project's reading of
      "penalties when agents compete for idleness (rewards) on the same node"
      (§4.3; the later same-cycle arrivals still hold their announcements when the
      first arrives, and themselves find ``Phi = 0``). ``wlu: same_cycle`` is the
      stricter reading: only another agent arriving at the same node in the same
      cycle is a competitor.
    * ``team`` (TG): the global reward, the sum of ``Phi`` over every visit by any
      agent during the action (cycles ``t0 < t_k <= t1``, all of ``t1``'s visits
      included), each discounted from its own cycle. With ``remove_agents`` /
      ``add_agents`` events (issue #13) the team is the agents patrolling now: a visit
      is credited to every active agent's action in progress, never to a parked slot
      (a removed agent, or one not added yet).

SMDP Q-learning (eq. 3, generalised to temporally extended actions, §3.3, §4.2)
    A decision at cycle ``t0`` in state ``s`` with action ``a`` of travel time
    ``d`` reaches ``s'`` at ``t1 = t0 + d``. With the action's return
    ``R = sum_k gamma^(t_k - t0) · Phi_k`` over its rewarded visits (for SU the one
    visit at ``t1``),

        ``Q(s,a) <- Q(s,a) + alpha · [R + gamma^d · max_a' Q(s',a') - Q(s,a)]``,

    so a path's value is ``sum_k gamma^(t_k) · Phi_k``, eq. (2) and (9) counted in
    cycles (§4.2, Fig. 1: 2.40 for A→B→C against 1.52 for A→C→B with
    ``gamma = 0.8``). ``discount: mdp`` discounts once per decision instead
    (every ``gamma^(t_k - t0)`` and ``gamma^d`` become ``gamma``; Fig. 1: 12.5 and
    18.2). A visit at ``t1`` belongs to the action ending at ``t1``: every visit of a
    cycle precedes its decisions. ``gamma_per: mean_step`` reads Table 1's
    ``gamma = 0.9`` as a discount per mean step: the per-cycle gamma becomes
    ``gamma^(1 / mean edge travel time)`` (:func:`cycle_gamma`).

Table 1 schedule
    ``alpha = 1 / (alpha_offset + n(s,a) / alpha_scale)`` with ``n(s,a)`` the number
    of earlier updates of ``(s,a)`` (Table 1: ``1 / (2 + n/15)``), ``gamma = 0.9``,
    epsilon-greedy with ``epsilon = 0.1``; greedy ties are broken uniformly at random
    with the run's generator (never "first index", which locks agents in early).

Beyond the paper (issue #10; every option defaults to the paper's behaviour)
    All of these use only what the paper's agents have: the shared idleness of the
    node's neighbours (the same flags as (iii)/(iv)) and GBLA's announced intentions.
    None reads global state, so none carries a "global" mark. They combine freely
    with each other and with every reward model; contradictory settings are a spec
    error naming the field.

    * ``objective: average`` — SMDP R-learning (Schwartz 1993, "A reinforcement
      learning method for maximizing undiscounted rewards", ICML; its semi-Markov
      form as in Das, Gosavi, Mahadevan & Marchalleck 1999, "Solving semi-Markov
      decision problems using average reward reinforcement learning", Management
      Science 45(4), the SMART algorithm). The criterion of patrolling is an average
      over time, which the discounted objective only approximates (§4.1 names
      R-learning). The update is

          ``Q(s,a) <- Q(s,a) + alpha · [R - rho·tau + max_a' Q(s',a') - Q(s,a)]``

      with ``R`` the action's *undiscounted* return (every discount is 1: gamma,
      ``discount`` and ``gamma_per`` have no effect), ``tau = t1 - t0`` its duration
      in cycles, alpha Table 1's schedule, and ``rho`` the agent's own reward rate.
      As in SMART, rho is estimated over greedy (non-exploring) actions only, after
      the Q update, as a ratio of sums: ``Rsum <- f·Rsum + R``, ``Tsum <- f·Tsum + tau``,
      ``rho = Rsum / Tsum`` with ``f = 1 - rho_forget``. ``rho_forget = 0`` (the
      default) is SMART's cumulative ratio, i.e. the step size ``tau / Tsum`` on the
      rate ``R / tau``; ``rho_forget > 0`` forgets old steps geometrically (for a
      policy that is still changing). rho starts at 0; it is reported as ``rho_mean``.
    * ``state: levels`` with ``levels: L`` (2..8) — §4.1's "group idleness values
      into a finite set of levels". It replaces (iii)/(iv) (and GBLA's bitmask):
      neighbour ``i`` gets the digit ``min(L-1, floor(I_i·(L-1)/S))`` of its
      shared idleness ``I_i``, with the top threshold ``S = level_scale·n·dbar/r``
      cycles (``n`` nodes, ``dbar`` the mean edge travel time in cycles, ``r``
      agents: the revisit period of a tour of ``n`` mean edges split among the
      agents; ``level_scale`` defaults to 1). The top level means "overdue".
      For GBLA an announced neighbour gets the extra digit ``L`` instead (an agent
      is on its way there, so its idleness is about to be reset). The state keeps
      the node and ``came``; per node ``(k+1)·B^k`` states with ``B = L`` (BBLA) or
      ``L+1`` (GBLA), ``local = came·B^k + sum_i digit_i·B^i``, the same per-node
      offset layout (see :func:`state_counts`).
    * ``reward: ex_gbla`` — M2Bench's (Wang et al. 2026, arXiv 2605.09633)
      Extended-GBLA reward: the idleness found, but 0 when, as the agent arrives,
      another agent is heading to the node. That is exactly this module's
      ``wonderful_life`` with ``wlu_penalty = 1`` and ``wlu: announced``, so
      ``ex_gbla`` is an alias of it (tables and runs identical, tested); asking for
      it with another penalty or reading is an error.
    * ``coordination: avoid_announced`` — an explicit, sequential coordination in the
      spirit of §6: the agents deciding in a cycle already decide one after another
      in the cycle's seeded order and see the targets announced before them (and
      those of the agents in transit); with this option the greedy choice skips every
      neighbour another agent has announced (unless all are), and the update's
      ``max Q(s', .)`` is taken over the same free actions (the actions the greedy
      policy can take in ``s'``). Exploration still picks any neighbour. Chosen over a
      Coordinated-RL joint update (Guestrin, Lagoudakis & Parr 2002) because it is
      exact in the discrete-cycle semantics (one pass in the existing decision
      order, no joint maximisation over agents), costs one bit test per neighbour, and
      attacks the crowding the paper reports (§5.3) directly. It uses GBLA's messages,
      so with it BBLA announces too (``messages`` counts them).
    * ``came: false`` — drops feature (ii), the came-from edge, from the state (any
      ``state:``): a node of degree ``k`` then owns ``k·k`` (paper) or ``B^k``
      (levels) states instead of ``(k+1)·k·k`` or ``(k+1)·B^k`` (times ``2^k`` with
      GBLA's bits), ``came`` is 0 in every encoding above. Issue #10's second round:
      on Map A (degrees up to 7) the 3-level table has 593 k entries per agent, about
      as many as the ~737 k decisions an agent of a 2-agent run makes in 6 M cycles,
      so most entries are seen a handful of times; under ``state: levels`` the
      node just left usually shows as the lowest level anyway, so much of what
      ``came`` says is already in the state (§6: "other designs of the ... state
      representation").
    * ``intention_bits: false`` (GBLA only) — the announced intentions drive only the
      coordination, not the state: ``gbla`` is then ``bbla`` with the same options
      (identical runs, tested). This is how a preset whose best base is BBLA is also
      spelled as a GBLA preset.

Randomness: every decision draws exactly two numbers from the run's generator,
``u = rng.random()`` then ``v = rng.random()``, before anything else (drawing
later, once the tables are read, would stop numba pruning their reference
counts: ~20 % of a decision's time, measured). The agent explores when ``u < epsilon``;
the chosen action is candidate ``min(int(v·c), c - 1)`` (``randint``'s rule) of the
``c`` candidates: all ``k`` actions when exploring, else the greedy ones, so ties
are broken uniformly at random. With learning off (evaluation) epsilon is 0 and
the draws go on, still seeded. The plain-Python twins draw the same.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal, NamedTuple

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field, model_validator

from patrol_cli.errors import PatrolError
from patrol_cli.maps.graph import Graph
from patrol_cli.sim.kernel import calendar, event_loop
from patrol_cli.sim.prefetch import prefetch
from patrol_cli.sim.state import PARKED
from patrol_cli.sim.strategy import Change, Setup, Strategy

#: Neighbours a node may have under intention bits or coordination (bits of an int64).
MAX_MASK_DEGREE = 62

REWARDS = ("selfish", "wonderful_life", "team")
SELFISH, WONDERFUL_LIFE, TEAM = 0, 1, 2
#: Named presets of the reward models: name -> (model, lambda). ``ex_gbla`` is M2Bench's
#: Extended-GBLA reward, identical to ``wonderful_life`` with ``wlu_penalty = 1``.
REWARD_PRESETS = {"ex_gbla": ("wonderful_life", 1.0)}

# Segments of LearnerState.ints: slot i of the header holds where segment i starts.
PREV, DEPART, CAME, NODE, INTENT, AT_NODE, Q_OFFSET, OFFSETS, NEIGHBORS, CAME_INDEX = range(10)
IN_OFFSETS, IN_NEIGHBORS, CFG, DISCOUNT = range(10, 14)
S_OFFSET, USED = range(14, 16)  # compact tables: first state of each node; pool entries in use
_HEADER = 16
# Slots of the CFG segment (slot 6, WLU_SAME_CYCLE, is the lead's; issue #10's follow).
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


class LearningSchedule(BaseModel):
    """The Q-learning schedule (Table 1), also the spec's ``learning:`` block."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    alpha_offset: float = Field(
        2.0, gt=0, description="alpha = 1 / (alpha_offset + n / alpha_scale)."
    )
    alpha_scale: float = Field(15.0, gt=0, description="Visits per unit of alpha's denominator.")
    gamma: float = Field(0.9, gt=0, lt=1, description="Discount factor per cycle.")
    epsilon: float = Field(0.1, ge=0, le=1, description="Exploration probability (epsilon-greedy).")
    discount: Literal["smdp", "mdp"] = Field(
        "smdp", description="smdp: discount per cycle (§4.2); mdp: once per decision."
    )
    gamma_per: Literal["cycle", "mean_step"] = Field(
        "cycle",
        description="cycle: gamma is per cycle; mean_step: gamma is per mean edge travel "
        "time (per-cycle gamma = gamma^(1/mean travel)); smdp only.",
    )
    wlu_penalty: float = Field(
        1.0, ge=0, le=1, description="Wonderful-life penalty lambda: reward x (1 - lambda)."
    )
    wlu: Literal["announced", "same_cycle"] = Field(
        "announced",
        description="WLU competitors: announced (another agent has the node as its target) "
        "or same_cycle (another agent arrives there in the same cycle).",
    )
    broadcast: Literal["all", "adjacent"] = Field(
        "all", description="GBLA intentions: to all agents, or only to adjacent ones."
    )
    objective: Literal["discounted", "average"] = Field(
        "discounted",
        description="discounted: SMDP Q-learning (§4.2); average: SMDP R-learning (SMART).",
    )
    rho_forget: float | None = Field(
        None, ge=0, lt=1,
        description="average only: forgetting of rho's reward/time sums (none = 0: SMART's ratio).",
    )
    state: Literal["paper", "levels"] = Field(
        "paper", description="paper: came/argmax/argmin (§4.4); levels: quantised idleness."
    )
    levels: int | None = Field(
        None, ge=2, le=8, description="state: levels only: idleness levels per neighbour (k)."
    )
    level_scale: float | None = Field(
        None, gt=0, description="state: levels only: top threshold, in units of n·dbar/r (1)."
    )
    coordination: Literal["none", "avoid_announced"] = Field(
        "none", description="avoid_announced: greedy choices skip announced neighbours (§6)."
    )
    came: bool = Field(
        True, description="Feature (ii), the came-from edge, in the state; false drops it "
        "(a node's states / (k+1)).",
    )

    @model_validator(mode="after")
    def _combinations(self) -> LearningSchedule:
        if self.rho_forget is not None and self.objective != "average":
            raise ValueError("rho_forget: only with objective: average")
        if self.state == "levels" and self.levels is None:
            raise ValueError("state: levels needs levels: k (2 to 8)")
        if self.state != "levels" and (self.levels is not None or self.level_scale is not None):
            raise ValueError("levels / level_scale: only with state: levels")
        return self

    @model_validator(mode="after")
    def _per_step_needs_smdp(self) -> LearningSchedule:
        if self.gamma_per == "mean_step" and self.discount != "smdp":
            raise ValueError(
                "gamma_per: mean_step sets a per-cycle gamma, so it needs discount: smdp"
            )
        return self


class LearnerParams(LearningSchedule):
    """BBLA parameters: the spec's ``learning:`` block plus the reward model."""

    reward: Literal["selfish", "wonderful_life", "team", "ex_gbla"] = Field(
        "selfish",
        description="Reward model: selfish (SU), wonderful_life (WLU), team (TG) or ex_gbla "
        "(M2Bench's Extended-GBLA = wonderful_life with wlu_penalty 1).",
    )

    @model_validator(mode="after")
    def _reward_preset(self) -> LearnerParams:
        preset = REWARD_PRESETS.get(self.reward)
        if preset is not None and (self.wlu_penalty != preset[1] or self.wlu != "announced"):
            raise ValueError(
                f"reward: {self.reward} is {preset[0]} with wlu_penalty = {preset[1]:g} and "
                f"wlu: announced; for another reading use reward: {preset[0]}"
            )
        return self


class LearnerState(NamedTuple):
    """Q-tables, visit counts, the actions in progress and the announced intentions.

    Packed into three arrays because every record field a compiled hook reads
    costs numba an atomic reference-count update that it cannot always prune
    (measured: ~10 ns a field, against a ~100 ns budget per decision). The
    properties give named views; the layout is:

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
      agent (each front rounds up to a 2 MB huge page); :func:`dense_tables` gives
      either storage in the state layout;
    * ``ints``: a header of segment starts, then the segments ``prev`` (entry of the
      action in progress, -1 before the first decision), ``depart`` (its start
      cycle), ``came`` (the came-from index at the node it is heading for),
      ``node`` (its node or target; these four mirror the simulator state so the
      hooks read no other record), ``intent`` (agents announcing each node),
      ``at_node`` (agents on or heading for each node), ``q_offset``, the CSR
      ``offsets``/``neighbors``, ``came_index`` (for CSR edge ``u->v``, ``u``'s index
      in ``v``'s row, or ``deg v``), the reverse CSR, and ``cfg`` (learning on/off,
      reward model, adjacent broadcast, messages sent, states, agents, WLU reading;
      issue #10's objective, levels, coordination, EXTRA, intention bits; #11's compact
      flag; #10's came; the entries of one agent's layout), then ``s_offset`` (first
      state of each node) and ``used`` (entries of each agent's states in the compact
      pool, then the pool's fill: its next free flat index);
    * ``floats``: epsilon, alpha_offset, alpha_scale, ``1 - wlu_penalty``, the
      agents' discounted returns ``R`` so far, then the discount table
      (``gamma^d``, or ``gamma`` for ``discount: mdp``), then the EXTRA block (level
      rate, rho memory, 4 per-agent blocks), then (issue #13) every node's priority,
      every CSR edge's open flag (1.0 open, 0.0 blocked) and the number of blocked edges;
    * ``slots``: ``int32[r, states]`` for compact tables (above), ``int32[r, 0]`` otherwise.
    """

    q: np.ndarray
    visits: np.ndarray
    ints: np.ndarray
    floats: np.ndarray
    slots: np.ndarray

    def segment(self, which: int, size: int) -> np.ndarray:
        """A view of one ``ints`` segment (``PREV``, ``INTENT``, ...)."""
        start = int(self.ints[which])
        return self.ints[start : start + size]

    @property
    def n_agents(self) -> int:
        """Population size."""
        return int(self.cfg[AGENTS])

    @property
    def layout(self) -> tuple[int, int]:
        """``(r, n_q)``: the shape of every agent's table in the state layout."""
        return self.n_agents, int(self.cfg[ENTRIES])

    @property
    def compact(self) -> bool:
        """True when only visited states are stored (``q``, ``visits``: the shared pool)."""
        return bool(self.cfg[COMPACT])

    def flat(self) -> tuple[np.ndarray, np.ndarray]:
        """``q``, ``visits`` as 1-D views, in one index space.

        Compact: the pool's, that of ``prev`` and of ``slots - 1``; full layout:
        ``agent·n_q + entry``.
        """
        return self.q.reshape(-1), self.visits.reshape(-1)

    @property
    def cfg(self) -> np.ndarray:
        """Learning, reward model, adjacent broadcast, messages, states, agents, WLU reading, ..."""
        return self.segment(CFG, _CFG_SLOTS)

    @property
    def rho(self) -> np.ndarray:
        """``float64[r]``: each agent's reward-rate estimate (``objective: average``)."""
        x = int(self.cfg[EXTRA]) + X_AGENTS
        return self.floats[x : x + self.n_agents]

    @property
    def returns(self) -> np.ndarray:
        """``float64[r]``: the discounted return of each agent's action in progress."""
        return self.floats[RETURN : RETURN + self.n_agents]

    @property
    def priority(self) -> np.ndarray:
        """``float64[n]``: the node priorities the reward is weighted by (issue #13)."""
        x = int(self.cfg[EXTRA]) + X_AGENTS + 4 * self.n_agents
        return self.floats[x : x + self._n_nodes]

    @property
    def _n_nodes(self) -> int:
        return int(self.ints[OFFSETS]) - int(self.ints[Q_OFFSET])  # Q_OFFSET has n entries

    @property
    def edge_open(self) -> np.ndarray:
        """``float64[m]``: each CSR edge's open flag (1.0 open, 0.0 blocked; issue #13)."""
        x = int(self.cfg[EXTRA]) + X_AGENTS + 4 * self.n_agents + self._n_nodes
        m = int(self.ints[CAME_INDEX]) - int(self.ints[NEIGHBORS])
        return self.floats[x : x + m]

    @property
    def blocked(self) -> np.ndarray:
        """``float64[1]`` view: how many CSR edges are blocked (0: no mask is computed)."""
        x = int(self.cfg[EXTRA]) + X_AGENTS + 4 * self.n_agents + self._n_nodes
        m = int(self.ints[CAME_INDEX]) - int(self.ints[NEIGHBORS])
        return self.floats[x + m : x + m + 1]

    @property
    def discount(self) -> np.ndarray:
        """The discount of a reward ``d`` cycles after the decision, by ``d``."""
        return self.floats[int(self.ints[DISCOUNT]) : int(self.cfg[EXTRA])]  # EXTRA follows


def level_base(levels: int, intentions: bool) -> int:
    """Values of one neighbour's feature under ``state: levels``: ``L``, or ``L + 1`` for GBLA."""
    return levels + 1 if intentions else levels


def states_per_node(degree: np.ndarray, intentions: bool, levels: int = 0,
                    came: bool = True) -> np.ndarray:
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


def level_scale_cycles(graph_n: int, travel: np.ndarray, n_agents: int, scale: float) -> float:
    """The top threshold of ``state: levels``, in cycles: ``scale · n · dbar / r``.

    ``dbar`` is the mean travel time of the directed edges (cycles, with the run's
    weights), so ``n · dbar / r`` is the period at which each node would be revisited
    if the ``r`` agents shared ``n`` edge walks evenly: the revisit period of a tour
    of ``n`` average edges split among ``r`` agents.
    """
    return scale * graph_n * float(np.mean(travel)) / n_agents


def idleness_level(idleness: int, rate: float, levels: int) -> int:
    """``min(L - 1, floor(idleness · (L - 1) / S))``: ``L - 1`` levels below ``S``, then overdue."""
    return min(levels - 1, int(idleness * rate))


def discount_table(gamma: float, discount: str, max_cycles: int) -> np.ndarray:
    """``table[d]``: the discount of a reward ``d`` cycles after the decision.

    ``smdp``: ``gamma^d`` (§4.2); ``mdp``: ``gamma`` for every ``d >= 1``, once per
    decision. ``table[0] = 1``.
    """
    d = np.arange(max_cycles + 1, dtype=np.float64)
    if discount == "smdp":
        # math.pow per element, not np.power: numpy dispatches its vectorised power by
        # the CPU's SIMD features (AVX-512 machines use different code whose results can
        # differ in the last bit), and one bit of gamma^d can flip a greedy tie and
        # change a run. The C library's scalar pow is what np.power gives without AVX-512.
        return np.array([math.pow(gamma, float(k)) for k in range(max_cycles + 1)])
    if discount == "mdp":
        return np.where(d > 0, gamma, 1.0)
    raise ValueError(f"discount must be 'smdp' or 'mdp', not {discount!r}")


def cycle_gamma(gamma: float, gamma_per: str, travel: np.ndarray) -> float:
    """The per-cycle discount: ``gamma`` itself, or ``gamma^(1 / mean travel time)``.

    ``mean_step`` reads the paper's 0.9 as a discount per step (§5.2, Table 1) on a
    map whose mean edge takes ``mean(travel)`` cycles, so a mean step is discounted
    by exactly ``gamma``. ``travel`` are the CSR edges' travel times after weights.
    """
    if gamma_per == "cycle":
        return gamma
    if gamma_per == "mean_step":
        return float(gamma ** (1.0 / float(np.mean(travel))))
    raise ValueError(f"gamma_per must be 'cycle' or 'mean_step', not {gamma_per!r}")


def learning_rate(n: float, alpha_offset: float, alpha_scale: float) -> float:
    """Table 1: ``alpha = 1 / (alpha_offset + n / alpha_scale)``, n = earlier updates."""
    return 1.0 / (alpha_offset + n / alpha_scale)


def q_update(q: float, target: float, alpha: float) -> float:
    """Eq. (3): ``Q + alpha (target - Q)``, ``target = R + gamma^d max Q(s', .)``."""
    return q + alpha * (target - q)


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
    p: LearnerParams = setup.params  # type: ignore[assignment]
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
    model, wlu_keep = p.reward, 1.0 - p.wlu_penalty
    if model in REWARD_PRESETS:
        model, penalty = REWARD_PRESETS[model]
        wlu_keep = 1.0 - penalty
    n_states = states_per_node(degree, intentions, levels, p.came)
    entries = n_states * degree
    q_offset = np.concatenate([[0], np.cumsum(entries)[:-1]])
    cfg = [1, REWARDS.index(model), int(p.broadcast == "adjacent"), 0, n_states.sum(), r,
           int(p.wlu == "same_cycle"),
           int(p.objective == "average"), levels, int(p.coordination == "avoid_announced"),
           0,  # EXTRA: filled below
           int(intentions),
           int(ENTRY_BYTES * r * int(entries.sum()) > COMPACT_ABOVE), int(p.came),
           int(entries.sum()),
           0]  # ONE_BITS: filled below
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
    discount = discount_table(gamma, p.discount, int(np.max(g.travel)))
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
    # Issue #13: the reward is priority x idleness; blocked actions are masked.
    events_block = np.concatenate(
        [setup.graph.priorities, np.ones(neighbors.size), [0.0]]
    )
    floats = np.concatenate(
        [[p.epsilon, p.alpha_offset, p.alpha_scale, wlu_keep], np.zeros(r), discount,
         extra_block, events_block]
    )
    compact = cfg[COMPACT] != 0
    shape = (r, int(entries.sum()))
    if compact:
        # The pool: room for every agent's whole layout, less what a state that would
        # straddle two rows leaves unused at a row's end (under max degree entries),
        # and for the one-action entry each state may have held before its whole row.
        rows = r * int(entries.sum()) // (POOL_ROW - int(degree.max()) + 1) + 1
        if rows * POOL_ROW >= 2**31 - 1:  # slots are int32
            raise PatrolError(f"{setup.graph.name}: {r * int(entries.sum())} table entries "
                              f"in all; compact tables support at most {2**31 - 2}")
        bits = max(1, int(degree.max() - 1).bit_length())
        with_ones = rows + r * int(n_states.sum()) // POOL_ROW + 1
        if (with_ones * POOL_ROW) << bits < 2**31 - 1:  # a one-action slot fits an int32
            rows = with_ones
            ints[ints[CFG] + ONE_BITS] = bits
        shape = (rows, POOL_ROW)
    # np.zeros reserves a compact pool at full size; its pages are touched as used.
    slots = np.zeros((r, int(n_states.sum()) if compact else 0), np.int32)
    return LearnerState(np.zeros(shape, np.float64), np.zeros(shape, np.uint32), ints, floats,
                        slots)


def prepare_bbla(setup: Setup) -> LearnerState:
    """Zeroed tables of the BBLA state space, one per agent."""
    return _prepare(setup, intentions=False)


class GBLAParams(LearnerParams):
    """GBLA parameters: BBLA's, plus whether the intentions are part of the state."""

    intention_bits: bool = Field(
        True, description="The announced-neighbour bits in the state (§4.4 v); false keeps "
        "GBLA's messages for coordination only (then gbla = bbla + its coordination).",
    )


def prepare_gbla(setup: Setup) -> LearnerState:
    """Zeroed tables of the GBLA state space, one per agent."""
    return _prepare(setup, intentions=bool(getattr(setup.params, "intention_bits", True)))


# --- compiled hooks ----------------------------------------------------------------------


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
    # Issue #13: the visit's reward is priority x idleness (priority 1: the paper's).
    weight = floats[ints[cfg + EXTRA] + X_AGENTS + 4 * ints[cfg + AGENTS] + node]
    if model == TEAM:
        # TG: every agent's action in progress gets the visit, discounted from its start;
        # a parked slot (removed, or not yet added: issue #13) has no action in progress.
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
def _decide(sim, ss, rng, agent, t, intentions):
    # Both draws first: an rng call after the arrays are read stops numba pruning
    # their reference counts (measured: ~20 ns of ~100 ns a decision).
    u = rng.random()
    v_draw = rng.random()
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
    # Issue #13: blocked edges are masked (no choice, no max Q(s')); the state keeps its layout.
    open_at = extra_at + X_AGENTS + 4 * ints[cfg + AGENTS] + last_visit.size
    n_edges = ints[offsets + last_visit.size]
    if floats[open_at + n_edges] != 0.0:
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
            # Issue #13: the j-th of the open actions.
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
@njit(cache=True)
def run_bbla(g, sim, ss, rng, acc, t_end, measure_from, nacc):
    """:func:`patrol_cli.sim.kernel.event_loop` with BBLA's hooks inlined."""
    mask, cal = calendar(sim.arrive_at, g.travel)
    _run_bbla(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(cache=True)
def run_gbla(g, sim, ss, rng, acc, t_end, measure_from, nacc):
    """:func:`patrol_cli.sim.kernel.event_loop` with GBLA's hooks inlined."""
    mask, cal = calendar(sim.arrive_at, g.travel)
    _run_gbla(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal)


@njit(cache=True, error_model="numpy", _nrt=False)
def _run_bbla(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal):
    event_loop(
        _on_visit, _decide_bbla, g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal
    )


@njit(cache=True, error_model="numpy", _nrt=False)
def _run_gbla(g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal):
    event_loop(
        _on_visit, _decide_gbla, g, sim, ss, rng, acc, t_end, measure_from, nacc, mask, cal
    )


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


# --- the tables in the state layout, whatever the storage ---------------------------------


def _n_nodes(ss: LearnerState) -> int:
    return int(ss.ints[AT_NODE] - ss.ints[INTENT])  # INTENT holds one count per node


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
    n = _n_nodes(ss)
    s_offset, q_offset = ss.segment(S_OFFSET, n + 1), ss.segment(Q_OFFSET, n)
    degree = np.diff(ss.segment(OFFSETS, n + 1))
    state = np.flatnonzero(ss.slots[agent]).astype(np.int64)
    slot = ss.slots[agent, state].astype(np.int64)
    bits = int(ss.cfg[ONE_BITS])
    code = -slot - 1
    at = np.where(slot > 0, slot - 1, code >> bits)
    one = np.where(slot > 0, -1, code & ((1 << bits) - 1))
    v = np.searchsorted(s_offset, state, side="right") - 1
    k = degree[v].astype(np.int64)
    return state, at, one, q_offset[v] + (state - s_offset[v]) * k, k


def state_q(ss: LearnerState, agent: int, v: int, local: int) -> np.ndarray:
    """The agent's Q of node ``v``'s state ``local`` (its ``k`` actions), whatever the storage."""
    n = _n_nodes(ss)
    offsets = ss.segment(OFFSETS, n + 1)
    k = int(offsets[v + 1] - offsets[v])
    row = int(ss.segment(Q_OFFSET, n)[v]) + local * k
    flat_q = ss.flat()[0]
    return np.array([0.0 if e is None else float(flat_q[e])
                     for e in state_entries_py(ss, agent, v, local, row, k)])


def dense_tables(ss: LearnerState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Copies of Q, n(s, a) (``float64[r, n_q]``) and ``prev``, in the state layout.

    ``prev``: the entries of the actions in progress. Whole tables: for tests and
    small runs.
    """
    r = ss.n_agents
    prev = ss.segment(PREV, r).copy()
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
    n = _n_nodes(ss)
    q_offset = ss.segment(Q_OFFSET, n).astype(np.int64)
    degree = np.diff(ss.segment(OFFSETS, n + 1))
    dtype = np.uint8 if degree.max(initial=0) <= 256 else np.uint16
    ends = np.append(q_offset[1:], n_q)
    flat_q = ss.flat()[0]
    # Full tables: the entries of every node with k actions, one state a row.
    groups = [] if ss.compact else [
        np.concatenate([np.arange(q_offset[v], ends[v]) for v in np.flatnonzero(degree == k)])
        .reshape(-1, int(k)) for k in np.unique(degree[degree > 0])]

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
    return (np.concatenate([e + a * n_q for a, (e, _) in enumerate(parts)]).astype(np.int64),
            np.concatenate([rk for _, rk in parts]))


def load_sparse_tables(ss: LearnerState,
                       q_row: Callable[[int], tuple[np.ndarray, np.ndarray]],
                       visits_row: Callable[[int], tuple[np.ndarray, np.ndarray]]) -> None:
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
    n = _n_nodes(ss)
    s_offset, q_offset = ss.segment(S_OFFSET, n + 1), ss.segment(Q_OFFSET, n)
    degree = np.diff(ss.segment(OFFSETS, n + 1))
    used = ss.segment(USED, r + 1)
    bits = int(ss.cfg[ONE_BITS])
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

    The kernel's rule (:func:`_store`): a state that would straddle two pool rows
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
    used = ss.segment(USED, r + 1)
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
    used = src.segment(USED, r + 1)
    top = int(used[r])  # the pool's entries in use: the rest is zeros on both sides
    for s_flat, d_flat in zip(src.flat(), dst.flat(), strict=True):
        d_flat[:top] = s_flat[:top]
    for a in range(r):
        stored = np.flatnonzero(src.slots[a])
        dst.slots[a, stored] = src.slots[a, stored]
    dst.segment(USED, r + 1)[...] = used


def extra(ss: LearnerState) -> dict:
    """Table sizes, how much of them was reached, and the messages sent."""
    r, n_q = ss.layout
    visits = ss.flat()[1]
    top = int(ss.segment(USED, r + 1)[r]) if ss.compact else visits.size
    out = {
        "states": int(ss.cfg[STATES]),
        "state_actions": int(n_q),
        "state_actions_visited": round(float(np.count_nonzero(visits[:top])) / r, 1),
        "messages": int(ss.cfg[MESSAGES]),
    }
    if ss.cfg[OBJECTIVE] == AVERAGE:
        out["rho_mean"] = round(float(np.mean(ss.rho)), 6)  # the agents' reward-rate estimates
    return out


#: Issue #10's ``beyond`` preset, chosen on Maps A and B only (real weights, 2-25 agents;
#: the exploratory sweeps are recorded in ``docs/beyond-notes.md``) and frozen before the
#: full-scale runs of ``configs/beyond*.yaml``. Its best base is BBLA; on GBLA the same
#: preset turns the intention bits off, so ``{name: gbla, preset: beyond}`` is an alias.
BEYOND = {
    "objective": "average",
    "state": "levels",
    "levels": 3,
    "coordination": "avoid_announced",
    "reward": "ex_gbla",
}

#: Issue #10's ``beyond2``: ``beyond`` with exploration ε = 0.05 instead of Table 1's 0.1,
#: the winner of round two's pre-registered screen (``tools/beyond_round2.py``; stage 1
#: ``configs/beyond-explore-r2.yaml``, stage 2 ``configs/beyond-explore-r2b.yaml``, Maps A and
#: B, seeds 10-12, rule and every arm in ``docs/beyond-notes.md``): distance to the goal
#: D = 1.013 against ``beyond``'s 2.592. ``beyond`` stays as it was.
BEYOND2 = {**BEYOND, "epsilon": 0.05}

def on_change(change: Change) -> LearnerState:
    """After an event (issue #13): what the hooks read of priorities, open edges and agents.

    A removed agent's announcement of its target is withdrawn (it will never arrive);
    an added agent starts as every agent starts at t = 0: no action in progress, "came
    from none", its slot's table (zero unless it learned in an earlier phase).
    """
    ss: LearnerState = change.ss  # type: ignore[assignment]
    ss.priority[:] = change.priority
    ss.edge_open[:] = change.edge_open
    ss.blocked[0] = float(np.count_nonzero(~change.edge_open))
    n, r = change.graph.n_nodes, ss.n_agents
    prev, node = ss.segment(PREV, r), ss.segment(NODE, r)
    intent, at_node = ss.segment(INTENT, n), ss.segment(AT_NODE, n)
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
            ss.segment(DEPART, r)[a] = int(change.sim.depart_at[a])
            ss.segment(CAME, r)[a] = degree[v]
            node[a] = v
            at_node[v] += 1
            ss.returns[a] = 0.0
    return ss


_PRIORITIES = (
    "reward = priority x idleness found (issue #13's form; the paper has no priorities, "
    "M2Bench's BBLA/GBLA ignore node weights)"
)

BBLA = Strategy(
    name="bbla",
    summary="Black-Box Learner Agent: SMDP Q-learning on (node, came-from, max/min idleness)",
    params=LearnerParams,
    prepare=prepare_bbla,
    decide=decide_bbla,
    decide_py=decide_bbla_py,
    on_visit=on_visit,
    on_visit_py=on_visit_py,
    learner=True,
    extra=extra,
    presets={"beyond": BEYOND, "beyond2": BEYOND2},
    run_segment=run_bbla,
    on_change=on_change,
    masks_edges=True,
    priorities=_PRIORITIES,
)

GBLA = Strategy(
    name="gbla",
    summary="Gray-Box Learner Agent: BBLA's state plus the neighbours others intend to visit",
    params=GBLAParams,
    prepare=prepare_gbla,
    decide=decide_gbla,
    decide_py=decide_gbla_py,
    on_visit=on_visit,
    on_visit_py=on_visit_py,
    learner=True,
    extra=extra,
    presets={"beyond": {**BEYOND, "intention_bits": False},
             "beyond2": {**BEYOND2, "intention_bits": False}},
    run_segment=run_gbla,
    on_change=on_change,
    masks_edges=True,
    priorities=_PRIORITIES,
)
