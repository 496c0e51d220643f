"""Closed walks and shortest paths on large maps, with no n × n matrix.

:func:`patrol_cli.strategies.paths.single_cycle_walk` uses this module above
:data:`patrol_cli.strategies.paths.DENSE_MAX_NODES` nodes, where the all-pairs
matrix and the local search over it would cost O(n³) time and n² memory.

* :func:`candidates` — the sparse candidate set of the tour: for every node its
  :data:`CANDIDATES` nearest nodes in the shortest-path metric, with the nodes as
  near as the last of them up to twice as many (a Dijkstra search from each node that
  stops there), and its graph neighbours,
  each pair with its shortest travel time. O(n · k log k) time, O(n · k) memory.
* :func:`lkh_tour` — a short Hamiltonian cycle of the metric closure restricted to
  those candidates, by LKH-3 (Helsgaun 2017, through the ``elkai`` package): the
  candidate pairs are the problem's edges (TSPLIB ``EDGE_LIST``), every other pair
  costs LKH's large constant, so the tour uses candidate pairs wherever it can.
  Fixed seed and trial count: the same map gives the same tour.
* :func:`tree_walk` — the fallback: the doubled minimum spanning tree walked depth
  first, every tree edge down and back up, so C = 2 · MST ≤ 2 · the optimal closed
  walk (any closed walk visiting every node contains a spanning tree: the classical
  doubled-tree 2-approximation). For a directed map, the depth-first preorder of an
  out-tree, each leg a shortest path.
* :func:`expand_legs` — a node order made a walk of CSR edges, each leg a shortest
  path found by a Dijkstra search from its start that stops at its end.
* :func:`dijkstra_all_pairs` — :func:`patrol_cli.strategies.paths.all_pairs`' tables
  by one Dijkstra search per source: O(n · m log n) time instead of Floyd–Warshall's
  O(n³), for strategies that keep the tables on large maps.

Every search settles nodes in (distance, node) order and replaces a predecessor only
on a strict improvement, so results do not depend on anything but the map.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from numba import njit

#: Nearest nodes (shortest-path metric) of every node in the tour's candidate set.
CANDIDATES = 10
#: Fixed seed of LKH-3: the tour is a property of the map, not of a run.
LKH_SEED = 2004
#: LKH-3's trial budget: ``max(1, min(LKH_MAX_TRIALS, LKH_TRIAL_BUDGET // n))``
#: trials (one from 10 000 nodes on); a trial costs about O(n) or a little more.
LKH_TRIAL_BUDGET = 10_000
LKH_MAX_TRIALS = 100
#: LKH-3's move type: sequential 3-opt moves. Its default (5-opt) found tours 0.1-0.4 %
#: shorter at 5-15x the time per trial (docs/performance.md).
LKH_MOVE_TYPE = 3
#: What LKH-3 charges for a pair outside the candidate set (``Distance_LARGE``);
#: candidate weights must stay well below it.
LKH_LARGE = 10_000_000
#: Largest candidate weight handed to LKH-3; heavier maps take the tree walk.
LKH_MAX_WEIGHT = LKH_LARGE // 100


class SolverUnavailable(Exception):
    """The TSP solver is not installed or failed on this problem."""


# --- a binary heap of (distance, node), smallest first ----------------------------------------


@njit(cache=True, inline="always")
def _less(hd, hn, i, j):
    return hd[i] < hd[j] or (hd[i] == hd[j] and hn[i] < hn[j])


@njit(cache=True, inline="always")
def _push(hd, hn, size, d, v):
    i = size
    hd[i] = d
    hn[i] = v
    while i > 0:
        p = (i - 1) // 2
        if _less(hd, hn, i, p):
            hd[i], hd[p] = hd[p], hd[i]
            hn[i], hn[p] = hn[p], hn[i]
            i = p
        else:
            break
    return size + 1


@njit(cache=True, inline="always")
def _pop(hd, hn, size):
    """Remove the root (read ``hd[0], hn[0]`` first); the new size."""
    size -= 1
    hd[0] = hd[size]
    hn[0] = hn[size]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= size:
            break
        b = a + 1
        c = b if b < size and _less(hd, hn, b, a) else a
        if _less(hd, hn, c, i):
            hd[i], hd[c] = hd[c], hd[i]
            hn[i], hn[c] = hn[c], hn[i]
            i = c
        else:
            break
    return size


# --- candidates --------------------------------------------------------------------------------


@njit(cache=True)
def _nearest(offsets, neighbors, travel, k):
    """Every node's k nearest nodes and its graph neighbours: ``(src, dst, dist)``.

    The nodes as near as the k-th come in too, up to 2k in all.
    """
    n = offsets.size - 1
    m = neighbors.size
    dist = np.zeros(n, np.int64)
    stamp = np.zeros(n, np.int64)  # == 2s+1 reached from s, == 2s+2 settled
    hd = np.empty(m + 1, np.int64)
    hn = np.empty(m + 1, np.int64)
    cap = n * (2 * k + 1) + m
    out_u = np.empty(cap, np.int64)
    out_v = np.empty(cap, np.int64)
    out_d = np.empty(cap, np.int64)
    count = 0
    for s in range(n):
        reached = 2 * s + 1
        settled = 2 * s + 2
        stamp[s] = reached
        dist[s] = 0
        size = _push(hd, hn, 0, 0, s)
        found = 0
        last = -1  # the k-th nearest's distance, once found: its ties come in too
        while size > 0:
            d = hd[0]
            u = hn[0]
            if last >= 0 and (d > last or found > 2 * k):
                break
            size = _pop(hd, hn, size)
            if stamp[u] == settled or d > dist[u]:
                continue
            stamp[u] = settled
            if u != s:
                out_u[count] = s
                out_v[count] = u
                out_d[count] = d
                count += 1
            found += 1
            if found == k + 1:
                last = d
            for e in range(offsets[u], offsets[u + 1]):
                w = neighbors[e]
                c = d + travel[e]
                if stamp[w] != settled and (stamp[w] != reached or c < dist[w]):
                    stamp[w] = reached
                    dist[w] = c
                    size = _push(hd, hn, size, c, w)
        # The graph neighbours, at their shortest distance (found by the search, or
        # at most the edge's travel when the search stopped before them).
        for e in range(offsets[s], offsets[s + 1]):
            w = neighbors[e]
            if w != s and stamp[w] != settled:
                out_u[count] = s
                out_v[count] = w
                out_d[count] = dist[w] if stamp[w] == reached else travel[e]
                count += 1
    return out_u[:count], out_v[:count], out_d[:count]


def candidates(
    offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray, k: int = CANDIDATES
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tour's candidate pairs ``(u, v, d)``, ``u < v``, once each, sorted.

    ``d`` is the shortest travel time between u and v of a symmetric metric (the
    smaller of the two searches' values when a neighbour was cut off).
    """
    u, v, d = _nearest(offsets, neighbors, travel, int(k))
    lo, hi = np.minimum(u, v), np.maximum(u, v)
    n = np.int64(offsets.size - 1)
    key = lo * n + hi
    order = np.lexsort((d, key))
    key, d = key[order], d[order]
    first = np.ones(key.size, bool)
    first[1:] = key[1:] != key[:-1]
    key, d = key[first], d[first]
    return key // n, key % n, d


