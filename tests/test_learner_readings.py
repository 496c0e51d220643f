"""Two readings of the paper as learning options: gamma per mean step, and WLU's competitors."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.experiment import tasks
from patrol_cli.experiment.spec import parse_spec
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.strategies import learners


def make(graph, name="bbla", agents=1, seed=0, backend="kernel", start="random", **params):
    s = strategies.get(name)
    return Simulation(
        graph,
        s,
        agents,
        np.random.default_rng(seed),
        params=s.make_params(params),
        start=start,
        backend=backend,
    )


# --- gamma per mean step -----------------------------------------------------------------


def test_gamma_per_mean_step_on_a_weighted_ring(write_map):
    # A 4-ring of edges 1, 2, 3, 6 cycles: mean travel 3, so gamma per cycle = 0.9^(1/3).
    g = load_map(
        write_map("abcd", [("a", "b", 1.0), ("b", "c", 2.0), ("c", "d", 3.0), ("d", "a", 6.0)])
    )
    per_cycle = make(g).ss.discount
    per_step = make(g, gamma_per="mean_step").ss.discount
    assert per_cycle[3] == pytest.approx(0.9**3)
    assert per_step[3] == pytest.approx(0.9)  # a mean step is discounted by exactly gamma
    assert per_step[6] == pytest.approx(0.81)
    np.testing.assert_allclose(per_step, 0.9 ** (np.arange(per_step.size) / 3.0))
    assert learners.cycle_gamma(0.9, "mean_step", np.array([2, 2])) == pytest.approx(0.9**0.5)
    assert learners.cycle_gamma(0.9, "cycle", np.array([2, 2])) == 0.9


def test_gamma_per_mean_step_needs_smdp():
    with pytest.raises(ValidationError, match="needs discount: smdp"):
        learners.LearnerParams(gamma_per="mean_step", discount="mdp")
    # A sweep that makes the combination is caught before any run starts.
    spec = parse_spec(
        {
            "name": "x",
            "maps": ["ring:4"],
            "agents": [1],
            "strategies": ["bbla"],
            "learning": {"gamma_per": "mean_step"},
            "sweep": {"discount": ["smdp", "mdp"]},
        }
    )
    with pytest.raises(PatrolError, match=r"^sweep: run .*discount=mdp.* needs discount: smdp"):
        tasks.check_tasks(tasks.expand(spec))


# --- WLU: announced or same-cycle competitors ----------------------------------------------


def _first_q(graph, start, agents, backend, **params):
    """Each agent's Q for its first action, after one step: alpha x R = R / 2."""
    sim = make(
        graph,
        "bbla",
        agents=agents,
        start=start,
        backend=backend,
        reward="wonderful_life",
        **params,
    )
    sim.advance(0)
    first = sim.ss.prev.copy()
    sim.advance(1)
    return [float(sim.ss.q[a, first[a]]) for a in range(agents)]


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_wlu_readings_when_the_rival_arrives_later(backend, write_map):
    # a -1- b -5- c: agent 0 reaches b at cycle 1 (Phi = 1), agent 1 is still on its
    # 5-cycle walk towards b. Announced: agent 1 competes (lambda = 1 takes it all);
    # same_cycle: nobody else arrives at b in cycle 1, so the reward stays.
    g = load_map(write_map("abc", [("a", "b", 1.0), ("b", "c", 5.0)]))
    announced = _first_q(g, ["a", "c"], 2, backend)
    same = _first_q(g, ["a", "c"], 2, backend, wlu="same_cycle")
    assert announced[0] == 0.0
    assert same[0] == pytest.approx(0.5 * 0.9 * 1)  # alpha x gamma^1 x Phi


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_wlu_same_cycle_penalty_on_two_agents_meeting(backend, write_map):
    # a -1- b -1- c: both agents reach b in cycle 1. The first in the cycle's order
    # finds Phi = 1, cut by lambda = 0.5 because the other arrives too; the second
    # finds Phi = 0. Both readings agree here.
    g = load_map(write_map("abc", [("a", "b", 1.0), ("b", "c", 1.0)]))
    half = 0.5 * 0.9 * 1
    for wlu in ("announced", "same_cycle"):
        got = sorted(_first_q(g, ["a", "c"], 2, backend, wlu=wlu, wlu_penalty=0.5))
        assert got == [0.0, pytest.approx(0.5 * half)], wlu


@pytest.mark.parametrize("option", [{"wlu": "same_cycle"}, {"gamma_per": "mean_step"}])
def test_kernel_equals_reference_with_the_reading_options(option):
    g = load_map("map_b")
    runs = [
        make(g, "gbla", 5, 3, backend=b, reward="wonderful_life", **option)
        for b in ("kernel", "reference")
    ]
    assert runs[0].run(3000) == runs[1].run(3000)
    for f, x, y in zip(runs[0].ss._fields, runs[0].ss, runs[1].ss, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f)
    assert runs[0].rng.bit_generator.state == runs[1].rng.bit_generator.state
