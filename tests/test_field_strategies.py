"""patrolling_sim's strategies (cgg, msp, gbs, sebs): hand-worked decisions and known answers.

The registry-wide suites (kernel == reference in test_sim, coverage and the lower
bound in test_strategies) pick these strategies up from the registry by themselves.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from patrol_cli import strategies
from patrol_cli.maps import MAPS_DIR, load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.state import SECONDS
from patrol_cli.strategies import msp, paths

SHIPPED = sorted(p.stem for p in MAPS_DIR.glob("*.yaml"))


def sim(graph, name, agents=1, seed=0, params=None, **kw):
    s = strategies.get(name)
    return Simulation(
        graph, s, agents, np.random.default_rng(seed), params=s.make_params(params), **kw
    )


# --- cgg ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("starts", [["0", "1"], ["5", "6"], ["11", "0"]])
def test_cgg_keeps_the_starts_gaps_on_a_ring(starts):
    # Two adjacent agents on ring:12 walk the same way: every node is visited at
    # intervals 1 and 11, so over 12 cycles its idleness is 0 + (0 + 1 + ... + 10) = 55.
    g = load_map("ring:12")
    m = sim(g, "cgg", 2, start=starts).run(cycles=1200, warmup=24)
    assert m.average_idleness == 55 / 12
    assert m.worst_idleness == 10
    assert m.interval_max == 11
    # Single Cycle on the same walk spaces them: every 6 cycles.
    assert sim(g, "sc", 2).run(cycles=1200, warmup=24).average_idleness == 2.5


def test_cgg_follows_the_single_cycle_walk_from_its_start():
    g = load_map("map_b")
    s = sim(g, "cgg", 4, seed=3)
    nodes, edges = paths.single_cycle_walk(s.g.offsets, s.g.neighbors, s.g.travel)
    np.testing.assert_array_equal(nodes[s.ss.cursor], s.state.position)
    for a in range(4):  # the first pass through the start node
        assert s.ss.cursor[a] == int(np.flatnonzero(nodes == s.state.position[a])[0])
    np.testing.assert_array_equal(s.ss.walk_edges, edges)
    np.testing.assert_array_equal(s.state.arrive_at, 0)  # no waits


# --- msp ---------------------------------------------------------------------------------------


def test_msp_on_a_ring_three_paths_of_four():
    # ring:12 into 3 connected balanced regions: three paths of 4 nodes. Each route is
    # the path there and back (6 cycles): the ends are visited every 6 cycles (mean
    # idleness 5/2), the middle nodes at intervals 2 and 4 ((0+1) + (0+1+2+3) = 7 per 6).
    g = load_map("ring:12")
    for seed in (0, 1, 2):
        s = sim(g, "msp", 3, seed=seed)
        assert sorted(np.bincount(s.ss.region).tolist()) == [4, 4, 4]
        assert sorted(s.ss.agent_region.tolist()) == [0, 1, 2]
        m = s.run(cycles=600, warmup=60)
        assert m.average_idleness == pytest.approx((2 * 2.5 + 2 * 7 / 6) / 4)
        assert m.worst_idleness == 5


def _connected(g, nodes):
    import networkx as nx

    h = nx.Graph()
    h.add_nodes_from(nodes.tolist())
    for u in nodes:
        for k in range(g.offsets[u], g.offsets[u + 1]):
            if int(g.neighbors[k]) in h:
                h.add_edge(int(u), int(g.neighbors[k]))
    return nx.is_connected(h)


@pytest.mark.parametrize("map_name", SHIPPED)
def test_msp_regions_connected_balanced_and_plans_are_walks(map_name):
    g = load_map(map_name)
    for r in (2, 5, 10):
        if r > g.n_nodes:
            continue
        s = sim(g, "msp", r, seed=1)
        sizes = np.bincount(s.ss.region, minlength=r)
        assert sizes.sum() == g.n_nodes
        if not g.directed:
            for p in np.flatnonzero(sizes):
                assert _connected(g, np.flatnonzero(s.ss.region == p)), (r, p)
        nonempty = sizes[sizes > 0]
        # contig=1 trades balance for connectivity (broughton, 5 agents: 18..59 nodes).
        assert nonempty.max() <= 2 * g.n_nodes / nonempty.size + 1, sizes.tolist()
        for a in range(r):
            plan = s.ss.plan[a, : s.ss.plan_len[a]]
            src = np.searchsorted(g.offsets, plan, side="right") - 1
            assert src[0] == s.state.position[a]
            np.testing.assert_array_equal(g.neighbors[plan[:-1]], src[1:])
            j = s.ss.prefix_len[a]
            assert g.neighbors[plan[-1]] == src[j]  # the route closes on itself
            route = set(src[j:].tolist())
            assert set(np.flatnonzero(s.ss.region == s.ss.agent_region[a])) <= route


def test_msp_agents_without_a_part_share_a_route():
    # METIS leaves parts empty on 1r5 with one agent per node; every agent still
    # patrols a route and every node is still in some region.
    g = load_map("1r5")
    s = sim(g, "msp", g.n_nodes, seed=0)
    assert (s.ss.agent_region >= 0).all()
    assert (s.ss.plan_len > s.ss.prefix_len).all()
    m = s.run(cycles=2000, warmup=500)
    assert m.unvisited_nodes == 0


def test_msp_partition_is_deterministic():
    g = load_map("map_a")
    a = msp.partition(g.offsets, g.neighbors, 6)
    b = msp.partition(g.offsets, g.neighbors, 6)
    np.testing.assert_array_equal(a, b)


# --- gbs / sebs --------------------------------------------------------------------------------


def _star(write_map):
    # c in the middle; a behind an edge of 1 cycle, b of 4, d of 2.
    return load_map(
        write_map(["c", "a", "b", "d"], [("c", "a", 1.0), ("c", "b", 4.0), ("c", "d", 2.0)])
    )


def _decisions(s, agent, t, seeds=range(40)):
    """Both loops' choice of neighbour (node id) over several generators."""
    st = s.strategy
    out = set()
    for seed in seeds:
        ks = [
            int(f(s.g, s.state, s.ss, np.random.default_rng(seed), agent, t))
            for f in (st.decide, st.decide_py)
        ]
        assert ks[0] == ks[1]
        out.add(s.graph.node_ids[int(s.g.neighbors[ks[0]])])
    return out


