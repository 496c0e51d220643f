"""dtap (DTA with partitions, Farinelli, Iocchi & Nardi 2017): hand-worked auctions.

The registry-wide suites (kernel == reference in test_sim, coverage and the lower
bound in test_strategies) pick dtap up from the registry by themselves.
"""

from __future__ import annotations

import numpy as np
import pytest

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.strategies import dtap, paths

FIELDS = (
    "goal",
    "path_len",
    "cursor",
    "claimed_at",
    "owner",
    "bid",
    "n_tasks",
    "centre",
    "home",
    "counts",
)


def sim(graph, agents, params=None, backend="kernel", **kw):
    s = strategies.get("dtap")
    return Simulation(
        graph,
        s,
        agents,
        np.random.default_rng(0),
        params=s.make_params(params),
        backend=backend,
        **kw,
    )


def _line(write_map, n):
    ids = [str(i) for i in range(n)]
    return load_map(write_map(ids, [(ids[i], ids[i + 1], 1.0) for i in range(n - 1)]))


def _decide(g, setup, params=None, t=20, starts=("0", "4")):
    """Agent 0's decision at t after ``setup(sim)`` in both loops; the states must agree."""
    out = []
    for backend in ("kernel", "reference"):
        s = sim(g, len(starts), params=params, backend=backend, start=list(starts))
        setup(s)
        f = s.strategy.decide if backend == "kernel" else s.strategy.decide_py
        f(s.g, s.state, s.ss, np.random.default_rng(0), 0, t)
        out.append(s)
    for field in FIELDS:
        np.testing.assert_array_equal(
            getattr(out[0].ss, field), getattr(out[1].ss, field), err_msg=field
        )
    return out[0].ss


def test_hops_follow_the_cheapest_path(write_map):
    # a-b-c costs 2, the direct edge a-c costs 5: the walked path to c has 2 hops.
    g = load_map(write_map(["a", "b", "c"], [("a", "b", 1.0), ("b", "c", 1.0), ("a", "c", 5.0)]))
    s = sim(g, 1)
    a, b, c = (g.index_of(x) for x in "abc")
    assert s.ss.hops[a, c] == 2 and s.ss.hops[a, b] == 1 and s.ss.hops[c, c] == 0
    dist, first = paths.all_pairs(s.g.offsets, s.g.neighbors, s.g.travel)
    np.testing.assert_array_equal(s.ss.hops, dtap.hop_table(dist, first, s.g.neighbors))


def test_first_auction_won(write_map):
    # Line 0-1-2-3-4, t = 20, idleness estimates 0, 15, 20, 10, 0. Agent 0 on node 0:
    # U = I - 2 * 5 * hops = 5, 0, -20, -40 for nodes 1..4. Node 1: agent 0 bids
    # d(1, 0) * 1 = 1, agent 1 (on 4) d(1, 4) * 1 = 3: agent 0 wins, node 1 its centre.
    g = _line(write_map, 5)

    def setup(s):
        s.state.last_visit[:] = [20, 5, 0, 10, 20]

    ss = _decide(g, setup)
    assert ss.goal[0] == 1 and ss.claimed_at[1] == 20 and ss.path_len[0] == 1
    assert ss.owner.tolist() == [-1, 0, -1, -1, -1] and ss.bid[1] == 1.0
    assert ss.n_tasks.tolist() == [1, 0] and ss.centre.tolist() == [1, 4]
    assert ss.counts.tolist() == [1, 0, 0]


def test_lost_auctions_tie_against_the_auctioneer(write_map):
    # As above, but agent 1 holds node 1 (its centre): it bids 0 for node 1 and wins it.
    # Node 1 is adjacent but its estimate 15 is below mean + 2 std = 9 + 2 * 8: no greedy
    # move. Node 2: agent 0 bids d(2, 0) * 1 = 2, agent 1 d(2, 1) * 2 = 2: a tie goes
    # against the auctioneer. Agent 1 now holds {1, 2} (centre 1, the lower of two
    # equal sums). Node 3: agent 0 bids 3, agent 1 d(3, 1) * 3 = 6: agent 0 wins.
    g = _line(write_map, 5)

    def setup(s):
        s.state.last_visit[:] = [20, 5, 0, 10, 20]
        s.ss.owner[1] = 1
        s.ss.bid[1] = 0.0
        s.ss.n_tasks[1] = 1
        s.ss.centre[1] = 1

    ss = _decide(g, setup)
    assert ss.goal[0] == 3 and ss.path_len[0] == 3
    assert ss.owner.tolist() == [-1, 1, 1, 0, -1]
    assert ss.bid[1:4].tolist() == [0.0, 2.0, 3.0]
    assert ss.n_tasks.tolist() == [1, 2] and ss.centre.tolist() == [3, 1]
    assert ss.counts.tolist() == [3, 0, 0]


