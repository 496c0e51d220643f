"""The baselines as first published (presets), against hand-worked decisions on a small graph."""

from __future__ import annotations

import numpy as np
import pytest

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation


@pytest.fixture
def star(write_map):
    """c in the middle; a at 7 cycles, b at 10: from c, near(a) = 3/10, near(b) = 0."""
    return load_map(write_map(["a", "b", "c"], [("c", "a", 7.0), ("c", "b", 10.0)]))


def _first_goal(graph, name, params, backend):
    """The coordinator's goal for one agent on c at t = 50, a just visited, b never.

    Shared idleness: a 0, b 50, c 0; I_max = 50, so I/I_max is 0 for a and 1 for b.
    """
    s = strategies.get(name)
    sim = Simulation(
        graph,
        s,
        1,
        np.random.default_rng(0),
        params=s.make_params(params),
        start=["c"],
        backend=backend,
    )
    t = 50
    idx = {v: graph.index_of(v) for v in "abc"}
    sim.state.last_visit[:] = t
    sim.state.last_visit[idx["b"]] = 0
    decide = s.decide if backend == "kernel" else s.decide_py
    k = int(decide(sim.g, sim.state, sim.ss, sim.rng, 0, t))
    return next(v for v, i in idx.items() if i == int(graph.neighbors[k]))


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_published_hc_prefers_the_near_node_the_tuned_one_the_idle_one(star, backend):
    # almeida2004 (w_i 0.2, w_d 0.8): a 0.8 * 0.3 + 0 = 0.24 > b 0 + 0.2 * 1 = 0.20 -> a.
    assert _first_goal(star, "hc", {"preset": "almeida2004"}, backend) == "a"
    # tuned defaults (w_i 1, w_d 2): a 2 * 0.3 = 0.6 < b 1.0 -> b.
    assert _first_goal(star, "hc", {}, backend) == "b"
    # an explicit value overrides the preset's: w_d 0.5 -> a 0.15 < b 0.2 -> b.
    assert _first_goal(star, "hc", {"preset": "almeida2004", "w_d": 0.5}, backend) == "b"


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_published_cc_goes_to_the_idlest_node(star, backend):
    assert _first_goal(star, "cc", {"preset": "machado2002"}, backend) == "b"


def test_published_values_are_the_cited_ones():
    hc = strategies.get("hc").make_params({"preset": "almeida2004"})
    assert (hc.w_i, hc.w_d, hc.lambda_) == (0.2, 0.8, 1.0)
    hcr = strategies.get("hcr").make_params({"preset": "almeida2004"})
    assert (hcr.w_i, hcr.w_d) == (1.0, 1.0)
    assert strategies.get("cr").resolve_params({"preset": "machado2002"}) == {}


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_published_hcr_weighs_nearness_as_much_as_idleness(write_map, backend):
    """hcr almeida2004 at c: neighbours a (7 cycles, idle 50) and b (10 cycles, idle 50 + 20).

    Own idleness (never visited: since t = 0) at t = 70 with a visited at 20: a 50, b 70.
    w_i = w_d = 1: a 50/70 + 3/10 = 1.014 > b 1 + 0 = 1 -> a; the tuned w_d = 0.5:
    a 0.714 + 0.15 = 0.864 < b 1 -> b.
    """
    g = load_map(write_map(["a", "b", "c"], [("c", "a", 7.0), ("c", "b", 10.0)]))
    idx = {v: g.index_of(v) for v in "abc"}
    s = strategies.get("hcr")
    out = {}
    for label, params in (("published", {"preset": "almeida2004"}), ("tuned", {})):
        sim = Simulation(
            g,
            s,
            1,
            np.random.default_rng(0),
            params=s.make_params(params),
            start=["c"],
            backend=backend,
        )
        sim.ss.my_last_visit[0, :] = 0
        sim.ss.my_last_visit[0, idx["a"]] = 20
        decide = s.decide if backend == "kernel" else s.decide_py
        k = int(decide(sim.g, sim.state, sim.ss, sim.rng, 0, 70))
        out[label] = next(v for v, i in idx.items() if i == int(g.neighbors[k]))
    assert out == {"published": "a", "tuned": "b"}
