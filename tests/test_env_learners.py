"""Saved learners in the environment: sequential decisions, == ``patrol eval --policy``."""

from __future__ import annotations

import json

import pytest
import yaml
from pettingzoo.test import parallel_api_test
from typer.testing import CliRunner

from patrol_cli.cli import app
from patrol_cli.env import SequentialDecisions, parallel_env
from patrol_cli.env.policies import LearnerPolicy, policy
from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import load_spec
from patrol_cli.experiment.tasks import expand
from patrol_cli.maps import load_map

CYCLES = 3000  # evaluation cycles of every run below
ARMS = [
    ("bbla", {}),
    ("gbla", {}),
    ("gbla", {"coordination": "avoid_announced"}),
]


def _spec(name: str, learning: dict) -> dict:
    return {
        "name": "envpol", "maps": ["map_b"], "weights": "real",
        "strategies": [{"name": name}], "agents": [5], "seeds": [3],
        "train": {"cycles": 30_000, "log_every": 10_000, "checkpoint_every": 30_000},
        "eval": {"cycles": CYCLES, "warmup": 0}, "learning": learning,
    }  # fmt: skip


@pytest.fixture(scope="module", params=ARMS, ids=lambda arm: "-".join([arm[0], *arm[1].values()]))
def trained(request, tmp_path_factory):
    """A trained run (patrol train) and its evaluation with patrol eval --policy."""
    name, learning = request.param
    tmp = tmp_path_factory.mktemp(name)
    path = tmp / "spec.yaml"
    path.write_text(yaml.safe_dump(_spec(name, learning)))
    res = CliRunner().invoke(app, ["train", str(path), "--out", str(tmp / "train")])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(
        app, ["eval", str(path), "--out", str(tmp / "eval"), "--policy", str(tmp / "train")]
    )
    assert res.exit_code == 0, res.output
    (task,) = expand(load_spec(path))
    row = json.loads((tmp / "eval" / task.run_id / "metrics.json").read_text())
    return name, task, tmp / "train" / task.run_id, row


def _drive(env, pol, rng):
    """Run an episode: its metrics, and how many decisions saw a target of their own cycle."""
    observations, _ = env.reset(options={"rng": rng})
    seen, t, at_start = 0, None, {}
    while env.agents:
        if env.unwrapped.t != t:  # a new cycle: the features before anyone decided
            t = env.unwrapped.t
            at_start = {a: int(o["observation"][4]) for a, o in observations.items()}
        for name in env.deciding_agents:
            seen += int(observations[name]["observation"][4]) != at_start[name]
        observations, *_ = env.step(pol.actions(observations))
    return env.unwrapped.metrics(), seen


def test_saved_policy_through_the_env_equals_patrol_eval_policy(trained):
    name, task, run_dir, row = trained
    env = parallel_env(
        map="map_b", agents=5, observation="gbla", max_cycles=CYCLES, decisions="sequential"
    )
    metrics, _ = _drive(env, policy(env, str(run_dir)), task.rng())
    assert metrics.as_dict().items() <= row.items()


def test_saved_policy_read_into_compact_tables_plays_the_same(trained, monkeypatch):
    # Loaded into the compact storage (only the visited states, in the pool's order of
    # first use), the tables are read through the state layout: the same game as
    # patrol eval --policy, which used the full layout.
    from patrol_cli.strategies import learners

    name, task, run_dir, row = trained
    monkeypatch.setattr(learners.layout, "COMPACT_ABOVE", -1)
    monkeypatch.setattr(learners.layout, "DIRECT_AGENT_MAX", -1)
    env = parallel_env(
        map="map_b", agents=5, observation="gbla", max_cycles=CYCLES, decisions="sequential"
    )
    pol = policy(env, str(run_dir))
    assert pol.ss.compact
    metrics, _ = _drive(env, pol, task.rng())
    assert metrics.as_dict().items() <= row.items()


def test_plain_env_hides_same_cycle_intentions_from_gbla(trained):
    # The deviation sequential decisions remove. On the plain env the agents deciding in
    # one cycle do not see each other's targets: BBLA, which does not read them, plays
    # patrol eval's game there too; GBLA another one.
    name, task, run_dir, row = trained
    sequential = parallel_env(
        map="map_b", agents=5, observation="gbla", max_cycles=CYCLES, decisions="sequential"
    )
    _, seen = _drive(sequential, policy(sequential, str(run_dir)), task.rng())
    plain = parallel_env(map="map_b", agents=5, observation="gbla", max_cycles=CYCLES)
    metrics, _ = _drive(plain, policy(plain, str(run_dir)), task.rng())
    print(
        f"{name}: {seen} decisions saw a target announced earlier in their cycle; plain env "
        f"average idleness {metrics.average_idleness:.4f}, eval {row['average_idleness']:.4f}"
    )
    assert seen > 0
    assert (metrics.average_idleness == row["average_idleness"]) == (name == "bbla")