def test_gbs_likelihood_by_hand():
    from patrol_cli.strategies.bayesian import likelihood, likelihood_py

    # g = I / c = 10 / 4 = 2.5 < G2 = 3: 0.1 · exp(ln 10 / 3 · 2.5) = 10^(2.5/3 − 1).
    for f in (likelihood, likelihood_py):
        assert f(10, 4, 0.1, 3.0, 1.0) == pytest.approx(10 ** (2.5 / 3 - 1))
        assert f(12, 4, 0.1, 3.0, 1.0) == 1.0  # g = G2: certain
        assert f(0, 4, 0.1, 3.0, 1.0) == pytest.approx(0.1)  # no gain: G1
        assert f(3, 1, 0.1, 3.0, 2.0) == pytest.approx(10 ** (1.5 / 3 - 1))  # c < edge_min


def test_gbs_and_sebs_single_decisions(write_map):
    g = _star(write_map)
    params = {"g2": 3.0}
    # t = 10; idleness a 2 (g = 2), b 10 (g = 2.5), d 3 (g = 1.5): GBS takes b.
    for name in ("gbs", "sebs"):
        s = sim(g, name, 2, params=params, start=["c", "a"])
        s.state.last_visit[:] = [10, 8, 0, 7]
        s.state.arrive_at[:] = [10, 10]  # agent 1 stands on a, announcing nothing
        assert _decisions(s, 0, 10) == {"b"}
    # SEBS: agent 1 heading for b (k_b = 1, r = 2): b's value × 2/3 = 0.454; a's 0.464 and
    # d's 0.316 stay (no one announced them): a wins. GBS ignores the intention.
    for name, want in (("gbs", {"b"}), ("sebs", {"a"})):
        s = sim(g, name, 2, params=params, start=["c", "a"])
        s.state.last_visit[:] = [10, 8, 0, 7]
        s.state.position[1] = g.index_of("b")
        s.state.arrive_at[:] = [10, 12]
        assert _decisions(s, 0, 10) == want, name
        if name == "sebs":
            from patrol_cli.strategies.bayesian import values_py

            vals = dict(zip("abd", values_py(True, s.g, s.state, s.ss, 0, 10), strict=True))
            assert vals["b"] == pytest.approx(10 ** (2.5 / 3 - 1) * 2 / 3)
            assert vals["a"] == pytest.approx(10 ** (2 / 3 - 1))


