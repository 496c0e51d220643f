"""The graph-neural patroller: features, batching, policy files, runner == twin, training."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import STRUCTURAL

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.world import world_of
from patrol_cli.strategies.neural.features import NODE_FEATURES, map_view, node_features

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from patrol_cli.strategies.neural.batch import Decision, ego  # noqa: E402
from patrol_cli.strategies.neural.config import NeuralTraining  # noqa: E402
from patrol_cli.strategies.neural.model import Architecture, PatrolNet  # noqa: E402
from patrol_cli.strategies.neural.policy import (  # noqa: E402
    FORMAT,
    Policy,
    load_policy,
    save_policy,
)
from patrol_cli.strategies.neural.training_maps import MapDistribution  # noqa: E402

GNN = strategies.get("gnn")


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    torch.manual_seed(3)
    path = tmp_path_factory.mktemp("gnn") / "p.pt"
    save_policy(path, PatrolNet(Architecture(hidden=16, layers=2)))
    return path


def _view(name="grid:3x4"):
    g = load_map(name)
    return g, map_view(g.offsets, g.neighbors, g.travel_time())


# -- features ---------------------------------------------------------------------------


def test_features_of_a_line_by_hand():
    """line:3, one agent at node 0 at cycle 6, nodes last visited at 6, 2, 0; S = 3."""
    g, view = _view("line:3")
    assert view.scale(1) == 3.0  # 3 nodes x mean travel 1 / 1 agent
    x = node_features(
        view, np.array([6, 2, 0]), 6, position=np.array([0]), origin=np.array([0]),
        depart_at=np.array([4]), arrive_at=np.array([6]), agents=1,
    )  # fmt: skip
    assert x.shape == (3, NODE_FEATURES)
    np.testing.assert_allclose(x[:, 0], [0.0, 4 / 3, 2.0], rtol=1e-6)
    np.testing.assert_allclose(x[:, 1], np.log1p([0.0, 4 / 3, 2.0]), rtol=1e-6)
    assert list(x[:, 5]) == [1, 0, 0]  # the agent stands at node 0
    assert list(x[:, 3]) == [0, 0, 0]  # nobody in transit
    np.testing.assert_allclose(x[:, 6], [0.25, 0.5, 0.25])  # out-degree / 4
    # The largest idleness within 8 hops, decayed 0.9 a hop: node 0 sees node 2's at 2 hops.
    np.testing.assert_allclose(x[:, 11], [2.0 * 0.81, 2.0 * 0.9, 2.0], rtol=1e-6)


def test_an_agent_that_decided_this_cycle_is_seen_at_its_node():
    g, view = _view("line:3")
    common = dict(origin=np.array([1, 0]), arrive_at=np.array([7, 5]), agents=2)
    # Agent 0 left node 1 for node 2 at cycle 5 (this cycle): seen standing at node 1.
    x = node_features(view, np.zeros(3, np.int64), 5, position=np.array([2, 0]),
                      depart_at=np.array([5, 3]), **common)  # fmt: skip
    assert list(x[:, 5]) == [1, 1, 0] and list(x[:, 3]) == [0, 0, 0]
    # The same move decided at cycle 4: in transit, heading to node 2, 2 cycles away.
    y = node_features(view, np.zeros(3, np.int64), 5, position=np.array([2, 0]),
                      depart_at=np.array([4, 3]), **common)  # fmt: skip
    assert list(y[:, 5]) == [1, 0, 0] and list(y[:, 3]) == [0, 0, 1]
    assert y[2, 4] == pytest.approx(np.exp(-2 / view.scale(2)), rel=1e-6)
    # Deciding in turn, the move decided this cycle is seen as announced: heading to 2.
    z = node_features(view, np.zeros(3, np.int64), 5, position=np.array([2, 0]),
                      depart_at=np.array([5, 3]), in_turn=True, **common)  # fmt: skip
    assert list(z[:, 5]) == [1, 0, 0] and list(z[:, 3]) == [0, 0, 1]
    assert z[2, 4] == pytest.approx(np.exp(-2 / view.scale(2)), rel=1e-6)


def test_ego_graph_of_a_grid_corner():
    """grid:3x4, node 0_0 with 3 rounds: the nodes within 4 hops, the edges among them."""
    g, view = _view("grid:3x4")
    e = ego(view, 0, 4)
    rows, cols = np.divmod(e.nodes, 4)
    assert e.nodes[0] == 0 and set(rows + cols) == {0, 1, 2, 3, 4}
    assert e.nodes.size == 1 + 2 + 3 + 3 + 2
    inside = {(int(a), int(b)) for a, b in zip(e.nodes[e.src], e.nodes[e.dst], strict=True)}
    assert (0, 1) in inside and (1, 0) in inside and (4, 8) in inside
    assert all(int(a) in set(e.nodes) and int(b) in set(e.nodes) for a, b in inside)
    assert sorted(e.nodes[e.out_nodes]) == [1, 4]


def test_a_decision_depends_on_its_ego_graph_alone(policy_file):
    """Changing the features of nodes beyond L + 1 hops leaves the probabilities as they were."""
    g, view = _view("grid:5x5")
    pol = Policy(load_policy(policy_file)[0])
    rng = np.random.default_rng(0)
    x = rng.random((25, NODE_FEATURES)).astype(np.float32)
    far = x.copy()
    far[24] += 5.0  # node 4_4: 8 hops from node 0_0, beyond the 3 hops of 2 rounds
    glob = np.zeros(4, np.float32)
    p = [pol.probabilities([Decision(view, a, glob, 0, a, glob)]) for a in (x, far)]
    np.testing.assert_array_equal(p[0], p[1])
    near = x.copy()
    near[1] += 5.0
    assert not np.array_equal(p[0], pol.probabilities([Decision(view, near, glob, 0, near, glob)]))


# -- masks, files ---------------------------------------------------------------------------


def test_illegal_and_padded_moves_have_zero_probability(policy_file):
    pol = Policy(load_policy(policy_file)[0])
    _, grid = _view("grid:3x4")
    _, ring = _view("ring:5")
    glob = np.zeros(4, np.float32)
    ds = [
        Decision(grid, np.ones((12, NODE_FEATURES), np.float32), glob, 5, None, glob),  # 4 moves
        Decision(ring, np.ones((5, NODE_FEATURES), np.float32), glob, 0, None, glob),  # 2 moves
    ]
    p = pol.probabilities(ds)
    assert p.shape == (2, 4)
    assert np.all(p[0] > 0) and np.all(p[1, :2] > 0) and np.all(p[1, 2:] == 0)
    np.testing.assert_allclose(p.sum(1), 1.0)
    for greedy in (True, False):
        chosen = pol.act(ds, greedy, np.random.default_rng(1))
        assert chosen[1] < 2


def test_a_saved_policy_acts_as_the_network_did(tmp_path):
    torch.manual_seed(0)
    net = PatrolNet(Architecture(hidden=8, layers=1))
    save_policy(tmp_path / "a.pt", net)
    again, _ = load_policy(tmp_path / "a.pt")
    for k, v in net.state_dict().items():
        assert torch.equal(v, again.state_dict()[k])
    g = load_map("map_a")
    runs = []
    for path in (tmp_path / "a.pt", tmp_path / "a.pt"):
        params = GNN.make_params({"policy": str(path), "greedy": False})
        runs.append(Simulation(g, GNN, 4, np.random.default_rng(5), params=params).run(800))
    assert runs[0] == runs[1]


def _bad_files(tmp_path):
    damaged = tmp_path / "damaged.pt"
    good = tmp_path / "good.pt"
    save_policy(good, PatrolNet(Architecture(hidden=8, layers=1)))
    damaged.write_bytes(good.read_bytes()[:200])
    other = tmp_path / "other.pt"
    torch.save({"format": "something else"}, other)
    layout = tmp_path / "layout.pt"
    payload = torch.load(good, weights_only=True)
    torch.save({**payload, "layout": "another layout"}, layout)
    arch = tmp_path / "arch.pt"
    torch.save({**payload, "architecture": {**payload["architecture"], "hidden": 16}}, arch)
    code = tmp_path / "code.pt"
    torch.save({"format": FORMAT, "weights": np.random.default_rng}, code)  # a global: code
    return {"damaged": damaged, "other": other, "layout": layout, "arch": arch, "code": code,
            "missing": tmp_path / "nothing.pt"}  # fmt: skip


@pytest.mark.parametrize("kind", ["damaged", "other", "layout", "arch", "code", "missing"])
def test_a_bad_policy_file_is_one_line_naming_it(tmp_path, kind):
    path = _bad_files(tmp_path)[kind]
    with pytest.raises(PatrolError) as e:
        GNN.make_params({"policy": str(path)})
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_a_bad_policy_in_a_spec_exits_2_before_any_run(tmp_path):
    from typer.testing import CliRunner

    from patrol_cli.cli import app

    bad = _bad_files(tmp_path)["damaged"]
    spec = tmp_path / "s.yaml"
    spec.write_text(
        "name: s\nmaps: [ring:6]\nagents: [2]\nseeds: [0]\neval: {cycles: 50}\n"
        f"strategies: [{{name: gnn, policy: {bad}}}]\n"
    )
    result = CliRunner().invoke(app, ["eval", str(spec), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert str(bad) in result.output and not (tmp_path / "out").exists()


# -- the runner, the twin, the environment ----------------------------------------------------


@pytest.mark.parametrize(
    "world", ["ideal", pytest.param("robots", marks=pytest.mark.slow),
              pytest.param("lossy", marks=pytest.mark.slow)]
)  # fmt: skip
@pytest.mark.parametrize("greedy", [True, False])
@pytest.mark.parametrize(
    ("decide", "others"), [("together", True), ("in_turn", True), ("in_turn", False)]
)
def test_batched_decisions_equal_the_reference_twin(policy_file, world, greedy, decide, others):
    w = world_of("robots").model_copy(
        update={"communication": world_of("robots").communication.model_copy(
            update={"loss": 0.3, "delay": 1.0})}
    ) if world == "lossy" else world_of(world)  # fmt: skip
    g = load_map("map_b")
    params = GNN.make_params(
        {"policy": str(policy_file), "greedy": greedy, "decide": decide, "others": others}
    )
    runs = [
        Simulation(g, GNN, 5, np.random.default_rng(2), params=params, backend=b, world=w)
        for b in ("kernel", "reference")
    ]
    cycles = 600 if world == "ideal" else 3000
    assert runs[0].run(cycles) == runs[1].run(cycles)
    np.testing.assert_array_equal(runs[0].state.last_visit, runs[1].state.last_visit)


def test_the_environment_driven_by_gnn_is_the_runner_s_run(policy_file):
    pytest.importorskip("pettingzoo")
    from patrol_cli.env import parallel_env
    from patrol_cli.env.policies import policy

    env = parallel_env(map="grid:4x4", agents=3, observation="bbla", max_cycles=300)
    gnn = policy(env, "gnn", {"policy": str(policy_file), "greedy": False})
    env.reset(seed=4)
    while env.agents:
        env.step(gnn.actions())
    params = GNN.make_params({"policy": str(policy_file), "greedy": False})
    run = Simulation(load_map("grid:4x4"), GNN, 3, np.random.default_rng(4), params=params)
    assert env.metrics() == run.run(300)


@pytest.mark.parametrize(
    ("map_name", "agents"), [("grid:3x3", 4), pytest.param("map_b", 10, marks=pytest.mark.slow)]
)
@pytest.mark.parametrize("decide", ["together", "in_turn"])
def test_the_environment_with_events_driven_by_gnn_is_the_runner_s_run(
    policy_file, map_name, agents, decide
):
    """Edges blocked and reopened, agents removed and added: the decisions made before a
    change of the map are not reused after it."""
    pytest.importorskip("pettingzoo")
    from patrol_cli.env import parallel_env
    from patrol_cli.env.policies import policy
    from patrol_cli.sim.events import events_of

    params = {"policy": str(policy_file), "decide": decide}
    env = parallel_env(map=map_name, agents=agents, start="same", max_cycles=2500,
                       events=STRUCTURAL[map_name])  # fmt: skip
    gnn = policy(env, "gnn", params)
    env.reset(seed=11)
    while env.agents:
        env.step(gnn.actions())
    events = events_of(STRUCTURAL[map_name])
    run = Simulation(load_map(map_name), GNN, agents, np.random.default_rng(11), start="same",
                     events=events, params=GNN.make_params(params))  # fmt: skip
    assert env.metrics() == run.run(2500, events=events)


# -- training -------------------------------------------------------------------------------


def _tiny(**kw):
    maps = MapDistribution(nodes_min=6, nodes_max=10, agents_max=2, families=("ring", "grid"))
    return NeuralTraining(**{"updates": 2, "episodes": 2, "intervals": 4.0, "hidden": 8,
                             "layers": 1, "epochs": 1, "minibatch": 64, "worlds": ("ideal",),
                             "maps": maps, **kw})  # fmt: skip


@pytest.mark.parametrize("decide", ["together", "in_turn"])
def test_training_is_deterministic_and_resumes_as_if_uninterrupted(tmp_path, decide):
    from patrol_cli.strategies.neural.training import Trainer

    whole = Trainer(_tiny(decide=decide), tmp_path / "a")
    whole.run(progress=False)
    again = Trainer(_tiny(decide=decide), tmp_path / "b")
    again.run(progress=False)
    cut = Trainer(_tiny(updates=1, decide=decide), tmp_path / "c")
    cut.run(progress=False)
    # The 1-update run's checkpoint, continued by the 2-update spec.
    resumed = Trainer(_tiny(decide=decide), tmp_path / "c")
    resumed.run(resume=True, progress=False)
    # A spec that differs in anything but its updates is refused; so is one it is past.
    other = "in_turn" if decide == "together" else "together"
    for spec in (_tiny(decide=other), _tiny(decide=decide, critic=False),
                 _tiny(decide=decide, updates=1)):  # fmt: skip
        with pytest.raises(PatrolError, match="checkpoint.pt: "):
            Trainer(spec, tmp_path / "c").run(resume=True, progress=False)
    for k, v in whole.net.state_dict().items():
        assert torch.equal(v, again.net.state_dict()[k])
        assert torch.equal(v, resumed.net.state_dict()[k])
    curve = (tmp_path / "a" / "curve.csv").read_text().splitlines()
    assert len(curve) == 3 and curve[0].startswith("update,")
    load_policy(tmp_path / "a" / "policy.pt")


def test_the_second_agent_deciding_in_turn_sees_the_first_on_its_way():
    """Two agents arrived at node 1 of line:3 at cycle 5; agent 0 has just left for node 2.

    Together, agent 1 decides on the cycle's picture (both at node 1, nobody heading
    anywhere); in turn, it sees agent 0 heading to node 2, one cycle away.
    """
    from patrol_cli.sim.state import new_state
    from patrol_cli.strategies.neural.strategy import GNNState, decisions

    g, view = _view("line:3")
    sim = new_state(3, np.array([1, 1]))
    sim.position[:], sim.origin[:] = [2, 1], [1, 0]
    sim.depart_at[:], sim.arrive_at[:] = [5, 3], [6, 5]
    for in_turn, here, heading in ((False, [0, 2, 0], [0, 0, 0]), (True, [0, 1, 0], [0, 0, 1])):
        ss = GNNState(view, None, True, np.ones(3), in_turn, True, {})
        (d,) = decisions(ss, sim, np.array([1]), 5, own_beliefs=False)
        assert d.node == 1
        assert list(d.x[:, 5]) == here and list(d.x[:, 3]) == heading
    # Without the others, agent 1 sees itself alone at node 1, either way.
    for in_turn in (False, True):
        ss = GNNState(view, None, True, np.ones(3), in_turn, False, {})
        (d,) = decisions(ss, sim, np.array([1]), 5, own_beliefs=False)
        assert list(d.x[:, 5]) == [0, 1, 0] and list(d.x[:, 3]) == [0, 0, 0]


def test_training_starts_from_a_policy_file_of_its_architecture(tmp_path):
    from patrol_cli.strategies.neural.training import Trainer

    torch.manual_seed(11)
    start = tmp_path / "start.pt"
    save_policy(start, PatrolNet(Architecture(hidden=8, layers=1)))
    net, _ = load_policy(start)
    t = Trainer(_tiny(init=str(start)), tmp_path / "a")
    for k, v in net.state_dict().items():
        assert torch.equal(v, t.net.state_dict()[k])
    fresh = Trainer(_tiny(), tmp_path / "b")
    assert not all(torch.equal(v, fresh.net.state_dict()[k]) for k, v in net.state_dict().items())
    with pytest.raises(PatrolError, match=r"start\.pt: architecture .*neural\.init"):
        Trainer(_tiny(init=str(start), hidden=16), tmp_path / "c")


def test_without_the_critic_its_weights_stay_as_they_were():
    from patrol_cli.strategies.neural.training import Trainer, actor_fn, episodes_for

    cfg = _tiny()
    ep = episodes_for(cfg, np.random.default_rng(0))[0]
    assert ep.step()
    ds = ep.decisions(ep.deciders())
    net = PatrolNet(cfg.architecture())
    for critic in (True, False):
        _, _, value = actor_fn(net, np.random.default_rng(1), torch.device("cpu"), critic)(ds)
        assert bool(np.all(value == 0)) is (not critic)

    for critic in (True, False):
        t = Trainer(_tiny(critic=critic), "/nonexistent")
        before = {k: v.clone() for k, v in t.net.critic.state_dict().items()}
        t.update()
        after = t.net.critic.state_dict()
        unchanged = all(torch.equal(v, after[k]) for k, v in before.items())
        assert unchanged is (not critic)


def test_agents_decide_in_one_wave_only_beyond_each_other_s_reach():
    """line:12, a network of 2 rounds (ego graphs of 3 hops): an agent whose node is
    within 4 hops of an earlier one's waits for it; farther ones decide together."""
    from types import SimpleNamespace

    from patrol_cli.sim.state import new_state
    from patrol_cli.strategies.neural.strategy import GNNState, waves

    _, view = _view("line:12")
    policy = SimpleNamespace(net=PatrolNet(Architecture(hidden=8, layers=2)))
    ss = GNNState(view, policy, True, np.ones(12), True, True, {})
    sim = new_state(12, np.array([0, 5, 9, 11, 4]))
    cut = [list(w) for w in waves(ss, sim, np.arange(5))]
    # 0 and 5 are 5 apart; 9 is 4 from 5: a new wave; 11 is 2 from 9; 4 is 5 from 9, 7 from 11.
    assert cut == [[0, 1], [2], [3, 4]]