def test_a_goal_of_another_agent_bids_zero(write_map):
    # Agent 1 heading for node 1 (arrives at 25) bids 0 for it; it wins node 1 and
    # then node 2 (agent 0: 2, agent 1: d(2, 1) * 2 = 2, the tie); agent 0 takes 3.
    g = _line(write_map, 5)

    def setup(s):
        s.state.last_visit[:] = [20, 5, 0, 10, 20]
        s.state.position[1] = 1
        s.state.arrive_at[1] = 25
        s.ss.goal[1] = 1

    ss = _decide(g, setup)
    assert ss.goal[0] == 3
    assert ss.owner.tolist() == [-1, 1, 1, 0, -1] and ss.bid[1] == 0.0


@pytest.mark.parametrize("greedy, goal", [(True, 1), (False, 3)])
def test_greedy_move_to_a_lost_overdue_neighbour(write_map, greedy, goal):
    # Line of 6, t = 100, node 1 unvisited since 0 (estimate 100), the others just
    # visited: mean 16.7, std 37.3, so 100 > mean + 2 std. Agent 0 on 0 holds {5}
    # (bid for 1: d(1, 5) * 2 = 8), agent 1 holds {2} (d(1, 2) * 2 = 2): agent 1 wins
    # node 1 with a positive bid, and agent 0, adjacent, goes there anyway (greedy).
    # Without the greedy move: node 2 to agent 1 (6 > d(2, 1) * 3 = 3), node 3 to
    # agent 0 (d(3, 5) * 2 = 4 < d(3, 1) * 3 = 6).
    g = _line(write_map, 6)

    def setup(s):
        s.state.last_visit[:] = [100, 0, 100, 100, 100, 100]
        for node, agent in ((5, 0), (2, 1)):
            s.ss.owner[node] = agent
            s.ss.n_tasks[agent] = 1
            s.ss.centre[agent] = node

    ss = _decide(g, setup, params={"greedy": greedy}, t=100, starts=("0", "4"))
    assert ss.goal[0] == goal
    assert ss.owner[1] == 1  # a greedy move takes no task
    assert ss.counts[1] == (1 if greedy else 0)


@pytest.mark.parametrize("map_name", ["map_a", "map_b", "grid", "cumberland"])
def test_partition_stays_consistent(map_name):
    # After a run: every agent's task count matches the table, every centre is one of
    # its tasks, and no two agents travel to the same goal.
    g = load_map(map_name)
    for agents in (2, 5):
        s = sim(g, agents)
        s.run(cycles=3000, warmup=0)
        ss = s.ss
        np.testing.assert_array_equal(
            ss.n_tasks, np.bincount(ss.owner[ss.owner >= 0], minlength=agents)
        )
        for b in range(agents):
            if ss.n_tasks[b]:
                assert ss.owner[ss.centre[b]] == b
        pending = [
            int(ss.goal[b])
            for b in range(agents)
            if s.state.arrive_at[b] > s.state.t[0] or s.state.position[b] != ss.goal[b]
        ]
        assert len(pending) == len(set(pending))
        assert ss.counts[0] > 0 and s.extra()["dtap_auctions"] == ss.counts[0]


def test_utility_in_the_sources_seconds_by_hand(tmp_path):
    # patrolling_sim SSIPatrolAgent.cpp:283: U = θ_idl · idleness (s) + θ_hop · hops · |V|.
    # A line of 5 units of 0.5 m: in the ideal world a cycle is 0.5 s, in world: robots
    # 0.2 s. Agent 0 on node 0 at t = 20, idleness 0, 0, 20, 20, 0 cycles; hops 1..4.
    import yaml

    from patrol_cli.sim.world import parse_world

    path = tmp_path / "line5.yaml"
    nodes = {str(i): [float(i), 0.0] for i in range(5)}
    edges = [[str(i), str(i + 1), 1.0] for i in range(4)]
    path.write_text(yaml.safe_dump({"name": "line5", "scale": 0.5, "nodes": nodes, "edges": edges}))
    g = load_map(path)
    for world, seconds, params in (
        (None, 0.5, None),
        ("robots", 0.2, None),
        (None, 1.0, {"units": "cycles"}),
        ("robots", 1.0, {"units": "cycles"}),
    ):
        s = sim(g, 2, params=params, start=["0", "4"], world=parse_world(world))
        s.state.last_visit[:] = [20, 20, 0, 0, 20]
        est, values = dtap.utilities_py(s.state, s.ss, 0, 20)
        assert est == [0.0, 0.0, 20.0, 20.0, 0.0]  # the greedy test's mean and std: cycles
        want = [seconds * e - 2.0 * h * 5 for e, h in zip(est, range(5), strict=True)]
        assert values[1:] == pytest.approx(want[1:]), (world, params)
