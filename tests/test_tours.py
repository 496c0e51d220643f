"""The Single-Cycle walk: pinned lengths on the shipped maps, the disk cache, large maps."""

from __future__ import annotations

import hashlib
import sys

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from patrol_cli.errors import PatrolError
from patrol_cli.experiment.bounds import sc_tour_cycles
from patrol_cli.maps import load_map
from patrol_cli.strategies import paths, tours, walk_cache

#: sc_tour_cycles (speed 1) and a hash of the walk, computed by the dense code before
#: large maps got their own path: every map below paths.DENSE_MAX_NODES keeps them.
PINNED = {
    ("map_a", "real"): (318, "da0374118dd2e4dc"),
    ("map_a", "unit"): (50, "0c6a592a0beece23"),
    ("map_b", "real"): (447, "136ccfc50a765dbd"),
    ("map_b", "unit"): (62, "7e4bf9a926907f72"),
    ("1r5", "real"): (1700, "666dae8e883d27eb"),
    ("DIAG_floor1", "real"): (8269, "93b5eda926101119"),
    ("cumberland", "real"): (5161, "eac7301415fc7874"),
    ("example", "unit"): (42, "d2ccd44d4041b6b2"),
    ("map_corridor", "real"): (392, "b1d6c68d65b11f0a"),
    ("map_islands", "real"): (312, "ed58ff97db7f480c"),
    ("move_base_arena", "real"): (1077, "40bd174b887f1e15"),
    ("grid:5x10", "real"): (50, "903802d1f324c97f"),
    ("line:7", "real"): (12, "f32e98b5cff4a1da"),
}


