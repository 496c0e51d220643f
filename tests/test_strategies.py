"""The non-adaptive family (hcr, hpcc, cc, hc, sc): known answers, coverage, rankings, bounds."""

from __future__ import annotations

from typing import NamedTuple

import networkx as nx
import numpy as np
import pytest
from numba import njit

from patrol_cli import strategies
from patrol_cli.experiment import bounds
from patrol_cli.experiment.spec import Spec
from patrol_cli.maps import MAPS_DIR, load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.kernel import randint
from patrol_cli.sim.state import kgraph
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.strategies import paths

FAMILY = ["hcr", "hpcc", "cc", "hc", "sc"]
# gnn needs the neural extra and a policy file: tests/test_neural.py covers it.
NON_LEARNERS = sorted(
    s for s in strategies.REGISTRY if not strategies.REGISTRY[s].learner and s != "gnn"
)
SHIPPED = sorted(p.stem for p in MAPS_DIR.glob("*.yaml"))


def sim(graph, name, agents=1, seed=0, params=None, **kw):
    s = strategies.get(name)
    return Simulation(
        graph, s, agents, np.random.default_rng(seed), params=s.make_params(params), **kw
    )


def mean_normalized(graph, name, agents, seeds=(0, 1), cycles=8000, warmup=2000):
    runs = [sim(graph, name, agents, seed).run(cycles, warmup) for seed in seeds]
    return float(np.mean([m.normalized_average_idleness for m in runs]))


# --- Single Cycle: known answers ---------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sc_one_agent_on_a_weighted_cycle(write_map, seed):
    lengths = [3.0, 1.0, 2.5, 5.0, 1.0, 7.2]  # travel 3, 1, 3, 5, 1, 8 -> C = 21
    nodes = list("abcdef")
    edges = [(nodes[i], nodes[(i + 1) % 6], lengths[i]) for i in range(6)]
    g = load_map(write_map(nodes, edges))
    c = 21
    s = sim(g, "sc", seed=seed)
    assert s.extra()["sc_tour_cycles"] == c
    m = s.run(cycles=40 * c, warmup=2 * c)
    assert m.average_idleness == (c - 1) / 2
    assert m.worst_idleness == c - 1


@pytest.mark.parametrize(("n", "r"), [(7, 1), (12, 3), (12, 4), (10, 5), (9, 3), (8, 8), (30, 6)])
def test_sc_evenly_spaced_on_a_ring(n, r):
    for seed in (0, 1):
        m = sim(load_map(f"ring:{n}"), "sc", agents=r, seed=seed).run(cycles=20 * n, warmup=2 * n)
        assert m.average_idleness == (n / r - 1) / 2
        assert m.worst_idleness == n // r - 1
        assert m.interval_max == n // r