def test_sebs_state_term_only_where_announced_or_everywhere(write_map):
    g = _star(write_map)
    # G2 = 2.5, t = 10: b's gain 10 / 4 = 2.5 saturates (P = 1), a's 2 / 1 gives
    # 10^(2/2.5 - 1) = 0.631, d's 3 / 2 gives 0.398. Agent 1 heads for b (k_b = 1, r = 2).
    # announced (the source): b 1 × 2/3 = 0.667 > a 0.631: b.
    # all: b 0.667 < a 0.631 × 4/3 = 0.841: a.
    for factor, want in (("announced", {"b"}), ("all", {"a"})):
        s = sim(g, "sebs", 2, params={"g2": 2.5, "state_factor": factor}, start=["c", "a"])
        s.state.last_visit[:] = [10, 8, 0, 7]
        s.state.position[1] = g.index_of("b")
        s.state.arrive_at[:] = [10, 12]
        assert _decisions(s, 0, 10) == want, factor
    assert strategies.get("sebs").make_params({}).state_factor == "announced"


def test_gbs_saturated_gains_tie_at_random(write_map):
    g = _star(write_map)
    s = sim(g, "gbs", 1, params={"g2": 2.0}, start=["c"])
    s.state.last_visit[:] = [10, 9, 0, 4]  # gains 1, 2.5, 3: b and d both >= G2, P = 1
    assert _decisions(s, 0, 10) == {"b", "d"}


def test_bayes_derived_g2_and_a_ring():
    # ring:12, 3 agents: C = 12, shortest edge 1 cycle -> G2 = (12 / 3) / 1 = 4.
    derived = {"g2": "derived"}
    assert sim(load_map("ring:12"), "gbs", 3, params=derived).extra() == {"bayes_g2": 4.0}
    # One agent on a ring never turns back (the node behind it has idleness 1 or 0).
    for name in ("gbs", "sebs"):
        for n in (5, 9):
            for params in (None, derived):
                m = sim(load_map(f"ring:{n}"), name, 1, seed=3, params=params).run(
                    cycles=20 * n, warmup=2 * n
                )
                assert m.average_idleness == (n - 1) / 2


def _consts(name, map_name, agents, params=None, world=None):
    from patrol_cli.sim.world import parse_world

    s = sim(load_map(map_name), name, agents, params=params, world=parse_world(world))
    g1, g2, edge_min, _ = (float(x) for x in s.ss.consts)
    return g2, edge_min, s


