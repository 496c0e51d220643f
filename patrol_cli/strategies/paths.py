"""Shortest paths, the heuristic pathfinder and the Single-Cycle tour of the cognitive strategies.

* :func:`all_pairs` — all-pairs shortest travel times and the first CSR edge of a
  shortest path (Floyd–Warshall over the travel times in numpy, strict
  improvements only, so the result is deterministic).
* :func:`shortest_path_edges` / :func:`heuristic_path_edges` (compiled) and their
  plain-Python twins — a path to a goal written as CSR edges into a buffer row.
* :func:`follow_path` (compiled) and its twin — an agent's next edge along its planned
  path, the strategy's own planning hook called when the path is used up.
* :func:`single_cycle_walk` — a closed walk through every node: a TSP tour of the
  shortest-path metric closure, each leg expanded into its shortest path. Up to
  :data:`DENSE_MAX_NODES` nodes: networkx's Christofides and the doubled MST, then a
  seeded iterated 2-opt / Or-opt search over the all-pairs matrix. Above: LKH-3 on a
  sparse candidate set, or a doubled spanning tree (:mod:`patrol_cli.strategies.tours`),
  with no n × n matrix. Cached per (CSR, travel times) in memory and on disk
  (:mod:`patrol_cli.strategies.walk_cache`); every seed is fixed, so every run on a
  (map, weights, speed) gets the same tour.

Above :data:`DENSE_MAX_NODES` nodes :func:`all_pairs` runs one Dijkstra search per
source instead of Floyd–Warshall (the same distances; O(n · m log n) instead of O(n³)).
"""

from __future__ import annotations

import heapq

import numpy as np
from numba import njit

from patrol_cli.errors import PatrolError
from patrol_cli.sim.kernel import randint

#: Larger than any path of travel times, small enough that a sum of two never overflows.
UNREACHABLE = np.int64(1) << np.int64(40)
#: Fixed seed of the tour search: the tour is a property of the map, not of a run.
TOUR_SEED = 2004
#: Double-bridge kicks of the iterated local search (fewer beyond 200 nodes).
TOUR_KICKS = 300
#: Largest map for Christofides (networkx builds the complete graph in Python).
CHRISTOFIDES_MAX_NODES = 300
#: Largest map whose tour and all-pairs tables are computed over the n x n matrix
#: (Floyd–Warshall, the iterated local search): every map the project ships and every
#: generated map of its tests and reports is far below, and keeps exactly those
#: results. Beyond, Floyd–Warshall's O(n³) and the search's complete graph would take
#: minutes to hours (a 1600-node grid: 40 s and 0.8 GB; 10 000 nodes: over 900 s and
#: 21 GB); larger maps take :mod:`patrol_cli.strategies.tours`.
DENSE_MAX_NODES = 2000


def all_pairs_bytes(n_nodes: int) -> int:
    """The memory of :func:`all_pairs`' two int64 tables on an n-node map."""
    return 16 * n_nodes * n_nodes


def all_pairs(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray):
    """All-pairs shortest travel times and first edges (Floyd–Warshall, compiled).

    Args:
        offsets: CSR row offsets.
        neighbors: CSR targets.
        travel: Travel time of every CSR edge (cycles).

    Returns:
        ``(dist, first)``: ``dist[u, v]`` int64 shortest travel time from u to v;
        ``first[u, v]`` the CSR edge leaving u on a shortest path to v (-1 when u == v).
    """
    if offsets.size - 1 > DENSE_MAX_NODES:
        from patrol_cli.strategies.tours import dijkstra_all_pairs

        return dijkstra_all_pairs(offsets, neighbors, travel, int(UNREACHABLE))
    dist, first = _direct_edges(offsets, neighbors, travel)
    _floyd_warshall(dist, first)
    return dist, first


def _direct_edges(offsets, neighbors, travel):
    n = offsets.size - 1
    dist = np.full((n, n), UNREACHABLE, np.int64)
    first = np.full((n, n), -1, np.int64)
    for u in range(n):
        dist[u, u] = 0
        for k in range(offsets[u], offsets[u + 1]):
            v = neighbors[k]
            if v != u and travel[k] < dist[u, v]:
                dist[u, v] = travel[k]
                first[u, v] = k
    return dist, first


