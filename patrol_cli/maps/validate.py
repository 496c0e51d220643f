"""The one place where raw nodes and edges become a validated :class:`Graph`.

Every loader (own YAML, SimPatrol XML, patrolling_sim ``.graph``, generators)
parses its format into node ids and :class:`RawEdge` records, then calls
:func:`build_graph`. Each problem raises one :class:`~patrol_cli.errors.MapError`
whose single line starts with the file path (or generator string) and names the
node or edge at fault.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from patrol_cli.errors import MapError
from patrol_cli.maps.graph import Graph

# How many node ids a "disconnected" message lists before eliding the rest.
_MAX_IDS_SHOWN = 5


class MapWarning(UserWarning):
    """A map that loads, but not exactly as written (a duplicate edge was merged)."""


@dataclass(frozen=True)
class RawEdge:
    """One edge as a loader read it, before validation.

    Attributes:
        source: Source node id.
        target: Target node id.
        length: Edge length, not yet checked.
        where: Where the edge was written, for messages (``edges[3] at line 12``, ``edge e55``).
    """

    source: str
    target: str
    length: float
    where: str


def listed_both_ways(
    arcs: Sequence[tuple[str, str, float, str]],
) -> tuple[bool, list[RawEdge]]:
    """``(directed, edges)`` from adjacency entries ``(source, target, length, where)``.

    Formats that list every edge at both ends (patrolling_sim, M2Bench): when each
    entry has its reverse with the same length the map is undirected and one end of
    each edge is kept (the one whose integer source id is not above its target;
    self-loops stay for :func:`build_graph` to report); otherwise the whole map is
    directed, every entry an edge.
    """
    lengths: dict[tuple[str, str], set[float]] = {}
    for s, t, length, _ in arcs:
        lengths.setdefault((s, t), set()).add(length)
    directed = any(length not in lengths.get((t, s), ()) for s, t, length, _ in arcs)
    edges = [
        RawEdge(s, t, float(length), where)
        for s, t, length, where in arcs
        if directed or int(s) <= int(t)
    ]
    return directed, edges


def build_graph(
    origin: str,
    name: str,
    node_ids: Sequence[str],
    edges: Sequence[RawEdge],
    *,
    directed: bool = False,
    coords: np.ndarray | Sequence[Sequence[float]] | None = None,
    description: str = "",
    source: str = "",
    node_where: Sequence[str] | None = None,
    priority: dict[str, object] | Sequence[object] | None = None,
    priority_where: str = "priority",
    scale: float | None = None,
) -> Graph:
    """Validate raw nodes and edges and build the CSR :class:`Graph`.

    Args:
        origin: File path or generator string; every message starts with it.
        name: Map name.
        node_ids: Node ids in index order.
        edges: Raw edges; in an undirected map ``(u, v)`` and ``(v, u)`` are the same edge.
        directed: True when each edge is one-way.
        coords: ``[n, 2]`` node positions, or None.
        description: One line about the map.
        source: Where the map comes from.
        node_where: Per node, where it was written (for duplicate-id messages).
        priority: Node priorities: a mapping node id -> value (unlisted nodes 1) or one
            value per node in index order; None: every node 1.
        priority_where: How messages name the priority field (``priority``, ``<node> #3``).
        scale: Metres per length unit, or None when unknown.

    Returns:
        The validated graph.

    Raises:
        MapError: On an empty or disconnected graph, a duplicate node id, an edge with an
            unknown node, a self-loop, a non-positive or non-finite length, or a duplicate
            edge with a different length, or a priority that is not a positive finite number
            or names an unknown node.

    Warns:
        MapWarning: Once per duplicate edge with the same length (it is merged).
    """
    if len(node_ids) == 0:
        raise MapError(f"{origin}: empty graph: no nodes")
    where_node = list(node_where) if node_where is not None else [f"node {v!r}" for v in node_ids]
    index: dict[str, int] = {}
    for i, v in enumerate(node_ids):
        if v in index:
            raise MapError(
                f"{origin}: {where_node[i]}: duplicate node id {v!r} "
                f"(first at {where_node[index[v]]})"
            )
        index[v] = i
    n = len(node_ids)

    xy = _check_coords(origin, coords, n)

    # key -> (length, where) of the first occurrence; insertion order keeps file order.
    seen: dict[tuple[int, int], tuple[float, str]] = {}
    arrow = "->" if directed else "--"
    for e in edges:
        label = f"{e.where} ({e.source} {arrow} {e.target})"
        for endpoint in (e.source, e.target):
            if endpoint not in index:
                raise MapError(f"{origin}: {label}: unknown node {endpoint!r}")
        if e.source == e.target:
            raise MapError(f"{origin}: {label}: self-loop at node {e.source!r}")
        length = e.length
        if not (isinstance(length, (int, float)) and math.isfinite(length) and length > 0):
            raise MapError(f"{origin}: {label}: length must be positive and finite, got {length!r}")
        iu, iv = index[e.source], index[e.target]
        key = (iu, iv) if directed or iu < iv else (iv, iu)
        if key in seen:
            first_length, first_where = seen[key]
            if first_length != length:
                raise MapError(
                    f"{origin}: {label}: duplicate edge with length {length!r}, "
                    f"but {first_where} gives {first_length!r}"
                )
            warnings.warn(
                f"{origin}: {label}: duplicate of {first_where} "
                f"with the same length {length!r}; merged",
                MapWarning,
                stacklevel=2,
            )
            continue
        seen[key] = (float(length), e.where)

    offsets, neighbors, lengths = _csr(n, seen, directed)
    _check_connected(origin, node_ids, offsets, neighbors, directed)
    weights = check_priorities(origin, priority, node_ids, index, priority_where)
    return Graph(
        name=name,
        node_ids=tuple(node_ids),
        offsets=offsets,
        neighbors=neighbors,
        lengths=lengths,
        directed=directed,
        coords=xy,
        description=description,
        source=source,
        priority=weights,
        scale=_check_scale(origin, scale),
    )


def _check_scale(origin: str, scale: float | None) -> float | None:
    if scale is None:
        return None
    if isinstance(scale, bool) or not isinstance(scale, int | float):
        raise MapError(f"{origin}: scale: expected metres per length unit, got {scale!r}")
    if not (math.isfinite(scale) and scale > 0):
        raise MapError(f"{origin}: scale: must be positive and finite, got {scale!r}")
    return float(scale)


def check_priorities(
    origin: str,
    priority: dict[str, object] | Sequence[object] | None,
    node_ids: Sequence[str],
    index: dict[str, int],
    where: str = "priority",
) -> np.ndarray | None:
    """Node priorities as ``float64[n]`` (None when absent); one-line errors naming the node.

    A priority must be a positive finite number (``priority <= 0`` is rejected).
    """
    if priority is None:
        return None
    n = len(node_ids)
    out = np.ones(n, np.float64)
    if isinstance(priority, dict):
        items = [(str(k), v) for k, v in priority.items()]
    else:
        values = list(priority)
        if len(values) != n:
            raise MapError(f"{origin}: {where}: {len(values)} priorities for {n} nodes")
        items = list(zip(node_ids, values, strict=True))
    for node, value in items:
        if node not in index:
            raise MapError(f"{origin}: {where}.{node}: unknown node {node!r}")
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not (math.isfinite(value) and value > 0)
        ):
            raise MapError(
                f"{origin}: {where}.{node}: priority must be a positive finite number, "
                f"got {value!r}"
            )
        out[index[node]] = float(value)
    return out


def _check_coords(
    origin: str, coords: np.ndarray | Sequence[Sequence[float]] | None, n: int
) -> np.ndarray | None:
    if coords is None:
        return None
    try:
        xy = np.array(coords, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MapError(f"{origin}: coordinates are not numbers: {exc}") from None
    if xy.shape != (n, 2):
        raise MapError(f"{origin}: coordinates must have shape ({n}, 2), got {xy.shape}")
    if not np.isfinite(xy).all():
        bad = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
        raise MapError(f"{origin}: node #{bad}: coordinates must be finite, got {xy[bad].tolist()}")
    xy.setflags(write=False)
    return xy


def _csr(
    n: int, edges: dict[tuple[int, int], tuple[float, str]], directed: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = len(edges)
    src = np.fromiter((k[0] for k in edges), dtype=np.int64, count=m)
    dst = np.fromiter((k[1] for k in edges), dtype=np.int64, count=m)
    lng = np.fromiter((v[0] for v in edges.values()), dtype=np.float64, count=m)
    if not directed:
        # An undirected edge is stored in both directions.
        src, dst, lng = np.concatenate([src, dst]), np.concatenate([dst, src]), np.tile(lng, 2)
    order = np.lexsort((dst, src))  # by row, then by neighbour index within the row
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=offsets[1:])
    return offsets, dst[order], lng[order]


def reach(start: int, offsets: np.ndarray, neighbors: np.ndarray) -> np.ndarray:
    """``bool[n]``: the nodes reachable from ``start`` along the CSR's edges."""
    seen = np.zeros(offsets.size - 1, dtype=bool)
    seen[start] = True
    stack = [start]
    while stack:
        u = stack.pop()
        for v in neighbors[offsets[u] : offsets[u + 1]]:
            if not seen[v]:
                seen[v] = True
                stack.append(int(v))
    return seen


def transpose(offsets: np.ndarray, neighbors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CSR of the reversed edges (``offsets``, ``neighbors``), sources in order."""
    n = offsets.size - 1
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(offsets))
    order = np.lexsort((src, neighbors))
    t_offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(neighbors, minlength=n), out=t_offsets[1:])
    return t_offsets, src[order]


def _check_connected(
    origin: str,
    node_ids: Sequence[str],
    offsets: np.ndarray,
    neighbors: np.ndarray,
    directed: bool,
) -> None:
    n = offsets.size - 1
    if directed:
        forward = reach(0, offsets, neighbors)
        backward = reach(0, *transpose(offsets, neighbors))
        if forward.all() and backward.all():
            return
        components = _strong_components(offsets, neighbors)
        what = "not strongly connected"
        kind = "strongly connected components"
    else:
        components = []
        unseen = np.ones(n, dtype=bool)
        while unseen.any():
            comp = reach(int(np.argmax(unseen)), offsets, neighbors)
            components.append(sorted(np.flatnonzero(comp).tolist()))
            unseen &= ~comp
        if len(components) == 1:
            return
        what = "disconnected"
        kind = "components"
    components.sort(key=lambda c: (-len(c), c[0]))
    sizes = ", ".join(str(len(c)) for c in components)
    smallest = [node_ids[i] for i in components[-1]]
    shown = ", ".join(smallest[:_MAX_IDS_SHOWN])
    if len(smallest) > _MAX_IDS_SHOWN:
        shown += ", ..."
    raise MapError(
        f"{origin}: {what}: {len(components)} {kind} of sizes {sizes}; the smallest holds {shown}"
    )


def _strong_components(offsets: np.ndarray, neighbors: np.ndarray) -> list[list[int]]:
    import networkx as nx  # only on the error path: a valid map never needs it

    g = nx.DiGraph()
    n = offsets.size - 1
    g.add_nodes_from(range(n))
    for u in range(n):
        g.add_edges_from((u, int(v)) for v in neighbors[offsets[u] : offsets[u + 1]])
    return [sorted(c) for c in nx.strongly_connected_components(g)]
