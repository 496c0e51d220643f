"""The simulator core: analytic idleness, kernel == reference, reruns, semantics details."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.metrics import window_metrics

# gnn needs the neural extra and a policy file: tests/test_neural.py covers it.
ALL = sorted(s for s in strategies.REGISTRY if s != "gnn")
NON_LEARNERS = [s for s in ALL if not strategies.REGISTRY[s].learner]


def sim(graph, name="cr", agents=1, seed=0, **kw):
    return Simulation(graph, strategies.get(name), agents, np.random.default_rng(seed), **kw)


@pytest.mark.parametrize("n", [3, 5, 10, 17])
def test_ring_one_cr_agent_exact(n):
    # One CR agent goes round the ring: every node visited every n cycles, and the
    # graph idleness is (n-1)/2 at every cycle.
    m = sim(load_map(f"ring:{n}")).run(cycles=10 * n, warmup=n)
    assert m.average_idleness == (n - 1) / 2
    assert m.worst_idleness == n - 1
    assert m.normalized_average_idleness == (n - 1) / 2 / n  # eq. (1)
    assert m.interval_mean == n and m.interval_max == n
    assert m.unvisited_nodes == 0 and m.node_idleness_std == 0.0


def test_weighted_cycle_one_agent(write_map):
    lengths = [3.0, 1.0, 2.5, 5.0, 1.0]  # travel 3, 1, 3, 5, 1 -> C = 13
    nodes = ["a", "b", "c", "d", "e"]
    edges = [(nodes[i], nodes[(i + 1) % 5], lengths[i]) for i in range(5)]
    g = load_map(write_map(nodes, edges))
    c = int(g.travel_time().sum() // 2)
    assert c == 13
    # CR on a cycle with one agent: after the first choice it keeps going the same way.
    m = sim(g).run(cycles=c * 40, warmup=2 * c)
    assert m.average_idleness == (c - 1) / 2
    assert m.worst_idleness == c - 1


def test_normalization_scales_with_agents_over_nodes():
    m = sim(load_map("grid:4x4"), "random", agents=3, seed=2).run(500)
    assert m.normalized_average_idleness == pytest.approx(m.average_idleness * 3 / 16)
    assert m.normalized_worst_idleness == pytest.approx(m.worst_idleness * 3 / 16)


def test_same_cycle_second_arrival_finds_zero():
    # line 0-1-2, agents on both ends: both reach node 1 at cycle 1.
    s = sim(load_map("line:3"), "cr", agents=2, start=["0", "2"])
    acc = s.advance(1, measure_from=0)
    assert acc.node_visits[1] == 2
    assert acc.interval_count[0] == 1 and acc.interval_sum[0] == 1
    assert s.state.last_visit[1] == 1


def test_unit_weights_ignore_lengths(write_map):
    g = load_map(write_map(["a", "b", "c"], [("a", "b", 7.0), ("b", "c", 2.0), ("c", "a", 4.0)]))
    m = sim(g, weights="unit").run(cycles=300, warmup=3)
    assert m.average_idleness == 1.0 and m.worst_idleness == 2


def _graphs():
    graphs = [load_map("ring:7"), load_map("line:6"), load_map("grid:3x4"), load_map("map_b")]
    try:
        graphs.append(load_map("move_base_arena"))  # directed
    except PatrolError:
        pass
    return graphs


def _same_state(a: Simulation, b: Simulation):
    for x, y in zip(a.state, b.state, strict=True):
        np.testing.assert_array_equal(x, y)
    for name in a.ss._fields:
        if not name.startswith("scratch"):  # kernel-only work space
            np.testing.assert_array_equal(getattr(a.ss, name), getattr(b.ss, name), err_msg=name)
    assert a.rng.bit_generator.state == b.rng.bit_generator.state


# fba's twin is slow (its auctions in Python): test_fba proves it on four maps quickly.
@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n == "fba" else n for n in NON_LEARNERS]
)
@pytest.mark.parametrize("seed", [0, *(pytest.param(s, marks=pytest.mark.slow) for s in (1, 2))])
def test_kernel_equals_reference(name, seed):
    for g in _graphs():
        for agents in (1, 3, 6):
            for weights in ("real", "unit"):
                runs = [
                    sim(g, name, agents, seed, weights=weights, backend=b)
                    for b in ("kernel", "reference")
                ]
                ms = [r.run(cycles=400, warmup=37) for r in runs]
                assert ms[0] == ms[1], (g.name, agents, weights)
                _same_state(*runs)


@pytest.mark.parametrize("name", NON_LEARNERS)
def test_segments_equal_one_run(name):
    g = load_map("map_b")
    one = sim(g, name, 5, 3)
    whole = one.advance(3000, measure_from=0)
    pieces = sim(g, name, 5, 3)
    accs = [pieces.advance(t, measure_from=t - 750) for t in (750, 1500, 2250, 3000)]
    _same_state(one, pieces)
    assert sum(int(a.node_integral.sum()) for a in accs) == int(whole.node_integral.sum())
    assert max(int(a.worst[0]) for a in accs) == int(whole.worst[0])
    assert sum(int(a.decisions[0]) for a in accs) == int(whole.decisions[0])


def test_same_seed_same_result_other_seed_differs():
    g = load_map("map_a")
    a = sim(g, "random", 5, 11).run(2000)
    b = sim(g, "random", 5, 11).run(2000)
    c = sim(g, "random", 5, 12).run(2000)
    assert a == b and a != c


def test_start_positions():
    g = load_map("ring:6")
    s = sim(g, "cr", agents=6, seed=1)
    assert sorted(s.state.position) == list(range(6))
    same = sim(g, "cr", agents=4, seed=1, start="same")
    assert len(set(same.state.position.tolist())) == 1
    explicit = sim(g, "cr", agents=2, start=["3", "5"])
    assert explicit.state.position.tolist() == [3, 5]
    with pytest.raises(PatrolError, match="7 agents > 6 nodes"):
        sim(g, "cr", agents=7)
    with pytest.raises(PatrolError, match="node 'x' is not in map"):
        sim(g, "cr", agents=1, start=["x"])


def test_empty_window_is_rejected():
    acc = sim(load_map("ring:4")).advance(10, measure_from=10)
    with pytest.raises(ValueError):
        window_metrics(acc, 0)


@st.composite
def connected_graphs(draw):
    n = draw(st.integers(2, 9))
    # A random spanning tree plus random extra edges keeps the graph connected.
    edges = {}
    for v in range(1, n):
        u = draw(st.integers(0, v - 1))
        edges[(u, v)] = draw(st.integers(1, 6))
    for _ in range(draw(st.integers(0, n))):
        u, v = sorted(draw(st.lists(st.integers(0, n - 1), min_size=2, max_size=2, unique=True)))
        edges.setdefault((u, v), draw(st.integers(1, 6)))
    return n, edges


def _graph(n, edges):
    from patrol_cli.maps.graph import Graph

    adj = {u: [] for u in range(n)}
    for (u, v), length in edges.items():
        adj[u].append((v, float(length)))
        adj[v].append((u, float(length)))
    offsets, nbrs, lens = [0], [], []
    for u in range(n):
        for v, length in sorted(adj[u]):
            nbrs.append(v)
            lens.append(length)
        offsets.append(len(nbrs))
    return Graph("h", tuple(map(str, range(n))), np.array(offsets), np.array(nbrs), np.array(lens))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(connected_graphs(), st.integers(0, 2**31), st.integers(1, 4))
def test_property_kernel_reference_and_coverage(graph, seed, agents):
    n, edges = graph
    g = _graph(n, edges)
    agents = min(agents, n)
    for name in NON_LEARNERS:
        runs = [sim(g, name, agents, seed, backend=b) for b in ("kernel", "reference")]
        accs = [r.advance(150, measure_from=20) for r in runs]
        for x, y in zip(accs[0], accs[1], strict=True):
            np.testing.assert_array_equal(x, y)
        assert (accs[0].node_integral >= 0).all() and accs[0].worst[0] >= 0
    # One CR agent visits every node: node-LRU walks cover a graph within n*D moves
    # (Wagner et al. 1998); 4*n*m*max_travel cycles is a generous bound.
    bound = 4 * n * len(edges) * max(edges.values())
    m = sim(g, "cr", 1, seed).run(cycles=bound)
    assert m.unvisited_nodes == 0
