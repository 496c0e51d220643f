"""fba (SimPatrol's Flexible Bidder): hand-worked decisions, the partition, kernel == reference.

The registry-wide suites (kernel == reference in test_sim, coverage and the lower
bound in test_strategies, the environments) pick fba up from the registry by themselves.
"""

from __future__ import annotations

import numpy as np
import pytest

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.strategies import fba

FIELDS = [f for f in fba.FbaState._fields if not f.startswith("scratch")]


def sim(graph, agents, params=None, backend="kernel", seed=0, **kw):
    s = strategies.get("fba")
    return Simulation(
        graph,
        s,
        agents,
        np.random.default_rng(seed),
        params=s.make_params(params),
        backend=backend,
        **kw,
    )


def _line(write_map, n):
    ids = [str(i) for i in range(n)]
    return load_map(write_map(ids, [(ids[i], ids[i + 1], 1.0) for i in range(n - 1)]))


def _own(s, tours):
    """Give agent b the tour ``tours[b]`` (a partition of the nodes), as prepare would."""
    ss = s.ss
    for b, tour in enumerate(tours):
        k = len(tour)
        ss.owner[tour] = b
        ss.order[b, :k] = tour
        ss.size[b] = k
        ss.cost[b] = fba.tour_cost_py(tour, ss.dist)
        ss.queue[b, :k] = fba.priority_queue_py(tour, ss.dist)


def _decide(g, setup, params=None, t=20, starts=("0",)):
    """Agent 0's decision at t after ``setup(sim)`` in both loops; the states must agree."""
    out = []
    for backend in ("kernel", "reference"):
        s = sim(g, len(starts), params=params, backend=backend, start=list(starts))
        setup(s)
        f = s.strategy.decide if backend == "kernel" else s.strategy.decide_py
        k = f(s.g, s.state, s.ss, np.random.default_rng(0), 0, t)
        out.append((s, int(k)))
    for field in FIELDS:
        np.testing.assert_array_equal(
            getattr(out[0][0].ss, field), getattr(out[1][0].ss, field), err_msg=field
        )
    assert out[0][1] == out[1][1]
    return out[0]


# --- tours -------------------------------------------------------------------------------------


def test_tours_order_cost_edit_and_queue(write_map):
    # Line 0-1-2-3-4-5, every edge 1 cycle. {0, 1, 4}: summed distances 5, 4, 7, so the
    # tour starts at 1, then its nearest 0, then 4: cost 1 + 4 + 3 = 8.
    g = _line(write_map, 6)
    dist = sim(g, 1).ss.dist
    tour = fba.order_nodes([4, 0, 1], dist)
    assert tour == [1, 0, 4] and fba.tour_cost_py(tour, dist) == 8
    # Without 4 and with 2 inserted: [1, 0] costs 2, 2 goes between 1 and 0 (+2).
    assert fba.edit_tour_py(tour, dist, (4,), (2,)) == ([1, 2, 0], 4)
    # Greedy removals: without 1, 0, 4 the tour costs 8, 6, 2: 4 first, then [1, 0].
    assert fba.priority_queue_py(tour, dist) == [4, 1, 0]
    queue = np.zeros((1, 6), np.int64)
    fba._mount_queue(dist, np.array([tour + [0, 0, 0]]), queue, 0, 3, np.zeros(8, np.int64))
    assert queue[0, :3].tolist() == [4, 1, 0]
    out = np.zeros(8, np.int64)
    c, m = fba._edit(dist, np.array([tour + [0, 0, 0]]), 0, 3, 4, -1, 2, -1, out)
    assert (c, m, out[:m].tolist()) == (4, 3, [1, 2, 0])


def test_deal_is_balanced_and_a_partition():
    g = load_map("map_b")
    s = sim(g, 7)
    ss = s.ss
    assert sorted(ss.size.tolist()) == [7] * 6 + [8]  # 50 = 7 * 7 + 1: agent 0 gets one more
    assert ss.size[0] == 8
    for b in range(7):
        assert sorted(ss.order[b, : ss.size[b]].tolist()) == np.flatnonzero(ss.owner == b).tolist()
    assert ss.nb_min.tolist() == [2] * 7
    again = sim(g, 7)
    np.testing.assert_array_equal(again.ss.owner, ss.owner)
    assert not np.array_equal(sim(g, 7, seed=1).ss.owner, ss.owner)


