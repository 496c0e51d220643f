"""Priorities and events: known answers, kernel == reference, recovery figures."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from patrol_cli import strategies
from patrol_cli.errors import MapError, PatrolError, SpecError
from patrol_cli.experiment import recovery
from patrol_cli.experiment.spec import parse_spec
from patrol_cli.maps import load_map
from patrol_cli.maps.generators import generate
from patrol_cli.maps.yaml_format import dump_map, load_yaml_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.events import PARKED, Event, check_events, events_of
from patrol_cli.strategies.single_cycle import respace_waits

DYNAMIC = ["random", "cr", "hcr", "hc", "sc", "cgg", "msp", "bbla", "gbla"]


def sim(graph, name, agents=2, seed=0, params=None, **kw):
    s = strategies.get(name)
    return Simulation(
        graph, s, agents, np.random.default_rng(seed), params=s.make_params(params), **kw
    )


# --- priorities in maps ------------------------------------------------------------------------


def test_yaml_priority_round_trip(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("nodes: [a, b, c]\nedges: [[a, b, 1], [b, c, 2]]\npriority: {b: 3, c: 0.5}\n")
    g = load_yaml_map(path)
    assert g.priorities.tolist() == [1.0, 3.0, 0.5]
    again = tmp_path / "q.yaml"
    again.write_text(dump_map(g))
    assert load_yaml_map(again).priorities.tolist() == [1.0, 3.0, 0.5]
    plain = load_map("ring:5")
    assert plain.priority is None and "priority" not in dump_map(plain)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("{b: 0}", "priority at line 3.b: priority must be a positive finite number, got 0"),
        ("{b: -2}", "got -2"),
        ("{z: 2}", "unknown node 'z'"),
        ("{b: high}", "got 'high'"),
        ("[1, 2]", "priority: expected a mapping node id -> value"),
    ],
)
def test_yaml_bad_priority_is_one_line_naming_file_and_field(tmp_path, text, needle):
    path = tmp_path / "p.yaml"
    path.write_text(f"nodes: [a, b]\nedges: [[a, b, 1]]\npriority: {text}\n")
    with pytest.raises(MapError) as e:
        load_yaml_map(path)
    assert str(path) in str(e.value) and needle in str(e.value) and "\n" not in str(e.value)


def test_simpatrol_node_priority(tmp_path):
    path = tmp_path / "s.xml"
    path.write_text(
        '<graph label="t"><node id="v1" priority="2"/><node id="v2"/>'
        '<edge id="e1" source="v1" target="v2" length="1"/></graph>'
    )
    assert load_map(path).priorities.tolist() == [2.0, 1.0]
    path.write_text(
        '<graph label="t"><node id="v1" priority="0"/><node id="v2"/>'
        '<edge id="e1" source="v1" target="v2" length="1"/></graph>'
    )
    with pytest.raises(MapError, match=r"s\.xml: <node> priority\.v1: priority must be"):
        load_map(path)


def test_generator_priority_list():
    assert generate("ring:3", priority=[1, 2, 4]).priorities.tolist() == [1.0, 2.0, 4.0]
    with pytest.raises(MapError, match="2 priorities for 3 nodes"):
        generate("line:3", priority=[1, 2])


def test_bad_priority_map_exits_2_with_one_line(tmp_path):
    from typer.testing import CliRunner

    from patrol_cli.cli import app

    path = tmp_path / "p.yaml"
    path.write_text("nodes: [a, b]\nedges: [[a, b, 1]]\npriority: {a: 0}\n")
    result = CliRunner().invoke(app, ["maps", "show", str(path)])
    assert result.exit_code == 2
    assert "priority" in result.output and str(path) in result.output


# --- weighted metrics: known answers -----------------------------------------------------------


def test_weighted_metrics_equal_plain_ones_when_every_priority_is_1():
    for name in ("cr", "hc", "gbla"):
        m = sim(load_map("map_a"), name, agents=4, seed=3).run(3000, warmup=200)
        assert m.weighted_average_idleness == m.average_idleness
        assert m.weighted_worst_idleness == m.worst_idleness
        assert m.normalized_weighted_average_idleness == m.normalized_average_idleness
        assert m.normalized_weighted_worst_idleness == m.normalized_worst_idleness
        assert m.weighted_interval_mean == m.interval_mean
        assert m.weighted_interval_qmean == m.interval_qmean
        assert m.weighted_interval_max == m.interval_max


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_weighted_metrics_of_one_agent_on_two_nodes(backend):
    # One agent bounces between two nodes: each is visited every 2 cycles, idleness 0, 1.
    g = generate("line:2", priority=[1.0, 3.0])
    m = sim(g, "random", agents=1, backend=backend).run(1000, warmup=10)
    assert m.average_idleness == 0.5 and m.worst_idleness == 1
    assert m.weighted_average_idleness == (0.5 + 1.5) / 2
    assert m.weighted_worst_idleness == 3.0
    assert m.weighted_interval_mean == 4.0  # intervals 2 x 1 and 2 x 3, alternating
    assert m.weighted_interval_max == 6.0
    assert m.weighted_interval_qmean == math.sqrt((4 + 36) / 2)


def test_priority_event_weights_only_the_cycles_after_it():
    g = load_map("line:2")
    ev = [Event(at=500, phase="eval", kind="priority", priority={"1": 3.0})]
    m = sim(g, "random", agents=1).run(1000, warmup=10, events=ev)
    # Node 1 has mean idleness 0.5 throughout; priority 3 for half the window.
    assert m.weighted_average_idleness == (0.5 + (0.5 * 500 + 1.5 * 500) / 1000) / 2


def test_learner_reward_is_priority_times_idleness():
    # Scaling every reward by 2 scales Q-learning's tables by exactly 2 (zero start).
    base = load_map("ring:6")
    doubled = generate("ring:6", priority=[2.0] * 6)
    one, two = (sim(g, "bbla", agents=2, seed=4) for g in (base, doubled))
    one.advance(5000)
    two.advance(5000)
    assert np.array_equal(two.ss.q, 2.0 * one.ss.q) and one.ss.q.any()


# --- events: the simulator ---------------------------------------------------------------------


EVENTS = {
    "block_edge": {"at": 300, "block_edge": ["v1", "v4"]},
    "open_edge": {"at": 700, "open_edge": ["v1", "v4"]},
    "priority": {"at": 400, "priority": {"v2": 4, "v7": 4}},
    "remove_agents": {"at": 500, "remove_agents": 2},
    "add_agents": {"at": 600, "add_agents": 3},
    "remove_listed": {"at": 800, "remove_agents": [5]},  # one of those added at 600
    "add_at": {"at": 900, "add_agents": {"count": 1, "nodes": ["v3"]}},
}


def _run(name, backend, events, series=100):
    g = load_map("map_a")
    s = sim(g, name, agents=4, seed=7, backend=backend, events=events)
    m = s.run(1200, warmup=50, events=events, series_every=series)
    return s, m


@pytest.mark.parametrize("name", DYNAMIC)
def test_kernel_equals_reference_through_every_event_kind(name):
    events = events_of(list(EVENTS.values()))
    ks, km = _run(name, "kernel", events)
    rs, rm = _run(name, "reference", events)
    assert km == rm
    assert ks.series == rs.series
    for key, value in ks.state_arrays().items():
        if "scratch" not in key:  # work space, not state
            assert np.array_equal(value, rs.state_arrays()[key]), key
    assert ks.n_active == 4 - 2 + 3 - 1 + 1


@pytest.mark.parametrize("name", DYNAMIC)
def test_a_run_cut_into_series_windows_is_the_same_run(name):
    plain = sim(load_map("map_a"), name, agents=3, seed=2).run(2000, warmup=100)
    cut = sim(load_map("map_a"), name, agents=3, seed=2).run(2000, warmup=100, series_every=70)
    assert plain == cut


@pytest.mark.parametrize("name", DYNAMIC)
def test_no_agent_takes_a_blocked_edge(name):
    g = load_map("map_a")
    u, v = g.index_of("v1"), g.index_of("v4")
    ev = events_of([{"at": 0, "block_edge": ["v1", "v4"]}])
    s = sim(
        g,
        name,
        agents=4,
        seed=1,
        events=ev,
        params={"epsilon": 1.0} if strategies.get(name).learner else None,
    )
    s.schedule(ev, origin=20)
    for t in range(1, 1500):
        s.advance(t)
        moved = s.state.depart_at > 20
        pairs = set(
            zip(s.state.origin[moved].tolist(), s.state.position[moved].tolist(), strict=True)
        )
        assert (u, v) not in pairs and (v, u) not in pairs, t


def test_removed_agents_never_visit_again_and_added_ones_start_at_their_node():
    g = load_map("map_a")
    ev = events_of(
        [
            {"at": 100, "remove_agents": [1, 2]},
            {"at": 200, "add_agents": {"count": 2, "nodes": ["v5", "v9"]}},
        ]
    )
    s = sim(g, "cr", agents=3, seed=0, events=ev)
    s.schedule(ev, origin=0)
    s.advance(100)
    assert (s.state.arrive_at[[1, 2]] == PARKED).all()
    after = s.advance(200, measure_from=100)
    assert after.agent_node_visits[[1, 2]].sum() == 0 and after.agent_node_visits[0].sum() > 0
    assert s.state.arrive_at[3] == s.state.arrive_at[4] == 201
    s.advance(201)
    assert s.state.last_visit[g.index_of("v5")] == 201
    assert s.state.last_visit[g.index_of("v9")] == 201
    assert s.n_active == 3


def test_sc_replans_on_the_open_graph():
    g = load_map("map_a")
    ev = events_of([{"at": 10, "block_edge": ["v1", "v4"]}])
    s = sim(g, "sc", agents=2, seed=0, events=ev)
    before = s.extra()["sc_tour_cycles"]
    s.run(2000, events=ev)
    assert s.extra()["sc_tour_cycles"] >= before
    u, v = g.index_of("v1"), g.index_of("v4")
    # The walk's edges index the open graph s.g; none of them is v1 -- v4.
    walked = {
        (int(np.searchsorted(s.g.offsets, k, side="right") - 1), int(s.g.neighbors[k]))
        for k in s.ss.walk_edges.tolist()
    }
    assert (u, v) not in walked and (v, u) not in walked
    assert set(s.ss.walk_nodes.tolist()) == set(range(g.n_nodes))


def _evenly_spaced(places, c):
    """Whether ``places`` (mod c) are ``lambda + floor(i c / r)`` for the r slots, some lambda."""
    r = len(places)
    slots = np.arange(r) * c // r
    have = sorted((np.asarray(places) % c).tolist())
    return any(sorted(((slots + lam) % c).tolist()) == have for lam in range(c))


def test_sc_respace_waits_are_the_least_total_wait_of_every_even_spacing():
    # Brute force over every offset and every assignment of agents to slots.
    rng = np.random.default_rng(5)
    for _ in range(150):
        r = int(rng.integers(1, 6))
        c = int(rng.integers(r, 13))
        x = rng.integers(0, c, r)
        ids = rng.permutation(10)[:r]
        w = respace_waits(x, ids, c)
        assert ((w >= 0) & (w < c)).all()
        assert _evenly_spaced(x - w, c), (x, c, w)
        slots = np.arange(r) * c // r
        brute = min(
            sum((int(x[a]) - lam - int(slots[perm[a]])) % c for a in range(r))
            for lam in range(c)
            for perm in itertools.permutations(range(r))
        )
        assert w.sum() == brute, (x, c, w)


def _ring_sc(name, n, agents, ev, **kw):
    s = sim(generate(f"ring:{n}"), name, agents=agents, seed=3, weights="unit", events=ev, **kw)
    s.schedule(ev, origin=0)
    return s


def test_sc_removing_one_of_four_on_a_ring_of_12_waits_2_1_0_then_every_interval_is_4():
    # Hand-worked: C = 12, agent a at walk place phase + 3a, no waits at t = 0. Removing
    # agent 3 leaves places 0, 3, 6 (from agent 0's) and a hole at 9. Leader agent 2
    # (place 6, slot 0) waits 0, agent 1 waits 1 (to 2), agent 0 waits 2 (to -2 = 10):
    # places 2, 6, 10, gaps 4 (total wait 3; every other leader and slot waits more).
    ev = events_of([{"at": 40, "remove_agents": [3]}])
    s = _ring_sc("sc", 12, 4, ev)
    assert s.ss.wait.tolist() == [0, 0, 0, 0]
    s.advance(40)  # the event is applied after cycle 40's moves (due at 41, unit edges)
    assert s.ss.wait.tolist() == [2, 1, 0, 0]
    assert s.state.arrive_at[:3].tolist() == [41 + 2, 41 + 1, 41 + 0]
    acc = s.advance(400, measure_from=60)  # the waits are over by cycle 43
    assert acc.interval_max[0] == 4 and acc.interval_sum[0] == 4 * acc.interval_count[0]
    assert acc.worst[0] == 3
    # cgg only re-plans: the same removal leaves a gap of 6 for ever.
    same = {"start": [str(v) for v in (0, 3, 6, 9)]}
    c = _ring_sc("cgg", 12, 4, ev, **same)
    c.advance(40)
    assert c.ss.wait.tolist() == [0, 0, 0, 0]
    acc = c.advance(400, measure_from=60)
    assert acc.interval_max[0] == 6 and acc.worst[0] == 5


@pytest.mark.parametrize(
    ("n", "r", "events", "after"),
    [
        (10, 4, [{"at": 23, "remove_agents": 1}], 3),
        (10, 4, [{"at": 23, "remove_agents": 2}], 2),
        (13, 5, [{"at": 7, "remove_agents": 3}], 2),
        (13, 6, [{"at": 31, "remove_agents": [0, 4]}, {"at": 50, "remove_agents": 1}], 3),
        (12, 2, [{"at": 17, "add_agents": 2}], 4),
        (13, 3, [{"at": 9, "add_agents": {"count": 2, "nodes": ["0", "0"]}}], 5),
        (11, 5, [{"at": 30, "remove_agents": 3}, {"at": 70, "add_agents": 4}], 6),
    ],
)
def test_sc_after_attrition_or_reinforcement_a_ring_is_patrolled_every_ceil_n_over_r(
    n, r, events, after
):
    # Steady state on a ring of n unit edges with r' agents evenly spaced: every node's
    # visit interval is floor(n/r') or ceil(n/r'), so the worst idleness is ceil(n/r') - 1.
    ev = events_of(events)
    s = _ring_sc("sc", n, r, ev)
    last = max(e.at for e in ev)
    s.advance(last)
    assert s.n_active == after
    acc = s.advance(last + 20 * n, measure_from=last + 2 * n)  # waits < n cycles
    assert acc.interval_max[0] == math.ceil(n / after)
    assert acc.worst[0] == math.ceil(n / after) - 1
    assert acc.node_visits.min() > 0


def test_sc_after_every_event_kind_the_virtual_places_are_evenly_spaced():
    # Map A, real travel times: right after each structural event every active agent's
    # virtual place (walk time of its next step minus its pending arrival, mod C) is
    # lambda + floor(i C / r) for the r slots.
    g = load_map("map_a")
    ev = events_of(list(EVENTS.values()))
    s = sim(g, "sc", agents=4, seed=7, events=ev)
    s.schedule(ev, origin=50)
    for c, e in sorted((50 + e.at, e) for e in ev if e.structural):
        s.advance(c)
        ids = np.flatnonzero(s.active)
        walk_time = np.concatenate([[0], np.cumsum(s.g.travel[s.ss.walk_edges])])
        big_c, r = int(s.ss.tour_cycles[0]), ids.size
        x = walk_time[s.ss.cursor[ids]] - s.state.arrive_at[ids]
        assert r == s.n_active and _evenly_spaced(x, big_c), (e.kind, x % big_c)
        assert (s.state.arrive_at[ids] > c).all()


def test_msp_after_a_removal_partitions_among_the_survivors_and_covers_every_node():
    g = load_map("map_a")
    ev = events_of([{"at": 200, "remove_agents": [1]}])
    s = sim(g, "msp", agents=4, seed=1, events=ev)
    s.schedule(ev, origin=0)
    s.advance(200)
    ids = np.flatnonzero(s.active)
    assert ids.tolist() == [0, 2, 3] and np.unique(s.ss.region).size == 3
    assert sorted(s.ss.agent_region[ids].tolist()) == [0, 1, 2] and s.ss.plan_len[1] == 0
    acc = s.advance(2000, measure_from=700)
    assert acc.node_visits.min() > 0 and acc.agent_node_visits[1].sum() == 0


@pytest.mark.parametrize("name", ["bbla", pytest.param("gbla", marks=pytest.mark.slow)])
def test_team_reward_through_removed_and_added_agents_kernel_equals_reference(name):
    events = events_of(list(EVENTS.values()))
    runs = []
    for backend in ("kernel", "reference"):
        s = sim(
            load_map("map_a"),
            name,
            agents=4,
            seed=7,
            backend=backend,
            events=events,
            params={"reward": "team", "epsilon": 0.2},
        )
        runs.append((s, s.run(1200, warmup=50, events=events, series_every=100)))
    (ks, km), (rs, rm) = runs
    assert km == rm and ks.series == rs.series
    for key, value in ks.state_arrays().items():
        if "scratch" not in key:
            assert np.array_equal(value, rs.state_arrays()[key]), key
    assert ks.n_active == 4 - 2 + 3 - 1 + 1 and ks.ss.q.any()


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_team_reward_of_a_lone_survivor_is_its_selfish_reward(backend):
    # Agent 1 leaves after cycle 0 (whose visits find idleness 0, no reward): the team is
    # agent 0 alone, every visit is its own, so TG credits exactly what SU does; the
    # parked slot's return and table never move.
    ev = events_of([{"at": 0, "remove_agents": [1]}])
    runs = {}
    for reward in ("team", "selfish"):
        s = sim(
            generate("ring:7"),
            "bbla",
            agents=2,
            seed=11,
            backend=backend,
            events=ev,
            params={"reward": reward, "epsilon": 0.3},
            start=["0", "3"],
        )
        s.schedule(ev, origin=0)
        s.advance(0)
        parked = (s.ss.returns[1], s.ss.q[1].copy())
        runs[reward] = (s.advance(3000), s)
        assert s.ss.returns[1] == parked[0] and np.array_equal(s.ss.q[1], parked[1])
    (team, ts), (selfish, ss) = runs["team"], runs["selfish"]
    assert np.array_equal(ts.ss.q, ss.ss.q) and ts.ss.q[0].any()
    assert np.array_equal(team.node_integral, selfish.node_integral)


@pytest.mark.parametrize("name", ["sc", "cgg", "msp"])
def test_a_planned_strategy_on_a_graph_cut_by_allow_disconnect_is_one_line_naming_the_event(name):
    # Without the check, the walk's shortest-path expansion loops for ever on the cut.
    ev = events_of([{"at": 5, "block_edge": ["0", "1"]}, {"at": 5, "block_edge": ["3", "4"]}])
    s = sim(generate("ring:6"), name, agents=2, seed=0, events=ev, allow_disconnect=True)
    with pytest.raises(PatrolError) as e:
        s.run(100, events=ev)
    assert str(e.value) == (
        f"events.1: {name}: the graph is not strongly connected: "
        + (
            "no closed walk visits every node"
            if name != "msp"
            else "msp's approaches and routes need every node reachable from every other"
        )
    )


# --- events: checks ------------------------------------------------------------------------


def test_blocking_a_bridge_is_a_spec_error_unless_allowed():
    g = load_map("line:4")
    ev = events_of([{"at": 5, "block_edge": [1, 2]}])
    with pytest.raises(PatrolError, match=r"events\.0: blocking disconnects map line:4"):
        check_events(g, ev, 2)
    check_events(g, ev, 2, allow_disconnect=True)
    with pytest.raises(PatrolError, match="node '0' would have no open edge left"):
        check_events(g, events_of([{"at": 5, "block_edge": [0, 1]}]), 2, allow_disconnect=True)


@pytest.mark.parametrize(
    ("event", "needle"),
    [
        ({"at": 99999, "remove_agents": 1}, "events.0.at: 99999 is past the eval phase"),
        ({"at": 5, "remove_agents": 1, "add_agents": 1}, "exactly one of"),
        ({"at": 5, "priority": {"v1": 0}}, "priority.v1: must be > 0"),
        ({"at": 5, "block_edge": ["v1"]}, "expected an edge [u, v]"),
    ],
)
def test_bad_events_are_spec_errors(event, needle):
    data = {
        "name": "x",
        "maps": ["map_a"],
        "strategies": ["cr"],
        "agents": [2],
        "eval": {"cycles": 1000},
        "events": [event],
    }
    with pytest.raises(SpecError) as e:
        parse_spec(data, "x.yaml")
    assert needle in str(e.value) and str(e.value).startswith("x.yaml: ")


def test_a_strategy_without_on_change_refuses_structural_events():
    data = {
        "name": "x",
        "maps": ["map_a"],
        "strategies": ["dtag"],
        "agents": [2],
        "eval": {"cycles": 1000},
        "events": [{"at": 5, "remove_agents": 1}],
    }
    with pytest.raises(SpecError, match="strategy 'dtag' does not support remove_agents"):
        parse_spec(data, "x.yaml")
    data["events"] = [{"at": 5, "priority": {"v1": 2}}]
    parse_spec(data, "x.yaml")


# --- recovery figures ----------------------------------------------------------------------


def test_recovery_figures_by_hand():
    # Blocks of 10 cycles, event at 60. Before it 9, 11, ...: the last 3 (11, 9, 11) have
    # mean 10.33 and SD 1.155, so h = 3 * 1.155 / sqrt(5) = 1.549 for a mean of 5 blocks
    # (3.46, 2.45, 2.0, 1.73 for 1 to 4). After it 30, 20, 10, 11, 9, 10, 11, 9, 10, 11:
    # steady 10 (the last 3); the moving averages are 30, 25, 20, 17.75, 16, 12, 10.2, 10,
    # 9.8, 10.2, in control from the seventh block on, which ends at cycle 130: recovered
    # 70 cycles after the event.
    values = [9, 11, 9, 11, 9, 11, 30, 20, 10, 11, 9, 10, 11, 9, 10, 11]
    ends = [10 * (j + 1) for j in range(len(values))]
    f = recovery.figures(values, ends, 10, at=60, prev=0, nxt=160, steady=3)
    assert f["steady_before"] == pytest.approx(31 / 3) and f["peak"] == 30
    assert f["steady_after"] == pytest.approx(10)
    assert recovery.control_limit([11, 9, 11], 10) == pytest.approx(3 * (4 / 3) ** 0.5 / 5**0.5)
    assert f["recovery_cycles"] == 130 - 60 and f["recovered"] == 1
    assert f["followed_cycles"] == 100


def test_recovery_just_after_the_event_is_judged_on_the_blocks_there_are():
    # Before: 9, 11, 9 (SD 1.155). Just after the event the moving average holds one
    # block, so its limit is that of one block: 3 * 1.155 = 3.46, and the first block
    # (12.5, off by 2.5 from the steady 10) is in control: recovered after one block.
    # (The limit of a mean of 5, 1.549, would have put it out.)
    values = [9, 11, 9, 11, 9, 11, 12.5, 10, 10, 10, 10, 10, 10, 10]
    ends = [10 * (j + 1) for j in range(len(values))]
    f = recovery.figures(values, ends, 10, at=60, prev=0, nxt=140, steady=3)
    assert recovery.control_limit([11, 9, 11], 10, 1) == pytest.approx(3 * (4 / 3) ** 0.5)
    assert f["recovery_cycles"] == 70 - 60


def test_recovery_without_pre_event_noise_uses_the_floor_and_censors():
    # A noiseless arm before the event (s = 0): the limit is 1 % of the level. Blocks that
    # keep alternating 30, 10 never settle: not recovered, censored at the 100 cycles watched.
    values = [10, 10] + [30, 10] * 5
    ends = [10 * (j + 1) for j in range(len(values))]
    f = recovery.figures(values, ends, 10, at=20, prev=0, nxt=120, steady=3)
    assert recovery.control_limit([10, 10], f["steady_after"]) == pytest.approx(
        0.01 * f["steady_after"]
    )
    assert math.isnan(f["recovery_cycles"]) and f["recovered"] == 0
    assert f["followed_cycles"] == 100
    # A series that settles exactly is in control once its moving average does.
    flat = recovery.figures([10, 10, 30, 12, 12, 12, 12, 12, 12], list(range(10, 100, 10)),
                            10, at=20, prev=0, nxt=90, steady=3)  # fmt: skip
    # moving averages 30, 21, 18, 16.5, 15.6, 12, 12: in control from the sixth block (ends 80)
    assert flat["recovery_cycles"] == 80 - 20


# --- the runner --------------------------------------------------------------------------


def test_a_run_with_events_writes_series_and_recovery_columns(tmp_path):
    import yaml

    from patrol_cli.experiment import pool
    from patrol_cli.experiment.tasks import expand

    data = {
        "name": "d",
        "maps": ["map_a"],
        "strategies": ["cr"],
        "agents": [3],
        "seeds": [0],
        "eval": {"cycles": 2000, "warmup": 100, "series_every": 100, "steady_windows": 3},
        "events": [{"at": 1000, "remove_agents": 1}],
    }
    tasks = expand(parse_spec(data, "d.yaml"))
    [record] = pool.run_tasks(tasks, tmp_path)
    run_dir = tmp_path / tasks[0].run_id
    lines = (run_dir / recovery.SERIES).read_text().splitlines()
    assert lines[0].split(",") == list(recovery.SERIES_COLUMNS) and len(lines) == 21
    assert lines[10].endswith(",3") and lines[11].endswith(",2")  # agents after the event
    assert record["event1_kind"] == "remove_agents" and record["event1_at"] == 1000
    assert record["event1_steady_after"] > record["event1_steady_before"]  # fewer agents
    saved = yaml.safe_load((run_dir / "spec.yaml").read_text())
    assert saved["events"] == [{"at": 1000, "phase": "eval", "remove_agents": 1}]
    static = expand(parse_spec({**data, "events": []}, "s.yaml"))[0].resolved()
    assert not {"events", "series", "series_every", "eval_learning"} & set(static)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("base: {}\nscenarios: {a: {title: x}}\n", "scenarios.a.events: expected a list of events"),
        ("base: {}\nscenarios: []\n", "scenarios: expected a mapping of named scenarios"),
        ("scenarios: {a: {events: []}}\n", "missing key 'base'"),
    ],
)
def test_a_bad_study_file_is_one_line(tmp_path, text, message):
    from patrol_cli.studies.dynamics import load_study

    path = tmp_path / "study.yaml"
    path.write_text(text)
    with pytest.raises(PatrolError) as err:
        load_study(path)
    assert str(err.value) == f"{path}: {message}"


def test_the_recovery_column_counts_runs_that_never_recover_as_censored():
    import pandas as pd

    from patrol_cli.studies import dynamics

    # Three seeds of one arm: recovered after 300 and 500 cycles, and one never within
    # the 2000 watched. Dropping it would give a median of 400; censored, it is 500.
    df = pd.DataFrame(
        {
            "arm": ["cr"] * 3,
            "average_idleness": [10.0, 11.0, 12.0],
            "event1_kind": ["remove_agents"] * 3,
            "event1_at": [1000] * 3,
            "event1_steady_before": [10.0] * 3,
            "event1_peak": [20.0] * 3,
            "event1_steady_after": [12.0] * 3,
            "event1_recovery_cycles": [300.0, 500.0, float("nan")],
            "event1_recovered": [1.0, 1.0, 0.0],
            "event1_followed_cycles": [2000.0] * 3,
        }
    )
    row = dynamics.recovery_table(df, weighted=False)[2]
    assert "| 500 [300, > 2000] | 1/3 |" in row, row