def test_advantages_are_gae_with_each_step_s_own_discount():
    from patrol_cli.strategies.neural.rollout import Samples
    from patrol_cli.strategies.neural.training import advantages

    s = Samples()
    s.reward, s.gamma = [1.0, 2.0, 0.5], [0.5, 0.8, 0.9]
    s.value, s.next_value = [0.1, 0.2, 0.3], [0.2, 0.3, 0.7]
    s.done = [False, True, True]  # two agents: rows 0-1, then row 2
    s.action = [0, 0, 0]
    lmbda = 0.9
    d = [r + g * nv - v for r, g, nv, v in zip(s.reward, s.gamma, s.next_value, s.value,
                                                 strict=True)]  # fmt: skip
    expect = [d[0] + 0.5 * lmbda * d[1], d[1], d[2]]
    adv, target = advantages(s, lmbda)
    np.testing.assert_allclose(adv.numpy(), expect, rtol=1e-5)
    np.testing.assert_allclose(target.numpy(), np.add(expect, s.value), rtol=1e-5)


@pytest.mark.slow
def test_it_learns_on_tiny_maps():
    """From a random network, 40 updates bring the idleness down on rings and grids of 6-10."""
    from patrol_cli.strategies.neural.training import Trainer

    cfg = _tiny(updates=40, episodes=4, hidden=16, layers=2, epochs=4, lr=3e-3, seed=1)
    t = Trainer(cfg, "/nonexistent")
    rows = [t.update() for _ in range(cfg.updates)]
    first = np.mean([r["idleness_over_s"] for r in rows[:5]])
    last = np.mean([r["idleness_over_s"] for r in rows[-5:]])
    assert last < 0.75 * first, (first, last)