# --- the next own node -------------------------------------------------------------------------


@pytest.mark.parametrize(("p", "goal"), [(0.75, 4), (0.25, 1)])
def test_next_node_by_idleness_and_distance(write_map, p, goal):
    # Line 0..4, one agent on 0 holding everything: tour [2, 1, 0, 3, 4], legs 1, 1, 3,
    # 1, 2, so D_max = 3, D_min = 1. Idleness read now: 0, 2, 4, 6, 8 (one reading each).
    # value(x) = p x/8 ... precisely p (I_x / 8) + (1 - p) (3 - d(0, x)) / 2:
    #   p = 0.75: 0.4375, 0.5, 0.5625, 0.625 for x = 1..4 -> 4 (the far, idle end);
    #   p = 0.25: 0.8125, 0.5, 0.1875, -0.125 -> 1 (the near one).
    g = _line(write_map, 5)

    def setup(s):
        s.state.last_visit[:] = [20, 18, 16, 14, 12]

    s, k = _decide(g, setup, params={"idleness_rate_path": p})
    ss = s.ss
    assert ss.order[0].tolist() == [2, 1, 0, 3, 4]
    assert ss.hsum.tolist() == [0, 2, 4, 6, 8] and ss.hcount.tolist() == [1] * 5
    values = fba.goal_values_py(ss, 0, 0)
    expected = (
        {1: 0.4375, 2: 0.5, 3: 0.5625, 4: 0.625}
        if p == 0.75
        else {1: 0.8125, 2: 0.5, 3: 0.1875, 4: -0.125}
    )
    assert values == pytest.approx(expected)
    assert ss.goal[0] == goal and ss.path_len[0] == goal and ss.cursor[0] == 1
    assert s.g.neighbors[k] == 1
    assert ss.counts.tolist() == [0, 0, 0, 0]  # one agent: no auctions


def test_single_own_node_here_steps_out_and_back(write_map):
    # Agent 0 on node 1 holds only node 1: it leaves by the shorter edge (to 0: 1 cycle,
    # to 2: 3 cycles) and comes back.
    g = load_map(write_map(["0", "1", "2"], [("0", "1", 1.0), ("1", "2", 3.0)]))

    def setup(s):
        _own(s, [[1], [0, 2]])

    s, k = _decide(g, setup, starts=("1", "2"))
    assert s.g.neighbors[k] == 0 and s.ss.goal[0] == 1
    # The step out is a path of one edge, used up: the agent decides again at node 0.
    assert s.ss.path[0, 0] == k and s.ss.path_len[0] == s.ss.cursor[0] == 1


# --- auctions ----------------------------------------------------------------------------------


def _two_agents(s):
    # Line 0..5: agent 0 holds tour [1, 0, 4] (cost 8), agent 1 [3, 2, 5] (cost 6).
    _own(s, [[1, 0, 4], [3, 2, 5]])


@pytest.mark.parametrize(
    ("a", "readings", "offers"),
    [
        (0.5, [0, 0, 0], (4, 0)),  # no idleness spread: scores 0.5 gain = 0, 0.125, 0.375
        (0.5, [8, 4, 0], (4, 0)),  # Ī(1, 0, 4) = 8, 4, 0: + 0.5 (8 - Ī) / 8 = 0, 0.25, 0.5
        (1.0, [0, 4, 8], (1, 0)),  # idleness only: 1 (lowest Ī: visited last), then 0
        (0.0, [0, 0, 0], (4, 0)),  # gain only: 0.75 (4), 0.25 (0); 1 gains 0, never offered
    ],
)
def test_which_nodes_are_auctioned(write_map, a, readings, offers):
    # Removing 1, 0, 4 from [1, 0, 4] leaves tours of 8, 6, 2: gains 0, 0.25, 0.75.
    # score = (1 - a) gain + a (Ī_max - Ī) / (Ī_max - Ī_min); both the kernel and the
    # twin choose the two highest positive scores.
    g = _line(write_map, 6)
    for chooser in (fba._choose_offers, fba.offers_py):
        s = sim(g, 2, params={"idleness_rate_auction": a}, start=["0", "5"])
        _two_agents(s)
        for x, val in zip((1, 0, 4), readings, strict=True):
            s.ss.hsum[x] = val
            s.ss.hcount[x] = 1
        assert tuple(int(o) for o in chooser(s.ss, 0)) == offers


