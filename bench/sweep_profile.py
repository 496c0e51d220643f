"""Did every worker stay busy to the end of a sweep? Read it from the run directories.

Every ``run.json`` has the worker's ``pid`` and its ``start``/``end`` (UTC, whole
seconds). Per output directory this prints the sweep's span, each worker's busy
time and last finish, the idle tail (from the first worker running out of work to
the sweep's end) and the share of worker-time spent idle.

    python bench/sweep_profile.py results/paper/fig3 results/paper/fig4
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from datetime import datetime
from pathlib import Path


def profile(out_dir: Path) -> dict:
    """Span, busy time per worker and idle tail of one sweep's completed runs."""
    runs = []
    for path in sorted(out_dir.glob("*/run.json")):
        info = json.loads(path.read_text())
        if info.get("status") != "COMPLETED" or "end" not in info:
            continue
        start = datetime.fromisoformat(info["start"]).timestamp()
        end = datetime.fromisoformat(info["end"]).timestamp()
        runs.append((info["pid"], start, end, info["run_id"]))
    if not runs:
        return {"dir": str(out_dir), "runs": 0}
    t0 = min(r[1] for r in runs)
    t1 = max(r[2] for r in runs)
    busy: dict[int, float] = defaultdict(float)
    last: dict[int, float] = defaultdict(float)
    for pid, start, end, _ in runs:
        busy[pid] += end - start
        last[pid] = max(last[pid], end)
    span = t1 - t0
    workers = len(busy)
    idle = workers * span - sum(busy.values())
    longest = max(runs, key=lambda r: r[2] - r[1])
    return {
        "dir": str(out_dir),
        "runs": len(runs),
        "workers": workers,
        "span_s": span,
        "busy_s": {str(p): b for p, b in sorted(busy.items())},
        "idle_tail_s": t1 - min(last.values()),
        "idle_share": round(idle / (workers * span), 4) if span > 0 else 0.0,
        "longest_run": {
            "run_id": longest[3],
            "s": longest[2] - longest[1],
            "ends_before_sweep_end_s": t1 - longest[2],
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="sweep output directories")
    for d in ap.parse_args().dirs:
        print(json.dumps(profile(d)))


if __name__ == "__main__":
    main()
