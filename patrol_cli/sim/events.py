"""Scheduled changes of the world: blocked and reopened edges, priorities, agents lost and added.

The rules are in :mod:`patrol_cli.sim.semantics` ("Events at cycle boundaries"). This
module holds the events as plain records, their static checks against a map (a
blocked edge must exist; the open graph must stay connected unless
``allow_disconnect``; no node may lose its last open out-edge) and the open-edge
bookkeeping. :class:`patrol_cli.sim.simulation.Simulation` applies them between
segments of the one compiled loop (or of the reference loop).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from patrol_cli.errors import PatrolError
from patrol_cli.maps.graph import Graph
from patrol_cli.maps.validate import reach as reach_from
from patrol_cli.maps.validate import transpose
from patrol_cli.sim.state import PARKED as PARKED  # re-exported (events park agents)

Phase = Literal["train", "eval"]
KINDS = ("block_edge", "open_edge", "priority", "remove_agents", "add_agents")


@dataclass(frozen=True)
class Event:
    """One scheduled change.

    Attributes:
        at: Cycles after the phase's origin (see the semantics).
        phase: ``train`` or ``eval``.
        kind: One of :data:`KINDS`.
        edge: ``block_edge`` / ``open_edge``: node ids ``(u, v)``.
        priority: ``priority``: node id -> new priority (> 0).
        count: ``remove_agents`` / ``add_agents``: how many (when ``agents`` / ``nodes``
            do not list them).
        agents: ``remove_agents``: the agent ids to remove, or None (seeded draw).
        nodes: ``add_agents``: the new agents' nodes, or None (seeded draw).
        where: How messages name the event (``events[2]``).
    """

    at: int
    phase: Phase
    kind: str
    edge: tuple[str, str] | None = None
    priority: dict[str, float] = field(default_factory=dict)
    count: int = 0
    agents: tuple[int, ...] | None = None
    nodes: tuple[str, ...] | None = None
    where: str = "events"

    @property
    def structural(self) -> bool:
        """Whether the event changes the graph or the population (not only priorities)."""
        return self.kind != "priority"


def added_agents(events: Sequence[Event]) -> int:
    """How many agent slots the ``add_agents`` events need beyond the starting population."""
    return sum(e.count for e in events if e.kind == "add_agents")


def edge_indices(graph: Graph, u: str, v: str, where: str) -> list[int]:
    """The CSR indices of edge ``u -> v`` (and ``v -> u`` on an undirected map)."""
    try:
        iu, iv = graph.index_of(str(u)), graph.index_of(str(v))
    except KeyError:
        missing = u if str(u) not in graph.node_ids else v
        raise PatrolError(f"{where}: node {missing!r} is not in map {graph.name}") from None
    out = []
    pairs = [(iu, iv)] if graph.directed else [(iu, iv), (iv, iu)]
    for a, b in pairs:
        row = graph.neighbors[graph.offsets[a] : graph.offsets[a + 1]]
        hit = np.flatnonzero(row == b)
        if hit.size == 0:
            raise PatrolError(f"{where}: map {graph.name} has no edge {u} -- {v}")
        out.append(int(graph.offsets[a] + hit[0]))
    return out


def check_open(graph: Graph, edge_open: np.ndarray, where: str, allow_disconnect: bool) -> None:
    """Refuse an open-edge set that strands a node or (unless allowed) disconnects the graph."""
    n = graph.n_nodes
    for v in range(n):
        lo, hi = int(graph.offsets[v]), int(graph.offsets[v + 1])
        if not edge_open[lo:hi].any():
            raise PatrolError(
                f"{where}: node {graph.node_ids[v]!r} would have no open edge left "
                "(agents never wait on a node)"
            )
    if allow_disconnect:
        return
    offsets, neighbors = open_csr(graph, edge_open)[:2]
    reach = reach_from(0, offsets, neighbors)
    if not reach.all():
        lost = [graph.node_ids[i] for i in np.flatnonzero(~reach)[:5]]
        raise PatrolError(
            f"{where}: blocking disconnects map {graph.name} (unreachable from "
            f"{graph.node_ids[0]}: {', '.join(lost)}); set allow_disconnect: true to allow it"
        )
    if graph.directed:
        # Strongly connected: every node also reaches node 0.
        back = reach_from(0, *transpose(offsets, neighbors))
        if not back.all():
            raise PatrolError(
                f"{where}: blocking leaves map {graph.name} not strongly connected; "
                "set allow_disconnect: true to allow it"
            )


def open_csr(graph: Graph, edge_open: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The open graph as CSR: ``(offsets, neighbors, csr_index)``.

    ``csr_index`` maps each of its edges to the full map's CSR index.
    """
    keep = np.flatnonzero(edge_open)
    src = np.repeat(np.arange(graph.n_nodes, dtype=np.int64), np.diff(graph.offsets))
    offsets = np.zeros(graph.n_nodes + 1, np.int64)
    np.cumsum(np.bincount(src[keep], minlength=graph.n_nodes), out=offsets[1:])
    return offsets, np.asarray(graph.neighbors)[keep].astype(np.int64), keep.astype(np.int64)