def test_random_auction_offers_the_priority_queue(write_map):
    # After max_visits_without_exchange failed auctions the next offers the queue's next
    # two nodes ([4, 1, 0] for [1, 0, 4]) and restarts the count.
    g = _line(write_map, 6)
    for chooser in (fba._choose_offers, fba.offers_py):
        s = sim(g, 2, start=["0", "5"])
        _two_agents(s)
        s.ss.no_exchange[0] = 10
        s.ss.qidx[0] = 2
        assert tuple(int(o) for o in chooser(s.ss, 0)) == (0, 4)
        assert s.ss.qidx[0] == 1 and s.ss.no_exchange[0] == 0 and s.ss.counts[1] == 1


def test_a_swap_that_shortens_both_tours_is_won(write_map):
    # Agent 0 (on node 0) auctions node 4 only: it holds 3 = nb_min + 1 nodes. Agent 1's
    # swaps for 4 (remove x from [3, 2, 5], insert 4 where cheapest), against its 6:
    #   give 3: [2, 4, 5] costs 6 (not cheaper); give 2: [3, 4, 5] 4; give 5: [3, 4, 2] 4.
    # Agent 0 costs them ([1, 0] = 2 plus the insertion): 2 -> [1, 2, 0] = 4, 5 -> 10.
    # 4 < 8: agent 0 takes 2 for 4; both tours drop to 4. Then it reads the idleness of
    # 1, 2, 0 (10, 10, 0 at t = 10) and goes to 1: value 0.75 + 0.25 (2 - 1) / 1 = 1
    # against 0.75 for 2 (the legs of [1, 2, 0] are 1, 2, 1).
    g = _line(write_map, 6)
    s0 = sim(g, 2, start=["0", "5"])
    _two_agents(s0)
    assert fba.bids_py(s0.ss, 0, 1, 4, -1) == [(fba.FIRST, 2, -1), (fba.FIRST, 5, -1)]

    def setup(s):
        _two_agents(s)
        s.state.last_visit[:] = [10, 0, 0, 0, 0, 0]

    s, k = _decide(g, setup, t=10, starts=("0", "5"))
    ss = s.ss
    assert ss.owner.tolist() == [0, 0, 0, 1, 1, 1]
    assert ss.order[0, :3].tolist() == [1, 2, 0] and ss.order[1, :3].tolist() == [3, 4, 5]
    assert ss.cost.tolist() == [4, 4] and ss.size.tolist() == [3, 3]
    assert ss.counts.tolist() == [1, 0, 1, 2]  # one auction, one exchange, two nodes moved
    assert ss.no_exchange[0] == 0 and ss.hcount[4] == 0  # agent 1 has no readings of 4 yet
    assert ss.goal[0] == 1 and s.g.neighbors[k] == 1


def test_no_cheaper_offer_no_exchange(write_map):
    # Agent 0 holds [1, 2, 0] and agent 1 [3, 4, 5] (both 4): agent 0 offers 2 (gain
    # 0.5: [1, 0] costs 2), and no swap with agent 1 shortens its tour.
    g = _line(write_map, 6)

    def setup(s):
        _own(s, [[1, 2, 0], [3, 4, 5]])

    s, _ = _decide(g, setup, t=10, starts=("0", "5"))
    assert s.ss.owner.tolist() == [0, 0, 0, 1, 1, 1]
    assert s.ss.counts.tolist() == [1, 0, 0, 0] and s.ss.no_exchange[0] == 1