def test_runs_batched_side_by_side_give_the_serial_records(tmp_path, policy_file):
    import pandas as pd
    from typer.testing import CliRunner

    from patrol_cli.cli import app

    spec = tmp_path / "s.yaml"
    spec.write_text(
        "name: s\nmaps: [ring:7, grid:3x4]\nagents: [1, 3]\nseeds: [0, 1]\n"
        "eval: {cycles: 300, warmup: 20}\n"
        f"strategies: [{{name: gnn, policy: {policy_file}, greedy: false}}, random]\n"
    )
    frames = []
    for name, extra in (("serial", []), ("batched", ["--batch", "5"])):
        out = tmp_path / name
        result = CliRunner().invoke(app, ["eval", str(spec), "--out", str(out), *extra])
        assert result.exit_code == 0, result.output
        frames.append(pd.read_csv(out / "results.csv").sort_values("run_id"))
    keep = [c for c in frames[0].columns if not any(k in c for k in ("wall", "rss", "per_s"))]
    pd.testing.assert_frame_equal(frames[0][keep].reset_index(drop=True),
                                  frames[1][keep].reset_index(drop=True))  # fmt: skip


def test_messages_that_lose_nothing_are_the_ideal_world(policy_file):
    from patrol_cli.sim.world import parse_world

    g = load_map("map_a")
    params = GNN.make_params({"policy": str(policy_file), "greedy": False})
    full = parse_world({"communication": {"hops": 1000}})
    runs = [Simulation(g, GNN, 5, np.random.default_rng(4), params=params, world=w)
            for w in (full, None)]  # fmt: skip
    assert runs[0].state.belief.shape == (5, g.n_nodes)
    assert runs[0].run(1500) == runs[1].run(1500)
    # Every message lost: the agents decide on their own visits alone, and it shows.
    lost = parse_world({"communication": {"loss": 1.0}})
    deaf = Simulation(g, GNN, 5, np.random.default_rng(4), params=params, world=lost)
    ideal = Simulation(g, GNN, 5, np.random.default_rng(4), params=params)
    assert deaf.run(1500) != ideal.run(1500)