@pytest.mark.parametrize("name", ["gbs", "sebs"])
def test_bayes_source_g2_from_the_table_in_cycles(name):
    # patrolling_sim src/GBS_Agent.cpp:82-112: G2 in seconds of idleness per pixel of cost.
    # Ours is cycles per pixel: G2 / SECONDS. The ideal world at speed 1 walks a pixel a
    # cycle and a robot 1 m/s, so a cycle on cumberland (0.075 m/px) is 0.075 s; in
    # world: robots a cycle is 1/5 s.
    g2, edge_min, s = _consts(name, "cumberland", 4)
    assert s.g.motion[SECONDS] == 0.075
    assert g2 == pytest.approx(80.74 / 0.075) and g2 == pytest.approx(1076.5333, abs=1e-4)
    assert edge_min == 50.0
    np.testing.assert_array_equal(s.ss.cost, s.graph.lengths)  # costs in pixels, as the source
    g2, edge_min, s = _consts(name, "cumberland", 4, world="robots")
    assert s.g.motion[SECONDS] == pytest.approx(0.2)
    assert g2 == pytest.approx(403.7) and edge_min == 50.0
    np.testing.assert_array_equal(s.ss.cost, s.graph.lengths)  # not the travel in cycles
    # Other rows, a team size off the table (100) and a map off it (100, edge_min 1).
    assert _consts(name, "example", 8)[:2] == pytest.approx((126.1 / 0.15, 20.0))
    assert _consts(name, "grid", 12)[:2] == pytest.approx((9.13 / 0.075, 1.0))
    assert _consts(name, "cumberland", 3)[:2] == pytest.approx((100 / 0.075, 50.0))
    assert _consts(name, "1r5", 4)[:2] == pytest.approx((100 / 0.05, 1.0))
    assert _consts(name, "map_b", 4)[:2] == pytest.approx((100.0, 1.0))  # no scale: 1 s a cycle
    # An edge_min given is the user's (in the map's units).
    assert _consts(name, "cumberland", 4, params={"edge_min": 5.0})[1] == 5.0


def test_sebs_head_g2_is_100_everywhere():
    # patrolling_sim HEAD src/SEBS_Agent.cpp:86-90 (the table is under #if 0 since 2016-01-21).
    for map_name, seconds in (("cumberland", 0.075), ("example", 0.15), ("map_b", 1.0)):
        g2, edge_min, _ = _consts("sebs", map_name, 4, params={"g2": "head"})
        assert (g2, edge_min) == pytest.approx((100 / seconds, 1.0))
    with pytest.raises(ValueError, match="g2"):
        strategies.get("gbs").make_params({"g2": "head"})  # GBS's source has its table only
    for bad in ("table", -1.0, 0, float("nan"), True):
        with pytest.raises(ValueError, match="g2\n.*expected source, head, derived or a posit"):
            strategies.get("sebs").make_params({"g2": bad})


def test_gbs_source_likelihood_is_the_sources_in_seconds_and_pixels():
    # Hand-worked: a neighbour of idleness 400 cycles behind an edge of 100 px, cumberland,
    # 4 robots. Ideal world: 400 cycles = 30 s, gain 30 / 100 = 0.3 s/px, and the source's
    # P = 0.1 · exp(ln 10 / 80.74 · 0.3). world: robots: 400 cycles = 80 s, gain 0.8.
    from patrol_cli.strategies.bayesian import likelihood, likelihood_py

    for world, seconds in ((None, 30.0), ("robots", 80.0)):
        g2, edge_min, _ = _consts("gbs", "cumberland", 4, world=world)
        for cost, c_src in ((100.0, 100.0), (22.0, 50.0)):  # 22 px < edge_min: 50
            want = 0.1 * math.exp(math.log(10) / 80.74 * (seconds / c_src))
            for f in (likelihood, likelihood_py):
                assert f(400, cost, 0.1, g2, edge_min) == pytest.approx(want, rel=1e-12)


# The runs of the options GBS and SEBS g2: derived and DTAG and DTAP units: cycles,
# pinned exactly: cumberland, 4 agents, seed 1, 20 000 cycles after 2 000, in the ideal
# world and in a robots world spelt out field by field (ROBOTS, so that a change of the
# profile does not move them). The last item is the G2 a GBS or SEBS run used.
ROBOTS = {
    "units": "metres",
    "speeds": 1.0,
    "resolution": 5,
    "dwell": 3.0,
    "interference": {"distance": 2.0, "stop": 3.0, "refractory": 10.0},
    "communication": {"delay": 0.2},
}
OPTION_RUNS = {
    ("gbs", None): (1014.73139875, 6650, 58.64772727272727),
    ("gbs", "robots"): (106.53917375, 793.8, 54.52777777777778),
    ("sebs", None): (631.362205, 3762, 58.64772727272727),
    ("sebs", "robots"): (74.3724795, 556.8, 54.52777777777778),
    ("dtag", None): (957.26811, 3206, None),
    ("dtag", "robots"): (130.071033, 361.8, None),
    ("dtap", None): (616.01552375, 2689, None),
    ("dtap", "robots"): (67.28692075000001, 238.8, None),
}


