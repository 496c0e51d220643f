"""The PettingZoo environment: PettingZoo's own conformance tests, determinism, env == eval."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import STRUCTURAL, by_family
from pettingzoo.test import api_test, parallel_api_test
from pettingzoo.utils.conversions import parallel_to_aec

from patrol_cli import strategies
from patrol_cli.env import parallel_env
from patrol_cli.env.policies import policy
from patrol_cli.errors import PatrolError
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation, stepping
from patrol_cli.sim.events import events_of
from patrol_cli.sim.kernel import close_window
from patrol_cli.sim.metrics import Metrics, window_metrics
from patrol_cli.sim.state import new_acc

MODES = ["bbla", "gbla", "full"]
MAPS = ["map_a", "map_b"]
# Every kind of event, before cycle 1000 (parallel_api_test's episode); v1 -- v2 is an edge
# of map_a and map_b whose loss keeps them connected.
EVENTS = [
    {"at": 40, "block_edge": ["v1", "v2"]},
    {"at": 90, "priority": {"v4": 3.0, "v7": 0.5}},
    {"at": 150, "remove_agents": 2},
    {"at": 220, "add_agents": 3},
    {"at": 400, "open_edge": ["v1", "v2"]},
]
WITH_EVENTS = pytest.mark.parametrize("events", [None, EVENTS], ids=["static", "events"])
# PettingZoo's generic advice, not defects: Dict observations (with the mask) are
# not arrays, and an agent in transit at node 0 can observe all zeros.
PZ_ADVICE = [
    "ignore:Observation is not a NumPy array:UserWarning",
    "ignore:Observation numpy array is all zeros:UserWarning",
    "ignore:Observation space for each agent probably should be:UserWarning",
]


# PettingZoo's warnings that an agent's dicts are missing or outlive it: defects here.
PZ_DEFECTS = [
    "error:Live agent was not given:UserWarning",
    "error:Agent was given:UserWarning",
    "error:No agents present but not all possible_agents:UserWarning",
]


def _pz_advice(fn):
    for spec in PZ_ADVICE + PZ_DEFECTS:
        fn = pytest.mark.filterwarnings(spec)(fn)
    return fn


@_pz_advice
@WITH_EVENTS
@pytest.mark.parametrize("observation", MODES)
@pytest.mark.parametrize("map_name", MAPS)
def test_parallel_api(map_name, observation, events):
    env = parallel_env(map=map_name, observation=observation, events=events)
    parallel_api_test(env, num_cycles=1000)


@_pz_advice
@pytest.mark.parametrize("observation", MODES)
def test_parallel_api_of_sequential_decisions_with_events(observation):
    env = parallel_env(map="map_b", observation=observation, events=EVENTS, decisions="sequential")
    parallel_api_test(env, num_cycles=3000)


@_pz_advice
@WITH_EVENTS
@pytest.mark.parametrize("observation", MODES)
@pytest.mark.parametrize("map_name", MAPS)
def test_aec_api(map_name, observation, events):
    env = parallel_env(map=map_name, observation=observation, events=events)
    api_test(parallel_to_aec(env), num_cycles=1000)


def test_the_api_tests_meet_every_event():
    # The episodes of the API tests cross every event: blocked, removed, added, reopened.
    env = parallel_env(map="map_b", observation="gbla", events=EVENTS, max_cycles=1000)
    observations, _ = env.reset(seed=0)
    picker = np.random.default_rng(0)
    seen, blocked_masked = set(), False
    while env.agents:
        observations, _, terminations, *_ = env.step(_random_actions(env, observations, picker))
        seen |= {name for name, done in terminations.items() if done}
        seen |= set(env.agents) - set(env.possible_agents[:10])
        blocked_masked |= not env.world.edge_open.all()
    assert len(env.possible_agents) == 13
    assert len(seen) == 5 and blocked_masked and env.world.edge_open.all()


def _random_actions(env, observations, rng):
    actions = {}
    for agent in env.agents:
        legal = np.flatnonzero(observations[agent]["action_mask"])
        actions[agent] = int(legal[int(rng.random() * legal.size)])
    return actions


def _assert_same(a, b, what):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), what
        for k in a:
            _assert_same(a[k], b[k], f"{what}[{k}]")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), what
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{what}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b), what
    else:
        assert a == b, what


@WITH_EVENTS
@pytest.mark.parametrize("observation", MODES)
def test_same_seed_same_rollout_at_every_step(observation, events):
    # team: its reward is paid to every agent, parked slots' accrual included.
    reward = "selfish" if events else "team"
    envs = [
        parallel_env(map="map_b", observation=observation, reward=reward, events=events)
        for _ in range(2)
    ]
    obs = [env.reset(seed=42) for env in envs]
    _assert_same(obs[0], obs[1], "reset")
    pickers = [np.random.default_rng(7), np.random.default_rng(7)]
    for step in range(1000):
        outs = [
            env.step(_random_actions(env, o[0], p))
            for env, o, p in zip(envs, obs, pickers, strict=True)
        ]
        _assert_same(outs[0], outs[1], f"step {step}")
        obs = outs
    assert envs[0].t > 0


@WITH_EVENTS
def test_reset_with_seed_fully_reseeds(events):
    def make():
        return parallel_env(
            map="map_a", agents=5, observation="gbla", max_cycles=500, events=events
        )

    env = make()
    first = env.reset(seed=3)
    picker = np.random.default_rng(0)
    observations = first[0]
    trajectory = []
    while env.agents:
        observations, *_ = env.step(_random_actions(env, observations, picker))
        trajectory.append(observations)
    _assert_same(env.reset(seed=3), first, "reset(seed=3) again")
    # ... and the events fire again: the same episode, step for step.
    picker = np.random.default_rng(0)
    observations = first[0]
    for step, expected in enumerate(trajectory):
        observations, *_ = env.step(_random_actions(env, observations, picker))
        _assert_same(observations, expected, f"second episode, step {step}")
    fresh = make()
    _assert_same(fresh.reset(seed=3), first, "a fresh env")


def _drive(env, name, seed, **reset):
    strategy = policy(env, name)
    observations, infos = env.reset(seed=seed, **reset)
    while env.agents:
        observations, _, _, _, infos = env.step(strategy.actions(observations))
    return env.metrics(), infos


# gnn needs the neural extra and a policy file: tests/test_neural.py covers it.
NON_LEARNERS = sorted(n for n, s in strategies.REGISTRY.items() if not s.learner and n != "gnn")


@pytest.mark.parametrize(
    ("map_name", "weights", "agents", "start"),
    [
        pytest.param("map_b", "real", 10, "random", marks=pytest.mark.slow),
        ("grid:3x3", "unit", 4, "same"),  # same-cycle arrivals at one node, many ties
    ],
)
@pytest.mark.parametrize("name", by_family(NON_LEARNERS))
def test_env_driven_by_a_strategy_equals_the_simulation(map_name, weights, agents, start, name):
    env = parallel_env(map=map_name, agents=agents, weights=weights, start=start, max_cycles=3000)
    metrics, infos = _drive(env, name, seed=11)
    expected = Simulation(
        load_map(map_name),
        strategies.get(name),
        agents,
        np.random.default_rng(11),
        weights=weights,
        start=start,
    ).run(3000)
    assert metrics == expected
    assert infos["agent_0"]["average_idleness"] == expected.average_idleness
    assert infos["agent_0"]["worst_idleness"] == expected.worst_idleness


# Every event kind, on map_b / grid:3x3 (v1 -- v2 and 0_0 -- 0_1 keep them connected).
PRIORITY = {
    "map_b": {"at": 500, "priority": {"v5": 4.0}},
    "grid:3x3": {"at": 3, "priority": {"1_1": 2.0}},
}
WITH_EVENTS_STRATEGIES = sorted(n for n in NON_LEARNERS if strategies.get(n).on_change)
PLAIN = [k for k in Metrics.__dataclass_fields__ if "weighted" not in k]


@pytest.mark.parametrize("backend", ["kernel", "reference"])
@pytest.mark.parametrize(
    ("map_name", "weights", "agents", "start"),
    [
        pytest.param("map_b", "real", 10, "random", marks=pytest.mark.slow),
        ("grid:3x3", "unit", 4, "same"),  # same-cycle arrivals at one node, many ties
    ],
)
@pytest.mark.parametrize("name", by_family(WITH_EVENTS_STRATEGIES))
def test_env_with_events_driven_by_a_strategy_equals_the_simulation(
    map_name, weights, agents, start, name, backend
):
    # Structural events only: every column, the weighted ones (= plain, priority 1) too.
    events = STRUCTURAL[map_name]
    env = parallel_env(
        map=map_name,
        agents=agents,
        weights=weights,
        start=start,
        max_cycles=3000,
        events=events,
        backend=backend,
    )
    metrics, infos = _drive(env, name, seed=11)
    sim = Simulation(
        load_map(map_name),
        strategies.get(name),
        agents,
        np.random.default_rng(11),
        weights=weights,
        start=start,
        events=events_of(events),
    )
    expected = sim.run(3000, events=events_of(events))
    assert metrics == expected
    assert np.array_equal(env.sim.last_visit, sim.state.last_visit)  # (the simulator's
    # agents arriving at the last cycle also decide there, the truncated env's do not)
    assert np.array_equal(env.world.active, sim.active)
    assert env.agents == [] and set(infos) == {
        env.possible_agents[a] for a in np.flatnonzero(sim.active)
    }
    # With a priority event too: the same run; the env leaves the weighted columns out.
    events = [*events, PRIORITY[map_name]]
    env = parallel_env(
        map=map_name,
        agents=agents,
        weights=weights,
        start=start,
        max_cycles=3000,
        events=events,
        backend=backend,
    )
    metrics, _ = _drive(env, name, seed=11)
    assert {k: getattr(metrics, k) for k in PLAIN} == {k: getattr(expected, k) for k in PLAIN}
    assert np.isnan(metrics.weighted_average_idleness)


def test_a_blocked_edge_is_masked_until_it_is_opened():
    # ring:4, unit: node 0's neighbours are (1, 3), node 1's (0, 2), node 2's (1, 3).
    env = parallel_env(
        map="ring:4",
        agents=1,
        weights="unit",
        observation="bbla",
        start=["0"],
        max_cycles=20,
        events=[{"at": 0, "block_edge": ["0", "1"]}, {"at": 2, "open_edge": ["1", "0"]}],
    )
    obs, _ = env.reset(seed=0)
    assert obs["agent_0"]["action_mask"].tolist() == [1, 1, 0]  # cycle 0: still open
    obs, *_ = env.step({"agent_0": 0})  # 0 -> 1, then the block (after cycle 0's decisions)
    assert env.t == 1 and obs["agent_0"]["observation"][0] == 1  # it finished its walk
    assert obs["agent_0"]["action_mask"].tolist() == [0, 1, 0]  # 1 -> 0 blocked too
    with pytest.raises(ValueError, match="not legal"):
        env.step({"agent_0": 0})
    obs, *_ = env.step({"agent_0": 1})  # 1 -> 2
    assert env.t == 2 and obs["agent_0"]["action_mask"].tolist() == [1, 1, 0]
    obs, *_ = env.step({"agent_0": 0})  # 2 -> 1; the edge opens after cycle 2
    assert env.t == 3 and obs["agent_0"]["action_mask"].tolist() == [1, 1, 0]
    obs, *_ = env.step({"agent_0": 0})  # 1 -> 0 again
    assert env.t == 4 and obs["agent_0"]["observation"][0] == 0


@pytest.mark.parametrize("reward", ["selfish", "team"])
def test_the_reward_is_priority_times_idleness(reward):
    # ring:4, unit, one agent 0 -> 1 -> 2 -> 3 -> 0: it finds idleness 1, 2, 3, 4; node 2's
    # priority is 3 from cycle 1 on (the visit at cycle 2), node 0's is 0.5 in the map.
    from dataclasses import replace

    graph = replace(load_map("ring:4"), priority=np.array([0.5, 1.0, 1.0, 1.0]))
    env = parallel_env(
        map=graph,
        agents=1,
        weights="unit",
        observation="bbla",
        start=["0"],
        reward=reward,
        max_cycles=10,
        events=[{"at": 1, "priority": {"2": 3.0}}],
    )
    obs, _ = env.reset(seed=0)
    rewards = []
    for _ in range(4):
        v = int(obs["agent_0"]["observation"][0])
        ahead = list(env.graph.neighbors[env.graph.offsets[v] : env.graph.offsets[v + 1]])
        obs, reward_of, *_ = env.step({"agent_0": ahead.index((v + 1) % 4)})
        rewards.append(reward_of["agent_0"])
    assert rewards == [1.0, 3.0 * 2, 3.0, 0.5 * 4]


def test_removed_agents_terminate_and_added_ones_join():
    # ring:6, unit: agents on 0, 2, 4 all walk clockwise; agent_1 leaves after cycle 0, one
    # agent joins on node 3 after cycle 1 and arrives there at cycle 2.
    env = parallel_env(
        map="ring:6",
        agents=3,
        weights="unit",
        observation="full",
        start=["0", "2", "4"],
        max_cycles=30,
        events=[
            {"at": 0, "remove_agents": [1]},
            {"at": 1, "add_agents": {"count": 1, "nodes": ["3"]}},
        ],
    )
    assert env.possible_agents == ["agent_0", "agent_1", "agent_2", "agent_3"]
    obs, _ = env.reset(seed=0)
    assert env.agents == ["agent_0", "agent_1", "agent_2"]
    space = env.observation_space("agent_0")
    assert obs["agent_0"]["observation"][6 + 3] == -1  # agent_3's node: not in the patrol
    assert space.contains(obs["agent_0"])

    def clockwise():
        out = {}
        for name in env.deciding_agents:
            v = int(env.sim.position[env.agent_name_mapping[name]])
            ahead = list(env.graph.neighbors[env.graph.offsets[v] : env.graph.offsets[v + 1]])
            out[name] = ahead.index((v + 1) % 6)
        return out

    obs, rewards, terminations, truncations, _ = env.step(clockwise())
    assert env.t == 1 and set(obs) == {"agent_0", "agent_1", "agent_2"}
    assert terminations == {"agent_0": False, "agent_1": True, "agent_2": False}
    assert env.agents == ["agent_0", "agent_2"]
    assert obs["agent_0"]["observation"][6 + 1] == -1  # agent_1 is gone (listed from agent_0)
    assert rewards == {"agent_0": 1.0, "agent_1": 0.0, "agent_2": 1.0}
    obs, rewards, terminations, *_ = env.step(clockwise())
    assert env.t == 2 and set(obs) == {"agent_0", "agent_2", "agent_3"}
    assert env.agents == ["agent_0", "agent_2", "agent_3"]
    assert rewards["agent_3"] == 0.0 and not any(terminations.values())
    assert sorted(env.deciding_agents) == ["agent_0", "agent_2", "agent_3"]
    assert obs["agent_3"]["observation"][6] == 3  # it stands on node 3
    assert space.contains(obs["agent_3"])
    # agent_0 reaches 2 (idle 2), agent_2 reaches 0 (idle 2), agent_3 visits 3 (idle 2)
    assert rewards["agent_0"] == 2.0 and rewards["agent_2"] == 2.0
    obs, rewards, *_ = env.step(clockwise())
    # cycle 3: agent_0 reaches 3 (agent_3 was there at 2), agent_2 reaches 1 (visited at 1),
    # agent_3 reaches 4 (visited at 0)
    assert rewards == {"agent_0": 1.0, "agent_2": 2.0, "agent_3": 3.0}


@pytest.mark.parametrize(
    ("events", "message"),
    [
        ([{"at": 5, "block_edge": ["v1"]}], r"^events\.0\.block_edge: expected an edge \[u, v\]$"),
        ([{"at": 5, "bock_edge": ["v1", "v2"]}], r"^events\.0\.bock_edge: unknown field"),
        (
            [{"at": 5, "priority": {"v1": 2}}, {"at": 9, "block_edge": ["v1", "v3"]}],
            r"^events\.1: map map_b has no edge v1 -- v3$",
        ),
        ([{"at": 5, "priority": {"nowhere": 2}}], r"^events\.0\.priority: node 'nowhere'"),
        ([{"at": 5, "phase": "train", "remove_agents": 1}], r"^events\.0\.phase: the env"),
        ([{"at": 100, "remove_agents": 1}], r"^events\.0\.at: 100 is past the episode"),
        ([{"at": 5, "remove_agents": 3}], r"^events\.0\.remove_agents: removing 3 of 3"),
        ("v1", r"^events: Input should be a valid list$"),
    ],
    ids=["edge", "field", "no-edge", "node", "phase", "past", "empty", "not-a-list"],
)
def test_bad_events_are_one_line_user_errors(events, message):
    with pytest.raises(PatrolError, match=message):
        parallel_env(map="map_b", agents=3, max_cycles=100, events=events)


def test_a_strategy_without_an_event_hook_is_refused():
    env = parallel_env(
        map="map_b", agents=3, max_cycles=100, events=[{"at": 5, "block_edge": ["v1", "v2"]}]
    )
    with pytest.raises(PatrolError, match=r"events\.0: strategy 'grav' does not support"):
        policy(env, "grav")
    priority_only = parallel_env(
        map="map_b", agents=3, max_cycles=100, events=[{"at": 5, "priority": {"v1": 2}}]
    )
    policy(priority_only, "grav")  # priorities need no hook


@pytest.mark.parametrize("twin", ["compiled", "python"])
def test_stepping_reproduces_the_reference_loop(twin):
    # next_cycle + decide + depart, cycle by cycle, == reference.run_segment.
    graph, cr = load_map("map_a"), strategies.get("cr")
    ours = Simulation(graph, cr, 6, np.random.default_rng(9), weights="unit")
    ref = Simulation(graph, cr, 6, np.random.default_rng(9), weights="unit", backend="reference")
    next_cycle, depart, on_visit, decide = (
        (stepping.next_cycle, stepping.depart, cr.on_visit, cr.decide)
        if twin == "compiled"
        else (stepping.next_cycle.py_func, stepping.depart.py_func, cr.on_visit_py, cr.decide_py)
    )
    acc = new_acc(graph.n_nodes, 6)
    pending, found, priority = np.zeros(6), np.zeros(6, np.int64), np.ones(graph.n_nodes)
    while next_cycle(
        on_visit,
        ours.g,
        ours.state,
        ours.ss,
        ours.rng,
        acc,
        0,
        300,
        stepping.SELFISH,
        1.0,
        1.0,
        pending,
        found,
        priority,
    ):
        for a in ours.state.order[: ours.state.n_order[0]]:
            depart(
                ours.g,
                ours.state,
                a,
                decide(ours.g, ours.state, ours.ss, ours.rng, a, ours.state.t[0]),
            )
    close_window(ours.state, acc, 300, 0)
    assert window_metrics(acc, 300) == ref.run(300)
    assert np.array_equal(ours.ss.my_last_visit, ref.ss.my_last_visit)
    assert ours.rng.random() == ref.rng.random()


def test_env_with_cr_equals_patrol_eval():
    from patrol_cli.experiment.runs import simulate
    from patrol_cli.experiment.tasks import RunTask

    task = RunTask(
        spec="t",
        map="map_b",
        weights="real",
        strategy="cr",
        params=(),
        agents=10,
        seed=5,
        base_seed=2004,
        speed=1.0,
        start="random",
        eval_cycles=2000,
        eval_warmup=0,
    )
    record, _ = simulate(task)
    env = parallel_env(map="map_b", agents=10, max_cycles=2000)
    metrics, _ = _drive(env, "cr", seed=None, options={"rng": task.rng()})
    assert metrics.average_idleness == record["average_idleness"]
    assert metrics.as_dict().items() <= record.items()


def test_step_needs_a_legal_action_from_every_deciding_agent():
    env = parallel_env(map="ring:6", agents=2, observation="bbla", max_cycles=50)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="must decide"):
        env.step({})
    with pytest.raises(ValueError, match="not legal"):
        env.step(dict.fromkeys(env.agents, env.noop))


def test_masks_and_semi_markov_steps(write_map):
    # a --1-- b --3-- c: from a and c an agent reaches b in 1 and 3 cycles.
    env = parallel_env(
        map=load_map(write_map("abc", [("a", "b", 1.0), ("b", "c", 3.0)])),
        agents=2,
        observation="bbla",
        start=["a", "c"],
        max_cycles=20,
    )
    obs, infos = env.reset(seed=0)
    assert sorted(env.deciding_agents) == ["agent_0", "agent_1"]
    for agent in env.agents:
        assert obs[agent]["action_mask"].dtype == np.int8
        assert obs[agent]["action_mask"].tolist() == [1, 0, 0]  # one neighbour; D = 2
    obs, rewards, *_, infos = env.step({"agent_0": 0, "agent_1": 0})
    assert env.t == 1 and env.deciding_agents == ["agent_0"]
    assert obs["agent_0"]["action_mask"].tolist() == [1, 1, 0]
    assert obs["agent_1"]["action_mask"].tolist() == [0, 0, 1]  # in transit: no-op only
    assert rewards == {"agent_0": 1.0, "agent_1": 0.0}  # b was idle for 1 cycle
    # (i) node b; (ii) came from a = neighbour 0; (iii)/(iv) a and c tie: lowest index
    assert obs["agent_0"]["observation"].tolist() == [1, 0, 0, 0]
    assert infos["agent_1"] == {
        "cycle": 1,
        "average_idleness": 2 / 3,
        "worst_idleness": 1,
        "graph_idleness": 2 / 3,
        "deciding": False,
        "duration": 1,
    }
    obs, rewards, *_ = env.step({"agent_0": 0, "agent_1": 0})  # agent_0 back to a
    assert env.t == 2 and env.deciding_agents == ["agent_0"]
    obs, rewards, *_ = env.step({"agent_0": 0, "agent_1": 0})  # both reach b at cycle 3
    assert env.t == 3 and sorted(env.deciding_agents) == ["agent_0", "agent_1"]
    assert sorted(rewards.values()) == [0.0, 2.0]  # idle since cycle 1; the second finds 0
    # At b: a idle 1 cycle, c idle 3: highest = c (1), lowest = a (0); came from a / c.
    assert obs["agent_0"]["observation"].tolist() == [1, 0, 1, 0]
    assert obs["agent_1"]["observation"].tolist() == [1, 1, 1, 0]


def test_gbla_sees_announced_targets(write_map):
    env = parallel_env(
        map=load_map(write_map("abc", [("a", "b", 1.0), ("b", "c", 3.0)])),
        agents=2,
        observation="gbla",
        start=["b", "c"],
        max_cycles=20,
    )
    obs, _ = env.reset(seed=0)
    assert obs["agent_0"]["observation"][4] == 0  # nobody is moving yet
    obs, *_ = env.step({"agent_0": 0, "agent_1": 0})  # agent_0 to a, agent_1 to b
    assert env.deciding_agents == ["agent_0"]
    assert obs["agent_0"]["observation"].tolist() == [0, 0, 0, 0, 0b1]  # b is announced


@pytest.mark.parametrize("weights", ["unit", "real"])
def test_reward_models_add_up(weights):
    totals = {}
    for reward in ("selfish", "team"):
        env = parallel_env(map="map_b", agents=6, weights=weights, reward=reward, max_cycles=1500)
        cr = policy(env, "cr")
        observations, _ = env.reset(seed=1)
        total = 0.0
        while env.agents:
            observations, rewards, *_ = env.step(cr.actions(observations))
            total += sum(rewards.values())
        totals[reward] = total
        phi_sum = int(env.acc.interval_sum[0])  # every visit's phi > 0
    assert totals["selfish"] == phi_sum
    assert totals["team"] == 6 * phi_sum  # every agent has an action under way at every visit


def test_wonderful_life_penalises_shared_arrivals():
    rewards_of = {}
    for reward in ("selfish", "wonderful_life"):
        env = parallel_env(
            map="ring:5",
            agents=2,
            weights="unit",
            reward=reward,
            start="same",
            observation="bbla",
            max_cycles=30,
        )
        env.reset(seed=0)
        total = 0.0
        while env.agents:  # both always go the same way and arrive together
            _, rewards, *_ = env.step(dict.fromkeys(env.agents, 1))
            total += sum(rewards.values())
        rewards_of[reward] = total
    assert rewards_of["selfish"] > 0 and rewards_of["wonderful_life"] == 0.0


def test_gamma_discounts_from_the_decision():
    env = parallel_env(
        map="ring:4",
        agents=1,
        weights="unit",
        gamma=0.5,
        start=["0"],
        observation="bbla",
        max_cycles=10,
    )
    obs, _ = env.reset(seed=0)
    rewards = []
    for _ in range(5):  # round the ring: 0 -> 1 -> 2 -> 3 -> 0 -> 1
        v = int(obs["agent_0"]["observation"][0])
        ahead = list(env.graph.neighbors[env.graph.offsets[v] : env.graph.offsets[v + 1]])
        obs, reward, *_ = env.step({"agent_0": ahead.index((v + 1) % 4)})
        rewards.append(reward["agent_0"])
    assert rewards == [0.5 * 1, 0.5 * 2, 0.5 * 3, 0.5 * 4, 0.5 * 4]  # one cycle per edge


def test_truncation_at_max_cycles():
    env = parallel_env(map="map_b", agents=3, observation="full", max_cycles=200)
    observations, _ = env.reset(seed=0)
    picker = np.random.default_rng(1)
    while True:
        observations, _, terminations, truncations, infos = env.step(
            _random_actions(env, observations, picker)
        )
        if any(truncations.values()):
            break
    assert all(truncations.values()) and not any(terminations.values())
    assert env.agents == [] and infos["agent_0"]["cycle"] == 200
    assert env.observation_space("agent_0").contains(observations["agent_0"])


def test_bad_arguments_are_user_errors():
    with pytest.raises(PatrolError, match="observation"):
        parallel_env(map="ring:5", observation="pixels")
    with pytest.raises(PatrolError, match="reward"):
        parallel_env(map="ring:5", reward="money")
    with pytest.raises(PatrolError, match="distinct nodes"):
        parallel_env(map="ring:5", agents=6)


def test_a_held_generator_is_the_env_generator_between_steps():
    # A policy may keep env.np_random once and draw from it: its draws and the env's must
    # interleave exactly as when it reads the property every step.
    runs = []
    for held in (True, False):
        env = parallel_env(map="ring:6", agents=2)
        obs, _ = env.reset(seed=1)
        rng = env.np_random
        draws = []
        for _ in range(20):
            if not env.agents:
                break
            gen = rng if held else env.np_random
            draws.append(gen.random())
            obs, *_ = env.step(_random_actions(env, obs, gen))
        runs.append(draws)
    assert runs[0] == runs[1]
    assert len(set(runs[0])) == len(runs[0])  # no draw repeats an env draw


@pytest.mark.parametrize("backend", ["kernel", "reference"])
@pytest.mark.parametrize("name", ["sc", "cr"])
def test_events_before_the_first_arrival_apply_before_it(name, backend):
    # On real weights Single Cycle's agents wait before their first arrival (its prepare),
    # so events of the first cycles come before anyone arrives: the env applies them at
    # reset, as Simulation.advance does (cr: everyone arrives at cycle 0, the usual path).
    events = [
        {"at": 0, "block_edge": ["v1", "v2"]},
        {"at": 0, "add_agents": 1},
        {"at": 1, "remove_agents": [1]},
        {"at": 700, "open_edge": ["v1", "v2"]},
    ]
    env = parallel_env(
        map="map_b", agents=3, weights="real", max_cycles=3000, events=events, backend=backend
    )
    metrics, _ = _drive(env, name, seed=0)
    sim = Simulation(
        load_map("map_b"),
        strategies.get(name),
        3,
        np.random.default_rng(0),
        weights="real",
        events=events_of(events),
    )
    expected = sim.run(3000, events=events_of(events))
    if name == "sc":  # the case this test is for: nobody arrives before cycle 2
        first = Simulation(
            load_map("map_b"),
            strategies.get(name),
            3,
            np.random.default_rng(0),
            weights="real",
            events=events_of(events),
        )
        assert int(first.state.arrive_at[:3].min()) >= 2
    assert metrics == expected
    assert np.array_equal(env.world.active, sim.active)