@pytest.mark.parametrize("name", ["grid:4x5", "map_a", "ring:9"])
def test_compiled_features_equal_their_twin(name):
    from patrol_cli.strategies.neural.features import node_features_py

    g, view = _view(name)
    rng = np.random.default_rng(7)
    for _ in range(5):
        r = int(rng.integers(1, 6))
        t = 50
        position = rng.integers(0, g.n_nodes, r)
        origin = rng.integers(0, g.n_nodes, r)
        depart_at = rng.integers(45, 51, r)
        arrive_at = np.where(rng.random(r) < 0.3, t, rng.integers(51, 60, r))
        args = (view, rng.integers(0, 51, g.n_nodes), t, position, origin, depart_at,
                arrive_at, r)  # fmt: skip
        np.testing.assert_array_equal(node_features(*args), node_features_py(*args))
        for in_turn in (False, True):
            np.testing.assert_array_equal(
                node_features(*args, None, in_turn), node_features_py(*args, None, in_turn)
            )


@pytest.mark.slow
def test_two_processes_train_one_network(tmp_path):
    """torch.distributed with 2 local processes: both play, gradients are averaged."""
    from patrol_cli.strategies.neural.training import train

    cfg = _tiny(processes=2, updates=2)
    policy = train(cfg, tmp_path / "two", progress=False)
    net, meta = load_policy(policy)
    assert meta["trained_updates"] == 2
    rows = (tmp_path / "two" / "curve.csv").read_text().splitlines()
    assert [r.split(",")[-1] for r in rows[1:]] == ["4", "4"]  # 2 episodes x 2 processes
    # Not the single process's network: the second process's episodes count.
    from patrol_cli.strategies.neural.training import Trainer

    one = Trainer(_tiny(updates=2), tmp_path / "one")
    one.run(progress=False)
    assert any(not torch.equal(v, one.net.state_dict()[k]) for k, v in net.state_dict().items())