@njit(cache=True)
def _floyd_warshall(dist, first):
    """In place, strict improvements only, intermediate nodes in index order.

    Row and column m do not change in step m, so updating in place gives exactly
    the tables of :func:`all_pairs_py`'s whole-matrix steps (4-10x faster: no
    n x n temporaries per step; 900 nodes: 4 s -> well under 1 s).
    """
    n = dist.shape[0]
    for m in range(n):
        for u in range(n):
            dum = dist[u, m]
            if dum >= UNREACHABLE:
                continue
            fum = first[u, m]
            for v in range(n):
                via = dum + dist[m, v]
                if via < dist[u, v]:
                    dist[u, v] = via
                    # The first edge to v via m is the first edge to m.
                    first[u, v] = fum


def all_pairs_py(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray):
    """Reference twin of :func:`all_pairs` (numpy, one whole-matrix step per node)."""
    dist, first = _direct_edges(offsets, neighbors, travel)
    n = dist.shape[0]
    for m in range(n):
        via = dist[:, m : m + 1] + dist[m : m + 1, :]
        better = via < dist
        if better.any():
            dist = np.where(better, via, dist)
            first = np.where(better, first[:, m : m + 1], first)
    return dist, first


@njit(cache=True, inline="always")
def shortest_path_edges(neighbors, first, src, dst, out, row):
    """Write the precomputed shortest path ``src -> dst`` into ``out[row]`` (CSR edges); its length.

    ``out`` is the 2-D path table and ``row`` the agent's row: taking the row as a
    view ``out[row]`` in the caller would cost a reference-count update per decision.
    """
    n_edges = 0
    u = src
    while u != dst:
        k = first[u, dst]
        out[row, n_edges] = k
        n_edges += 1
        u = neighbors[k]
    return n_edges


def shortest_path_edges_py(neighbors, first, src: int, dst: int, out) -> int:
    """Reference twin of :func:`shortest_path_edges`."""
    path = []
    u = src
    while u != dst:
        k = int(first[u, dst])
        path.append(k)
        u = int(neighbors[k])
    out[: len(path)] = path
    return len(path)


def pathfinder_work(n_nodes: int, n_edges: int) -> tuple[np.ndarray, np.ndarray]:
    """Work space of :func:`heuristic_path_edges`: ``(float64[n + m + 1], int64[2n + m + 2])``."""
    return np.zeros(n_nodes + n_edges + 1), np.zeros(2 * n_nodes + n_edges + 2, np.int64)