def test_sc_waits_its_offset_before_the_first_arrival():
    # Map B's walk has edges of several cycles: some agents must wait at their start node.
    s = sim(load_map("map_b"), "sc", agents=7, seed=3)
    assert (s.ss.wait >= 0).all() and (s.ss.wait > 0).any()
    np.testing.assert_array_equal(s.state.arrive_at, s.ss.wait)
    np.testing.assert_array_equal(s.state.position, s.ss.walk_nodes[s.ss.cursor])
    # Agent a is always ⌊a·C/r⌋ (mod C) cycles of walk ahead of agent 0.
    c = int(s.ss.tour_cycles[0])
    at = np.concatenate([[0], np.cumsum(s.g.travel[s.ss.walk_edges])])
    place = (at[s.ss.cursor] - s.ss.wait) % c
    np.testing.assert_array_equal((place - place[0]) % c, [a * c // 7 for a in range(7)])


# --- The tour ----------------------------------------------------------------------------------


def _mst(graph, travel):
    g = nx.Graph()
    for u in range(graph.n_nodes):
        for k in range(graph.offsets[u], graph.offsets[u + 1]):
            v = int(graph.neighbors[k])
            w = int(travel[k])
            if not g.has_edge(u, v) or g[u][v]["weight"] > w:
                g.add_edge(u, v, weight=w)
    return nx.minimum_spanning_tree(g).size(weight="weight")


@pytest.mark.parametrize("name", SHIPPED + ["ring:9", "line:6", "grid:4x5"])
def test_tour_is_a_closed_walk_covering_every_node(name):
    graph = load_map(name)
    for weights in ("real", "unit"):
        travel = graph.travel_time(weights)
        nodes, edges = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
        # Step i leaves nodes[i] by edges[i] and arrives at nodes[i + 1] (cyclically).
        assert all(
            graph.offsets[u] <= k < graph.offsets[u + 1] for u, k in zip(nodes, edges, strict=True)
        )
        np.testing.assert_array_equal(graph.neighbors[edges], np.roll(nodes, -1))
        assert set(nodes.tolist()) == set(range(graph.n_nodes))
        c = int(travel[edges].sum())
        assert c == bounds.sc_tour_cycles(graph, weights)
        if not graph.directed:
            mst = _mst(graph, travel)
            assert mst <= c <= 2 * mst, (weights, c, mst)


def test_tour_is_deterministic():
    graph = load_map("map_a")
    travel = graph.travel_time()
    first = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    paths._WALKS.clear()  # recompute from scratch: the fixed seed gives the same walk
    again = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


def test_tours_of_maps_a_and_b_near_the_best_known():
    # Best tours known (real lengths): Map A 304.3, Map B 435.3. Travel times round every
    # edge up, adding under one cycle per step of the walk.
    for name, best in (("map_a", 304.3), ("map_b", 435.3)):
        graph = load_map(name)
        travel = graph.travel_time()
        _, edges = paths.single_cycle_walk(graph.offsets, graph.neighbors, travel)
        real = float(graph.lengths[edges].sum())
        assert best - 1e-6 <= real <= best * 1.03, (name, real)


# --- Paths -------------------------------------------------------------------------------------


def test_all_pairs_matches_networkx():
    graph = load_map("map_b")
    travel = graph.travel_time()
    dist, first = paths.all_pairs(graph.offsets, graph.neighbors, travel)
    g = nx.DiGraph()
    for u in range(graph.n_nodes):
        for k in range(graph.offsets[u], graph.offsets[u + 1]):
            g.add_edge(u, int(graph.neighbors[k]), weight=int(travel[k]))
    want = dict(nx.all_pairs_dijkstra_path_length(g))
    for u in range(graph.n_nodes):
        for v in range(graph.n_nodes):
            assert dist[u, v] == want[u][v]
            out = np.zeros((2, graph.n_nodes), np.int64)
            length = paths.shortest_path_edges(graph.neighbors, first, u, v, out, 1)
            assert travel[out[1, :length]].sum() == dist[u, v]
            assert not out[0].any()


@pytest.mark.parametrize("map_name", ["map_a", "map_b", "1r5", "grid:6x7", "map_islands"])
@pytest.mark.parametrize("weights", ["real", "unit"])
def test_all_pairs_kernel_equals_reference(map_name, weights):
    """Same distances and the same first edges, ties included (unit weights: many)."""
    graph = load_map(map_name)
    travel = graph.travel_time(weights)
    dist, first = paths.all_pairs(graph.offsets, graph.neighbors, travel)
    want_dist, want_first = paths.all_pairs_py(graph.offsets, graph.neighbors, travel)
    np.testing.assert_array_equal(dist, want_dist)
    np.testing.assert_array_equal(first, want_first)


@pytest.mark.parametrize("lam", [0.0, 0.5, 2.0])
def test_heuristic_pathfinder_kernel_equals_reference(lam):
    graph = load_map("map_a")
    travel = graph.travel_time()
    dist, _ = paths.all_pairs(graph.offsets, graph.neighbors, travel)
    rng = np.random.default_rng(5)
    n = graph.n_nodes
    work = paths.pathfinder_work(n, graph.neighbors.size)
    for _ in range(200):
        last = rng.integers(0, 40, n)
        src, dst = (int(x) for x in rng.choice(n, 2, replace=False))
        t = 45
        i_max = t - int(last.min())
        rows, b = np.zeros((2, n), np.int64), np.zeros(n, np.int64)
        la = paths.heuristic_path_edges(
            graph.offsets, graph.neighbors, travel, last, t, i_max, lam, src, dst, *work, rows, 1
        )
        a = rows[1]
        assert not rows[0].any()
        lb = paths.heuristic_path_edges_py(
            graph.offsets, graph.neighbors, travel, last, t, i_max, lam, src, dst, b
        )
        assert la == lb and (a[:la] == b[:lb]).all()
        assert graph.neighbors[a[la - 1]] == dst
        if lam == 0.0:
            assert travel[a[:la]].sum() == dist[src, dst]
        else:
            assert travel[a[:la]].sum() <= (1 + lam) * dist[src, dst]


class _Where(NamedTuple):
    position: np.ndarray  # int64[r]


class _Walk(NamedTuple):
    first: np.ndarray  # int64[n, n]
    goal: np.ndarray  # int64[r]
    path: np.ndarray  # int64[r, n]
    path_len: np.ndarray  # int64[r]
    cursor: np.ndarray  # int64[r]
    plans: np.ndarray  # int64[1]: calls of the planning hook


def _walk_state(first, agents):
    n = first.shape[0]
    return _Walk(
        first=first,
        goal=np.full(agents, -1, np.int64),
        path=np.zeros((agents, n), np.int64),
        path_len=np.zeros(agents, np.int64),
        cursor=np.zeros(agents, np.int64),
        plans=np.zeros(1, np.int64),
    )


@njit(inline="always")
def _far_end(g, sim, ss, rng, agent, t):
    """Test hook: the goal is the far end of the line (3 from nodes 0 and 1, else 0)."""
    v = sim.position[agent]
    goal = 3 if v < 2 else 0
    ss.goal[agent] = goal
    ss.plans[0] += 1
    return paths.shortest_path_edges(g.neighbors, ss.first, v, goal, ss.path, agent)


def _far_end_py(g, sim, ss, rng, agent, t):
    v = int(sim.position[agent])
    goal = 3 if v < 2 else 0
    ss.goal[agent] = goal
    ss.plans[0] += 1
    return paths.shortest_path_edges_py(g.neighbors, ss.first, v, goal, ss.path[agent])


@njit(inline="always")
def _random_goal(g, sim, ss, rng, agent, t):
    """Test hook: a goal drawn uniformly among the other nodes (one draw)."""
    v = sim.position[agent]
    goal = randint(rng, ss.first.shape[0] - 1)
    goal += goal >= v
    ss.goal[agent] = goal
    ss.plans[0] += 1
    return paths.shortest_path_edges(g.neighbors, ss.first, v, goal, ss.path, agent)


def _random_goal_py(g, sim, ss, rng, agent, t):
    v = int(sim.position[agent])
    goal = randint_py(rng, ss.first.shape[0] - 1)
    goal += goal >= v
    ss.goal[agent] = goal
    ss.plans[0] += 1
    return paths.shortest_path_edges_py(g.neighbors, ss.first, v, goal, ss.path[agent])


@njit
def _follow_far_end(g, sim, ss, rng, agent, t):
    return paths.follow_path(_far_end, g, sim, ss, rng, agent, t)


@njit
def _follow_random_goal(g, sim, ss, rng, agent, t):
    return paths.follow_path(_random_goal, g, sim, ss, rng, agent, t)


def _line4():
    # The line 0 - 1 - 2 - 3, both ways: CSR edges 0: 0->1 | 1: 1->0, 2: 1->2 |
    # 3: 2->1, 4: 2->3 | 5: 3->2.
    g = kgraph(
        offsets=np.array([0, 1, 3, 5, 6], np.int64),
        neighbors=np.array([1, 0, 2, 1, 3, 2], np.int64),
        travel=np.ones(6, np.int64),
    )
    _, first = paths.all_pairs(g.offsets, g.neighbors, g.travel)
    return g, first


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_follow_path_known_answer(backend):
    follow = (
        _follow_far_end
        if backend == "kernel"
        else (lambda *a: paths.follow_path_py(_far_end_py, *a))
    )
    g, first = _line4()
    ss = _walk_state(first, 2)
    where = _Where(position=np.array([0, 2], np.int64))
    rng = np.random.default_rng(0)
    # Agent 0 at node 0 has no path: it plans 0 -> 3 (edges 0, 2, 4), takes edge 0.
    assert follow(g, where, ss, rng, 0, 0) == 0
    assert ss.path[0, :3].tolist() == [0, 2, 4] and ss.path_len[0] == 3 and ss.cursor[0] == 1
    assert ss.goal[0] == 3 and ss.plans[0] == 1
    # Along the path: edges 2 then 4, no new plan; the cursor ends at the path's end.
    where.position[0] = 1
    assert follow(g, where, ss, rng, 0, 1) == 2 and ss.cursor[0] == 2
    where.position[0] = 2
    assert follow(g, where, ss, rng, 0, 2) == 4 and ss.cursor[0] == 3 and ss.plans[0] == 1
    # At node 3 the path is used up: it plans 3 -> 0 (edges 5, 3, 1), takes edge 5.
    where.position[0] = 3
    assert follow(g, where, ss, rng, 0, 3) == 5
    assert ss.path[0, :3].tolist() == [5, 3, 1] and ss.path_len[0] == 3 and ss.cursor[0] == 1
    assert ss.goal[0] == 0 and ss.plans[0] == 2
    # A path cut at the cursor (as dtag stops a robot whose goal another announced) is
    # used up too: agent 0, now at node 2, plans 2 -> 0 (edges 3, 1).
    ss.path_len[0] = ss.cursor[0]
    where.position[0] = 2
    assert follow(g, where, ss, rng, 0, 4) == 3
    assert ss.path[0, :2].tolist() == [3, 1] and ss.path_len[0] == 2 and ss.cursor[0] == 1
    # Agent 1 was never asked: its row is as it started, and no draw was made.
    assert not ss.path[1].any() and ss.path_len[1] == 0 and ss.cursor[1] == 0
    assert ss.goal[1] == -1 and ss.plans[0] == 3
    assert rng.random() == np.random.default_rng(0).random()


@pytest.mark.parametrize("map_name", ["map_a", "1r5", "grid:3x4"])
def test_follow_path_kernel_equals_reference(map_name):
    graph = load_map(map_name)
    g = kgraph(graph.offsets, graph.neighbors, graph.travel_time())
    _, first = paths.all_pairs(g.offsets, g.neighbors, g.travel)
    agents = 3
    states = [_walk_state(first, agents) for _ in range(2)]
    wheres = [_Where(position=np.arange(agents, dtype=np.int64)) for _ in range(2)]
    rngs = [np.random.default_rng(3) for _ in range(2)]
    cut = np.random.default_rng(4)
    for step in range(600):
        agent = step % agents
        if cut.random() < 0.05:  # cut the agent's path at its cursor: it re-plans now
            for ss in states:
                ss.path_len[agent] = ss.cursor[agent]
        k = int(_follow_random_goal(g, wheres[0], states[0], rngs[0], agent, step))
        k_py = paths.follow_path_py(_random_goal_py, g, wheres[1], states[1], rngs[1], agent, step)
        assert k == k_py, step
        assert g.offsets[wheres[0].position[agent]] <= k < g.offsets[wheres[0].position[agent] + 1]
        for where in wheres:
            where.position[agent] = g.neighbors[k]
        for field in _Walk._fields:
            np.testing.assert_array_equal(
                getattr(states[0], field),
                getattr(states[1], field),
                err_msg=f"{field} at step {step}",
            )
    assert states[0].plans[0] > 60  # many paths planned and walked to their end
    assert rngs[0].random() == rngs[1].random()


VARIANTS = [
    ("hcr", {"w_i": 0.5, "w_d": 2.0}),
    ("hpcc", {"w_d": 0.25, "lambda": 1.0}),
    ("hc", {"w_d": 0.5, "lambda": 1.0}),
    ("hc", {"w_i": 0.0, "lambda": 0.5}),
]


@pytest.mark.parametrize(("name", "params"), VARIANTS, ids=lambda x: str(x))
def test_variants_kernel_equals_reference(name, params):
    # The registry-wide test in test_sim runs the defaults; this covers the pathfinder too.
    for g in (load_map("map_b"), load_map("grid:3x4"), load_map("move_base_arena")):
        for agents in (1, 4):
            runs = [sim(g, name, agents, 7, params, backend=b) for b in ("kernel", "reference")]
            ms = [r.run(cycles=400, warmup=37) for r in runs]
            assert ms[0] == ms[1], (g.name, agents)
            for field in runs[0].ss._fields:
                if not field.startswith("scratch"):  # kernel-only work space
                    np.testing.assert_array_equal(
                        getattr(runs[0].ss, field), getattr(runs[1].ss, field), err_msg=field
                    )


def test_params_from_a_spec():
    spec = Spec.model_validate(
        {
            "name": "t",
            "maps": ["map_b"],
            "agents": [2],
            "strategies": [
                "hc",
                {"name": "hc", "w_d": 0.5, "lambda": 1.0},
                {"name": "hcr", "w_i": 2},
            ],
        }
    )
    p = strategies.get("hc").make_params(spec.strategies[1].params)
    assert (p.w_d, p.lambda_) == (0.5, 1.0)
    with pytest.raises(ValueError, match="lambda_x"):
        Spec.model_validate(
            {
                "name": "t",
                "maps": ["map_b"],
                "agents": [2],
                "strategies": [{"name": "hc", "lambda_x": 1.0}],
            }
        )
    with pytest.raises(ValueError):
        strategies.get("hcr").make_params({"lambda": 1.0})  # hcr has no pathfinder


# --- Coordination ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["cc", "hc"])
@pytest.mark.parametrize(("map_name", "agents"), [("map_a", 10), ("map_b", 25), ("grid:3x3", 8)])
def test_coordinator_never_gives_two_agents_the_same_goal(name, map_name, agents):
    s = sim(load_map(map_name), name, agents, seed=4)
    for t in range(400):  # one cycle per segment: inspect the coordinator after every cycle
        s.advance(t)
        goals = s.ss.goal[s.ss.goal >= 0]
        assert goals.size == np.unique(goals).size, (t, s.ss.goal.tolist())
    assert (s.ss.goal >= 0).all()


# --- Coverage ----------------------------------------------------------------------------------


def _cover_budget(graph, name):
    """Cycles within which every node must be visited (again) after t = 0.

    sc: every node is on the walk, reached within C cycles after the agent's wait (< C).
    cc: a node unvisited since t = 0 has the largest shared idleness, so every goal
    choice takes such a node while one is free; each trip is at most D (the longest
    shortest path), so their number drops by one at least every D cycles: n·D.
    hcr, hpcc, hc, cr: the same n·D budget (not proven for them; with the tuned defaults
    they use 0.6 of it at most on the shipped maps, hc on 1r5), times (1 + λ) for the
    pathfinder's detours.
    random: the expected cover time of a random walk, 2m(n−1) steps (Aleliunas et
    al. 1979), of at most d_max cycles each.
    """
    travel = graph.travel_time()
    n = graph.n_nodes
    if name == "sc":
        return 2 * bounds.sc_tour_cycles(graph)
    if name == "random":
        return 2 * graph.n_edges * (n - 1) * int(travel.max())
    dist, _ = paths.all_pairs(graph.offsets, graph.neighbors, travel)
    lam = getattr(strategies.get(name).make_params(), "lambda_", 0.0)
    return int(n * dist.max() * (1 + lam))


#: Strategies without a cover guarantee: the gravitational default (edge propagation,
#: summed pulls) can oscillate between two nodes for good and leave others unvisited, as
#: its docstring says (1 agent on map_b, 1r5 and broughton within the budget below).
NO_COVER = {"grav"}


@pytest.mark.parametrize("map_name", SHIPPED)
def test_every_strategy_visits_every_node(map_name):
    graph = load_map(map_name)
    for name in NON_LEARNERS:
        if name in NO_COVER:
            continue
        budget = _cover_budget(graph, name)
        for agents in (1, 3):
            acc = sim(graph, name, agents, seed=1).advance(budget, measure_from=0)
            assert (acc.node_visits > 0).all(), (name, agents, budget)


# --- Rankings (what later work found) ----------------------------------------------------------


@pytest.mark.parametrize("map_name", ["map_a", "map_b"])
@pytest.mark.parametrize("agents", [5, 10])
def test_sc_beats_the_rest_of_the_family(map_name, agents):
    graph = load_map(map_name)
    sc = mean_normalized(graph, "sc", agents)
    for name in ["random", "cr", "hcr", "hpcc", "cc", "hc"]:
        assert sc < mean_normalized(graph, name, agents), name


@pytest.mark.parametrize("map_name", ["map_a", "map_b"])
@pytest.mark.parametrize("agents", [5, 10])
def test_family_beats_random(map_name, agents):
    graph = load_map(map_name)
    random = mean_normalized(graph, "random", agents)
    for name in ["hcr", "hpcc", "cc", "hc"]:
        assert mean_normalized(graph, name, agents) < random, name


# --- Bounds ------------------------------------------------------------------------------------


def test_reference_columns_on_a_ring():
    ref = bounds.reference_columns(load_map("ring:12"), "real", 1.0, 3)
    assert ref == {
        "sc_tour_cycles": 12,
        "sc_predicted_normalized_average": (12 - 3) / 24,
        "sc_predicted_normalized_worst": (12 - 3) / 12,
        "lower_bound_normalized_average": pytest.approx((12 - 3) / 24),
    }
    assert bounds.lower_bound_normalized_average(load_map("ring:12"), agents=12) == 0.0


@pytest.mark.parametrize("map_name", ["map_a", "map_b", "ring:12", "grid:4x4", "1r5"])
@pytest.mark.parametrize("agents", [1, 4, 10])
def test_no_strategy_beats_the_lower_bound(map_name, agents):
    graph = load_map(map_name)
    n = graph.n_nodes
    ref = bounds.reference_columns(graph, "real", 1.0, agents)
    cycles = 50 * ref["sc_tour_cycles"]
    for name in NON_LEARNERS:
        m = sim(graph, name, agents, seed=2).run(cycles, warmup=2 * ref["sc_tour_cycles"])
        # Finite windows: the first and last partial intervals are worth O(n / T).
        slack = graph.n_nodes / cycles
        assert m.normalized_average_idleness >= ref["lower_bound_normalized_average"] - slack, name
        if name == "sc":
            # Spacing ⌊C/r⌋ or ⌈C/r⌉: the prediction (exact when r | C) up to that rounding.
            c = ref["sc_tour_cycles"]
            gap = -(-c // agents)
            assert ref["sc_predicted_normalized_average"] <= (gap - 1) * agents / (2 * n) + 1e-12
            assert m.normalized_average_idleness <= (gap - 1) * agents / (2 * n) + 1e-12
            assert m.normalized_worst_idleness <= (gap - 1) * agents / n + 1e-12


def test_sc_attains_the_lower_bound_on_rings():
    for n, r in ((12, 3), (20, 5), (9, 1)):
        graph = load_map(f"ring:{n}")
        m = sim(graph, "sc", r).run(10 * n, warmup=2 * n)
        lb = bounds.lower_bound_normalized_average(graph, agents=r)
        assert m.normalized_average_idleness == pytest.approx(lb)
