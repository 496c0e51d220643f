"""One patrol run: a graph, a strategy, a population and a generator, advanced in segments.

This is the validating wrapper around the compiled loop: it builds the arrays,
draws the start positions, lets the strategy prepare its state, and runs the
kernel (or the reference loop) segment by segment. Everything above it (runner,
environment, animation) goes through this class.

Scheduled events (:mod:`patrol_cli.sim.events`) are applied here, between
segments: :meth:`Simulation.advance` runs the loop up to an event's cycle, applies it
in Python and runs on; the windows measured across the cut are merged exactly (sums
and maxima of the same tallies), so one simulator serves static and dynamic runs.
:class:`World` holds what events change and applies them; the PettingZoo environment
applies its events through a World of its own, so both follow one set of rules.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, cast

import numpy as np
from pydantic import BaseModel

from patrol_cli.errors import PatrolError
from patrol_cli.maps.graph import Graph, Weights
from patrol_cli.sim import kernel, reference
from patrol_cli.sim.events import (
    PARKED,
    Event,
    added_agents,
    check_open,
    edge_indices,
    open_csr,
)
from patrol_cli.sim.metrics import Metrics, WeightedSums, window_metrics
from patrol_cli.sim.state import (
    ACTIVE,
    Acc,
    KGraph,
    NodeAcc,
    SimState,
    kgraph,
    new_acc,
    new_node_acc,
    new_state,
    randint,
    start_nodes,
)
from patrol_cli.sim.strategy import Change, Setup, Strategy
from patrol_cli.sim.world import IDEAL, Communication, Motion, WorldSpec

Backend = Literal["kernel", "reference"]


class Simulation:
    """A run in progress.

    Args:
        graph: The map.
        strategy: A registered strategy.
        agents: Population size.
        rng: The run's generator; every random draw of the run comes from it.
        params: The strategy's parameters (validated ``strategy.params``), or None
            for the defaults.
        weights: ``real`` (travel time from lengths) or ``unit`` (every edge 1 cycle).
        speed: Length units per cycle.
        start: ``random`` (distinct nodes), ``same`` (one drawn node) or node ids.
        backend: ``kernel`` (compiled) or ``reference`` (plain Python, per cycle).
        events: Every event the run may meet (both phases); only their ``add_agents``
            counts matter here (the agent slots are allocated once, the extra ones parked
            until added). Schedule them with :meth:`schedule`.
        allow_disconnect: Blocked edges may disconnect the graph.
        world: The world agents move in (:mod:`patrol_cli.sim.world`); None: the ideal one.
    """

    def __init__(
        self,
        graph: Graph,
        strategy: Strategy,
        agents: int,
        rng: np.random.Generator,
        *,
        params: BaseModel | None = None,
        weights: Weights = "real",
        speed: float = 1.0,
        start: str | list[str] = "random",
        backend: Backend = "kernel",
        events: Sequence[Event] = (),
        allow_disconnect: bool = False,
        world: WorldSpec | None = None,
    ) -> None:
        self.graph = graph
        self.strategy = strategy
        self.rng = rng
        self.params = params if params is not None else strategy.make_params()
        self.backend = backend
        if isinstance(start, str):
            starts = start_nodes(graph.n_nodes, agents, start, rng)
        else:
            starts = start_nodes(graph.n_nodes, agents, _indices(graph, start), rng)
        extra = added_agents(events)
        if extra:
            starts = np.concatenate([starts, np.zeros(extra, np.int64)])
        world = world or IDEAL
        if not strategy.messages and not world.communication.perfect:
            # Its agents tell each other nothing: messages cannot change it, and are not run.
            world = world.model_copy(update={"communication": Communication()})
        self.motion = Motion(world, graph, weights, speed, starts.size, rng)
        #: Cycles per time unit: the metrics divide by it.
        self.resolution = self.motion.resolution
        # The map's CSR; :attr:`g` is the open graph reactive strategies see.
        self.g_full = self.motion.kgraph(graph)
        self.state = self.motion.prepare_state(new_state(graph.n_nodes, starts), graph.n_nodes, rng)
        # sim.edge indexes the open graph, unless the strategy decides on the map's CSR.
        self.world = World(
            graph,
            self.g_full,
            self.state,
            agents,
            allow_disconnect,
            edges_in_open_graph=not strategy.masks_edges,
        )
        self.start_agents = agents
        if extra:
            self.state.arrive_at[agents:] = PARKED
        self.ss = strategy.prepare(
            Setup(graph, self.g, self.state, self.params, rng, active_agents=agents)
        )
        if extra:
            self.state.arrive_at[~self.active] = PARKED  # a prepare that placed every slot
        self.pending: list[tuple[int, Event]] = []
        self.applied: list[tuple[int, Event]] = []
        self.last_window: Acc | None = None
        self.last_weighted: WeightedSums | None = None
        self.series: list[dict] = []
        self.last_active = agents

    # The world's figures, under the names the runner, checkpoints and tests read.

    @property
    def g(self) -> KGraph:
        """The open graph (the map's, minus blocked edges)."""
        return self.world.g

    @property
    def active(self) -> np.ndarray:
        """``bool[slots]``: which agents patrol now."""
        return self.world.active

    @property
    def priority(self) -> np.ndarray:
        """``float64[nodes]``: the priorities in force."""
        return self.world.priority

    @property
    def edge_open(self) -> np.ndarray:
        """``bool[edges]`` over the map's CSR: which edges are open."""
        return self.world.edge_open

    @property
    def csr_index(self) -> np.ndarray:
        """The map's CSR index of each edge of the open graph."""
        return self.world.csr_index

    @property
    def n_agents(self) -> int:
        """Agent slots (the population, plus the slots of agents added by events)."""
        return int(self.state.position.size)

    @property
    def n_active(self) -> int:
        """Agents patrolling now."""
        return int(self.world.active.sum())

    @property
    def has_events(self) -> bool:
        """Whether events were scheduled or applied."""
        return bool(self.pending or self.applied)

    @property
    def t(self) -> int:
        """The last processed cycle (-1 before the start)."""
        return int(self.state.t[0])

    def schedule(self, events: Sequence[Event], origin: int) -> None:
        """Schedule events at ``origin + event.at`` (after that cycle; see the semantics).

        An event whose cycle is already processed is applied at the next :meth:`advance`
        before anything else only when its cycle is the current one; earlier is an error.
        """
        for e in events:
            c = origin + e.at
            if c < self.t:
                raise PatrolError(f"{e.where}: cycle {c} is already past (the run is at {self.t})")
            self.pending.append((c, e))
        self.pending.sort(key=lambda x: x[0])  # stable: one cycle's events keep spec order

    def advance(self, t_end: int, measure_from: int | None = None) -> Acc:
        """Process every event up to cycle ``t_end``, measuring ``(measure_from, t_end]``.

        ``measure_from=None`` measures from the current cycle; ``measure_from=t_end``
        measures nothing (warm-up). Scheduled events in ``[sim.t, t_end]`` are applied
        after their cycle; the window's weighted sums are left in :attr:`last_weighted`.
        """
        if t_end < self.t:
            raise ValueError(f"cannot go back from cycle {self.t} to {t_end}")
        mf = max(self.t, 0) if measure_from is None else measure_from
        weighted = WeightedSums()
        total: Acc | None = None
        while True:
            self._apply_due()
            cut = self.pending[0][0] if self.pending and self.pending[0][0] < t_end else t_end
            acc, nacc = self._segment(cut, max(mf, self.t) if total is not None else mf)
            weighted.add(acc, nacc, self.priority)
            total = acc if total is None else _merge(total, acc)
            if cut == t_end:
                break
        self.last_active = self.n_active  # who patrolled the window's last cycle
        self._apply_due()
        self.last_weighted = weighted
        return total

    def _segment(self, t_end: int, measure_from: int) -> tuple[Acc, NodeAcc]:
        acc = new_acc(self.graph.n_nodes, self.n_agents)
        nacc = new_node_acc(self.graph.n_nodes)
        s = self.strategy
        if self.backend == "kernel" and s.run_segment is not None:
            s.run_segment(
                self._decision_graph(),
                self.state,
                self.ss,
                self.rng,
                acc,
                t_end,
                measure_from,
                nacc,
            )
        elif self.backend == "kernel":
            kernel.run_segment(
                s.on_visit,
                s.decide,
                self._decision_graph(),
                self.state,
                self.ss,
                self.rng,
                acc,
                t_end,
                measure_from,
                nacc,
            )
        else:
            reference.run_segment(
                s.on_visit_py,
                s.decide_py,
                self._decision_graph(),
                self.state,
                self.ss,
                self.rng,
                acc,
                t_end,
                measure_from,
                nacc,
            )
        return acc, nacc

    def _decision_graph(self) -> KGraph:
        # Strategies that mask blocked actions themselves decide on the map's CSR.
        return self.g_full if self.strategy.masks_edges else self.g

    def run(
        self,
        cycles: int,
        warmup: int = 0,
        events: Sequence[Event] = (),
        series_every: int | None = None,
    ) -> Metrics:
        """Run ``warmup`` unmeasured cycles, then measure ``cycles`` cycles.

        ``events`` (the evaluation's) are scheduled from the measured window's origin;
        with ``series_every`` the window is also cut into blocks of that many cycles,
        whose figures go to :attr:`series` (``series.csv``).
        """
        if cycles <= 0:
            raise ValueError("cycles must be positive")
        if warmup < 0:
            raise ValueError("warmup must be >= 0")
        if warmup:
            t_end = max(self.t, 0) + warmup
            self.advance(t_end, measure_from=t_end)
        start = max(self.t, 0)
        if events:
            self.schedule(events, start)
        if not series_every:
            acc = self.advance(start + cycles, measure_from=start)
            weighted = self.last_weighted
        else:
            acc, weighted = None, WeightedSums()
            t = start
            while t < start + cycles:
                t_next = min(t + series_every, start + cycles)
                part = self.advance(t_next, measure_from=t)
                window = cast(WeightedSums, self.last_weighted)  # advance() set it
                self.series.append(self._series_row(t, t_next, start, part, window))
                weighted.merge(window)
                acc = part if acc is None else _merge(acc, part)
                t = t_next
        self.last_window = acc  # kept for per-agent figures (territories)
        self.last_weighted = weighted
        return window_metrics(
            cast(Acc, acc), cycles, weighted, agents=self.start_agents, resolution=self.resolution
        )

    def _series_row(self, t0: int, t1: int, origin: int, acc: Acc, w: WeightedSums) -> dict:
        n, cycles = self.graph.n_nodes, t1 - t0
        row = {
            "cycle": t1 - origin,  # cycles after the window's origin, as an event's ``at``
            "average_idleness": float(acc.node_integral.sum()) / (n * cycles),
            "worst_idleness": int(acc.worst[0]),
            "weighted_average_idleness": w.integral / (n * cycles),
            "weighted_worst_idleness": w.worst,
            "agents": self.last_active,
        }
        if self.resolution != 1:  # idleness in time units, as the run's metrics
            for k in ("average_idleness", "worst_idleness", "weighted_average_idleness",
                      "weighted_worst_idleness"):  # fmt: skip
                row[k] = row[k] / self.resolution
        return row

    # -- events ------------------------------------------------------------------------

    def _apply_due(self) -> None:
        while self.pending and self.pending[0][0] == self.t:
            c, e = self.pending.pop(0)
            self.apply(e)
            self.applied.append((c, e))

    def apply(self, e: Event) -> None:
        """Apply one event now, between cycles ``sim.t`` and ``sim.t + 1``."""
        ss, _ = self.world.apply(e, self.rng, self.strategy, self.ss, self.params)
        self.ss = cast(tuple, ss)  # with a strategy, the state after its hook

    def extra(self) -> dict:
        """Per-run figures the strategy reports (e.g. Single Cycle's tour)."""
        return self.strategy.extra(self.ss) if self.strategy.extra else {}

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Every array that evolves in the run, by name: ``sim.<field>``, ``strategy.<field>``.

        The arrays themselves, not copies (a checkpoint writes them out).
        """
        out = {f"sim.{k}": v for k, v in self.state._asdict().items()}
        for k, v in cast(Any, self.ss)._asdict().items():
            if isinstance(v, np.ndarray):
                out[f"strategy.{k}"] = v
        if self.has_events:
            out["events.active"] = self.active
            out["events.priority"] = self.priority
            out["events.edge_open"] = self.edge_open
        return out

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Overwrite the run's state in place with arrays saved from :meth:`state_arrays`.

        Every array is checked before any is written: on a mismatch the run is untouched.
        """
        pairs = []
        for name, dst in self.state_arrays().items():
            if name not in arrays and name in _WORLD_ARRAYS and not self.motion.world.ideal:
                raise PatrolError(f"saved state has no {name!r} (it was saved in the ideal world)")
            if name not in arrays and name in _WORLD_ARRAYS:
                continue  # a state saved before the world's arrays: unused in the ideal world
            if name not in arrays:
                raise PatrolError(f"saved state has no {name!r}")
            src = np.asarray(arrays[name])
            if src.shape != dst.shape or src.dtype != dst.dtype:
                raise PatrolError(
                    f"saved {name!r} is {src.dtype}{list(src.shape)}, "
                    f"this run has {dst.dtype}{list(dst.shape)}"
                )
            pairs.append((dst, src))
        for dst, src in pairs:
            _copy_touching_less(dst, src)
        if self.has_events:
            # Events up to the saved cycle were applied before it was saved.
            done = [(c, e) for c, e in self.pending if c <= self.t]
            self.pending = [(c, e) for c, e in self.pending if c > self.t]
            self.applied += done
            self.world.next_slot = self.start_agents + sum(
                e.count for _, e in self.applied if e.kind == "add_agents"
            )
            self.world.rebuild_open_graph(remap=False)


class World:
    """What events change in a run, and the one place they are changed.

    The open edges (and the open graph built from them), the node priorities and the
    agents patrolling, over one run's state arrays. :class:`Simulation` applies its
    events through it, and so does the PettingZoo environment (:mod:`patrol_cli.env`):
    the rules of :mod:`patrol_cli.sim.semantics` ("Events at cycle boundaries") are
    written once, here.

    Args:
        graph: The map.
        g_full: The map's kernel graph (travel times included).
        state: The run's state; its slots beyond ``agents`` are parked.
        agents: The starting population.
        allow_disconnect: Blocked edges may disconnect the graph.
        edges_in_open_graph: ``state.edge`` holds CSR indices of the open graph (a
            strategy deciding on it), remapped when it is rebuilt; False: of the map.
    """

    def __init__(
        self, graph: Graph, g_full: KGraph, state: SimState, agents: int,
        allow_disconnect: bool = False, edges_in_open_graph: bool = True,
    ) -> None:  # fmt: skip
        self.graph = graph
        self.g_full = g_full
        self.g = g_full
        self.state = state
        self.active = np.ones(state.position.size, bool)
        self.active[agents:] = False
        self.next_slot = agents
        self.priority = graph.priorities.astype(np.float64)
        self.edge_open = np.ones(graph.neighbors.size, bool)
        self.allow_disconnect = allow_disconnect
        self.edges_in_open_graph = edges_in_open_graph
        self.csr_index = np.arange(graph.neighbors.size, dtype=np.int64)

    def apply(
        self, e: Event, rng: np.random.Generator, strategy: Strategy | None = None,
        ss: tuple | None = None, params: BaseModel | None = None,
    ) -> tuple[tuple | None, list[int]]:  # fmt: skip
        """Apply one event now, between cycles ``state.t`` and ``state.t + 1``.

        With a ``strategy``, its ``on_change`` hook follows (a structural event needs
        one). Returns the strategy state after the hook and the agents removed or added.
        """
        changed: list[int] = []
        if e.kind in ("block_edge", "open_edge"):
            need_hook(strategy, e)
            assert e.edge is not None
            ks = edge_indices(self.graph, e.edge[0], e.edge[1], e.where)
            self.edge_open[ks] = e.kind == "open_edge"
            if e.kind == "block_edge":
                check_open(self.graph, self.edge_open, e.where, self.allow_disconnect)
            self.rebuild_open_graph()
        elif e.kind == "priority":
            for node, value in e.priority.items():
                self.priority[_indices(self.graph, [node])[0]] = float(value)
        elif e.kind == "remove_agents":
            need_hook(strategy, e)
            changed = self._remove(e, rng)
        elif e.kind == "add_agents":
            need_hook(strategy, e)
            changed = self._add(e, rng)
        else:  # pragma: no cover - Event kinds are validated by the spec
            raise PatrolError(f"{e.where}: unknown event kind {e.kind!r}")
        if strategy is not None and strategy.on_change is not None:
            try:
                ss = strategy.on_change(
                    Change(
                        graph=self.graph,
                        g=self.g,
                        g_full=self.g_full,
                        sim=self.state,
                        ss=cast(tuple, ss),
                        params=cast(BaseModel, params),
                        rng=rng,
                        kind=e.kind,
                        agents=tuple(changed),
                        active=self.active,
                        edge_open=self.edge_open,
                        priority=self.priority,
                        csr_index=self.csr_index,
                    )
                )
            except PatrolError as err:  # a plan the changed world does not allow
                raise PatrolError(f"{e.where}: {strategy.name}: {err}") from None
        return ss, changed

    def rebuild_open_graph(self, remap: bool = True) -> None:
        """Build the open graph of :attr:`edge_open` (``remap``: move ``state.edge`` onto it)."""
        offsets, neighbors, keep = open_csr(self.graph, self.edge_open)
        old_index = self.csr_index
        full = self.g_full
        ideal = full.motion[ACTIVE] == 0
        self.g = kgraph(
            offsets,
            neighbors,
            np.asarray(full.travel)[keep],
            None if ideal else np.asarray(full.agent_travel)[:, keep],
            full.motion,
            None if ideal else int(full.longest[0]),
            full.reach,
        )
        self.csr_index = keep
        if not self.edges_in_open_graph or not remap:
            return
        # sim.edge of agents in transit: the same edge's index in the new open graph (-1: it
        # was just blocked); nothing but the learners (which use the map's CSR) reads it.
        new_of_full = np.full(self.graph.neighbors.size, -1, np.int64)
        new_of_full[keep] = np.arange(keep.size)
        edge = self.state.edge
        for a in range(edge.size):
            if edge[a] >= 0:
                edge[a] = new_of_full[old_index[edge[a]]]

    def _remove(self, e: Event, rng: np.random.Generator) -> list[int]:
        ids = np.flatnonzero(self.active)
        if e.agents is not None:
            chosen = list(e.agents)
        else:
            # Partial Fisher-Yates over the active ids in increasing order, randint per pick.
            pool = [int(a) for a in ids]
            chosen = []
            for _ in range(e.count):
                j = randint(rng, len(pool))
                chosen.append(pool.pop(j))
        for a in chosen:
            if not self.active[a]:
                raise PatrolError(f"{e.where}.remove_agents: agent {a} is not in the patrol")
            self.active[a] = False
            self.state.arrive_at[a] = PARKED  # its pending arrival is cancelled
        if not self.active.any():
            raise PatrolError(f"{e.where}.remove_agents: no agent would be left")
        return chosen

    def _add(self, e: Event, rng: np.random.Generator) -> list[int]:
        n = self.graph.n_nodes
        if e.nodes is not None:
            nodes = _indices(self.graph, list(e.nodes))
        else:
            nodes = [randint(rng, n) for _ in range(e.count)]
        slots = list(range(self.next_slot, self.next_slot + len(nodes)))
        st = self.state
        if slots and slots[-1] >= st.position.size:
            raise PatrolError(f"{e.where}.add_agents: no agent slot left (schedule it in events)")
        self.next_slot += len(nodes)
        t = max(int(st.t[0]), 0)
        for a, v in zip(slots, nodes, strict=True):
            self.active[a] = True
            if st.belief.shape[0] > 1:
                st.belief[a] = st.last_visit  # briefed as it joins
            st.position[a] = st.origin[a] = v
            st.edge[a] = -1
            st.depart_at[a] = t
            st.arrive_at[a] = t + 1  # its first visit, then it decides in that cycle's order
        return slots


def need_hook(strategy: Strategy | None, e: Event) -> None:
    """A structural event ``e`` needs ``strategy``'s ``on_change`` hook (one line if not)."""
    if strategy is not None and strategy.on_change is None:
        raise PatrolError(
            f"{e.where}: strategy {strategy.name!r} does not support {e.kind} events "
            "(it has no on_change hook)"
        )


#: The state arrays of the world (:mod:`patrol_cli.sim.world`), unused in the ideal one.
_WORLD_ARRAYS = {
    f"sim.{k}" for k in ("leave_at", "calm_until", "noise_rng", "belief", "mail", "mail_ends",
                         "comm_rng")
}  # fmt: skip

#: Chunk of :func:`_copy_touching_less`, bytes.
_CHUNK = 1 << 20


def _copy_touching_less(dst: np.ndarray, src: np.ndarray) -> None:
    """``dst[...] = src``, skipping the chunks that are all zero bytes on both sides.

    A learner's compact table is reserved at full size and only its pages in use are
    resident; copying zeros over the rest would make all of it resident. Reading a
    page never written costs no memory. Exact: zero bytes are skipped, nothing else.
    """
    if dst.nbytes <= _CHUNK or not (dst.flags.c_contiguous and src.flags.c_contiguous):
        dst[...] = src
        return
    d, s = dst.reshape(-1).view(np.uint8), np.ascontiguousarray(src).reshape(-1).view(np.uint8)
    for lo in range(0, d.size, _CHUNK):
        hi = lo + _CHUNK
        if s[lo:hi].any() or d[lo:hi].any():
            d[lo:hi] = s[lo:hi]


def _merge(total: Acc, part: Acc) -> Acc:
    """Two adjacent windows' tallies as one (sums and maxima; exact, all integers)."""
    total.node_integral[...] += part.node_integral
    total.node_visits[...] += part.node_visits
    total.agent_node_visits[...] += part.agent_node_visits
    total.worst[0] = max(total.worst[0], part.worst[0])
    total.interval_count[0] += part.interval_count[0]
    total.interval_sum[0] += part.interval_sum[0]
    total.interval_sq[0] += part.interval_sq[0]
    total.interval_max[0] = max(total.interval_max[0], part.interval_max[0])
    total.decisions[0] += part.decisions[0]
    return total


def _indices(graph: Graph, ids: list[str]) -> list[int]:
    out = []
    for node in ids:
        try:
            out.append(graph.index_of(str(node)))
        except KeyError:
            raise PatrolError(f"start: node {node!r} is not in map {graph.name}") from None
    return out
