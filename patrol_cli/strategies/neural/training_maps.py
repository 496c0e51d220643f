"""The maps the graph-neural patroller trains on: generated, never the shipped ones.

A draw (:func:`draw_map`) picks a size ``n`` uniformly in ``[nodes_min, nodes_max]``
(default 10-150), a family uniformly, and a mean edge length uniformly in
``[length_min, length_max]`` (default 3-30, metres in ``world: robots``):

``geometric``
    n points uniform in a square; the edges of their Delaunay triangulation, then
    each edge removed with probability 0.4 while the graph stays connected, so nodes
    have degree 2-5 as in a building's corridors; lengths Euclidean.
``grid``
    the smallest grid with at least n/0.8 cells, nodes deleted at random (keeping the
    graph connected) down to n, unit spacing jittered by ±30 %.
``tree``
    a random spanning tree of n uniform points (their Euclidean minimum spanning tree)
    plus ``n // 10`` extra edges between near nodes: corridors with few loops, as in
    Santana et al.'s Map B.
``ring``
    rooms on a ring: a cycle of n nodes with ``n // 8`` chords, lengths uniform in
    [0.5, 1.5] x the mean.

Lengths are then scaled so their mean is the drawn one and rounded up to integers
(travel times in cycles at speed 1). The generator is the caller's, so a draw is
reproducible from a seed. The team size is uniform in ``[1, min(agents_max, n // 2)]``.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from patrol_cli.maps.graph import Graph
from patrol_cli.maps.validate import RawEdge, build_graph

FAMILIES = ("geometric", "grid", "tree", "ring")


class MapDistribution(BaseModel):
    """The training maps and teams (a spec's ``neural.maps`` block)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    nodes_min: int = Field(10, ge=3)
    nodes_max: int = Field(150, ge=3, le=2000)
    agents_min: int = Field(1, ge=1)
    agents_max: int = Field(25, ge=1)
    length_min: float = Field(3.0, gt=0)
    length_max: float = Field(30.0, gt=0)
    families: tuple[str, ...] = FAMILIES

    @model_validator(mode="after")
    def _ordered(self) -> MapDistribution:
        if self.nodes_max < self.nodes_min:
            raise ValueError("nodes_max: must be at least nodes_min")
        if self.agents_max < self.agents_min:
            raise ValueError("agents_max: must be at least agents_min")
        if self.length_max < self.length_min:
            raise ValueError("length_max: must be at least length_min")
        unknown = [f for f in self.families if f not in FAMILIES]
        if unknown or not self.families:
            raise ValueError(f"families: choose from {', '.join(FAMILIES)}")
        return self


def _connected(n: int, edges: set[tuple[int, int]]) -> bool:
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    parts = n
    for u, v in edges:
        a, b = find(u), find(v)
        if a != b:
            parent[a] = b
            parts -= 1
    return parts == 1


def _mst(points: np.ndarray) -> set[tuple[int, int]]:
    """Prim's algorithm on the complete Euclidean graph (n <= a few thousand)."""
    n = len(points)
    inside = np.zeros(n, bool)
    best = np.full(n, np.inf)
    link = np.zeros(n, np.int64)
    best[0] = 0.0
    edges: set[tuple[int, int]] = set()
    for _ in range(n):
        u = int(np.argmin(np.where(inside, np.inf, best)))
        inside[u] = True
        if u != 0:
            edges.add((min(u, int(link[u])), max(u, int(link[u]))))
        d = np.linalg.norm(points - points[u], axis=1)
        closer = ~inside & (d < best)
        best[closer] = d[closer]
        link[closer] = u
    return edges


def _prune(n: int, edges: set[tuple[int, int]], p: float, rng: np.random.Generator) -> set:
    kept = set(edges)
    for e in sorted(edges):
        if rng.random() < p:
            kept.discard(e)
            if not _connected(n, kept):
                kept.add(e)
    return kept


def _geometric(n: int, rng: np.random.Generator) -> tuple[np.ndarray, set]:
    from scipy.spatial import Delaunay

    points = rng.random((n, 2))
    edges: set[tuple[int, int]] = set()
    for simplex in Delaunay(points).simplices:
        for i in range(3):
            u, v = int(simplex[i]), int(simplex[(i + 1) % 3])
            edges.add((min(u, v), max(u, v)))
    return points, _prune(n, edges, 0.4, rng)


def _grid(n: int, rng: np.random.Generator) -> tuple[np.ndarray, set]:
    side = int(np.ceil(np.sqrt(n / 0.8)))
    rows = max(2, side)
    cols = max(2, int(np.ceil(n / 0.8 / rows)))
    cells = [(r, c) for r in range(rows) for c in range(cols)]
    alive = set(range(len(cells)))

    def edges_of(keep: set[int]) -> set[tuple[int, int]]:
        out = set()
        for i in keep:
            r, c = cells[i]
            for j in (i + 1 if c + 1 < cols else -1, i + cols if r + 1 < rows else -1):
                if j >= 0 and j in keep:
                    out.add((i, j))
        return out

    for i in rng.permutation(len(cells)):
        if len(alive) <= n:
            break
        trial = alive - {int(i)}
        index = {v: k for k, v in enumerate(sorted(trial))}
        if _connected(len(trial), {(index[u], index[v]) for u, v in edges_of(trial)}):
            alive = trial
    keep = sorted(alive)
    index = {v: k for k, v in enumerate(keep)}
    points = np.array([cells[i] for i in keep], np.float64)[:, ::-1]
    points += rng.uniform(-0.3, 0.3, points.shape)
    return points, {(index[u], index[v]) for u, v in edges_of(alive)}


def _tree(n: int, rng: np.random.Generator) -> tuple[np.ndarray, set]:
    points = rng.random((n, 2))
    edges = _mst(points)
    for _ in range(n // 10):
        u = int(rng.integers(n))
        d = np.linalg.norm(points - points[u], axis=1)
        for v in np.argsort(d)[1:6]:
            e = (min(u, int(v)), max(u, int(v)))
            if e not in edges:
                edges.add(e)
                break
    return points, edges


def _ring(n: int, rng: np.random.Generator) -> tuple[np.ndarray, set]:
    angle = 2 * np.pi * np.arange(n) / n
    points = np.stack([np.cos(angle), np.sin(angle)], 1)
    edges = {(min(i, (i + 1) % n), max(i, (i + 1) % n)) for i in range(n)}
    for _ in range(n // 8):
        u, v = (int(x) for x in rng.choice(n, 2, replace=False))
        edges.add((min(u, v), max(u, v)))
    return points, edges


def draw_map(dist: MapDistribution, rng: np.random.Generator) -> Graph:
    """One training map of the distribution, from ``rng``."""
    n = int(rng.integers(dist.nodes_min, dist.nodes_max + 1))
    family = dist.families[int(rng.integers(len(dist.families)))]
    points, edges = {"geometric": _geometric, "grid": _grid, "tree": _tree, "ring": _ring}[family](
        n, rng
    )
    n = len(points)
    pairs = sorted(edges)
    if family == "ring":
        raw = rng.uniform(0.5, 1.5, len(pairs))
    else:
        raw = np.array([np.linalg.norm(points[u] - points[v]) for u, v in pairs])
    mean = rng.uniform(dist.length_min, dist.length_max)
    lengths = np.maximum(1.0, np.ceil(raw / raw.mean() * mean))
    ids = [str(i) for i in range(n)]
    name = f"train-{family}-{n}"
    return build_graph(
        name,
        name,
        ids,
        [RawEdge(ids[u], ids[v], float(w), f"edge {k}") for k, ((u, v), w) in
         enumerate(zip(pairs, lengths, strict=True))],
        coords=points * mean / max(raw.mean(), 1e-9),
        description=f"generated training map ({family}, {n} nodes)",
        source="patrol_cli.strategies.neural.training_maps",
        scale=1.0,
    )  # fmt: skip


def draw_team(dist: MapDistribution, n_nodes: int, rng: np.random.Generator) -> int:
    """A team size for a map of ``n_nodes``: uniform in ``[agents_min, min(agents_max, n/2)]``."""
    hi = max(dist.agents_min, min(dist.agents_max, n_nodes // 2))
    return int(rng.integers(dist.agents_min, hi + 1))


__all__ = ["FAMILIES", "MapDistribution", "draw_map", "draw_team"]