def run_cumberland(name, params, world):
    from patrol_cli.sim.world import parse_world

    world = ROBOTS if world == "robots" else world
    s = sim(load_map("cumberland"), name, 4, seed=1, params=params, world=parse_world(world))
    m = s.run(20000, warmup=2000)
    return m.average_idleness, m.worst_idleness, s.extra().get("bayes_g2")


@pytest.mark.parametrize(("name", "world"), list(OPTION_RUNS), ids=lambda x: str(x))
def test_the_derived_and_cycles_options_give_their_pinned_runs(name, world):
    option = {"g2": "derived"} if name in ("gbs", "sebs") else {"units": "cycles"}
    assert run_cumberland(name, option, world) == OPTION_RUNS[name, world]


# --- dtag --------------------------------------------------------------------------------------


def _line_with_coords(tmp_path, scale=None):
    import yaml

    path = tmp_path / "line4.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": "line4",
                "directed": False,
                **({"scale": scale} if scale is not None else {}),
                "nodes": {"0": [0.0, 0.0], "1": [1.0, 0.0], "2": [2.0, 0.0], "3": [3.0, 0.0]},
                "edges": [["0", "1", 1.0], ["1", "2", 1.0], ["2", "3", 1.0]],
            }
        )
    )
    return load_map(path)


def _dtag_goal(g, params, setup, t=20, world=None):
    """Both loops' first goal for agent 0 after ``setup(sim)``; both states must agree."""
    from patrol_cli.sim.world import parse_world

    out = []
    for backend in ("kernel", "reference"):
        s = sim(
            g, "dtag", 2, params=params, start=["1", "2"], backend=backend, world=parse_world(world)
        )
        setup(s)
        st = s.strategy
        f = st.decide if backend == "kernel" else st.decide_py
        f(s.g, s.state, s.ss, np.random.default_rng(0), 0, t)
        out.append(s)
    for field in ("goal", "path_len", "cursor", "claimed_at"):
        np.testing.assert_array_equal(getattr(out[0].ss, field), getattr(out[1].ss, field))
    return int(out[0].ss.goal[0]), out[0]


def test_dtag_utility_by_hand(tmp_path):
    g = _line_with_coords(tmp_path)

    def lv(s):
        s.state.last_visit[:] = [10, 20, 14, 0]

    # Agent 0 on node 1 (its start) at t = 20: idleness 10, -, 6, 20; path 1, -, 1, 2
    # cycles; distance from start 1, -, 1, 2. Defaults (1, -0.75, -5): U = 4.25, 0.25, 8.5.
    goal, s = _dtag_goal(g, None, lv)
    assert goal == 3
    assert s.ss.claimed_at[3] == 20 and s.ss.path_len[0] == 2
    # theta_odist = -10: U = -0.75, -4.75, -1.5 -> node 0.
    assert _dtag_goal(g, {"theta_odist": -10.0}, lv)[0] == 0


def test_dtag_announced_goals_look_visited_and_conflicts_replan(tmp_path):
    g = _line_with_coords(tmp_path)

    def claimed(s):
        s.state.last_visit[:] = [10, 20, 14, 0]
        s.ss.claimed_at[3] = 18  # agent 1 chose node 3 at cycle 18: estimate 2, U = -9.5

    assert _dtag_goal(g, None, claimed)[0] == 0

    def conflict(s):
        s.state.last_visit[:] = [10, 20, 14, 0]
        s.ss.goal[1] = 3  # agent 1 heading for 3 (announced earlier, not yet claimed here)
        s.ss.path_len[1] = 1
        s.ss.cursor[1] = 0
        s.state.arrive_at[1] = 25

    goal, s = _dtag_goal(g, None, conflict)
    assert goal == 3
    assert s.ss.path_len[1] == s.ss.cursor[1] == 0  # agent 1 picks again at its next node


