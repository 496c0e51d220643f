"""Benchmark the environments: agent decisions/s with uniformly random valid actions.

Map B, real weights, 25 agents, GBLA observations, one process. The caller draws
the random legal actions in numpy inside the timed loop, as a learner's rollout
would:

* ``vector_env`` (B = 256): one ``rng.random((B, agents))`` scaled by each
  agent's number of legal out-edges, counted from the action masks (a float
  product with ``[1, ..., 1, 0]``: numpy reduces a short int8 axis slowly);
* ``parallel_env``: for every live agent, its mask; the no-op for agents in
  transit, a uniform legal out-edge for deciding agents.

An agent decision is one deciding agent's action taken by the environment.
Best of three (the machine is shared); the first pass warms numba's cache.
Rates are per wall second and, less sensitive to a loaded machine, per CPU
second of this process.
Target: >= 1 M decisions/s (vector_env), >= 40,000 (parallel_env).

    python bench/bench_env.py [--steps N]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

TARGET = {"vector_env": 1e6, "parallel_env": 4e4}


def bench_vector(num_envs: int, steps: int) -> dict:
    from patrol_cli.env import vector_env

    venv = vector_env(
        map="map_b", agents=25, num_envs=num_envs, observation="gbla", max_cycles=23_000, seed=0
    )
    rng = np.random.default_rng(1)
    out_edges = np.ones(venv.max_degree + 1, np.float32)
    out_edges[venv.noop] = 0.0  # the no-op is not an out-edge
    best = best_cpu = float("inf")
    decisions = 0
    for round_ in range(4):
        observations, infos = venv.reset(seed=round_)
        decisions = 0
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(steps):
            degree = observations["action_mask"].astype(np.float32) @ out_edges
            actions = (rng.random(degree.shape) * degree).astype(np.int64)
            decisions += int(np.count_nonzero(infos["deciding"]))
            observations, rewards, terminations, truncations, infos = venv.step(actions)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if round_:
            best, best_cpu = min(best, wall), min(best_cpu, cpu)
    assert np.isfinite(rewards).all()
    return {
        "env": "vector_env",
        "num_envs": num_envs,
        "steps": steps,
        "wall_s": round(best, 4),
        "cpu_s": round(best_cpu, 4),
        "decisions": decisions,
        "decisions_per_s": round(decisions / best),
        "decisions_per_cpu_s": round(decisions / best_cpu),
        "env_steps_per_s": round(steps * num_envs / best),
    }


def bench_parallel(steps: int) -> dict:
    from patrol_cli.env import parallel_env

    env = parallel_env(map="map_b", agents=25, observation="gbla", max_cycles=23_000)
    rng = np.random.default_rng(1)
    noop = env.noop
    best = best_cpu = float("inf")
    decisions = 0
    for round_ in range(4):
        observations, infos = env.reset(seed=round_)
        decisions = 0
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(steps):
            actions = {}
            for agent, obs in observations.items():
                mask = obs["action_mask"]
                if mask[noop]:
                    actions[agent] = noop
                else:
                    legal = np.flatnonzero(mask)
                    actions[agent] = int(legal[int(rng.random() * legal.size)])
                    decisions += 1
            observations, rewards, terminations, truncations, infos = env.step(actions)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if round_:
            best, best_cpu = min(best, wall), min(best_cpu, cpu)
    return {
        "env": "parallel_env",
        "num_envs": 1,
        "steps": steps,
        "wall_s": round(best, 4),
        "cpu_s": round(best_cpu, 4),
        "decisions": decisions,
        "decisions_per_s": round(decisions / best),
        "decisions_per_cpu_s": round(decisions / best_cpu),
        "env_steps_per_s": round(steps / best),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per pass")
    args = parser.parse_args()
    rows = [bench_vector(256, args.steps), bench_parallel(5 * args.steps)]
    for row in rows:
        print(json.dumps(row), flush=True)
    print(
        f"\n{'env':13} {'B':>4} {'env steps/s':>12} {'decisions/s':>12} "
        f"{'per CPU s':>12} {'target':>10}"
    )
    for r in rows:
        ok = "ok" if r["decisions_per_s"] >= TARGET[r["env"]] else "MISSED"
        print(
            f"{r['env']:13} {r['num_envs']:4d} {r['env_steps_per_s']:12,d} "
            f"{r['decisions_per_s']:12,d} {r['decisions_per_cpu_s']:12,d} "
            f"{TARGET[r['env']]:10,.0f} {ok}"
        )


if __name__ == "__main__":
    main()