# --- LKH-3 -------------------------------------------------------------------------------------


def lkh_trials(n: int) -> int:
    """LKH-3's ``MAX_TRIALS`` on an n-node problem."""
    return max(1, min(LKH_MAX_TRIALS, LKH_TRIAL_BUDGET // max(n, 1)))


def lkh_tour(n: int, u: np.ndarray, v: np.ndarray, d: np.ndarray) -> np.ndarray:
    """A short Hamiltonian cycle over the candidate pairs (node order from 0, not closed).

    Raises :class:`SolverUnavailable` when ``elkai`` is missing, a weight is too
    large for LKH-3's integer costs, or the solver fails.
    """
    try:
        from elkai import _elkai
    except ImportError as e:
        raise SolverUnavailable(f"elkai is not installed ({e})") from None
    if n < 3:
        return np.arange(n, dtype=np.int64)
    if d.size and int(d.max()) > LKH_MAX_WEIGHT:
        raise SolverUnavailable(f"a candidate weight {int(d.max())} exceeds {LKH_MAX_WEIGHT}")
    # elkai reads an edge list only from a file (its in-memory reader takes matrices).
    header = (
        f"NAME : patrol\nTYPE : TSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : SPECIAL\n"
        "EDGE_DATA_FORMAT : EDGE_LIST\nEDGE_DATA_SECTION"
    )
    fd, name = tempfile.mkstemp(suffix=".tsp", prefix="patrol-")
    try:
        with os.fdopen(fd, "wb") as f:
            table = np.column_stack([u + 1, v + 1, d])
            np.savetxt(f, table, fmt="%d", header=header, footer="-1\nEOF", comments="")
        params = (
            f"PROBLEM_FILE = {name}\nRUNS = 1\nMAX_TRIALS = {lkh_trials(n)}\n"
            f"MOVE_TYPE = {LKH_MOVE_TYPE}\nSUBGRADIENT = NO\nPRECISION = 1\n"
            f"SEED = {LKH_SEED}\nTRACE_LEVEL = 0\n"
        )
        try:
            tour = _elkai.solve_problem(params, "")
        except Exception as e:  # LKH-3's errors come back as Python exceptions
            raise SolverUnavailable(f"LKH-3 failed: {e}") from None
    finally:
        Path(name).unlink(missing_ok=True)
    order = np.asarray(tour, np.int64) - 1
    if order.size != n or not np.array_equal(np.sort(order), np.arange(n)):
        raise SolverUnavailable("LKH-3 returned no permutation of the nodes")
    return np.roll(order, -int(np.flatnonzero(order == 0)[0]))


# --- legs: a node order as a walk of CSR edges -------------------------------------------------


@njit(cache=True)
def _expand(offsets, neighbors, travel, order):
    """Each leg ``order[i] -> order[i+1]`` (cyclic) as a shortest path; (nodes, edges)."""
    n = offsets.size - 1
    m = neighbors.size
    dist = np.zeros(n, np.int64)
    pred = np.full(n, -1, np.int64)
    stamp = np.zeros(n, np.int64)
    hd = np.empty(m + 1, np.int64)
    hn = np.empty(m + 1, np.int64)
    path = np.empty(n, np.int64)
    cap = 2 * n + 16
    nodes = np.empty(cap, np.int64)
    edges = np.empty(cap, np.int64)
    count = 0
    legs = order.size
    for i in range(legs):
        src = order[i]
        dst = order[(i + 1) % legs]
        if src == dst:
            continue
        reached = 2 * i + 1
        settled = 2 * i + 2
        stamp[src] = reached
        dist[src] = 0
        size = _push(hd, hn, 0, 0, src)
        while size > 0:
            d = hd[0]
            u = hn[0]
            size = _pop(hd, hn, size)
            if stamp[u] == settled or d > dist[u]:
                continue
            stamp[u] = settled
            if u == dst:
                break
            for e in range(offsets[u], offsets[u + 1]):
                w = neighbors[e]
                c = d + travel[e]
                if stamp[w] != settled and (stamp[w] != reached or c < dist[w]):
                    stamp[w] = reached
                    dist[w] = c
                    pred[w] = e
                    size = _push(hd, hn, size, c, w)
        # Walk back from dst along pred edges (the source of CSR edge e: its row).
        length = 0
        v = dst
        while v != src:
            e = pred[v]
            path[length] = e
            length += 1
            lo = 0
            hi = n
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if offsets[mid] <= e:
                    lo = mid
                else:
                    hi = mid
            v = lo
        if count + length > cap:
            cap = 2 * (count + length)
            nodes2 = np.empty(cap, np.int64)
            edges2 = np.empty(cap, np.int64)
            nodes2[:count] = nodes[:count]
            edges2[:count] = edges[:count]
            nodes = nodes2
            edges = edges2
        u = src
        for j in range(length - 1, -1, -1):
            e = path[j]
            nodes[count] = u
            edges[count] = e
            count += 1
            u = neighbors[e]
    return nodes[:count].copy(), edges[:count].copy()


def expand_legs(
    offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray, order: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The closed walk through ``order`` (cyclic), each leg a shortest path: (nodes, edges)."""
    order = np.ascontiguousarray(order, np.int64)
    return _expand(offsets, neighbors, travel, order)


# --- the fallback: a doubled spanning tree ----------------------------------------------------


def _cheapest_edges(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray):
    """Per ordered pair (u, v), u != v: the CSR edge of least travel (lowest index on ties)."""
    n = offsets.size - 1
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(offsets))
    keep = src != neighbors
    e = np.flatnonzero(keep)
    key = src[e] * np.int64(n) + neighbors[e]
    order = np.lexsort((e, travel[e], key))
    e, key = e[order], key[order]
    first = np.ones(e.size, bool)
    first[1:] = key[1:] != key[:-1]
    return e[first], key[first]


def is_symmetric(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray) -> bool:
    """Whether every edge u -> v has a reverse v -> u of the same least travel time."""
    n = np.int64(offsets.size - 1)
    e, key = _cheapest_edges(offsets, neighbors, travel)
    rev = (key % n) * n + key // n
    pos = np.searchsorted(key, rev)
    pos = np.minimum(pos, key.size - 1)
    return bool(np.all(key[pos] == rev) and np.array_equal(travel[e[pos]], travel[e]))


def tree_walk(
    offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The fallback closed walk from node 0: a doubled spanning tree, depth first.

    Symmetric maps: the minimum spanning tree (scipy), each tree edge walked down and
    back up, children in node order, so C = 2 · MST. Directed maps: the depth-first
    preorder of the out-edges from node 0, each leg a shortest path (:func:`expand_legs`).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import depth_first_order, minimum_spanning_tree

    n = offsets.size - 1
    e, key = _cheapest_edges(offsets, neighbors, travel)
    u, v = key // n, key % n
    if not is_symmetric(offsets, neighbors, travel):
        graph = csr_matrix((travel[e].astype(np.float64), (u, v)), shape=(n, n))
        order, _ = depth_first_order(graph, 0, directed=True)
        return expand_legs(offsets, neighbors, travel, order)
    upper = u < v
    graph = csr_matrix((travel[e[upper]].astype(np.float64), (u[upper], v[upper])), shape=(n, n))
    tree = minimum_spanning_tree(graph).tocoo()
    a, b = tree.row.astype(np.int64), tree.col.astype(np.int64)
    # Both directions of every tree edge, as CSR edges; children in node order.
    tu, tv = np.concatenate([a, b]), np.concatenate([b, a])
    pos = np.searchsorted(key, tu * n + tv)
    t_edge = e[pos]
    o = np.lexsort((tv, tu))
    tu, tv, t_edge = tu[o], tv[o], t_edge[o]
    t_off = np.zeros(n + 1, np.int64)
    np.add.at(t_off, tu + 1, 1)
    t_off = np.cumsum(t_off)
    return _euler(t_off, tv, t_edge, e, key, n)


@njit(cache=True)
def _euler(t_off, t_nb, t_edge, cheapest, key, n):
    """The depth-first Euler tour of a tree (adjacency ``t_off``/``t_nb``) from node 0."""
    steps = 2 * (n - 1)
    nodes = np.empty(steps, np.int64)
    edges = np.empty(steps, np.int64)
    parent = np.full(n, -1, np.int64)
    up = np.full(n, -1, np.int64)  # the CSR edge back to the parent
    cursor = t_off[:-1].copy()
    stack = np.empty(n, np.int64)
    top = 0
    stack[0] = 0
    parent[0] = 0
    count = 0
    while top >= 0:
        u = stack[top]
        went = False
        while cursor[u] < t_off[u + 1]:
            j = cursor[u]
            cursor[u] += 1
            w = t_nb[j]
            if parent[w] < 0:
                parent[w] = u
                nodes[count] = u
                edges[count] = t_edge[j]
                count += 1
                # The way back: the cheapest CSR edge w -> u.
                target = w * n + u
                lo = 0
                hi = key.size
                while lo < hi:
                    mid = (lo + hi) // 2
                    if key[mid] < target:
                        lo = mid + 1
                    else:
                        hi = mid
                up[w] = cheapest[lo]
                top += 1
                stack[top] = w
                went = True
                break
        if not went:
            if u != 0:
                nodes[count] = u
                edges[count] = up[u]
                count += 1
            top -= 1
    return nodes[:count], edges[:count]


# --- the large-map walk ------------------------------------------------------------------------


def sparse_walk(
    offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray, solver: bool = True
) -> tuple[tuple[np.ndarray, np.ndarray], str]:
    """The closed walk of a large map and how it was found (``"lkh"`` or ``"tree"``).

    LKH-3 over :func:`candidates` on symmetric maps when ``solver`` and ``elkai``
    allow it, each leg expanded into a shortest path; otherwise :func:`tree_walk`.
    """
    n = offsets.size - 1
    if solver and is_symmetric(offsets, neighbors, travel):
        try:
            order = lkh_tour(n, *candidates(offsets, neighbors, travel))
            return expand_legs(offsets, neighbors, travel, order), "lkh"
        except SolverUnavailable:
            pass
    return tree_walk(offsets, neighbors, travel), "tree"


def solver_available() -> bool:
    """Whether LKH-3 (``elkai``) can be imported."""
    try:
        from elkai import _elkai  # noqa: F401
    except ImportError:
        return False
    return True


# --- all pairs by Dijkstra ---------------------------------------------------------------------


@njit(cache=True)
def _dijkstra_rows(offsets, neighbors, travel, dist, first, unreachable):
    n = offsets.size - 1
    m = neighbors.size
    stamp = np.zeros(n, np.int64)
    hd = np.empty(m + 1, np.int64)
    hn = np.empty(m + 1, np.int64)
    for s in range(n):
        row = dist[s]
        frow = first[s]
        reached = 2 * s + 1
        settled = 2 * s + 2
        for v in range(n):
            row[v] = unreachable
            frow[v] = -1
        row[s] = 0
        stamp[s] = reached
        size = _push(hd, hn, 0, 0, s)
        while size > 0:
            d = hd[0]
            u = hn[0]
            size = _pop(hd, hn, size)
            if stamp[u] == settled or d > row[u]:
                continue
            stamp[u] = settled
            for e in range(offsets[u], offsets[u + 1]):
                w = neighbors[e]
                if w == s:
                    continue
                c = d + travel[e]
                if stamp[w] != settled and (stamp[w] != reached or c < row[w]):
                    stamp[w] = reached
                    row[w] = c
                    frow[w] = e if u == s else frow[u]
                    size = _push(hd, hn, size, c, w)


def dijkstra_all_pairs(
    offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray, unreachable: int
) -> tuple[np.ndarray, np.ndarray]:
    """All-pairs ``(dist, first)`` as :func:`patrol_cli.strategies.paths.all_pairs` gives them.

    One Dijkstra search per source. The distances are the same; among shortest paths
    of equal length ``first`` may name another first edge than Floyd–Warshall's.
    """
    n = offsets.size - 1
    dist = np.empty((n, n), np.int64)
    first = np.empty((n, n), np.int64)
    _dijkstra_rows(offsets, neighbors, travel, dist, first, np.int64(unreachable))
    return dist, first


__all__ = [
    "CANDIDATES",
    "SolverUnavailable",
    "candidates",
    "dijkstra_all_pairs",
    "expand_legs",
    "is_symmetric",
    "lkh_tour",
    "lkh_trials",
    "solver_available",
    "sparse_walk",
    "tree_walk",
]
