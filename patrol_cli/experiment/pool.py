"""Many runs: serially, in loky worker processes (joblib) or on a Dask scheduler.

Records come back in task order whatever the backend, and are identical across
backends: every run draws only from its own generator.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.experiment.runs import execute
from patrol_cli.experiment.tasks import RunTask, cost
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation


def warm_cache(tasks: list[RunTask]) -> None:
    """Compile every strategy of the sweep once, here, before workers start.

    The strategies' hooks then sit in numba's disk cache, so worker processes
    load them instead of all compiling at once; each worker (reused across its
    tasks) still compiles the event loop once per strategy (see
    :mod:`patrol_cli.sim.kernel`).
    """
    seen = set()
    for t in tasks:
        if (t.strategy, t.weights) in seen:
            continue
        seen.add((t.strategy, t.weights))
        strategy = strategies.get(t.strategy)
        graph = load_map("ring:6")
        sim = Simulation(
            graph,
            strategy,
            2,
            np.random.default_rng(0),
            params=t.model,
            weights=t.weights,  # type: ignore[arg-type]
        )
        sim.run(10)


def run_tasks(
    tasks: list[RunTask],
    out_dir: str | Path | None = None,
    *,
    workers: int = 1,
    cluster: str | None = None,
    resume: bool = False,
    policy: str | Path | None = None,
    progress: Callable[[dict], None] | None = None,
    run_progress: Callable[[RunTask], Callable[[int], None] | None] | None = None,
    batch: int = 1,
) -> list[dict]:
    """Execute tasks serially, with joblib's loky backend, or on a Dask scheduler.

    ``workers == 1`` runs in-process; ``cluster="tcp://host:port"`` sends the same
    :func:`execute` calls to an existing Dask distributed scheduler. Records come
    back in task order whatever the backend, and are identical across backends.
    ``progress`` is called with every finished record; in serial mode
    ``run_progress(task)`` may give a callback for the run's training cycles.
    ``batch > 1`` plays that many runs side by side in threads of this process, the
    network decisions of their ``gnn`` runs in shared forward passes
    (:mod:`patrol_cli.strategies.neural.batched`); other runs are unaffected by it.
    """
    out = str(out_dir) if out_dir is not None else None
    pol = str(policy) if policy is not None else None
    records: list[dict | None] = [None] * len(tasks)

    def done(i: int, record: dict) -> None:
        records[i] = record
        if progress:
            progress(record)

    if cluster is not None:
        _run_dask(tasks, out, resume, pol, cluster, done)
    elif batch > 1 and len(tasks) > 1:
        _run_batched(tasks, out, resume, pol, batch, done)
    elif workers == 1 or len(tasks) <= 1:
        for i, t in enumerate(tasks):
            done(i, execute(t, out, resume, pol, run_progress(t) if run_progress else None))
    else:
        from joblib import Parallel, delayed

        warm_cache(tasks)
        # Longest first, so that no long run is left alone at the end of the sweep.
        order = sorted(range(len(tasks)), key=lambda i: -cost(tasks[i]))
        results = Parallel(n_jobs=workers, backend="loky", return_as="generator")(
            delayed(execute)(tasks[i], out, resume, pol) for i in order
        )
        try:
            for i, r in zip(order, results, strict=True):
                done(i, r)
        finally:
            _stop_loky_workers()
    return [r for r in records if r is not None]


def _run_batched(tasks: list[RunTask], out: str | None, resume: bool, pol: str | None,
                 batch: int, done: Callable[[int, dict], None]) -> None:  # fmt: skip
    from concurrent.futures import ThreadPoolExecutor, as_completed

    from patrol_cli.strategies.neural.batched import batching, run_in_batch

    with batching(), ThreadPoolExecutor(max_workers=batch) as threads:
        futures = {
            threads.submit(run_in_batch, execute, t, out, resume, pol): i
            for i, t in enumerate(tasks)
        }
        for f in as_completed(futures):
            done(futures[f], f.result())


def _stop_loky_workers() -> None:
    """Shut loky's reusable executor down now, while the interpreter is whole.

    Left to interpreter exit, its worker processes and queue semaphores are torn
    down after the resource tracker's last look, which then reports "leaked
    semaphore objects". A later sweep in the same process starts fresh workers.
    """
    from joblib.externals.loky import reusable_executor

    executor = getattr(reusable_executor, "_executor", None)
    if executor is not None:
        executor.shutdown(wait=True)


def _run_dask(
    tasks: list[RunTask],
    out: str | None,
    resume: bool,
    policy: str | None,
    address: str,
    done: Callable[[int, dict], None],
) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise PatrolError("--cluster needs the 'distributed' package") from None
    try:
        client = Client(address, timeout=10)
    except OSError as e:
        raise PatrolError(
            f"--cluster: cannot reach the Dask scheduler at {address} ({e})"
        ) from None
    with client:
        client.run(_warm_worker, _distinct(tasks))
        futures = [client.submit(execute, t, out, resume, policy, pure=False) for t in tasks]
        index = {f.key: i for i, f in enumerate(futures)}
        for future in as_completed(futures):
            done(index[future.key], future.result())


def _distinct(tasks: list[RunTask]) -> list[RunTask]:
    seen: dict[tuple, RunTask] = {}
    for t in tasks:
        seen.setdefault((t.strategy, t.weights), t)
    return list(seen.values())


def _warm_worker(tasks: list[RunTask]) -> None:
    warm_cache(tasks)
