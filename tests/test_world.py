"""The world block: speeds, resolution, noise, dwell and interference, with known answers.

Hand-worked runs on a ring and on a two-node line, the ideal world as the limit of a
vanishing noise, the compiled loop against the reference twin with every option on,
the noise's draws against their twin and their moments, the environments in the same
world as ``patrol eval``, and bad values as one-line errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from patrol_cli import strategies
from patrol_cli.cli import app
from patrol_cli.env import parallel_env, vector_env
from patrol_cli.errors import PatrolError
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation, kernel
from patrol_cli.sim.pcg64 import STATE, to_row
from patrol_cli.sim.state import COMM, DWELL, LOGNORMAL, SECONDS, UNIFORM
from patrol_cli.sim.world import (
    MAX_CYCLES,
    NOISE_KEY,
    PROFILES,
    WorldSpec,
    child_seed,
    noisy_py,
    parse_world,
    send_py,
    world_of,
)

# gnn needs the neural extra and a policy file: tests/test_neural.py covers it.
NON_LEARNERS = sorted(n for n, s in strategies.REGISTRY.items() if not s.learner and n != "gnn")
LEARNERS = ["bbla", "gbla"]
SLOW = pytest.mark.slow


def _sim(graph, name, agents, seed=0, world=None, **kw):
    return Simulation(
        graph, strategies.get(name), agents, np.random.default_rng(seed), world=world, **kw
    )


def _line(write_map, length=4.0):
    return load_map(write_map(["a", "b"], [("a", "b", length)], name="line2"))


# -- known answers ------------------------------------------------------------------------


@pytest.mark.parametrize(("speed", "resolution", "step"), [(1.0, 1, 1), (1.5, 4, 3), (0.4, 2, 5)])
def test_one_agent_on_a_ring_at_speed_v_and_resolution_r(speed, resolution, step):
    # An edge of length 1 takes ceil(resolution / speed) cycles: a tour of 6 edges, tau
    # cycles, visits each node every tau: mean idleness (tau - 1)/2, worst tau - 1, in
    # cycles; the metrics are in time units, cycles / resolution.
    world = {"speeds": speed, "resolution": resolution}
    tau = 6 * step
    assert math.ceil(resolution / speed) == step
    m = _sim(load_map("ring:6"), "sc", 1, world=parse_world(world)).run(10 * tau, warmup=2 * tau)
    assert m.average_idleness == pytest.approx((tau - 1) / 2 / resolution, abs=1e-12)
    assert m.worst_idleness == pytest.approx((tau - 1) / resolution, abs=1e-12)
    assert m.cycles == 10 * tau


def test_two_agents_on_a_line_with_interference(write_map):
    # a --4-- b, both agents start on a. Ideal: they walk together, each node visited
    # every 8 cycles (mean 3.5, worst 7). With stop 3, refractory 10, distance 0:
    # agent 1 leaves a at 3 (agent 0 is there at 0), and never stops again: agent 0
    # visits b at 4 + 8k and a at 8k, agent 1 b at 7 + 8k and a at 11 + 8k. Each node's
    # intervals alternate 3 and 5: idleness 1+2+0 + 1+2+3+4+0 = 13 per 8 cycles.
    g = _line(write_map)
    ideal = _sim(g, "cr", 2, start=["a", "a"]).run(80, warmup=16)
    assert (ideal.average_idleness, ideal.worst_idleness) == (3.5, 7)
    world = parse_world({"interference": {"distance": 0, "stop": 3, "refractory": 10}})
    run = _sim(g, "cr", 2, start=["a", "a"], world=world)
    m = run.run(80, warmup=16)
    assert (m.average_idleness, m.worst_idleness) == (13 / 8, 4)
    assert list(run.state.calm_until) == [0, 10]  # agent 0 never stops; agent 1 once, at 0


def test_a_dwell_ends_every_action(write_map):
    # One agent, a --4-- b, dwell 2: it reaches b at 4, visits and decides at 6, reaches a
    # at 10, visits at 12: every node every 12 cycles, mean 5.5 and worst 11.
    m = _sim(_line(write_map), "cr", 1, world=parse_world({"dwell": 2})).run(120, warmup=24)
    assert (m.average_idleness, m.worst_idleness) == (5.5, 11)


def test_metres_use_the_maps_scale(write_map):
    # robots: 1 m/s over 0.05 m per unit, 5 cycles per second: an edge of 40 units is 2 m,
    # 2 s, 10 cycles, plus the 3 s dwell (15 cycles); one agent: every 50 cycles, 10 s.
    g = load_map(write_map(["a", "b"], [("a", "b", 40.0)], name="line40"))
    g = type(g)(**{**{f: getattr(g, f) for f in ("name", "node_ids", "offsets", "neighbors",
                                                  "lengths")}, "scale": 0.05})  # fmt: skip
    m = _sim(g, "cr", 1, world=parse_world("robots")).run(500, warmup=100)
    assert m.worst_idleness == pytest.approx(49 / 5)


def test_metres_alone_walk_the_maps_scale(write_map):
    # units: metres and nothing else: 1 m/s over 0.05 m per unit, one cycle per second:
    # 40 units are 2 m, 2 cycles; one agent visits each node every 4 s (worst 3).
    g = load_map(write_map(["a", "b"], [("a", "b", 40.0)], name="line40"))
    g = type(g)(**{**{f: getattr(g, f) for f in ("name", "node_ids", "offsets", "neighbors",
                                                  "lengths")}, "scale": 0.05})  # fmt: skip
    world = parse_world({"units": "metres"})
    assert not world.ideal
    run = _sim(g, "cr", 1, world=world)
    assert run.run(40, warmup=8).worst_idleness == 3
    assert run.g.motion[SECONDS] == 1.0


# -- the ideal world, exactly ------------------------------------------------------------


@pytest.mark.parametrize("dist", [pytest.param("uniform", marks=SLOW), "lognormal"])
@pytest.mark.parametrize("name", ["cr", "hc", "gbs", "cbls", "sc", "dtap", "bbla"])
def test_a_vanishing_noise_is_the_ideal_world(name, dist):
    g = load_map("map_a")
    ideal = _sim(g, name, 5, seed=3).run(2000)
    tiny = parse_world({"noise": {"dist": dist, "cv": 1e-9}})
    noisy = _sim(g, name, 5, seed=3, world=tiny)
    assert noisy.g.motion[0] == 1  # the world's path of the kernel, not the ideal one
    assert noisy.run(2000) == ideal


def test_the_ideal_world_is_the_default():
    assert WorldSpec().ideal and parse_world(None).ideal and parse_world("ideal").ideal
    assert WorldSpec().label() == "ideal" and not parse_world("noisy").ideal
    assert _sim(load_map("map_a"), "cr", 3).g.motion[0] == 0


# -- kernel == reference ------------------------------------------------------------------

EVERYTHING = {
    "speeds": [1.0, 0.7, 1.3],
    "resolution": 3,
    "noise": {"dist": "lognormal", "cv": 0.3},
    "dwell": 1.5,
    "interference": {"distance": 2.0, "stop": 2.0, "refractory": 5.0},
    "communication": {"delay": 2, "loss": 0.3, "hops": 3},
}


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n == "fba" else n for n in NON_LEARNERS]
)
@pytest.mark.parametrize(
    "world",
    [
        EVERYTHING,  # every option at once: the fast suite's case
        pytest.param({**EVERYTHING, "noise": {"dist": "uniform", "cv": 0.5}}, marks=SLOW),
        pytest.param("robots", marks=SLOW),
    ],
    ids=["lognormal", "uniform", "robots"],
)
def test_kernel_equals_reference_in_every_world(name, world):
    w = parse_world(world)
    for graph, agents in ((load_map("map_a"), 4), (load_map("grid:3x3"), 3)):
        runs = [
            _sim(graph, name, agents, seed=5, world=w, backend=b) for b in ("kernel", "reference")
        ]
        ms = [r.run(600, warmup=31) for r in runs]
        assert ms[0] == ms[1], graph.name
        for x, y in zip(runs[0].state, runs[1].state, strict=True):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("name", ["bbla", "gbla"])
@pytest.mark.parametrize(
    "world", [EVERYTHING, pytest.param("robots", marks=SLOW)], ids=["everything", "robots"]
)
def test_learners_equal_their_reference_in_every_world(name, world):
    # Learning on: every action's discount is read at its whole duration, waits and
    # noise included, in both twins.
    w = parse_world(world)
    runs = [
        _sim(load_map("map_a"), name, 4, seed=5, world=w, backend=b)
        for b in ("kernel", "reference")
    ]
    ms = [r.run(1500, warmup=31) for r in runs]
    assert ms[0] == ms[1]
    for x, y in zip(runs[0].state, runs[1].state, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_learners_discount_covers_its_longest_action():
    # world: robots adds a 3 s wait and a 3 s stop (30 cycles) to the longest edge:
    # an action can last g.longest cycles, and its reward is discounted gamma^d.
    run = _sim(load_map("map_a"), "bbla", 3, world=parse_world("robots"))
    longest = int(run.g.longest[0])
    assert longest > int(run.g.travel.max()) + 30
    table = run.ss.discount
    assert table.size == longest + 1
    gamma = 0.9  # the paper's, per cycle (gamma_per: cycle)
    assert table[longest] == math.pow(gamma, longest) and table[0] == 1.0


def test_a_world_with_events_matches_its_reference():
    w = parse_world(EVERYTHING)
    events = [{"at": 100, "remove_agents": 1}, {"at": 200, "add_agents": 2}]
    from patrol_cli.sim.events import events_of

    evs = events_of([{**e, "phase": "eval"} for e in events])
    ms = []
    for b in ("kernel", "reference"):
        run = _sim(load_map("map_a"), "cr", 4, seed=2, world=w, backend=b, events=evs)
        ms.append(run.run(500, events=evs))
    assert ms[0] == ms[1]


# -- communication ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=SLOW) if n == "fba" else n for n in NON_LEARNERS + LEARNERS]
)
def test_messages_that_lose_nothing_are_the_ideal_world(name):
    # Every message at once to everyone (a range that covers the map): each belief is
    # the truth, so the run is the ideal world's, through the kernel's message path.
    g = load_map("map_a")
    run = _sim(g, name, 5, seed=4, world=parse_world({"communication": {"hops": 1000}}))
    if strategies.get(name).messages:
        assert run.g.motion[COMM] == 1 and run.state.belief.shape == (5, g.n_nodes)
    else:  # its agents share nothing: no messages are run at all
        assert run.g.motion[COMM] == 0 and run.state.belief.shape == (1, 1)
    assert run.run(1500) == _sim(g, name, 5, seed=4).run(1500)


def test_a_lost_message_never_arrives():
    # Every message lost: an agent knows only its own visits. Measured from t = 0, a node
    # the agent never visited is still at 0 in its belief, one it visited is not.
    g = load_map("map_a")
    run = _sim(g, "gbs", 4, seed=1, world=parse_world({"communication": {"loss": 1.0}}))
    run.run(2000)
    own = run.last_window.agent_node_visits > 0
    belief = run.state.belief
    assert ((belief > 0) == own).all()
    assert (belief <= run.state.last_visit).all() and (belief < run.state.last_visit).any()
    # With nothing lost the beliefs are the truth.
    full = _sim(g, "gbs", 4, seed=1, world=parse_world({"communication": {"hops": 1000}}))
    full.run(2000)
    assert (full.state.belief == full.state.last_visit).all()


@pytest.mark.parametrize("name", sorted(n for n in NON_LEARNERS if not strategies.get(n).messages))
def test_strategies_without_messages_ignore_communication(name):
    g = load_map("map_a")
    world = parse_world({"communication": {"delay": 7, "loss": 0.5, "hops": 2}})
    assert _sim(g, name, 5, seed=2, world=world).run(1500) == _sim(g, name, 5, seed=2).run(1500)


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=SLOW) if n == "fba" else n
        for n in NON_LEARNERS
        if strategies.get(n).messages
    ],
)
def test_strategies_with_messages_feel_them(name):
    g = load_map("map_a")
    world = parse_world({"communication": {"loss": 1.0}})
    assert _sim(g, name, 5, seed=2, world=world).run(1500) != _sim(g, name, 5, seed=2).run(1500)


MESSAGES = sorted(n for n in NON_LEARNERS if strategies.get(n).messages)


@pytest.mark.parametrize("twin", ["kernel", "reference"])
def test_a_message_reaches_only_the_receivers_within_its_distance(twin):
    # line:4 has its nodes at x = 0, 1, 2, 3. Agent 0 visits node 0 at cycle 5 with a
    # range of 1.5: agent 1, standing on node 1 (1 away), hears it; agent 2, on node 3
    # (3 away), does not.
    g = load_map("line:4")
    world = parse_world({"communication": {"distance": 1.5}})
    run = _sim(g, "gbs", 3, start=["0", "1", "3"], world=world)
    st = run.state
    assert run.g.reach.shape == (4, 4) and list(st.position) == [0, 1, 3]
    if twin == "kernel":
        kernel.send(st.arrive_at, st.position, st.origin, st.belief, st.mail, st.mail_ends,
                    run.g.reach, st.comm_rng, 0, 0.0, 0, 0, 0, 5)  # fmt: skip
    else:
        send_py(run.g, st, 0, 0, 5)
    assert list(st.belief[:, 0]) == [0, 5, 0]


@pytest.mark.parametrize("twin", ["kernel", "reference"])
def test_a_receiver_waiting_at_its_goal_hears_from_there(twin):
    # Agent 1 walks 3 -> 1, reaches node 1 at cycle 6 and waits there 4 cycles (to 10).
    # Agent 0's visits of node 0 (range 1.5): at 5 agent 1 is still on its way, counted at
    # node 3, and hears nothing; at 7 it stands on node 1, 1 away, and hears.
    g = load_map("line:4")
    world = parse_world({"communication": {"distance": 1.5}, "dwell": 4})
    run = _sim(g, "gbs", 3, start=["0", "1", "3"], world=world)
    st = run.state
    dwell = int(run.g.motion[DWELL])
    assert dwell == 4
    st.origin[1], st.position[1], st.arrive_at[1] = 3, 1, 10
    for t in (5, 7):
        if twin == "kernel":
            kernel.send(st.arrive_at, st.position, st.origin, st.belief, st.mail, st.mail_ends,
                        run.g.reach, st.comm_rng, 0, 0.0, dwell, 0, 0, t)  # fmt: skip
        else:
            send_py(run.g, st, 0, 0, t)
        assert st.belief[1, 0] == (0 if t == 5 else 7)


@pytest.mark.parametrize("name", MESSAGES)
def test_kernel_equals_reference_with_a_distance(name):
    # A range in coordinates (grid:3x3's nodes are 1 apart), with a delay and a loss.
    w = parse_world({**EVERYTHING, "communication": {"delay": 2, "loss": 0.2, "distance": 1.5}})
    graph = load_map("grid:3x3")
    runs = [_sim(graph, name, 3, seed=5, world=w, backend=b) for b in ("kernel", "reference")]
    assert runs[0].g.reach.shape == (9, 9) and not runs[0].g.reach.all()
    ms = [r.run(600, warmup=31) for r in runs]
    assert ms[0] == ms[1]
    for x, y in zip(runs[0].state, runs[1].state, strict=True):
        np.testing.assert_array_equal(x, y)


# -- the noise ----------------------------------------------------------------------------


@pytest.mark.parametrize(("kind", "p1", "p2"), [(UNIFORM, math.sqrt(3) * 0.2, 0.0),
                                               (LOGNORMAL, -math.log1p(0.09) / 2,
                                                math.sqrt(math.log1p(0.09)))])  # fmt: skip
def test_noise_draws_match_their_twin_and_have_the_cv(kind, p1, p2):
    rows = [np.array([1, 2, 3, 5, 0, 0], np.uint64) for _ in range(2)]
    assert rows[0].size == STATE
    a = np.array([kernel.noisy(1000, kind, p1, p2, rows[0]) for _ in range(20_000)])
    b = np.array([noisy_py(1000, kind, p1, p2, rows[1]) for _ in range(20_000)])
    np.testing.assert_array_equal(a, b)
    x = a / 1000
    assert x.mean() == pytest.approx(1.0, abs=0.01)
    assert x.std() / x.mean() == pytest.approx(0.2 if kind == UNIFORM else 0.3, rel=0.05)


@pytest.mark.parametrize("name", ["cr", "random"])
def test_noise_has_its_own_generator(name):
    # Building a noisy run draws from the run's generator exactly what the ideal run
    # draws (the starts, the strategy's setup); its noise generator is the child of the
    # run's seed keyed NOISE_KEY, not a draw from the run's generator.
    g = load_map("map_a")
    runs = [_sim(g, name, 4, seed=1, world=parse_world(w)) for w in (None, "noisy")]
    assert runs[0].rng.bit_generator.state == runs[1].rng.bit_generator.state
    expected = np.zeros(STATE, np.uint64)
    to_row(np.random.Generator(np.random.PCG64(child_seed(np.random.default_rng(1), NOISE_KEY))),
           expected)  # fmt: skip
    np.testing.assert_array_equal(runs[1].state.noise_rng, expected)
    assert not runs[0].state.noise_rng.any()
    if name == "cr":
        # cr's decisions draw alike in both worlds: 300 noisy cycles draw noise from
        # its own generator and leave the run's generator where the ideal run leaves it.
        for r in runs:
            r.run(300)
        assert runs[0].rng.bit_generator.state == runs[1].rng.bit_generator.state
        assert (runs[1].state.noise_rng != expected).any()  # the noise was drawn


# -- labels and bad values ----------------------------------------------------------------


LABELLED = [
    None,
    "robots",
    "noisy",
    {"profile": "robots", "dwell": 0},
    {"noise": {"dist": "lognormal", "cv": 0.2}},
    EVERYTHING,
]


@pytest.mark.parametrize("value", LABELLED)
def test_a_label_gives_its_world_back(value):
    w = parse_world(value)
    assert world_of(w.label()) == w


def test_profiles_are_overridden_field_by_field():
    w = parse_world({"profile": "robots", "interference": {"stop": 5}})
    assert w.interference is not None
    assert (w.interference.stop, w.interference.distance) == (5, 2.0)
    assert w.dwell == PROFILES["robots"]["dwell"]


BAD = {
    "profile": ("marsh", ["world", "unknown world 'marsh'"]),
    "speed": ({"speeds": [1, -2]}, ["world.speeds", "positive"]),
    "resolution": ({"resolution": 0}, ["world.resolution", "greater than 0"]),
    "cv": ({"noise": {"cv": -0.1}}, ["world.noise.cv", "greater than or equal to 0"]),
    "uniform-cv": ({"noise": {"cv": 0.8}}, ["world.noise", "1/sqrt(3)"]),
    "dist": ({"noise": {"dist": "gamma", "cv": 0.1}}, ["world.noise.dist"]),
    "dwell": ({"dwell": -1}, ["world.dwell"]),
    "stop": ({"interference": {"stop": 0}}, ["world.interference.stop"]),
    "inf-dwell": ({"dwell": math.inf}, ["world.dwell", "finite"]),
    "nan-resolution": ({"resolution": math.nan}, ["world.resolution", "finite"]),
    "inf-cv": ({"noise": {"dist": "lognormal", "cv": math.inf}}, ["world.noise.cv", "finite"]),
    "inf-delay": ({"communication": {"delay": math.inf}}, ["world.communication.delay"]),
    "inf-speed": ({"speeds": {"low": 1, "high": math.inf}}, ["world.speeds.high", "finite"]),
    "inf-refractory": (
        {"interference": {"refractory": math.inf}},
        ["world.interference.refractory", "finite"],
    ),  # fmt: skip
    "speeds-low": (
        {"speeds": {"dist": "uniform", "low": -1, "high": 2}},
        ["world.speeds.low", "greater than 0"],
    ),  # fmt: skip
    "speeds-dist": ({"speeds": {"dist": "normal", "low": 1, "high": 2}}, ["world.speeds.dist"]),
    "speeds-word": ({"speeds": "fast"}, ["world.speeds", "'fast'"]),
    "speeds-bool": ({"speeds": True}, ["world.speeds", "True"]),
    "speeds-bool-item": ({"speeds": [1, True]}, ["world.speeds", "True"]),
    "huge-delay": (
        {"resolution": 1e9, "communication": {"delay": 1000}},
        ["world.communication.delay", "1e+12 cycles", "1e+08"],
    ),  # fmt: skip
    "huge-dwell": ({"profile": "robots", "dwell": 1e8}, ["world.dwell", "1e+08"]),
    "huge-action": ({"resolution": 1e9}, ["world.resolution", "ring:6", "1e+09 cycles", "1e+08"]),
    "huge-mailbox": (
        {"communication": {"delay": 6e7}},
        ["world.communication.delay", "mailbox", "1e+08"],
    ),  # fmt: skip
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_world_values_are_one_line(tmp_path, case):
    world, words = BAD[case]
    spec = tmp_path / "bad.yaml"
    spec.write_text(
        yaml.safe_dump(
            {
                "name": "bad",
                "maps": ["ring:6"],
                "strategies": ["cr"],
                "agents": [2],
                "eval": {"cycles": 50},
                "world": world,
            }  # fmt: skip
        )
    )
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["eval", str(spec), "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for w in [str(spec), *words]:
        assert w in lines[0], (w, lines[0])
    assert not out.exists()


def test_the_limit_is_generous():
    # A second of the robots world at 1000 cycles per second is far inside the limit.
    assert parse_world({"profile": "robots", "resolution": 1000}).resolution == 1000
    assert MAX_CYCLES == 10**8


def test_a_distance_needs_coordinates_before_any_run(tmp_path):
    # map_a has no coordinates: the spec is rejected when it is checked, naming its file.
    spec = tmp_path / "bad.yaml"
    spec.write_text(
        yaml.safe_dump(
            {
                "name": "bad",
                "maps": ["grid:3x3", "map_a"],
                "strategies": ["gbs"],
                "agents": [2],
                "eval": {"cycles": 50},
                "world": {"communication": {"distance": 2.0}},
            }  # fmt: skip
        )
    )
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["eval", str(spec), "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for w in [str(spec), "world.communication.distance", "map_a", "no coordinates"]:
        assert w in lines[0], (w, lines[0])
    assert not out.exists()


def test_the_environments_reject_a_bad_world():
    with pytest.raises(PatrolError, match="world: noise.cv"):
        parallel_env(map="ring:6", agents=2, world={"noise": {"cv": -1}})
    with pytest.raises(PatrolError, match="distribution"):
        vector_env(map="ring:6", agents=2, num_envs=2,
                   world={"speeds": {"dist": "uniform", "low": 1, "high": 2}})  # fmt: skip
    with pytest.raises(PatrolError, match="communication"):
        vector_env(map="ring:6", agents=2, num_envs=2, world={"communication": {"loss": 0.5}})


def _episode(env, seed, steps=400):
    """Observations, rewards and infos of an episode with seeded random legal actions."""
    pick = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    out = [(obs, infos)]
    for _ in range(steps):
        if not env.agents:
            break
        actions = {}
        for name in env.agents:
            legal = np.flatnonzero(obs[name]["action_mask"])
            actions[name] = int(legal[pick.integers(len(legal))])
        obs, rewards, _, _, infos = env.step(actions)
        out.append((obs, rewards, infos))
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for dx, dy in zip(x, y, strict=True):
            assert dx.keys() == dy.keys()
            for k in dx:
                if isinstance(dx[k], dict):
                    for kk in dx[k]:
                        np.testing.assert_array_equal(dx[k][kk], dy[k][kk])
                else:
                    assert dx[k] == dy[k]


@pytest.mark.parametrize("observation", ["gbla", "full"])
def test_the_environment_with_messages_that_lose_nothing_is_the_ideal_one(observation):
    kw = dict(map="map_a", agents=4, observation=observation, max_cycles=600, reward="team")
    ideal = _episode(parallel_env(**kw), 3)
    lossless = _episode(parallel_env(**kw, world={"communication": {"hops": 1000}}), 3)
    _same(ideal, lossless)


@pytest.mark.parametrize("observation", ["gbla", "full"])
def test_the_environment_with_messages_kernel_equals_reference(observation):
    world = {**EVERYTHING, "communication": {"delay": 3, "loss": 0.4, "hops": 2}}
    kw = dict(map="map_a", agents=4, observation=observation, max_cycles=600, world=world)
    kernel_run = _episode(parallel_env(**kw), 5)
    reference_run = _episode(parallel_env(**kw, backend="reference"), 5)
    _same(kernel_run, reference_run)


def test_an_agent_observes_its_own_belief():
    env = parallel_env(map="map_a", agents=3, observation="full", max_cycles=2000,
                       world={"communication": {"loss": 1.0}})  # fmt: skip
    steps = _episode(env, 1, steps=300)
    obs = steps[-1][0]
    t, sim = env.t, env.sim
    for name in env.agents:
        a = env.agent_name_mapping[name]
        n = sim.last_visit.size
        expected = np.minimum((t - sim.belief[a]) * env.idleness_scale, env.idleness_cap)
        np.testing.assert_allclose(obs[name]["observation"][:n], expected.astype(np.float32))
    assert (sim.belief < sim.last_visit).any()


# -- the environments ---------------------------------------------------------------------


@pytest.mark.parametrize("name", ["cr", "gbs"])  # without messages, and with them
def test_the_environment_in_a_world_equals_patrol_eval(name):
    from patrol_cli.env.policies import policy
    from patrol_cli.experiment.runs import record_of, simulate
    from patrol_cli.experiment.tasks import RunTask

    world = parse_world({**EVERYTHING, "speeds": {"dist": "uniform", "low": 0.8, "high": 1.2}})
    task = RunTask(
        spec="t", map="map_b", weights="real", strategy=name, params=(), agents=6, seed=5,
        base_seed=2004, speed=1.0, start="random", eval_cycles=3000, eval_warmup=0,
        world=world.label(),
    )  # fmt: skip
    record, _ = simulate(task)
    assert record_of(task, record, 0.0)["world"] == world.label()
    env = parallel_env(map="map_b", agents=6, max_cycles=3000, world=world)
    strategy = policy(env, name)
    observations, _ = env.reset(options={"rng": task.rng()})
    while env.agents:
        observations, *_ = env.step(strategy.actions(observations))
    metrics = env.metrics()
    assert metrics.as_dict().items() <= record.items()


def test_the_series_is_in_time_units_as_the_metrics():
    # One agent on a ring of 6 at resolution 4, speed 1.5 (tau = 18 cycles): every
    # 100-cycle block after the warm-up averages about (tau - 1) / 2 / 4 time units.
    w = parse_world({"speeds": 1.5, "resolution": 4})
    run = _sim(load_map("ring:6"), "sc", 1, world=w)
    m = run.run(1800, warmup=36, series_every=180)
    blocks = [row["average_idleness"] for row in run.series]
    assert blocks == pytest.approx([m.average_idleness] * 10)
    assert m.average_idleness == pytest.approx(17 / 2 / 4)
    assert max(row["worst_idleness"] for row in run.series) == m.worst_idleness


def test_the_training_curve_is_in_time_units(tmp_path):
    # Speed 2 at 2 cycles per unit: every edge takes the ideal world's cycles, so the
    # learner walks the same run, and its curve (in time units) is the ideal one halved.
    from patrol_cli.experiment import training

    train = {"cycles": 4000, "log_every": 1000}
    curves = []
    for world, out in ((None, "ideal"), ({"speeds": 2.0, "resolution": 2}, "fine")):
        sim = _sim(load_map("map_a"), "bbla", 3, seed=7, world=parse_world(world))
        extra = training.train(sim, train, tmp_path / out)
        curves.append((np.loadtxt(tmp_path / out / "curve.csv", delimiter=",", skiprows=1), extra))
    (ideal, ideal_extra), (fine, fine_extra) = curves
    np.testing.assert_array_equal(fine[:, 0], ideal[:, 0])  # the windows' cycles
    np.testing.assert_allclose(fine[:, 1:], ideal[:, 1:] / 2, rtol=1e-12)
    assert fine_extra["train_final_normalized_average"] == pytest.approx(
        ideal_extra["train_final_normalized_average"] / 2, rel=1e-12
    )


@pytest.mark.parametrize(
    ("world", "bound"),
    [
        # ring:6, unit edges, 2 agents. Speeds 1 and 2 at 2 cycles per unit: the nominal
        # 1.5 takes 2 cycles an edge, the fast agent 1; the bound on d = 1, in time units:
        # ((6 sqrt 1)^2 / (2 * 36) - 2 / 12) / 2 = 1/6 (on the nominal 2 cycles: 5/12).
        ({"speeds": [1.0, 2.0], "resolution": 2}, 1 / 6),
        # A wait of one cycle at each goal: every action takes at least 2 cycles:
        # (6 sqrt 2)^2 / 72 - 2 / 12 = 5/6.
        ({"dwell": 1}, 5 / 6),
        # Uniform noise down to 1 - 0.5: an edge of 2 cycles may take round(1.0) = 1.
        ({"noise": {"dist": "uniform", "cv": 0.5 / math.sqrt(3)}, "resolution": 2}, 1 / 6),
    ],
    ids=["fast-agent", "dwell", "noise"],
)
def test_the_lower_bound_holds_for_the_fastest_action(world, bound):
    from patrol_cli.experiment.runs import simulate
    from patrol_cli.experiment.tasks import RunTask

    w = parse_world(world)
    task = RunTask(
        spec="t", map="ring:6", weights="real", strategy="sc", params=(), agents=2, seed=0,
        base_seed=1, speed=1.0, start="random", eval_cycles=600, eval_warmup=60,
        world=w.label(),
    )  # fmt: skip
    record, _ = simulate(task)
    assert record["lower_bound_normalized_average"] == pytest.approx(bound, abs=1e-12)
    assert record["normalized_average_idleness"] >= bound