def test_the_report_gives_the_goal_s_verdicts(tmp_path, policy_file):
    from typer.testing import CliRunner

    from patrol_cli.cli import app
    from patrol_cli.studies.neural import write_neural

    spec = tmp_path / "s.yaml"
    spec.write_text(
        "name: s\nmaps: [map_a]\nagents: [2, 5]\nseeds: [0, 1]\neval: {cycles: 400, warmup: 50}\n"
        f"strategies: [{{name: gnn, policy: {policy_file}}}, sc, hc, cr]\n"
    )
    out = tmp_path / "runs"
    result = CliRunner().invoke(app, ["eval", str(spec), "--out", str(out), "--batch", "4"])
    assert result.exit_code == 0, result.output
    train = tmp_path / "train"
    train.mkdir()
    (train / "curve.csv").write_text(
        "update,decisions,samples,seconds,decisions_per_s,idleness_over_s,reward,entropy,"
        "loss_objective,loss_critic,episodes\n1,10,9,1.0,10,2.0,0.1,0.9,0,0,2\n"
        "2,10,9,1.0,10,1.5,0.1,0.8,0,0,2\n"
    )
    path = write_neural({"ideal": out}, {"training": train}, policy_file, tmp_path,
                        tmp_path / "none", validation_maps=1)  # fmt: skip
    text = path.read_text()
    for needle in ("average at or below SC's in every cell:", "worst within 2x SC's",
                   "no run leaves a node unvisited", "| map_a | 2 |", "| map_a | 5 |",
                   "Held-out generated maps", "neural_curve.png"):  # fmt: skip
        assert needle in text, needle
    assert (tmp_path / "neural_curve.png").is_file()


