"""The patrol graph: node ids at the edges of the system, CSR arrays inside.

A ``Graph`` is immutable. Nodes are indexed ``0..n-1`` in the order of
``node_ids``. Out-neighbours of node ``u`` are
``neighbors[offsets[u]:offsets[u+1]]``, sorted by node index, with the edge
lengths in ``lengths`` at the same positions. An undirected graph stores each
edge in both directions. Travel times (integer cycles) are derived on demand
by :meth:`Graph.travel_time`, so one loaded map serves every ``weights`` and
``speed`` setting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Weights = Literal["real", "unit"]


@dataclass(frozen=True, eq=False)
class Graph:
    """A validated patrol graph.

    Attributes:
        name: Short name of the map (``map_b``, ``ring:8``).
        node_ids: Node ids, position = node index.
        offsets: ``int64[n+1]`` CSR row offsets.
        neighbors: ``int64[m]`` out-neighbour indices, sorted within each row.
        lengths: ``float64[m]`` edge lengths aligned with ``neighbors``.
        directed: True when each stored edge is one-way.
        coords: ``float64[n, 2]`` positions, or None when the source has none.
        description: One line about the map.
        source: Where the map comes from.
        priority: ``float64[n]`` node priorities (all > 0), or None when every node has
            priority 1 (the default; see :attr:`priorities`).
        scale: Metres per length unit (a patrolling_sim map's metres per pixel), or None
            when the source gives none (a world in metres then takes one unit as 1 m).
    """

    name: str
    node_ids: tuple[str, ...]
    offsets: np.ndarray
    neighbors: np.ndarray
    lengths: np.ndarray
    directed: bool = False
    coords: np.ndarray | None = None
    description: str = ""
    source: str = ""
    priority: np.ndarray | None = None
    scale: float | None = None
    _index: dict[str, int] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", {v: i for i, v in enumerate(self.node_ids)})
        for arr in (self.offsets, self.neighbors, self.lengths):
            arr.setflags(write=False)
        if self.priority is not None:
            self.priority.setflags(write=False)

    @property
    def priorities(self) -> np.ndarray:
        """Every node's priority (``float64[n]``; 1 where the map gives none)."""
        if self.priority is None:
            return np.ones(self.n_nodes, np.float64)
        return self.priority

    @property
    def has_priorities(self) -> bool:
        """Whether some node's priority is not 1."""
        return self.priority is not None and bool(np.any(self.priority != 1.0))

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.node_ids)

    @property
    def n_edges(self) -> int:
        """Number of distinct edges (undirected edges counted once)."""
        m = int(self.neighbors.size)
        return m if self.directed else m // 2

    @property
    def degree(self) -> np.ndarray:
        """Out-degree of every node (``int64[n]``)."""
        return np.diff(self.offsets)

    @property
    def max_degree(self) -> int:
        """Largest out-degree."""
        return int(self.degree.max())

    def index_of(self, node_id: str) -> int:
        """Index of a node id; ``KeyError`` when unknown."""
        return self._index[node_id]

    def edge_list(self) -> list[tuple[int, int, float]]:
        """Distinct edges as ``(source, target, length)``; undirected ones once, u < v."""
        out = []
        for u in range(self.n_nodes):
            for k in range(self.offsets[u], self.offsets[u + 1]):
                v = int(self.neighbors[k])
                if self.directed or u < v:
                    out.append((u, v, float(self.lengths[k])))
        return out

    def travel_time(self, weights: Weights = "real", speed: float = 1.0) -> np.ndarray:
        """Travel time in cycles of every CSR edge (``int64[m]``).

        An edge of length L takes ``ceil(L / speed)`` cycles, at least 1;
        ``weights="unit"`` makes every edge one cycle (the paper's non-weighted graphs).
        """
        if weights == "unit":
            return np.ones(self.neighbors.size, dtype=np.int64)
        if weights != "real":
            raise ValueError(f"weights must be 'real' or 'unit', not {weights!r}")
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be a positive number, not {speed!r}")
        # Guard against 3.0000000001 / 1.0 -> 4 from float noise in the source files.
        cycles = np.ceil(np.round(self.lengths / speed, 9))
        return np.maximum(cycles, 1).astype(np.int64)