def test_double_bid_two_for_one(write_map):
    # Line 0..9. Agent 0 holds [0, 1, 9] (cost 18) and offers 9 only (gain 16/18; it holds
    # nb_min + 1 = 3). Agent 1 holds [2, ..., 8] (cost 12): no swap for 9 is cheaper
    # (giving 2 leaves 3..9, 12 again), but giving the pair (2, 3) is: 4..9 costs 10. For
    # agent 0, 9 out and 2, 3 in gives [0, 3, 2, 1], 6 < 18: the double bid wins.
    g = _line(write_map, 10)
    s0 = sim(g, 2, start=["0", "5"])
    _own(s0, [[0, 1, 9], [2, 3, 4, 5, 6, 7, 8]])
    assert fba.bids_py(s0.ss, 0, 1, 9, -1) == [(fba.DOUBLE, 2, 3)]

    def setup(s):
        _own(s, [[0, 1, 9], [2, 3, 4, 5, 6, 7, 8]])

    s, _ = _decide(g, setup, t=10, starts=("0", "5"))
    ss = s.ss
    assert ss.owner.tolist() == [0] * 4 + [1] * 6
    assert ss.order[0, :4].tolist() == [0, 3, 2, 1]
    assert ss.order[1, :6].tolist() == [4, 5, 6, 7, 9, 8]  # 9 between 7 and 8: +2, first
    assert ss.cost.tolist() == [6, 10] and ss.size.tolist() == [4, 6]
    assert ss.counts.tolist() == [1, 0, 1, 3]


# --- whole runs --------------------------------------------------------------------------------


def _check_partition(ss, agents):
    n = ss.owner.size
    assert ((ss.owner >= 0) & (ss.owner < agents)).all()
    assert ss.size.sum() == n
    for b in range(agents):
        tour = ss.order[b, : ss.size[b]].tolist()
        assert sorted(tour) == np.flatnonzero(ss.owner == b).tolist()
        assert ss.cost[b] == fba.tour_cost_py(tour, ss.dist)
        assert ss.size[b] >= ss.nb_min[b]
        assert sorted(ss.queue[b, : ss.size[b]].tolist()) == sorted(tour)


@pytest.mark.parametrize("map_name", ["map_a", "map_b", "grid", "map_islands"])
def test_ownership_stays_a_partition_every_step(map_name):
    g = load_map(map_name)
    for agents in (2, 5):
        s = sim(g, agents, seed=4)
        costs = s.ss.cost.sum()
        exchanges = 0
        for t in range(1, 1501):
            s.advance(t, measure_from=0)
            if s.ss.counts[2] != exchanges:  # every exchange shortens the tours' total
                assert s.ss.cost.sum() < costs
                costs, exchanges = s.ss.cost.sum(), s.ss.counts[2]
            _check_partition(s.ss, agents)
        assert s.ss.counts[0] > 0 and s.extra()["fba_auctions"] == s.ss.counts[0]


@pytest.mark.parametrize("map_name", ["map_a", "map_b", "grid", "map_islands"])
@pytest.mark.parametrize("agents", [2, pytest.param(5, marks=pytest.mark.slow)])
def test_kernel_equals_reference(map_name, agents):
    g = load_map(map_name)
    runs = [sim(g, agents, seed=7, backend=b) for b in ("kernel", "reference")]
    accs = [r.advance(1200, measure_from=100) for r in runs]
    for x, y in zip(accs[0], accs[1], strict=True):  # every node's visits and idleness sums
        np.testing.assert_array_equal(x, y)
    for field in FIELDS:
        np.testing.assert_array_equal(
            getattr(runs[0].ss, field), getattr(runs[1].ss, field), err_msg=field
        )
    for x, y in zip(runs[0].state, runs[1].state, strict=True):
        np.testing.assert_array_equal(x, y)
    assert runs[0].rng.bit_generator.state == runs[1].rng.bit_generator.state
    assert runs[0].extra() == runs[1].extra() and runs[0].ss.counts[0] > 0


def test_same_seed_same_run():
    g = load_map("map_b")
    a = sim(g, 5, seed=11).run(5000)
    b = sim(g, 5, seed=11).run(5000)
    c = sim(g, 5, seed=12).run(5000)
    assert a == b and a != c


def test_params_are_checked():
    s = strategies.get("fba")
    with pytest.raises(ValueError):
        s.make_params({"idleness_rate_path": 1.5})
    with pytest.raises(ValueError):
        s.make_params({"max_visits": 3})
    assert all(f.description for f in fba.FbaParams.model_fields.values())