def test_the_arm_rule_takes_the_lowest_median_and_breaks_ties_to_greedy_then_together():
    import pandas as pd

    from patrol_cli.studies.neural import ARMS, chosen_arm

    sc = [1.0, 1.0, 1.0]
    v = pd.DataFrame({"sc": sc, "gnn": [1.3, 1.2, 1.1], "gnn drawn": [1.0, 0.9, 1.1],
                      "gnn in turn": [0.95, 0.95, 2.0],
                      "gnn in turn drawn": [0.9, 0.9, 3.0]})  # fmt: skip
    assert chosen_arm(v) == "gnn in turn drawn"  # medians 1.2, 1.0, 0.95, 0.90
    v["gnn in turn"] = [0.905, 0.905, 2.0]  # within 0.01 of the best: greedy wins the tie
    assert chosen_arm(v) == "gnn in turn"
    v["gnn"] = [0.9, 0.9, 0.9]  # greedy and together, tied at the best
    assert chosen_arm(v) == "gnn"
    assert set(ARMS) == {"gnn", "gnn drawn", "gnn in turn", "gnn in turn drawn"}


def test_the_policy_rule_takes_the_stage_with_the_lower_chosen_arm_first_on_ties():
    import pandas as pd

    from patrol_cli.studies.neural import committed_stage

    def table(arm_ratio):
        other = [2.0, 2.0]
        return pd.DataFrame({"sc": [1.0, 1.0], "gnn": arm_ratio, "gnn drawn": other,
                             "gnn in turn": other, "gnn in turn drawn": other})  # fmt: skip

    assert committed_stage({"first": table([1.2, 1.2]), "second": table([1.1, 1.1])}) == "second"
    assert committed_stage({"first": table([1.105, 1.105]), "second": table([1.1, 1.1])}) == "first"
    assert committed_stage({"first": table([1.0, 1.0]), "second": table([1.1, 1.1])}) == "first"