def test_dtag_utility_in_the_sources_seconds_by_hand(tmp_path):
    # patrolling_sim DTAGreedy_Agent.cpp:141: U = θ_idl · idleness (s) + θ_nav · path cost
    # (the map's units: pixels) + θ_odist · distance from the start (metres). The line's
    # unit is 0.5 m: in the ideal world (a unit a cycle, a robot 1 m/s) a cycle is 0.5 s.
    from patrol_cli.strategies.dtag import utilities_py

    g = _line_with_coords(tmp_path, scale=0.5)

    def lv(s):
        s.state.last_visit[:] = [10, 20, 14, 0]
        s.ss.claimed_at[:] = 0  # (again after a decision, which announces its goal)

    # Agent 0 on node 1 at t = 20: idleness 10, -, 6, 20 cycles = 5, -, 3, 10 s; path 1, -,
    # 1, 2 units; from its start 1, -, 1, 2. U = 5 - 0.75 - 5, 3 - 0.75 - 5, 10 - 1.5 - 10
    # = -0.75, -2.75, -1.5: node 0 (in cycles node 3, U = 4.25, 0.25, 8.5).
    goal, s = _dtag_goal(g, None, lv)
    assert goal == 0
    lv(s)
    u = utilities_py(s.state, s.ss, 0, 20)
    assert [u[0], u[2], u[3]] == pytest.approx([-0.75, -2.75, -1.5])
    assert _dtag_goal(g, {"units": "cycles"}, lv)[0] == 3
    # world: robots: a cycle is 0.2 s, an edge of 0.5 m takes ceil(2.5) = 3 cycles but costs
    # 1 unit still: U = 2 - 0.75 - 5, 1.2 - 0.75 - 5, 4 - 1.5 - 10 = -3.75, -4.55, -7.5.
    goal, s = _dtag_goal(g, None, lv, world="robots")
    assert goal == 0 and int(s.g.travel[0]) == 3
    lv(s)
    u = utilities_py(s.state, s.ss, 0, 20)
    assert [u[0], u[2], u[3]] == pytest.approx([-3.75, -4.55, -7.5])
    # In cycles: 10 - 0.75·3 - 5, 6 - 2.25 - 5, 20 - 0.75·6 - 10 = 2.75, -1.25, 5.5: node 3.
    goal, s = _dtag_goal(g, {"units": "cycles"}, lv, world="robots")
    assert goal == 3
    lv(s)
    u = utilities_py(s.state, s.ss, 0, 20)
    assert [u[0], u[2], u[3]] == pytest.approx([2.75, -1.25, 5.5])


def test_dtag_path_costs_are_lengths_without_coordinates(write_map):
    # No coordinates: the distance from the start is the shortest path's length too; a
    # path of two edges of 1.5 (3 cycles) beats the direct edge of 3.2 (4 cycles).
    g = load_map(write_map(["a", "b", "c"], [("a", "b", 1.5), ("b", "c", 1.5), ("a", "c", 3.2)]))
    s = sim(g, "dtag", 1, start=["a"])
    assert s.ss.cost[0].tolist() == [0.0, 1.5, 3.0]
    assert s.ss.odist[0].tolist() == [0.0, 1.5, 3.0]
    s = sim(g, "dtag", 1, start=["a"], params={"units": "cycles"})
    assert s.ss.cost[0].tolist() == [0.0, 2.0, 4.0]  # ceil(1.5) + ceil(1.5); ceil(3.2) = 4
    assert s.ss.odist[0].tolist() == [0.0, 2.0, 4.0]


