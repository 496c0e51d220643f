"""grav (Sampaio, Ramalho & Tedesco 2010): hand-worked pulls and decisions.

The registry-wide suites (kernel == reference in test_sim, coverage and the lower
bound in test_strategies) pick grav up from the registry; the variants are checked
kernel == reference here.
"""

from __future__ import annotations

import numpy as np
import pytest

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.strategies.gravitational import masses_py, pulls_py


def sim(graph, agents=1, params=None, seed=0, **kw):
    s = strategies.get("grav")
    return Simulation(
        graph, s, agents, np.random.default_rng(seed), params=s.make_params(params), **kw
    )


def _line(write_map):
    # a - u - b - c, every edge 1 cycle.
    return load_map(
        write_map(["u", "a", "b", "c"], [("a", "u", 1.0), ("u", "b", 1.0), ("b", "c", 1.0)])
    )


def _setup(g, params, agents=1):
    s = sim(g, agents, params, start=["u", "a"][:agents])
    # t = 10: idleness a 4, b 1, c 10; u is where the agent stands.
    s.state.last_visit[[g.index_of(x) for x in "uabc"]] = [10, 6, 9, 0]
    s.state.arrive_at[:] = 10
    return s


def _choice(s, t=10):
    st = s.strategy
    out = set()
    for seed in range(20):
        ks = [
            int(f(s.g, s.state, s.ss, np.random.default_rng(seed), 0, t))
            for f in (st.decide, st.decide_py)
        ]
        assert ks[0] == ks[1]
        out.add(s.graph.node_ids[int(s.g.neighbors[ks[0]])])
    return out


def _pulls(s, t=10):
    u = int(s.state.position[0])
    targets = [
        s.graph.node_ids[int(s.g.neighbors[k])] for k in range(s.g.offsets[u], s.g.offsets[u + 1])
    ]
    return dict(zip(targets, pulls_py(s.g, s.state, s.ss, 0, t), strict=True))


@pytest.mark.parametrize(
    "params, pulls, want",
    [
        # Edge propagation: toward a only a's force 4/1^e; toward b, b's 1/1^e and c's 10/2^e.
        ({"exponent": 2.0}, {"a": 4.0, "b": 1 + 10 / 4}, "a"),
        ({"exponent": 1.0}, {"a": 4.0, "b": 1 + 10 / 2}, "b"),
        ({"exponent": 2.0, "combine": "max"}, {"a": 4.0, "b": 10 / 4}, "a"),
        ({"exponent": 1.0, "combine": "max"}, {"a": 4.0, "b": 10 / 2}, "b"),
        # Node propagation: every mass pulls on the neighbour itself, its own with factor 1.
        ({"propagation": "node"}, {"a": 4 + 1 / 4 + 10 / 9, "b": 4 / 4 + 1 + 10}, "b"),
        # Masses 1.05^(I - 10): a 1.05^-6, b 1.05^-9, c 1; and all 1 without growth.
        ({"mass": "geometric"}, {"a": 1.05**-6, "b": 1.05**-9 + 1 / 4}, "b"),
        ({"mass": "none"}, {"a": 1.0, "b": 1.25}, "b"),
    ],
)
def test_pulls_by_hand(write_map, params, pulls, want):
    s = _setup(_line(write_map), params)
    got = _pulls(s)
    assert got == pytest.approx(pulls)
    assert _choice(s) == {want}


def test_claimed_nodes_have_no_mass(write_map):
    # Agent 1 heading for c: c's mass is 0, so toward b only b's 1 pulls (a's 4 wins).
    g = _line(write_map)
    s = _setup(g, {"exponent": 1.0}, agents=2)
    s.state.position[1] = g.index_of("c")
    s.state.arrive_at[1] = 12
    mass = dict(zip(g.node_ids, masses_py(s.state, s.ss, 10), strict=True))
    assert mass == {"u": 0.0, "a": 4.0, "b": 1.0, "c": 0.0}
    assert _pulls(s) == pytest.approx({"a": 4.0, "b": 1.0})
    assert _choice(s) == {"a"}


def test_equal_pulls_tie_at_random(write_map):
    # a - u - b without mass growth: a and b each pull 1 (the agent's own node has none).
    g = load_map(write_map(["u", "a", "b"], [("a", "u", 1.0), ("u", "b", 1.0)]))
    s = sim(g, 1, {"mass": "none"}, start=["u"])
    assert _choice(s, t=0) == {"a", "b"}


@pytest.mark.parametrize(
    "params",
    [
        {"propagation": "node", "combine": "max"},
        {"mass": "geometric", "exponent": 1.0},
        {"mass": "none", "combine": "max"},
    ],
)
def test_variants_kernel_equals_reference(params):
    for map_name in ("map_a", "example", "move_base_arena"):
        g = load_map(map_name)
        runs = [sim(g, 4, params, seed=2, backend=b) for b in ("kernel", "reference")]
        ms = [r.run(cycles=1500, warmup=100) for r in runs]
        assert ms[0] == ms[1], map_name


def test_geometric_masses_stay_finite():
    # 1.05^(idleness - 1) overflows past ~14,500 cycles; the relative masses do not.
    g = load_map("DIAG_floor1")
    m = sim(g, 1, {"mass": "geometric"}).run(cycles=40_000)
    assert m.unvisited_nodes == 0 and np.isfinite(m.average_idleness)