def _walk_hash(nodes, edges) -> str:
    return hashlib.sha256(nodes.tobytes() + edges.tobytes()).hexdigest()[:16]


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """An empty in-process walk cache and an empty disk cache of its own."""
    monkeypatch.setenv(walk_cache.ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(paths, "_WALKS", {})
    return tmp_path / "cache" / "walks"


def _csr(graph):
    return graph.offsets, graph.neighbors


@pytest.mark.parametrize(("name", "weights"), sorted(PINNED))
def test_shipped_walks_keep_their_tour(name, weights, fresh):
    graph = load_map(name)
    travel = graph.travel_time(weights)
    cycles, digest = PINNED[name, weights]
    assert sc_tour_cycles(graph, weights) == cycles
    nodes, edges = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    assert _walk_hash(nodes, edges) == digest
    # and the walk read back from disk is the same
    paths._WALKS.clear()
    again = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    assert _walk_hash(*again) == digest


def test_cache_hit_returns_the_same_walk(fresh, monkeypatch):
    graph = load_map("map_b")
    travel = graph.travel_time("real")
    first = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    assert len(list(fresh.glob("*.npz"))) == 1
    assert not list(fresh.glob("*.lock"))
    paths._WALKS.clear()

    def boom(*args):
        raise AssertionError("computed again")

    dense = paths._dense_walk
    monkeypatch.setattr(paths, "_dense_walk", boom)
    second = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    assert np.array_equal(first[0], second[0]) and np.array_equal(first[1], second[1])
    # another map (unit weights) is another file
    monkeypatch.setattr(paths, "_dense_walk", dense)
    paths.single_cycle_walk(graph.offsets, graph.neighbors, graph.travel_time("unit"))
    assert len(list(fresh.glob("*.npz"))) == 2


@pytest.mark.parametrize("damage", ["garbage", "empty", "wrong walk"])
def test_corrupt_cache_file_is_ignored_and_rewritten(fresh, damage):
    graph = load_map("map_a")
    travel = graph.travel_time("real")
    walk = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    (path,) = fresh.glob("*.npz")
    if damage == "garbage":
        path.write_bytes(b"not an npz file at all")
    elif damage == "empty":
        path.write_bytes(b"")
    else:  # a valid npz whose walk skips a node
        with open(path, "wb") as f:
            np.savez(f, nodes=walk[0][:-1], edges=walk[1][:-1])
    paths._WALKS.clear()
    again = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    assert np.array_equal(walk[1], again[1])
    with np.load(path) as npz:  # rewritten whole
        assert np.array_equal(npz["edges"], walk[1])


def test_unwritable_cache_dir_is_no_error(fresh, monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache directory should be")
    monkeypatch.setenv(walk_cache.ENV, str(blocker))
    graph = load_map("map_a")
    nodes, edges = paths.single_cycle_walk(graph.offsets, graph.neighbors, graph.travel_time())
    assert walk_cache.is_walk((nodes, edges), graph.offsets, graph.neighbors)


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(walk_cache.ENV, str(tmp_path / "x"))
    assert walk_cache.cache_dir() == tmp_path / "x" / "walks"
    monkeypatch.delenv(walk_cache.ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert walk_cache.cache_dir() == tmp_path / "xdg" / "patrol" / "walks"


def _leg_sum(graph, travel, order) -> int:
    """The sum of the shortest travel times between consecutive nodes of ``order`` (scipy)."""
    n = graph.n_nodes
    src = np.repeat(np.arange(n), np.diff(graph.offsets))
    m = csr_matrix((travel.astype(float), (src, graph.neighbors)), shape=(n, n))
    nxt = np.roll(order, -1)
    d = dijkstra(m, indices=order)
    return int(d[np.arange(order.size), nxt].sum())


def _check_walk(graph, travel, nodes, edges):
    assert walk_cache.is_walk((nodes, edges), graph.offsets, graph.neighbors)
    assert np.array_equal(graph.neighbors[edges], np.roll(nodes, -1))  # closed
    assert set(nodes.tolist()) == set(range(graph.n_nodes))


@pytest.mark.parametrize("name", ["roads:12x15", "roads:20x20:3", "grid:7x9"])
def test_large_graph_path_gives_a_closed_walk_of_shortest_legs(name):
    graph = load_map(name)
    travel = graph.travel_time("real")
    u, v, d = tours.candidates(graph.offsets, graph.neighbors, travel)
    order = tours.lkh_tour(graph.n_nodes, u, v, d)
    assert order[0] == 0 and sorted(order.tolist()) == list(range(graph.n_nodes))
    nodes, edges = tours.expand_legs(graph.offsets, graph.neighbors, travel, order)
    _check_walk(graph, travel, nodes, edges)
    # its length is the sum of its edges, and each leg is a shortest path
    assert int(travel[edges].sum()) == _leg_sum(graph, travel, order)
    (walk_nodes, walk_edges), how = tours.sparse_walk(graph.offsets, graph.neighbors, travel)
    assert how == "lkh" and np.array_equal(walk_edges, edges)


def test_candidates_are_the_nearest_at_their_shortest_distance():
    graph = load_map("roads:10x12")
    travel = graph.travel_time("real")
    u, v, d = tours.candidates(graph.offsets, graph.neighbors, travel, k=4)
    assert np.all(u < v)
    keys = u * graph.n_nodes + v
    assert np.all(np.diff(keys) > 0)  # sorted, once each
    n = graph.n_nodes
    src = np.repeat(np.arange(n), np.diff(graph.offsets))
    m = csr_matrix((travel.astype(float), (src, graph.neighbors)), shape=(n, n))
    full = dijkstra(m)
    assert np.all(d >= full[u, v])  # at least the shortest distance
    # every node's 4 nearest are in the set, at exactly their distance
    found = {(a, b): w for a, b, w in zip(u.tolist(), v.tolist(), d.tolist(), strict=True)}
    for s in range(n):
        row = [(full[s, t], t) for t in range(n) if t != s]
        for dist, t in sorted(row)[:4]:
            assert found[min(s, t), max(s, t)] == dist


@pytest.mark.parametrize(("name", "optimal"), [("ring:60", 60), ("grid:10x10", 100),
                                               ("grid:6x8", 48)])  # fmt: skip
def test_solver_finds_the_optimal_tour(name, optimal):
    graph = load_map(name)
    travel = graph.travel_time("real")
    (nodes, edges), how = tours.sparse_walk(graph.offsets, graph.neighbors, travel)
    assert how == "lkh"
    _check_walk(graph, travel, nodes, edges)
    assert int(travel[edges].sum()) == optimal


def _mst(graph, travel) -> int:
    n = graph.n_nodes
    src = np.repeat(np.arange(n), np.diff(graph.offsets))
    m = csr_matrix((travel.astype(float), (src, graph.neighbors)), shape=(n, n))
    return int(minimum_spanning_tree(m).sum())


def test_fallback_without_the_solver_is_the_doubled_tree(monkeypatch, fresh):
    monkeypatch.setitem(sys.modules, "elkai", None)  # import elkai fails
    assert not tours.solver_available()
    graph = load_map("roads:15x15")
    travel = graph.travel_time("real")
    with pytest.raises(tours.SolverUnavailable):
        tours.lkh_tour(graph.n_nodes, *tours.candidates(graph.offsets, graph.neighbors, travel))
    (nodes, edges), how = tours.sparse_walk(graph.offsets, graph.neighbors, travel)
    assert how == "tree"
    _check_walk(graph, travel, nodes, edges)
    assert edges.size == 2 * (graph.n_nodes - 1)
    assert int(travel[edges].sum()) == 2 * _mst(graph, travel)
    # and single_cycle_walk takes it above the threshold
    monkeypatch.setattr(paths, "DENSE_MAX_NODES", 100)
    assert paths.walk_method(graph.offsets, graph.neighbors, travel) == "tree"
    walk = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    assert np.array_equal(walk[1], edges)


def test_solver_failure_falls_back(monkeypatch):
    def fail(*args):
        raise tours.SolverUnavailable("no")

    monkeypatch.setattr(tours, "lkh_tour", fail)
    graph = load_map("grid:6x6")
    travel = graph.travel_time("real")
    (nodes, edges), how = tours.sparse_walk(graph.offsets, graph.neighbors, travel)
    assert how == "tree" and int(travel[edges].sum()) == 2 * 35


def test_directed_map_takes_the_preorder_walk(write_map):
    # a one-way ring with a chord: no reverse edges, so no LKH and no doubled tree
    path = write_map(
        ["a", "b", "c", "d", "e"],
        [("a", "b", 1), ("b", "c", 2), ("c", "d", 1), ("d", "e", 1), ("e", "a", 1), ("a", "c", 5)],
        directed=True,
    )
    graph = load_map(path)
    travel = graph.travel_time("real")
    assert not tours.is_symmetric(graph.offsets, graph.neighbors, travel)
    (nodes, edges), how = tours.sparse_walk(graph.offsets, graph.neighbors, travel)
    assert how == "tree"
    _check_walk(graph, travel, nodes, edges)
    assert int(travel[edges].sum()) == 6


def test_single_cycle_walk_above_the_threshold(monkeypatch, fresh):
    monkeypatch.setattr(paths, "DENSE_MAX_NODES", 50)
    graph = load_map("grid:10x10")
    travel = graph.travel_time("real")
    assert paths.walk_method(graph.offsets, graph.neighbors, travel) == "lkh"
    nodes, edges = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    _check_walk(graph, travel, nodes, edges)
    assert int(travel[edges].sum()) == 100
    assert len(list(fresh.glob("*.npz"))) == 1


def test_disconnected_large_map_is_refused(monkeypatch, fresh):
    # an open graph cut by an event: a one-way path 0 -> 1 -> 2 -> 3 (CSR arrays)
    monkeypatch.setattr(paths, "DENSE_MAX_NODES", 3)
    offsets = np.array([0, 1, 2, 3, 3], np.int64)
    neighbors = np.array([1, 2, 3], np.int64)
    with pytest.raises(PatrolError, match="not strongly connected"):
        paths.single_cycle_walk(offsets, neighbors, np.ones(3, np.int64))


@pytest.mark.parametrize("name", ["map_b", "roads:9x11", "1r5"])
def test_dijkstra_all_pairs_has_floyd_warshalls_distances(name):
    graph = load_map(name)
    travel = graph.travel_time("real")
    dist, first = paths.all_pairs(graph.offsets, graph.neighbors, travel)
    unreachable = int(paths.UNREACHABLE)
    d2, f2 = tours.dijkstra_all_pairs(graph.offsets, graph.neighbors, travel, unreachable)
    assert np.array_equal(dist, d2)
    # every first edge starts a shortest path
    n = graph.n_nodes
    src = np.repeat(np.arange(n), np.diff(graph.offsets))
    for u in range(n):
        for v in range(n):
            k = f2[u, v]
            if u == v:
                assert k == -1
                continue
            assert src[k] == u
            assert travel[k] + d2[graph.neighbors[k], v] == d2[u, v]


def test_all_pairs_above_the_threshold_uses_dijkstra(monkeypatch):
    graph = load_map("map_a")
    travel = graph.travel_time("real")
    dense = paths.all_pairs(graph.offsets, graph.neighbors, travel)
    monkeypatch.setattr(paths, "DENSE_MAX_NODES", 10)
    sparse = paths.all_pairs(graph.offsets, graph.neighbors, travel)
    assert np.array_equal(dense[0], sparse[0])


def test_roads_generator_is_seeded_connected_and_planar_like():
    a, b = load_map("roads:20x30"), load_map("roads:20x30")
    assert np.array_equal(a.neighbors, b.neighbors) and np.array_equal(a.lengths, b.lengths)
    c = load_map("roads:20x30:1")
    assert c.name == "roads:20x30:1" and not np.array_equal(a.neighbors, c.neighbors)
    assert a.n_nodes == 600 and paths.strongly_connected(a.offsets, a.neighbors)
    degrees = np.diff(a.offsets)
    assert degrees.min() >= 1 and 2.5 < degrees.mean() < 3.6
    assert a.coords is not None


@pytest.mark.parametrize("spec", ["roads:1x5", "roads:3", "roads:3x3:x"])
def test_roads_generator_rejects_bad_sizes(spec):
    from patrol_cli.errors import MapError

    with pytest.raises(MapError, match="roads:RxC"):
        load_map(spec)


def _spec(tmp_path, strategy: str, map_name: str):
    import yaml

    path = tmp_path / "big.yaml"
    spec = {"name": "big", "maps": [map_name], "weights": "real", "strategies": [strategy],
            "agents": [10], "seeds": [0], "eval": {"cycles": 100}}  # fmt: skip
    path.write_text(yaml.safe_dump(spec))
    return path


def test_run_needing_more_memory_than_the_machine_is_refused(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from patrol_cli import machine
    from patrol_cli.cli import app

    monkeypatch.setattr(machine, "memory_bytes", lambda: 300 * 2**20)  # a 300 MiB machine
    out = tmp_path / "out"
    spec = _spec(tmp_path, "hc", "grid:60x60")  # 3 tables of 3600² x 8 bytes: 311 MB
    res = CliRunner().invoke(app, ["eval", str(spec), "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    line = lines[0]
    assert str(spec) in line and "hc on grid:60x60 (3600 nodes, 10 agents)" in line
    assert "needs about 0.525 GB" in line and "this machine's 0.315 GB" in line
    assert "all-pairs shortest-path tables: 3 x 8 bytes x n² = 0.311 GB" in line
    assert not out.exists()
    # cr on the same map fits
    from patrol_cli.experiment.tasks import check_memory

    check_memory("cr", load_map("grid:60x60"), "grid:60x60", 10)


def test_run_memory_of_a_linear_strategy_stays_small():
    from patrol_cli.experiment.tasks import run_memory

    need, why = run_memory("cr", load_map("grid:100x100"), 100)
    assert need < 250 * 2**20 and why == "the simulator's state"
    need, why = run_memory("hpcc", load_map("grid:100x100"), 100)
    assert 2.4e9 < need < 2.7e9 and "3 x 8 bytes x n²" in why