# --- cbls --------------------------------------------------------------------------------------


def _cbls_graph(write_map):
    # a - c - b - d, every edge 1 cycle: a is a dead end, b looks ahead to d.
    return load_map(
        write_map(["c", "a", "b", "d"], [("c", "a", 1.0), ("c", "b", 1.0), ("b", "d", 1.0)])
    )


def _cbls_state(s):
    idx = s.graph.index_of
    for node, count, avg, last in (
        ("a", 2, 3.0, 6),
        ("b", 1, 4.0, 2),
        ("c", 3, 1.0, 10),
        ("d", 0, 0.0, 0),
    ):
        s.ss.node_count[idx(node)] = count
        s.ss.avg_idle[idx(node)] = avg
        s.state.last_visit[idx(node)] = last


def _arc(g, u, w):
    u, w = g.index_of(u), g.index_of(w)
    return next(k for k in range(g.offsets[u], g.offsets[u + 1]) if g.neighbors[k] == w)


def test_cbls_prior_with_lookahead_by_hand(write_map):
    from patrol_cli.strategies.cbls import posterior_py

    g = _cbls_graph(write_map)
    s = sim(g, "cbls", 2, start=["c", "d"])
    _cbls_state(s)
    s.state.arrive_at[:] = [10, 10]
    # Current average idleness at t = 10: a (2·3 + 4)/3 = 10/3 (dead end: the prior);
    # b (1·4 + 8)/2 = 6, looking ahead to c (3·1 + 0)/4 and d (0 + 10)/1 = 10:
    # 0.75·6 + 0.25·10 = 7. Normalized: 10/31 and 21/31; flat histogram.
    cands, post = posterior_py(s.g, s.state, s.ss, 0, 10)
    assert cands == [_arc(g, "c", "a"), _arc(g, "c", "b")]
    assert post == pytest.approx([10 / 31, 21 / 31])
    assert _decisions(s, 0, 10, seeds=[0]) == {"b"}
    # A learned histogram can overturn the prior: 2 · 10/31 > 0.5 · 21/31.
    s.ss.hist[0, _arc(g, "c", "a")] = 2.0
    s.ss.hist[0, _arc(g, "c", "b")] = 0.5
    assert _decisions(s, 0, 10, seeds=[0]) == {"a"}
    # Agent 1 heading for b: b is no candidate, a is the forced move (nothing to learn).
    s.state.position[1] = g.index_of("b")
    s.state.arrive_at[1] = 11
    assert _decisions(s, 0, 10, seeds=[0]) == {"a"}
    assert s.ss.prev_node[0] == -1


def test_cbls_learning_step_by_hand(write_map):
    from patrol_cli.strategies import cbls

    g = _cbls_graph(write_map)
    for backend in ("kernel", "reference"):
        s = sim(g, "cbls", 1, start=["c"], backend=backend)
        _cbls_state(s)
        h = -(10 / 31 * math.log2(10 / 31) + 21 / 31 * math.log2(21 / 31))  # 2 candidates
        s.ss.prev_node[0] = g.index_of("c")
        s.ss.cand[0, :2] = [_arc(g, "c", "a"), _arc(g, "c", "b")]
        s.ss.n_cand[0] = 2
        s.ss.entropy[0] = h
        s.ss.node_count[g.index_of("b")] = 2  # the visit of b that ends the decision
        s.state.position[0] = g.index_of("b")
        (cbls._learn if backend == "kernel" else cbls._learn_py)(s.g, s.state, s.ss, 0, 11)
        # Visits per degree: a 2/1, b 2/2: b least visited (+ (1 − H)), a most (− (1 − H)).
        assert s.ss.hist[0, _arc(g, "c", "b")] == pytest.approx(1 + (1 - h))
        assert s.ss.hist[0, _arc(g, "c", "a")] == pytest.approx(max(0.5, 1 - (1 - h)))
        assert s.ss.hist[0, _arc(g, "b", "d")] == 1.0  # other arcs untouched
