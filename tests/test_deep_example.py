"""The deep-MARL example (``examples/deep_marl.py``): its adapter and a short run.

Skipped unless the ``deep`` extra (torch, skrl) is installed.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("skrl")

import torch  # noqa: E402  (after the skips)

from patrol_cli.env import parallel_env, vector_env  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "deep_marl.py"


@pytest.fixture(scope="module")
def deep():
    spec = importlib.util.spec_from_file_location("deep_marl", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules["deep_marl"] = module
    spec.loader.exec_module(module)
    return module


def test_encoder_is_one_hot_features_bits_and_mask(deep):
    enc = deep.Encoder(n_nodes=4, max_degree=3, intentions=True)
    x = enc(np.array([2, 3, 1, 0, 0b101]), np.array([1, 1, 0, 0], np.int8))
    #        node 2     came 3 (none)  hi 1     lo 0     bits 1,0,1  mask
    assert x.tolist() == [0, 0, 1, 0, 0, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 0, 1, 1, 1, 0, 0]
    assert enc.size == 4 + 4 + 3 + 3 + 3 + 4


def test_adapter_steps_the_batch_as_the_single_envs(deep):
    # Random legal actions through the adapter: patrol b of the batch plays the episodes a
    # parallel_env with its seed plays with the same actions, across the auto-reset.
    venv = vector_env(map="map_b", agents=3, num_envs=2, observation="gbla", max_cycles=150, seed=4)
    env = deep.SkrlVectorEnv(venv, seed=4, reward_scale=2.0)
    singles = [
        parallel_env(map="map_b", agents=3, observation="gbla", max_cycles=150) for _ in range(2)
    ]
    single_obs = [
        s.reset(options={"rng": np.random.default_rng(venv.env_seed(b, 4))})[0]
        for b, s in enumerate(singles)
    ]
    obs, _ = env.reset()
    assert env.reset()[0] is obs  # a batch resets itself: later resets change nothing
    picker = np.random.default_rng(0)
    ended = [False, False]
    resets = 0
    for step in range(120):
        for b in range(2):
            for name, o in single_obs[b].items():
                expected = env.encoder(o["observation"], o["action_mask"])
                assert obs[name][b].tolist() == expected.tolist(), (step, b, name)
        picks = {
            name: [
                int(picker.choice(np.flatnonzero(single_obs[b][name]["action_mask"])))
                for b in range(2)
            ]
            for name in env.possible_agents
        }
        obs, rewards, _, truncated, _ = env.step(
            {name: torch.tensor(p).reshape(2, 1) for name, p in picks.items()}
        )
        for b, s in enumerate(singles):
            if ended[b]:  # this step reset patrol b: its actions were ignored
                single_obs[b], _ = s.reset()
                r, trunc = (
                    dict.fromkeys(s.possible_agents, 0.0),
                    dict.fromkeys(s.possible_agents, False),
                )
                ended[b], resets = False, resets + 1
            else:
                single_obs[b], r, _, trunc, _ = s.step({name: picks[name][b] for name in s.agents})
                ended[b] = not s.agents
            for name in s.possible_agents:
                assert float(rewards[name][b, 0]) == pytest.approx(2.0 * r[name]), (step, b)
                assert bool(truncated[name][b, 0]) == trunc[name], (step, b)
    assert resets >= 2  # both patrols went through an auto-reset
    assert env.decisions > 0
    assert env.observation_space("agent_0").shape == (env.encoder.size,)
    assert env.action_space("agent_0").n == venv.max_degree + 1


def test_a_short_training_run_prints_patrol_eval_columns(deep, capsys):
    assert (
        deep.main(
            [
                "--agents",
                "3",
                "--envs",
                "4",
                "--timesteps",
                "64",
                "--rollouts",
                "16",
                "--max-cycles",
                "200",
                "--eval-seeds",
                "0",
                "--eval-cycles",
                "300",
                "--eval-warmup",
                "50",
                "--threads",
                "1",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "agent decisions" in out
    assert "ippo" in out and "norm. average" in out and "map_b" in out