def check_events(
    graph: Graph, events: Sequence[Event], agents: int, allow_disconnect: bool = False
) -> None:
    """Static checks of a phase-ordered event list against a map and a starting population.

    Every edge exists, the open graph after every block keeps each node an open edge
    and (unless ``allow_disconnect``) stays connected, every priority names a node and
    is positive, removals never leave the patrol empty, listed agents and nodes exist.
    """
    edge_open = np.ones(graph.neighbors.size, bool)
    active = agents
    slots = agents
    removed: set[int] = set()
    for e in sorted(events, key=lambda x: (x.phase != "train", x.at)):
        if e.kind in ("block_edge", "open_edge"):
            assert e.edge is not None
            ks = edge_indices(graph, e.edge[0], e.edge[1], e.where)
            edge_open[ks] = e.kind == "open_edge"
            if e.kind == "block_edge":
                check_open(graph, edge_open, e.where, allow_disconnect)
        elif e.kind == "priority":
            for node, value in e.priority.items():
                if str(node) not in graph.node_ids:
                    raise PatrolError(
                        f"{e.where}.priority: node {node!r} is not in map {graph.name}"
                    )
                if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                    raise PatrolError(
                        f"{e.where}.priority.{node}: priority must be a positive finite number, "
                        f"got {value!r}"
                    )
        elif e.kind == "remove_agents":
            if e.agents is not None:
                for a in e.agents:
                    if not 0 <= a < slots or a in removed:
                        raise PatrolError(
                            f"{e.where}.remove_agents: agent {a} is not in the patrol"
                        )
                    removed.add(a)
            if e.count >= active:
                raise PatrolError(
                    f"{e.where}.remove_agents: removing {e.count} of {active} agents leaves none"
                )
            active -= e.count
        elif e.kind == "add_agents":
            if e.nodes is not None:
                for node in e.nodes:
                    if str(node) not in graph.node_ids:
                        raise PatrolError(
                            f"{e.where}.add_agents: node {node!r} is not in map {graph.name}"
                        )
            active += e.count
            slots += e.count


def event_from_dict(d: dict, where: str = "events") -> Event:
    """An :class:`Event` from its spec form (``{at, phase, <kind>: ...}``)."""
    kinds = [k for k in KINDS if d.get(k) is not None]
    if len(kinds) != 1:
        raise PatrolError(f"{where}: an event has exactly one of: {', '.join(KINDS)}")
    kind = kinds[0]
    value = d[kind]
    common = {"at": int(d["at"]), "phase": d.get("phase", "eval"), "kind": kind, "where": where}
    if kind in ("block_edge", "open_edge"):
        u, v = value
        return Event(**common, edge=(str(u), str(v)))
    if kind == "priority":
        return Event(**common, priority={str(k): float(x) for k, x in value.items()})
    if kind == "remove_agents":
        if isinstance(value, list):
            return Event(**common, count=len(value), agents=tuple(int(a) for a in value))
        return Event(**common, count=int(value))
    if isinstance(value, dict):
        nodes = value.get("nodes")
        count = int(value["count"])
        if nodes is not None and len(nodes) != count:
            raise PatrolError(f"{where}.add_agents: {len(nodes)} nodes for {count} agents")
        return Event(
            **common, count=count, nodes=tuple(str(x) for x in nodes) if nodes is not None else None
        )
    return Event(**common, count=int(value))


def events_of(dicts: Sequence[dict]) -> list[Event]:
    """Every event of a spec's ``events:`` list, named ``events.<i>`` in messages."""
    return [event_from_dict(d, f"events.{i}") for i, d in enumerate(dicts)]
