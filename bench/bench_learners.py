"""Benchmark BBLA and GBLA training: wall time, agent-decisions/s and peak RSS, one core.

The paper's scale (§5.2): 25 agents on Map B, 6 million training cycles, with unit
and with real weights; Conscientious Reactive on the same map is the reference in
the same run, and so are the options beyond the paper (alone and as the ``beyond`` preset),
which should stay within 1.5x of the plain learner's decisions/s. Each case runs in
its own process, so its peak RSS is its own; the numba cache is warmed by a short run
first, not timed. GBLA on Map A with 25 agents (the largest table of the paper's
runs, stored compact) runs 1 M cycles. Prints the machine, one JSON object per case,
then a table. Targets: BBLA >= 16 M decisions/s and GBLA >= 12 M with
unit weights, >= 12 M and >= 9 M with real weights; GBLA on Map A >= 6 M; peak RSS
<= 300 MB. ``--repeat 3`` runs every case three times and keeps the best.

Then the yardstick: ``patrol train`` (the whole process) of BBLA and GBLA on a 5x10
grid with unit weights, 25 agents, 6 M cycles, run alternately with a hand-written
numba loop doing the same learning (``../shared/bench/reference_learner.py`` beside
the checkout, skipped when it is not there), and the ratio of their wall times
(>= 1: ``patrol train`` as fast). ``train_wall_s`` is the training alone; the rest of
the process is start-up, evaluation and the files.

    python bench/bench_learners.py [--cycles N] [--repeat K] [--only 0,4] [--yardstick-only]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from patrol_cli import machine as machine_info

#: (strategy, map, weights, agents[, params])
CASES = [
    ("bbla", "map_b", "unit", 25),
    ("bbla", "map_b", "real", 25),
    ("gbla", "map_b", "unit", 25),
    ("gbla", "map_b", "real", 25),
    ("gbla", "map_a", "real", 25, None, 1_000_000),
    ("cr", "map_b", "unit", 25),
    ("cr", "map_b", "real", 25),
    # the options beyond the paper: each alone, then the preset (real weights, the study's setting)
    ("bbla", "map_b", "real", 25, {"objective": "average"}),
    ("bbla", "map_b", "real", 25, {"state": "levels", "levels": 3}),
    ("bbla", "map_b", "real", 25, {"coordination": "avoid_announced"}),
    ("gbla", "map_b", "real", 25, {"objective": "average"}),
    ("gbla", "map_b", "real", 25, {"state": "levels", "levels": 2}),
    ("gbla", "map_b", "real", 25, {"coordination": "avoid_announced"}),
    ("bbla", "map_b", "real", 25, {"preset": "beyond"}),
    ("gbla", "map_b", "real", 25, {"preset": "beyond"}),
    # the merged (stage-2) arm of the screen of beyond's neighbours (docs/beyond-notes.md)
    ("bbla", "map_b", "real", 25, {"preset": "beyond", "epsilon": 0.05, "rho_forget": 1e-4}),
]
#: (strategy, map, weights) -> decisions/s
TARGET = {
    ("bbla", "map_b", "unit"): 16e6,
    ("gbla", "map_b", "unit"): 12e6,
    ("bbla", "map_b", "real"): 12e6,
    ("gbla", "map_b", "real"): 9e6,
    ("gbla", "map_a", "real"): 6e6,
}
RSS_LIMIT_MB = 300


def run_case(
    strategy: str, map_name: str, weights: str, agents: int, cycles: int, params: dict | None = None
) -> dict:
    import numpy as np

    from patrol_cli import strategies
    from patrol_cli.experiment import training
    from patrol_cli.maps import load_map
    from patrol_cli.sim import Simulation

    graph = load_map(map_name)
    s = strategies.get(strategy)

    def fresh(seed: int) -> Simulation:
        return Simulation(
            graph,
            s,
            agents,
            np.random.default_rng(seed),
            weights=weights,
            params=s.make_params(params or {}),
        )

    fresh(0).run(1000)  # warm the numba cache
    sim = fresh(1)
    t0 = time.perf_counter()
    if s.learner:
        out = training.train(
            sim,
            {"cycles": cycles, "log_every": 100_000, "checkpoint_every": cycles + 1},
            None,
            False,
        )
        decisions = out["train_decisions"]
    else:
        decisions = sim.run(cycles).decisions
    wall = time.perf_counter() - t0
    if s.learner:
        training.evaluation_mode(sim)
    m = sim.run(23_000)
    return {
        "strategy": strategy,
        "params": params or {},
        "map": map_name,
        "weights": weights,
        "agents": agents,
        "cycles": cycles,
        "wall_s": round(wall, 3),
        "decisions": int(decisions),
        "decisions_per_s": round(decisions / wall),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "eval_normalized_average_idleness": round(m.normalized_average_idleness, 4),
        **{k: v for k, v in sim.extra().items() if k in ("states", "state_actions_visited")},
    }


#: The hand-written numba loop of the yardstick, beside the checkout (not in a user's clone).
YARDSTICK = Path(__file__).resolve().parents[2] / "shared" / "bench" / "reference_learner.py"
#: The yardstick's case: its grid, unit weights, its population.
YARDSTICK_CASE = {"maps": ["grid:5x10"], "weights": "unit", "agents": [25], "seeds": [0]}


def yardstick_pair(strategy: str, cycles: int) -> dict:
    """One ``patrol train`` of the yardstick's case and one yardstick run, wall times."""
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.json"  # JSON is YAML
        spec.write_text(
            json.dumps(
                {
                    "name": "yardstick",
                    **YARDSTICK_CASE,
                    "strategies": [strategy],
                    "start": "random",
                    "train": {"cycles": cycles, "log_every": 100_000, "checkpoint_every": cycles},
                    "eval": {"cycles": 23_000, "warmup": 2_000},
                }
            )
        )
        out = Path(tmp) / "out"
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "patrol_cli", "train", str(spec), "--out", str(out)]
            + ["--workers", "1"],
            capture_output=True,
            check=True,
        )
        patrol_s = time.perf_counter() - t0
        metrics = json.loads(next(out.glob("*/metrics.json")).read_text())
    child = subprocess.run(
        [sys.executable, str(YARDSTICK), "25", str(cycles), strategy],
        capture_output=True,
        text=True,
        check=True,
    )
    yard_s = float(child.stdout.split()[1])
    return {
        "yardstick_case": strategy,
        "cycles": cycles,
        "patrol_train_s": round(patrol_s, 2),
        "train_wall_s": metrics["train_wall_s"],
        "yardstick_s": yard_s,
        "ratio_process": round(yard_s / patrol_s, 3),
        "ratio_training": round(yard_s / metrics["train_wall_s"], 3),
    }


