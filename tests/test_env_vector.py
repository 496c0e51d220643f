"""The batched environment: env b of a batch is a PatrolEnv with env b's seed, step for step.

The single environments compared against use the ``reference`` backend (the
Python step around ``stepping.next_cycle``, drawing from numpy's own generator),
so the batch's compiled step, its emulated PCG64 and its auto-reset are all
checked against an independent path.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import by_family
from gymnasium.vector import VectorEnv

from patrol_cli import strategies
from patrol_cli.env import parallel_env, vector_env
from patrol_cli.env.policies import vector_policy
from patrol_cli.errors import PatrolError
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation, pcg64

MODES = ["bbla", "gbla", "full"]
REWARDS = ["selfish", "wonderful_life", "team"]
# gnn needs the neural extra and a policy file: tests/test_neural.py covers it.
NON_LEARNERS = sorted(n for n, s in strategies.REGISTRY.items() if not s.learner and n != "gnn")


# -- the generator ---------------------------------------------------------------------------


@pytest.mark.parametrize("twin", ["compiled", "python"])
def test_pcg64_rows_draw_what_numpy_draws(twin):
    random, permutation = (
        (pcg64.random, pcg64.permutation) if twin == "compiled"
        else (pcg64.random_py, pcg64.permutation_py)
    )  # fmt: skip
    for seed in (0, 1, 2**63 + 5):
        rng = np.random.default_rng(seed)
        row = np.zeros(pcg64.STATE, np.uint64)
        pcg64.to_row(rng, row)
        assert [random(row) for _ in range(200)] == rng.random(200).tolist()
        # permutations draw 32-bit halves: an odd number of them leaves one buffered
        for n in (50, 7, 1, 3):
            assert permutation(row, n).tolist() == rng.permutation(n).tolist()
        assert random(row) == rng.random()
        assert pcg64.to_generator(row).random() == rng.random()


def test_pcg64_needs_a_pcg64_generator():
    with pytest.raises(TypeError, match="PCG64"):
        pcg64.to_row(np.random.Generator(np.random.MT19937(0)), np.zeros(6, np.uint64))


# -- env b == a single env with env b's seed ---------------------------------------------------


def _random_actions(mask, rng):
    degree = mask[:, :, :-1].sum(axis=2)
    return np.minimum((rng.random(degree.shape) * degree).astype(np.int64), degree - 1).clip(0)


def _assert_env_equal(single, out, venv_out, b, step):
    observations, infos = out[0], out[-1]
    vobs, vinfos = venv_out[0], venv_out[-1]
    for k, name in enumerate(single.possible_agents):
        where = f"step {step}, env {b}, {name}"
        for key in ("observation", "action_mask"):
            mine, theirs = vobs[key][b, k], observations[name][key]
            assert mine.dtype == theirs.dtype and np.array_equal(mine, theirs), f"{where} {key}"
        for key in ("cycle", "average_idleness", "worst_idleness", "graph_idleness"):
            assert vinfos[key][b] == infos[name][key], f"{where} {key}"
        for key in ("deciding", "duration"):
            assert vinfos[key][b, k] == infos[name][key], f"{where} {key}"
        if len(out) == 5:  # a step (a reset has no rewards)
            assert venv_out[1][b, k] == out[1][name], f"{where} reward"
            assert venv_out[3][b, k] == out[3][name], f"{where} truncation"
            assert not venv_out[2][b, k]
        elif len(venv_out) == 5:  # the batch's auto-reset step
            assert venv_out[1][b, k] == 0.0 and not venv_out[3][b, k], f"{where} reset step"


@pytest.mark.parametrize("reward", REWARDS)
@pytest.mark.parametrize("observation", MODES)
def test_env_b_of_a_batch_is_a_single_env_with_its_seed(observation, reward):
    # Short episodes: every env auto-resets a few times within the 600 steps.
    _compare_batch(map="map_b", agents=7, observation=observation, reward=reward, max_cycles=250)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(
            map="map_a",
            agents=5,
            reward="wonderful_life",
            gamma=0.9,
            wlu_penalty=0.5,
            start="same",
            weights="unit",
        ),
        dict(map="ring:9", agents=3, reward="team", gamma=0.8, start=["0", "4", "5"]),
        dict(
            map="map_a",
            agents=4,
            world={
                "speeds": [1.0, 0.7],
                "resolution": 2,
                "noise": {"dist": "lognormal", "cv": 0.3},
                "dwell": 1,
                "interference": {"distance": 2, "stop": 2, "refractory": 4},
            },
        ),
    ],
)
def test_batch_discounted_and_other_starts(kwargs):
    _compare_batch(observation="gbla", max_cycles=120, **kwargs)


def _compare_batch(**kwargs):
    n = 3
    venv = vector_env(num_envs=n, seed=2026, **kwargs)
    singles = [parallel_env(backend="reference", **kwargs) for _ in range(n)]
    venv_out = venv.reset()
    outs = [
        env.reset(options={"rng": np.random.default_rng(venv.env_seed(b))})
        for b, env in enumerate(singles)
    ]
    picker = np.random.default_rng(0)
    resets = 0
    for step in range(600):
        for b, env in enumerate(singles):
            _assert_env_equal(env, outs[b], venv_out, b, step)
        actions = _random_actions(venv_out[0]["action_mask"], picker)
        for b, env in enumerate(singles):
            if env.agents:
                outs[b] = env.step(
                    {name: int(actions[b, k]) for k, name in enumerate(env.possible_agents)}
                )
            else:  # NEXT_STEP autoreset: the batch resets env b now, its generator runs on
                outs[b] = env.reset()
                resets += 1
        venv_out = venv.step(actions)
    assert resets >= 2 * n


def test_batch_seeds_lists_and_reseeding():
    kwargs = dict(map="map_a", agents=4, observation="gbla", max_cycles=400)
    venv = vector_env(num_envs=2, **kwargs)
    obs, _ = venv.reset(seed=[11, 12])
    first = obs["observation"].copy()
    single = parallel_env(**kwargs)
    for b, seed in enumerate((11, 12)):
        single_obs, _ = single.reset(seed=seed)
        assert np.array_equal(first[b], np.stack([o["observation"] for o in single_obs.values()]))
    for _ in range(30):
        venv.step(np.zeros((2, 4), np.int64).clip(0))
    assert np.array_equal(venv.reset(seed=[11, 12])[0]["observation"], first)
    a = vector_env(num_envs=3, seed=5, **kwargs).reset()[0]["observation"]
    b = vector_env(num_envs=3, **kwargs).reset(seed=5)[0]["observation"]
    assert np.array_equal(a, b) and not np.array_equal(a[0], a[1])


@pytest.mark.parametrize("map_name", ["map_b", "map_a"])
def test_kernel_backend_equals_reference_backend(map_name):
    # The single env's compiled step against its Python one, team reward, discounted.
    envs = [parallel_env(map=map_name, agents=9, observation=obs, reward="team", gamma=0.9,
                         backend=backend, max_cycles=300)
            for obs in MODES for backend in ("kernel", "reference")]  # fmt: skip
    for kernel, reference in zip(envs[::2], envs[1::2], strict=True):
        outs = [kernel.reset(seed=4), reference.reset(seed=4)]
        pickers = [np.random.default_rng(3), np.random.default_rng(3)]
        while reference.agents:
            assert repr(outs[0]) == repr(outs[1])
            outs = [
                env.step({a: int(np.flatnonzero(o[0][a]["action_mask"])[
                    int(p.random() * np.count_nonzero(o[0][a]["action_mask"]))])
                    for a in env.agents})
                for env, o, p in zip((kernel, reference), outs, pickers, strict=True)
            ]  # fmt: skip
        assert repr(outs[0]) == repr(outs[1]) and not kernel.agents
        assert kernel.metrics() == reference.metrics()
        assert kernel.np_random.random() == reference.np_random.random()


# -- a batch driven by a strategy == the simulation --------------------------------------------


@pytest.mark.parametrize(
    ("map_name", "weights", "agents", "start"),
    [
        pytest.param("map_b", "real", 10, "random", marks=pytest.mark.slow),
        ("grid:3x3", "unit", 4, "same"),  # same-cycle arrivals at one node, many ties
    ],
)
@pytest.mark.parametrize("name", by_family(NON_LEARNERS))
def test_batch_driven_by_a_strategy_equals_the_simulation(map_name, weights, agents, start, name):
    cycles, n = 1500, 3
    venv = vector_env(
        map=map_name,
        agents=agents,
        weights=weights,
        start=start,
        num_envs=n,
        max_cycles=cycles,
        seed=77,
    )
    policy = vector_policy(venv, name)
    venv.reset()
    finished: dict[int, object] = {}
    while len(finished) < n:
        _, _, _, truncations, infos = venv.step(policy.actions())
        for b in np.flatnonzero(truncations[:, 0]).tolist():
            finished.setdefault(b, (venv.metrics(b), float(infos["average_idleness"][b])))
    for b in range(n):
        expected = Simulation(
            load_map(map_name),
            strategies.get(name),
            agents,
            np.random.default_rng(venv.env_seed(b)),
            weights=weights,
            start=start,
        ).run(cycles)
        metrics, average = finished[b]
        assert metrics == expected
        assert average == expected.average_idleness


# -- API ---------------------------------------------------------------------------------------


def test_spaces_and_outputs_are_batched():
    venv = vector_env(map="map_b", agents=5, num_envs=4, observation="gbla", max_cycles=100, seed=0)
    assert isinstance(venv, VectorEnv)
    assert venv.metadata["autoreset_mode"].value == "NextStep"
    obs, infos = venv.reset()
    assert venv.observation_space.contains(obs)
    assert obs["observation"].shape == (4, 5, 5) and obs["action_mask"].shape == (4, 5, 6)
    assert venv.single_observation_space["observation"].shape == (5, 5)
    assert venv.action_space.shape == (4, 5)
    obs2, rewards, terminations, truncations, infos = venv.step(np.zeros((4, 5), np.int64))
    assert obs2["observation"] is obs["observation"]  # the env's own buffers, no copies
    assert rewards.shape == terminations.shape == truncations.shape == (4, 5)
    assert rewards.dtype == np.float64 and truncations.dtype == bool
    assert {k: v.shape for k, v in infos.items()} == {
        "cycle": (4,), "average_idleness": (4,), "worst_idleness": (4,),
        "graph_idleness": (4,), "deciding": (4, 5), "duration": (4, 5), "episodes": (4,),
        "final_average_idleness": (4,), "final_worst_idleness": (4,),
    }  # fmt: skip
    assert np.isnan(infos["final_average_idleness"]).all() and not infos["episodes"].any()
    copying = vector_env(map="map_b", agents=5, num_envs=4, max_cycles=100, seed=0, copy=True)
    first, _ = copying.reset()
    again, *_ = copying.step(np.zeros((4, 5), np.int64))
    assert first["observation"] is not again["observation"]


def test_truncation_keeps_the_final_metrics_then_resets():
    venv = vector_env(
        map="ring:6",
        agents=2,
        num_envs=2,
        weights="unit",
        observation="bbla",
        max_cycles=10,
        seed=1,
    )
    venv.reset()
    steps = 0
    while True:  # unit ring, every agent decides every cycle: 10 steps to cycle 10
        _, rewards, _, truncations, infos = venv.step(np.zeros((2, 2), np.int64))
        steps += 1
        if truncations.any():
            break
    assert steps == 10 and truncations.all() and (infos["cycle"] == 10).all()
    final = infos["average_idleness"].copy()
    assert np.array_equal(final, [venv.metrics(b).average_idleness for b in range(2)])
    worst = infos["worst_idleness"].copy()
    assert np.array_equal(infos["final_average_idleness"], final)
    _, rewards, _, truncations, infos = venv.step(np.full((2, 2), 99))  # ignored: resetting
    assert (infos["cycle"] == 0).all() and not truncations.any() and not rewards.any()
    assert np.array_equal(infos["final_average_idleness"], final)  # kept across the reset
    assert np.array_equal(infos["final_worst_idleness"], worst)
    assert (infos["episodes"] == 1).all()


def test_illegal_actions_move_nothing():
    venv = vector_env(map="ring:6", agents=2, num_envs=3, observation="bbla", max_cycles=50, seed=0)
    venv.reset()
    before = venv.state.position.copy()
    actions = np.zeros((3, 2), np.int64)
    actions[2, 1] = 2  # a ring node has two out-edges: 0 and 1
    with pytest.raises(ValueError, match="environment 2, agent_1: action 2 is not legal"):
        venv.step(actions)
    assert np.array_equal(venv.state.position, before)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((2, 2), np.int64))


def test_bad_arguments_are_user_errors():
    with pytest.raises(PatrolError, match="num_envs"):
        vector_env(map="ring:5", num_envs=0)
    with pytest.raises(PatrolError, match="observation"):
        vector_env(map="ring:5", observation="pixels")


def test_events_are_refused_by_name():
    with pytest.raises(PatrolError, match="vector_env: events are not supported"):
        vector_env(map="ring:4", agents=1, num_envs=1, events=[{"at": 5, "remove_agents": 1}])
