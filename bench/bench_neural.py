"""Benchmark gnn's evaluation: decisions per second, one run alone and runs batched.

The committed policy (or ``--policy``) on Map B with 10 agents: one run alone, then
``B`` runs side by side in threads whose decisions share forward passes
(:mod:`patrol_cli.strategies.neural.batched`, what ``patrol eval --batch B`` does), then
one run alone again (machines drift: the two serial figures bracket the batched one).
One torch thread. Prints one JSON object per case. Run with ``make bench`` (skipped
without the neural extra).
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation


def _one(graph, params, agents: int, cycles: int, seed: int) -> int:
    s = strategies.get("gnn")
    return (
        Simulation(graph, s, agents, np.random.default_rng(seed), params=params)
        .run(cycles)
        .decisions
    )


def main() -> None:
    """Print the serial and batched decisions per second."""
    try:
        import torch  # noqa: F401
    except ModuleNotFoundError:
        print(json.dumps({"bench": "neural", "skipped": "no torch (make install-neural)"}))
        return
    from patrol_cli.strategies.neural.batched import STATS, batching, run_in_batch

    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", default=None)
    ap.add_argument("--batch", type=int, default=25)
    ap.add_argument("--cycles", type=int, default=2000)
    args = ap.parse_args()
    graph = load_map("map_b")
    s = strategies.get("gnn")
    params = s.make_params({"policy": args.policy} if args.policy else {})
    _one(graph, params, 10, 50, 0)  # compile and load
    rows = []
    for case in ("serial", "batched", "serial"):
        t0 = time.perf_counter()
        if case == "serial":
            decisions = _one(graph, params, 10, args.cycles, 0)
        else:
            with batching(), ThreadPoolExecutor(args.batch) as pool:
                futures = [
                    pool.submit(run_in_batch, _one, graph, params, 10, args.cycles, seed)
                    for seed in range(args.batch)
                ]
                decisions = sum(f.result() for f in futures)
        wall = time.perf_counter() - t0
        row = {"bench": "neural", "case": case, "map": "map_b", "agents": 10,
               "cycles": args.cycles, "runs": 1 if case == "serial" else args.batch,
               "decisions": int(decisions), "wall_s": round(wall, 3),
               "decisions_per_s": round(decisions / wall)}  # fmt: skip
        if case == "batched":
            row["forward_passes"] = STATS.get("passes")
        rows.append(row)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