def yardstick(repeat: int) -> None:
    """Print each learner's pairs and their medians (nothing when the yardstick is absent)."""
    if not YARDSTICK.exists():
        print(json.dumps({"yardstick": f"skipped: {YARDSTICK} not found"}), flush=True)
        return
    for strategy in ("bbla", "gbla"):
        yardstick_pair(strategy, 20_000)  # compile, or load the caches
        rows = [yardstick_pair(strategy, 6_000_000) for _ in range(repeat)]
        for row in rows:
            print(json.dumps(row), flush=True)
        med = {
            k: round(float(statistics.median(r[k] for r in rows)), 3)
            for k in ("patrol_train_s", "train_wall_s", "yardstick_s")
        }
        print(
            f"{strategy}: patrol train {med['patrol_train_s']:.2f} s (training "
            f"{med['train_wall_s']:.2f}), yardstick {med['yardstick_s']:.2f} s: "
            f"{med['yardstick_s'] / med['patrol_train_s']:.2f}x whole process, "
            f"{med['yardstick_s'] / med['train_wall_s']:.2f}x training (target >= 1)",
            flush=True,
        )


def machine() -> dict:
    """What the numbers were measured on, and the load average when they were."""
    return {
        "cpu": machine_info.cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=6_000_000, help="Training cycles per case.")
    ap.add_argument("--repeat", type=int, default=1, help="Runs per case; the best is kept.")
    ap.add_argument("--only", help="Comma-separated case numbers (0-based) to run.")
    ap.add_argument("--yardstick-only", action="store_true", help="Only the yardstick pairs.")
    ap.add_argument("--case", type=int, help=argparse.SUPPRESS)  # child process: one case
    args = ap.parse_args()
    if args.case is not None:
        strategy, map_name, weights, agents, *rest = CASES[args.case]
        params = rest[0] if rest else None
        cycles = rest[1] if len(rest) > 1 else args.cycles
        print(json.dumps(run_case(strategy, map_name, weights, agents, cycles, params)), flush=True)
        return
    print(json.dumps({"machine": machine()}), flush=True)
    if args.yardstick_only:
        yardstick(max(args.repeat, 3))
        return
    rows = []
    chosen = [int(x) for x in args.only.split(",")] if args.only else range(len(CASES))
    for i in chosen:
        best = None
        for _ in range(args.repeat):
            child = subprocess.run(
                [sys.executable, __file__, "--case", str(i), "--cycles", str(args.cycles)],
                capture_output=True,
                text=True,
                check=True,
            )
            row = json.loads(child.stdout.strip().splitlines()[-1])
            if best is None or row["decisions_per_s"] > best["decisions_per_s"]:
                best = row
        rows.append(best)
        print(json.dumps(best), flush=True)
    print(
        f"\n{'strategy':8} {'map':6} {'weights':7} {'agents':>6} {'cycles':>9} {'wall s':>7} "
        f"{'Mdecisions/s':>12} {'target':>6} {'RSS MB':>7} {'eval norm. avg':>14}"
    )
    for r in rows:
        target = TARGET.get((r["strategy"], r["map"], r["weights"])) if not r["params"] else None
        ok = "" if target is None else ("ok" if r["decisions_per_s"] >= target else "MISS")
        rss = f"{r['peak_rss_mb']:7.0f}" + ("" if r["peak_rss_mb"] <= RSS_LIMIT_MB else "!")
        print(
            f"{r['strategy']:8} {r['map']:6} {r['weights']:7} {r['agents']:6d} {r['cycles']:9d} "
            f"{r['wall_s']:7.2f} {r['decisions_per_s'] / 1e6:12.2f} {ok:>6} {rss} "
            f"{r['eval_normalized_average_idleness']:14.3f} {r['params'] or ''}"
        )
    if not args.only:
        yardstick(max(args.repeat, 3))
    print(json.dumps({"load_average_end": [round(x, 2) for x in os.getloadavg()]}))


if __name__ == "__main__":
    main()
