"""Benchmark a learner run's peak resident set, run by run, as ``make reproduce-paper`` runs it.

The paper's largest tables are GBLA's on Map A (§5.2's Fig. 4 populations 2-25,
6 million training cycles, checkpoints every 3 million, 23 000 evaluation cycles).
This runs those five runs (seed 0, real weights) through ``patrol run`` with two
workers, as the reproduction does, and reads each run's ``peak_rss_mb`` from its
``run.json`` (the run's own high-water mark: the worker resets it at the start of
each run). Target: <= 300 MB per run. Prints the machine, one JSON object
per run, then a table.

    python bench/bench_memory.py [--strategy gbla] [--map map_a] [--cycles N]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

from patrol_cli import machine as machine_info

RSS_LIMIT_MB = 300
AGENTS = [2, 5, 10, 15, 25]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strategy", default="gbla", help="Learner to run.")
    ap.add_argument("--map", default="map_a", help="Map to run it on.")
    ap.add_argument("--cycles", type=int, default=6_000_000, help="Training cycles per run.")
    args = ap.parse_args()
    print(
        json.dumps(
            {
                "machine": {
                    "cpu": machine_info.cpu_model(),
                    "cores": os.cpu_count(),
                    "python": platform.python_version(),
                    "load_average": [round(x, 2) for x in os.getloadavg()],
                }
            }
        ),
        flush=True,
    )
    spec = {
        "name": "bench-memory",
        "maps": [args.map],
        "weights": "real",
        "strategies": [{"name": args.strategy, "reward": "selfish", "seeds": [0]}],
        "agents": AGENTS,
        "start": "random",
        "train": {
            "cycles": args.cycles,
            "log_every": 100_000,
            "checkpoint_every": max(args.cycles // 2, 100_000),
        },
        "eval": {"cycles": 23_000, "warmup": 2_000},
    }
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "spec.yaml"
        path.write_text(yaml.safe_dump(spec))
        patrol = Path(sys.executable).with_name("patrol")
        subprocess.run(
            [str(patrol), "run", str(path), "--out", str(Path(tmp) / "out"), "--workers", "2"],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        rows = []
        for run_json in sorted(Path(tmp, "out").rglob("run.json")):
            info = json.loads(run_json.read_text())
            record = json.loads((run_json.parent / "metrics.json").read_text())
            row = {
                "agents": int(record["agents"]),
                "peak_rss_mb": info["peak_rss_mb"],
                "wall_s": round(info["wall_s"], 2),
                "state_actions_visited": record.get("state_actions_visited"),
                "run_dir_kb": sum(p.stat().st_size for p in run_json.parent.iterdir()) // 1024,
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    rows.sort(key=lambda r: r["agents"])
    print(f"\n{args.strategy} on {args.map}, {args.cycles} training cycles")
    print(f"{'agents':>6} {'peak RSS MB':>11} {'run s':>7} {'dir KB':>8}")
    for r in rows:
        mark = "" if r["peak_rss_mb"] <= RSS_LIMIT_MB else "  above 300"
        print(
            f"{r['agents']:6d} {r['peak_rss_mb']:11.0f} {r['wall_s'] or 0:7.1f} "
            f"{r['run_dir_kb']:8d}{mark}"
        )


if __name__ == "__main__":
    main()