@njit(cache=True, inline="always")
def heuristic_path_edges(
    offsets, neighbors, travel, last, t, i_max, lam, src, dst, work_f, work_i, out, row
):
    """The heuristic pathfinder: Dijkstra on idleness-discounted edge costs; its length.

    Entering node w over an edge of travel time d costs
    ``d * (1 + lam * (1 - I_w / i_max))`` with ``I_w = t - last[w]`` (``d`` when
    ``i_max == 0``), so among paths of similar length the one through idle nodes is
    cheaper and the detour is at most a factor ``1 + lam``. Nodes are settled in
    (cost, node) order (what ``heapq`` does with (cost, node) tuples); an edge
    replaces a predecessor only when strictly cheaper; the search stops when ``dst``
    is settled. ``work_f``/``work_i`` come from :func:`pathfinder_work` and are
    stamped, never cleared, so a short search touches only the nodes it reaches.
    The path goes into ``out[row]`` (see :func:`shortest_path_edges`).

    The frontier (reached, unsettled nodes) is a plain list scanned for its minimum
    instead of a binary heap: the searches are short (the goal is usually a few
    hops away), and the scan settles nodes in exactly the heap's order.
    """
    # Layout: work_f = [dist (n) | unused (m + 1)];
    # work_i = [pred (n) | state (n) | frontier (m + 1) | stamp].
    n = offsets.size - 1
    sb = n  # state: == stamp reached, == stamp + 1 settled
    fb = 2 * n  # frontier nodes
    top = work_i.size - 1
    stamp = work_i[top] + 2
    work_i[top] = stamp
    work_f[src] = 0.0
    work_i[sb + src] = stamp
    work_i[fb] = src
    size = 1
    while size > 0:
        # Settle the frontier's (cost, node)-least node.
        best = 0
        u = work_i[fb]
        d = work_f[u]
        for i in range(1, size):
            w = work_i[fb + i]
            dw = work_f[w]
            if dw < d or (dw == d and w < u):
                best = i
                u = w
                d = dw
        size -= 1
        work_i[fb + best] = work_i[fb + size]
        if u == dst:
            break
        work_i[sb + u] = stamp + 1
        for k in range(offsets[u], offsets[u + 1]):
            w = neighbors[k]
            state = work_i[sb + w]
            if state == stamp + 1:
                continue
            if i_max > 0:
                cost = travel[k] * (1.0 + lam * (1.0 - (t - last[w]) / i_max))
            else:
                cost = travel[k] * 1.0
            c = d + cost
            if state != stamp:
                work_i[sb + w] = stamp
                work_f[w] = c
                work_i[w] = k  # pred
                work_i[fb + size] = w
                size += 1
            elif c < work_f[w]:
                work_f[w] = c
                work_i[w] = k
    # Walk back from dst, then reverse into out.
    n_edges = 0
    v = dst
    while v != src:
        k = work_i[v]
        out[row, n_edges] = k
        n_edges += 1
        # The source of CSR edge k: the row that contains it.
        lo = 0
        hi = n
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if offsets[mid] <= k:
                lo = mid
            else:
                hi = mid
        v = lo
    for i in range(n_edges // 2):
        tmp = out[row, i]
        out[row, i] = out[row, n_edges - 1 - i]
        out[row, n_edges - 1 - i] = tmp
    return n_edges


@njit(cache=True, inline="always")
def largest_idleness(last, t):
    """``I_max = t - min(last)``: the idleness of the longest-unvisited node."""
    lo = last[0]
    for x in range(1, last.size):
        if last[x] < lo:
            lo = last[x]
    return t - lo


@njit(cache=True, _nrt=False, inline="always")
def plan_path(
    offsets, neighbors, first, travel, last, t, i_max, lam, src, dst, work_f, work_i, out, row
):
    """The path to a new goal: shortest when ``lam == 0``, else the heuristic pathfinder's.

    ``last`` is the last-visit array the idleness comes from (shared or the agent's
    own) and ``i_max`` its :func:`largest_idleness` (the caller has it already from the
    goal choice). Returns the number of edges written into ``out[row]``. Compiled
    without reference counting: it allocates nothing, and numba's counting of its
    dozen array arguments cost more than the search itself (docs/performance.md).
    """
    if lam == 0.0:
        return shortest_path_edges(neighbors, first, src, dst, out, row)
    return heuristic_path_edges(
        offsets, neighbors, travel, last, t, i_max, lam, src, dst, work_f, work_i, out, row
    )


def plan_path_py(
    offsets, neighbors, first, travel, last, t: int, lam: float, src: int, dst: int, out
) -> int:
    """Reference twin of :func:`plan_path`."""
    if lam == 0.0:
        return shortest_path_edges_py(neighbors, first, src, dst, out)
    i_max = t - int(last.min())
    return heuristic_path_edges_py(offsets, neighbors, travel, last, t, i_max, lam, src, dst, out)


def heuristic_path_edges_py(
    offsets, neighbors, travel, last, t: int, i_max: int, lam: float, src: int, dst: int, out
) -> int:
    """Reference twin of :func:`heuristic_path_edges` (a heap Dijkstra, same costs and ties)."""
    n = len(offsets) - 1
    dist = [float("inf")] * n
    pred = [-1] * n
    done = [False] * n
    dist[src] = 0.0
    heap = [(0.0, src)]
    while heap:
        d, u = heapq.heappop(heap)
        if done[u]:
            continue
        if u == dst:
            break
        done[u] = True
        for k in range(int(offsets[u]), int(offsets[u + 1])):
            w = int(neighbors[k])
            if done[w]:
                continue
            if i_max > 0:
                cost = int(travel[k]) * (1.0 + lam * (1.0 - (t - int(last[w])) / i_max))
            else:
                cost = int(travel[k]) * 1.0
            if d + cost < dist[w]:
                dist[w] = d + cost
                pred[w] = k
                heapq.heappush(heap, (dist[w], w))
    source_of = np.repeat(np.arange(n), np.diff(offsets))
    path = []
    v = dst
    while v != src:
        k = pred[v]
        path.append(k)
        v = int(source_of[k])
    path.reverse()
    out[: len(path)] = path
    return len(path)


@njit(inline="always")  # not cache=True: it takes a function (see patrol_cli.sim.kernel)
def follow_path(plan, g, sim, ss, rng, agent, t):
    """The agent's next edge along its planned path; at the path's end, a new path first.

    ``ss`` holds every agent's path: ``ss.path[agent, :ss.path_len[agent]]`` (CSR
    edges) and ``ss.cursor[agent]``, the index of the next edge to take. When the
    cursor has reached the end (or the path is empty), ``plan(g, sim, ss, rng, agent,
    t)`` chooses the strategy's next goal, writes the path to it into ``ss.path[agent]``
    and returns its number of edges; the agent then takes its first edge. ``plan``
    should be a global ``inline="always"`` function, so numba inlines it here (a hook
    passed on from a caller's arguments is called instead).
    """
    cursor = ss.cursor
    path_len = ss.path_len
    path = ss.path
    c = cursor[agent]
    if c >= path_len[agent]:
        path_len[agent] = plan(g, sim, ss, rng, agent, t)
        c = 0
    cursor[agent] = c + 1
    return path[agent, c]


def follow_path_py(plan, g, sim, ss, rng, agent: int, t: int) -> int:
    """Reference twin of :func:`follow_path` (``plan`` is the strategy's Python twin hook)."""
    c = int(ss.cursor[agent])
    if c >= ss.path_len[agent]:
        ss.path_len[agent] = plan(g, sim, ss, rng, agent, t)
        c = 0
    ss.cursor[agent] = c + 1
    return int(ss.path[agent, c])


# --- Single Cycle: a TSP tour of the metric closure -------------------------------------------


@njit(cache=True)
def _tour_cost(tour, d):
    n = tour.size
    total = 0
    for i in range(n):
        total += d[tour[i], tour[(i + 1) % n]]
    return total


@njit(cache=True)
def _reverse(tour, i, j):
    while i < j:
        tmp = tour[i]
        tour[i] = tour[j]
        tour[j] = tmp
        i += 1
        j -= 1


@njit(cache=True)
def _two_opt(tour, d):
    """First-improvement 2-opt (symmetric metrics only)."""
    n = tour.size
    improved = True
    while improved:
        improved = False
        for i in range(n - 1):
            for j in range(i + 2, n):
                if i == 0 and j == n - 1:
                    continue
                a = tour[i]
                b = tour[i + 1]
                c = tour[j]
                e = tour[(j + 1) % n]
                if d[a, c] + d[b, e] < d[a, b] + d[c, e]:
                    _reverse(tour, i + 1, j)
                    improved = True


@njit(cache=True)
def _or_opt(tour, d):
    """Move segments of 1-3 nodes elsewhere, forwards or reversed (exact also when asymmetric)."""
    n = tour.size
    buf = np.empty(n, np.int64)
    improved = True
    while improved:
        improved = False
        for s in range(1, 4):
            if s > n - 2:
                break
            for i in range(n):
                # Segment tour[i..i+s-1] (cyclic), between prev and nxt.
                prev = tour[(i - 1) % n]
                s0 = tour[i]
                s1 = tour[(i + s - 1) % n]
                nxt = tour[(i + s) % n]
                removed = d[prev, s0] + d[s1, nxt] - d[prev, nxt]
                inner_fwd = 0
                inner_rev = 0
                for q in range(s - 1):
                    x = tour[(i + q) % n]
                    y = tour[(i + q + 1) % n]
                    inner_fwd += d[x, y]
                    inner_rev += d[y, x]
                best_gain = 0
                best_p = -1
                best_rev = False
                # Insert between tour[p] and tour[p+1], p outside the segment and != prev.
                for off in range(s, n - 1):
                    p = (i + off) % n
                    a = tour[p]
                    b = tour[(p + 1) % n]
                    added = d[a, s0] + d[s1, b] - d[a, b]
                    gain = removed - added
                    if gain > best_gain:
                        best_gain = gain
                        best_p = p
                        best_rev = False
                    # Reversed: the segment's inner legs are walked the other way.
                    added_r = d[a, s1] + d[s0, b] - d[a, b] + inner_rev - inner_fwd
                    gain_r = removed - added_r
                    if gain_r > best_gain:
                        best_gain = gain_r
                        best_p = p
                        best_rev = True
                if best_p >= 0:
                    # Rebuild: the rest of the tour from nxt to tour[best_p], the segment, the rest.
                    m = 0
                    q = (i + s) % n
                    while True:
                        buf[m] = tour[q]
                        m += 1
                        if q == best_p:
                            break
                        q = (q + 1) % n
                    for r in range(s):
                        idx = (i + s - 1 - r) % n if best_rev else (i + r) % n
                        buf[m] = tour[idx]
                        m += 1
                    q = (best_p + 1) % n
                    while m < n:
                        buf[m] = tour[q]
                        m += 1
                        q = (q + 1) % n
                    tour[:] = buf
                    improved = True


@njit(cache=True)
def _local_search(tour, d, symmetric):
    before = _tour_cost(tour, d) + 1
    while True:
        cost = _tour_cost(tour, d)
        if cost >= before:
            break
        before = cost
        if symmetric:
            _two_opt(tour, d)
        _or_opt(tour, d)


@njit(cache=True)
def _iterated_local_search(tour, d, symmetric, kicks, rng):
    """Local search, then double-bridge kicks kept when they shorten the tour."""
    n = tour.size
    best = tour.copy()
    _local_search(best, d, symmetric)
    best_cost = _tour_cost(best, d)
    if n < 8:
        return best
    cand = np.empty(n, np.int64)
    for _ in range(kicks):
        # Cut points 0 < p1 < p2 < p3 < n: A C B D keeps every segment's direction.
        p1 = 1 + randint(rng, n - 3)
        p2 = p1 + 1 + randint(rng, n - p1 - 2)
        p3 = p2 + 1 + randint(rng, n - p2 - 1)
        m = 0
        for x in range(p1):
            cand[m] = best[x]
            m += 1
        for x in range(p2, p3):
            cand[m] = best[x]
            m += 1
        for x in range(p1, p2):
            cand[m] = best[x]
            m += 1
        for x in range(p3, n):
            cand[m] = best[x]
            m += 1
        _local_search(cand, d, symmetric)
        c = _tour_cost(cand, d)
        if c < best_cost:
            best_cost = c
            best[:] = cand
    return best


def _initial_tours(dist: np.ndarray, symmetric: bool) -> list[np.ndarray]:
    """Christofides and the doubled-MST shortcut (symmetric), or nearest-neighbour tours."""
    n = dist.shape[0]
    tours = []
    if symmetric and n >= 3:
        # Imported here: networkx (and the scipy it loads) is ~30 MB of every worker's
        # memory, and only a tour's construction needs it.
        import networkx as nx

        k = nx.Graph()
        for u in range(n):
            for v in range(u + 1, n):
                k.add_edge(u, v, weight=int(dist[u, v]))
        if n <= CHRISTOFIDES_MAX_NODES:
            tours.append(nx.approximation.christofides(k, weight="weight")[:-1])
        mst = nx.minimum_spanning_tree(k, weight="weight")
        tours.append(list(nx.dfs_preorder_nodes(mst, source=0)))
    else:
        for s in range(min(n, 10)):
            tour, left = [s], set(range(n)) - {s}
            while left:
                row = dist[tour[-1]]
                tour.append(min(left, key=lambda v: (row[v], v)))
                left.remove(tour[-1])
            tours.append(tour)
    return [np.asarray(t, np.int64) for t in tours]


def tsp_tour(dist: np.ndarray, symmetric: bool) -> np.ndarray:
    """A short Hamiltonian cycle of the metric ``dist`` (node order, not closed).

    The best of the initial tours after a seeded iterated local search; the doubled-MST
    tour among them keeps the result within twice the MST on symmetric metrics.
    """
    n = dist.shape[0]
    if n <= 3:
        return np.arange(n, dtype=np.int64)
    rng = np.random.default_rng(TOUR_SEED)
    kicks = TOUR_KICKS if n <= 200 else max(20, TOUR_KICKS * 200 // n)
    best: np.ndarray | None = None
    best_cost = 0
    for tour in _initial_tours(dist, symmetric):
        t = _iterated_local_search(tour, dist, symmetric, kicks, rng)
        c = int(_tour_cost(t, dist))
        if best is None or c < best_cost:
            best, best_cost = t, c
    assert best is not None  # _initial_tours gives at least one tour
    # Start at node 0 so the walk does not depend on where the search ended.
    return np.roll(best, -int(np.flatnonzero(best == 0)[0]))


_WALKS: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}


def _dense_walk(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray):
    """The walk over the all-pairs matrix (maps of at most :data:`DENSE_MAX_NODES` nodes)."""
    dist, first = all_pairs(offsets, neighbors, travel)
    if (dist >= UNREACHABLE).any():  # e.g. an open graph cut by allow_disconnect
        raise PatrolError("the graph is not strongly connected: no closed walk visits every node")
    symmetric = bool(np.array_equal(dist, dist.T))
    order = tsp_tour(dist, symmetric)
    nodes, edges = [], []
    for i in range(order.size):
        u, goal = int(order[i]), int(order[(i + 1) % order.size])
        while u != goal:
            k = int(first[u, goal])
            nodes.append(u)
            edges.append(k)
            u = int(neighbors[k])
    return np.asarray(nodes, np.int64), np.asarray(edges, np.int64)


def strongly_connected(offsets: np.ndarray, neighbors: np.ndarray) -> bool:
    """Whether every node reaches every other (scipy's strong components, O(n + m))."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n = offsets.size - 1
    graph = csr_matrix((np.ones(neighbors.size, np.int8), neighbors, offsets), shape=(n, n))
    return connected_components(graph, directed=True, connection="strong")[0] == 1


def walk_method(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray) -> str:
    """How :func:`single_cycle_walk` finds this map's walk: ``dense``, ``lkh`` or ``tree``."""
    from patrol_cli.strategies import tours

    if offsets.size - 1 <= DENSE_MAX_NODES:
        return "dense"
    if tours.solver_available() and tours.is_symmetric(offsets, neighbors, travel):
        return "lkh"
    return "tree"


def single_cycle_walk(
    offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The Single-Cycle closed walk: ``(nodes, edges)``, step i leaves ``nodes[i]`` by ``edges[i]``.

    Every node appears at least once; ``travel[edges].sum()`` is the tour length C in
    cycles. Up to :data:`DENSE_MAX_NODES` nodes the tour of :func:`tsp_tour` over the
    all-pairs matrix; above, :func:`patrol_cli.strategies.tours.sparse_walk` (LKH-3 on
    a sparse candidate set, else a doubled spanning tree). Cached per (offsets,
    neighbors, travel) in this process and on disk (:mod:`~patrol_cli.strategies.walk_cache`).
    A graph that is not strongly connected (an open graph cut under
    ``allow_disconnect``) is a :class:`PatrolError`.
    """
    from patrol_cli.strategies import tours, walk_cache

    arrays = (offsets, neighbors, travel)
    key = b"|".join(np.ascontiguousarray(a, np.int64).tobytes() for a in arrays)
    if key not in _WALKS:
        offsets, neighbors, travel = (np.ascontiguousarray(a, np.int64) for a in arrays)
        method = walk_method(offsets, neighbors, travel)
        if method != "dense" and not strongly_connected(offsets, neighbors):
            raise PatrolError(
                "the graph is not strongly connected: no closed walk visits every node"
            )

        def compute() -> tuple[np.ndarray, np.ndarray]:
            if method == "dense":
                return _dense_walk(offsets, neighbors, travel)
            walk, _ = tours.sparse_walk(offsets, neighbors, travel, solver=method == "lkh")
            return walk

        walk = walk_cache.load_or_compute(offsets, neighbors, travel, method, compute)
        for a in walk:
            a.setflags(write=False)
        _WALKS[key] = walk
    return _WALKS[key]