def test_later_deciders_see_the_targets_announced_before_them(write_map):
    # a - b - c; both agents start on b and decide at cycle 0, one after the other.
    graph = load_map(write_map("abc", [("a", "b", 1.0), ("b", "c", 2.0)]))
    env = parallel_env(
        map=graph,
        agents=2,
        observation="gbla",
        start=["b", "b"],
        max_cycles=20,
        decisions="sequential",
    )
    obs, infos = env.reset(seed=0)
    first, second = env.unwrapped.deciding_agents
    assert env.deciding_agents == [first] and infos[first]["deciding"]
    assert obs[first]["action_mask"].tolist() == [1, 1, 0]
    assert obs[second]["action_mask"].tolist() == [0, 0, 1]  # waits its turn
    assert obs[second]["observation"][4] == 0
    obs, rewards, _, _, infos = env.step({first: 1, second: 1})  # first heads for c
    assert env.unwrapped.t == 0 and env.deciding_agents == [second]
    assert rewards == {first: 0.0, second: 0.0}
    assert obs[second]["action_mask"].tolist() == [1, 1, 0]
    assert obs[second]["observation"].tolist() == [1, 2, 0, 0, 0b10]  # c announced
    assert obs[first]["action_mask"].tolist() == [0, 0, 1]
    with pytest.raises(ValueError, match="not legal"):
        env.step({second: 2})
    obs, *_ = env.step({second: 0})  # to a: the cycle's decisions go to the env at once
    assert env.unwrapped.t == 1 and env.deciding_agents == [second]  # reached a
    assert obs[second]["observation"].tolist() == [0, 0, 0, 0, 0]


@pytest.mark.filterwarnings("ignore:Observation is not a NumPy array:UserWarning")
@pytest.mark.filterwarnings("ignore:Observation numpy array is all zeros:UserWarning")
@pytest.mark.filterwarnings("ignore:Observation space for each agent probably should be")
@pytest.mark.parametrize("observation", ["bbla", "gbla", "full"])
def test_sequential_decisions_pass_the_parallel_api_test(observation):
    env = parallel_env(map="map_a", agents=6, observation=observation, decisions="sequential")
    assert isinstance(env, SequentialDecisions)
    parallel_api_test(env, num_cycles=500)


def test_full_observations_carry_earlier_targets(write_map):
    graph = load_map(write_map("abc", [("a", "b", 1.0), ("b", "c", 2.0)]))
    env = parallel_env(
        map=graph,
        agents=2,
        observation="full",
        start=["b", "b"],
        max_cycles=20,
        decisions="sequential",
    )
    obs, _ = env.reset(seed=0)
    first, second = env.unwrapped.deciding_agents
    f, s = int(first[-1]), int(second[-1])
    obs, *_ = env.step({first: 1})  # c is node 2
    row = obs[second]["observation"]  # idleness (3), positions (2), targets (2) from s on
    assert row[3 + 2 + (f - s) % 2] == 2.0 and row[3 + 2] == 1.0


def test_bad_runs_and_envs_are_user_errors(trained, tmp_path):
    name, task, run_dir, _ = trained
    with pytest.raises(PatrolError, match="no run spec"):
        LearnerPolicy(parallel_env(map="map_b", agents=5), tmp_path)
    with pytest.raises(PatrolError, match="agents: trained with 5"):
        policy(parallel_env(map="map_b", agents=4), str(run_dir))
    with pytest.raises(PatrolError, match="map: trained on map_b"):
        policy(parallel_env(map="map_a", agents=5), str(run_dir))
    with pytest.raises(PatrolError, match="map: trained on map_b"):
        policy(parallel_env(map="map_b", agents=5, weights="unit"), str(run_dir))
    with pytest.raises(
        PatrolError, match="reads gbla observations" if name == "gbla" else "reads bbla or gbla"
    ):
        policy(parallel_env(map="map_b", agents=5, observation="full"), str(run_dir))


@pytest.mark.slow
def test_a_policy_trained_in_a_world_drives_the_env_in_that_world(tmp_path):
    # Trained at 2 cycles per unit, evaluated by patrol eval --policy and in the env of
    # the same world: the same run. An env of the ideal world is refused, naming both.
    spec = {**_spec("bbla", {}), "train": {"cycles": 20_000, "log_every": 10_000},
            "world": {"resolution": 2}}  # fmt: skip
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    for cmd, out, extra in (("train", "train", []), ("eval", "eval", ["--policy"])):
        args = [cmd, str(path), "--out", str(tmp_path / out)]
        res = CliRunner().invoke(app, args + extra + ([str(tmp_path / "train")] if extra else []))
        assert res.exit_code == 0, res.output
    (task,) = expand(load_spec(path))
    row = json.loads((tmp_path / "eval" / task.run_id / "metrics.json").read_text())
    run_dir = str(tmp_path / "train" / task.run_id)
    env = parallel_env(
        map="map_b", agents=5, observation="gbla", max_cycles=CYCLES,
        decisions="sequential", world={"resolution": 2},
    )  # fmt: skip
    metrics, _ = _drive(env, policy(env, run_dir), task.rng())
    assert metrics.as_dict().items() <= row.items()
    ideal = parallel_env(map="map_b", agents=5, observation="gbla", max_cycles=CYCLES)
    with pytest.raises(
        PatrolError, match=r'world ideal\{"resolution":2.0\}\); .* in world ideal differs'
    ):
        policy(ideal, run_dir)
