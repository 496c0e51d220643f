"""A loky sweep ends cleanly: its workers are shut down before the command returns.

Left alive to interpreter exit, the reusable executor's workers and queue semaphores
are torn down after the resource tracker's last look, which reports "leaked
semaphore objects" at the end of a sweep.
"""

from __future__ import annotations

import psutil

from patrol_cli.experiment import pool, tasks
from patrol_cli.experiment.spec import parse_spec

SPEC = {
    "name": "tiny",
    "maps": ["ring:6"],
    "strategies": ["random", "cr"],
    "agents": [1, 2],
    "seeds": [0],
    "eval": {"cycles": 300},
}


def _workers() -> list[psutil.Process]:
    # Resource trackers (multiprocessing's and loky's) live until exit; workers must not.
    return [
        c
        for c in psutil.Process().children(recursive=True)
        if "resource_tracker" not in " ".join(c.cmdline())
    ]


def test_loky_workers_are_stopped_when_the_sweep_ends(tmp_path):
    records = pool.run_tasks(tasks.expand(parse_spec(SPEC)), tmp_path, workers=2)
    assert len(records) == 4 and all(r["status"] == "COMPLETED" for r in records)
    assert _workers() == []
