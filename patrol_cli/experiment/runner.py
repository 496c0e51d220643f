r"""Grid expansion, per-run seeds, run directories, and many runs (serial or joblib/loky).

Plain functions: :func:`expand` (pure) turns a spec into :class:`RunTask`\\ s;
:func:`execute` (top-level, picklable) runs one task into its run directory and
returns its record; :func:`run_tasks` maps it over tasks serially or in worker
processes. Records are plain dicts; :mod:`patrol_cli.reporting.results` turns them into CSV.
"""

from __future__ import annotations

import ctypes
import hashlib
import itertools
import json
import os
import platform
import socket
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import ValidationError

from patrol_cli import atomic, machine, strategies
from patrol_cli.errors import PatrolError
from patrol_cli.experiment import bounds, recovery
from patrol_cli.experiment.spec import Spec, format_params
from patrol_cli.maps import Graph, load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.events import check_events, events_of

COMPLETED, RUNNING, FAILED, INTERRUPTED = "COMPLETED", "RUNNING", "FAILED", "INTERRUPTED"


@dataclass(frozen=True)
class RunTask:
    """One run: everything needed to reproduce it, and nothing else."""

    spec: str
    map: str
    weights: str
    strategy: str
    params: tuple[tuple[str, Any], ...]
    agents: int
    seed: int
    base_seed: int
    speed: float
    start: str | tuple[str, ...]
    eval_cycles: int
    eval_warmup: int
    train: dict = field(default_factory=dict, compare=False, hash=False)
    learning: dict = field(default_factory=dict, compare=False, hash=False)
    eval_start: str = "continue"
    # Issue #13 (defaults: a static world; left out of spec.yaml when at their default).
    events: tuple = field(default=(), compare=False, hash=False)
    allow_disconnect: bool = False
    eval_learning: bool = False
    eval_epsilon: float | None = None
    series: bool = False
    series_every: int = 100
    steady_windows: int = 10

    @property
    def params_str(self) -> str:
        """The ``params`` column: ``k=v,...`` or empty."""
        return format_params(dict(self.params))

    @property
    def run_id(self) -> str:
        """``<map>__<weights>__<strategy>__a<agents>__s<seed>[__<params>]``, filesystem-safe."""
        rid = f"{_safe(self.map)}__{self.weights}__{self.strategy}__a{self.agents}__s{self.seed}"
        return rid + (f"__{_safe(self.params_str)}" if self.params else "")

    def seed_sequence(self) -> np.random.SeedSequence:
        """The run's seed, derived from the base seed and the run's identity.

        Adding a population or a strategy to a spec never changes another run's seed.
        """
        identity = "|".join(
            [
                self.map,
                self.weights,
                self.strategy,
                self.params_str,
                str(self.agents),
                str(self.seed),
            ]
        )
        digest = hashlib.sha256(identity.encode()).digest()
        words = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))
        return np.random.SeedSequence(entropy=self.base_seed, spawn_key=words)

    def rng(self) -> np.random.Generator:
        """The run's generator: every random draw of the run comes from it."""
        return np.random.Generator(np.random.PCG64(self.seed_sequence()))

    def resolved(self) -> dict:
        """The resolved spec of this run alone (written as ``spec.yaml``)."""
        d = asdict(self)
        d["params"] = dict(self.params)
        d["start"] = list(self.start) if isinstance(self.start, tuple) else self.start
        d["events"] = [dict(e) for e in self.events]
        for name, default in _DYNAMIC_DEFAULTS.items():
            if d[name] == default:
                del d[name]  # a static run's spec.yaml stays as it was
        return d

    @property
    def has_events(self) -> bool:
        """Whether the run meets scheduled events."""
        return bool(self.events)


_DYNAMIC_DEFAULTS = {
    "events": [], "allow_disconnect": False, "eval_learning": False, "eval_epsilon": None,
    "series": False, "series_every": 100, "steady_windows": 10,
}


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_.=," else "-" for c in text)


def expand(
    spec: Spec, seeds: list[int] | None = None, agents: list[int] | None = None
) -> list[RunTask]:
    """Every map x weights x strategy x agents x seed of the spec, in that order (pure)."""
    start = spec.start if isinstance(spec.start, str) else tuple(spec.start)
    keys = list(spec.sweep)
    combos = [
        dict(zip(keys, values, strict=True))
        for values in itertools.product(*(spec.sweep[k] for k in keys))
    ]
    tasks = []
    for map_name in spec.maps:
        for weights in spec.weights:
            for s in spec.strategies:
                learner = strategies.get(s.name).learner
                for combo in combos if learner else [{}]:
                    params = {**combo, **s.params}
                    for a in agents or spec.agents:
                        if (spec.skip_crowded and start == "random"
                                and a > cached_map(map_name).n_nodes):
                            continue
                        for seed in seeds or s.seeds or spec.seeds:
                            tasks.append(
                                _task(spec, map_name, weights, s.name, params, a, seed, start)
                            )
    return tasks


def _task(
    spec: Spec,
    map_name: str,
    weights: str,
    strategy: str,
    params: dict,
    agents: int,
    seed: int,
    start: str | tuple[str, ...],
) -> RunTask:
    return RunTask(
        spec=spec.name,
        map=map_name,
        weights=weights,
        strategy=strategy,
        params=tuple(sorted(params.items())),
        agents=agents,
        seed=seed,
        base_seed=spec.base_seed,
        speed=spec.speed,
        start=start,
        eval_cycles=spec.eval.cycles,
        eval_warmup=spec.eval.warmup,
        train=spec.train.model_dump(),
        learning=spec.learning.model_dump(),
        eval_start=spec.eval.start,
        events=tuple(e.model_dump(exclude_none=True) for e in spec.events),
        allow_disconnect=spec.allow_disconnect,
        eval_learning=spec.eval.learning,
        eval_epsilon=spec.eval.epsilon,
        series=spec.eval.series,
        series_every=spec.eval.series_every,
        steady_windows=spec.eval.steady_windows,
    )


@lru_cache(maxsize=64)
def cached_map(name: str) -> Graph:
    """Load each map once per process."""
    return load_map(name)


def check_tasks(tasks: Iterable[RunTask]) -> None:
    """Fail fast, before anything is written, on bad maps, populations or parameters.

    Parameters are checked per run: a sweep can combine values that are valid alone.
    Events are checked against every map they meet (edges, connectivity, nodes, agents).
    """
    checked: set[tuple[str, int]] = set()
    for t in tasks:
        strategy = strategies.get(t.strategy)
        params = strategy.resolve_params(dict(t.params))
        try:
            strategy.make_params({**t.learning, **params} if strategy.learner else params)
        except ValidationError as e:
            err = e.errors()[0]
            where = ".".join(str(x) for x in err["loc"])
            msg = err["msg"].removeprefix("Value error, ")
            raise PatrolError(
                f"sweep: run {t.run_id} combines invalid parameters: "
                f"{where + ': ' if where else ''}{msg}"
            ) from None
        graph = cached_map(t.map)
        if t.start == "random" and t.agents > graph.n_nodes:
            raise PatrolError(
                f"agents: {t.agents} agents on {t.map} ({graph.n_nodes} nodes) cannot start on "
                "distinct nodes; use start: same or fewer agents"
            )
        if t.events and (t.map, t.agents) not in checked:
            checked.add((t.map, t.agents))
            try:
                check_events(graph, events_of(t.events), t.agents, t.allow_disconnect)
            except PatrolError as e:
                raise PatrolError(f"{t.map}: {e}") from None


def eval_rng(task: RunTask) -> np.random.Generator:
    """The generator of a fresh evaluation (``eval.start: fresh``), for all its draws.

    A spawned child of the run's seed sequence: start positions and every later draw
    of the evaluation come from it, whatever training (or loading a policy) drew before.
    """
    return np.random.Generator(np.random.PCG64(task.seed_sequence().spawn(1)[0]))


def simulate(
    task: RunTask,
    run_dir: Path | None = None,
    resume: bool = False,
    policy: Path | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[dict, Simulation]:
    """Run one task: train (learners), evaluate; its metrics record and the simulation.

    A learner trains for ``task.train["cycles"]`` first (curve, checkpoints and
    the saved policy go to ``run_dir``); with ``policy`` it loads that saved
    policy instead and trains nothing.
    """
    strategy = strategies.get(task.strategy)
    graph = cached_map(task.map)
    params = strategy.resolve_params(dict(task.params))
    if strategy.learner:
        params = {**task.learning, **params}
    rng = task.rng()
    events = events_of(task.events)
    train_events = [e for e in events if e.phase == "train"] if strategy.learner else []
    eval_events = [e for e in events if e.phase == "eval"]

    def new_simulation(rng: np.random.Generator = rng) -> Simulation:
        return Simulation(
            graph,
            strategy,
            task.agents,
            rng,
            params=strategy.make_params(params),
            weights=task.weights,  # type: ignore[arg-type]
            speed=task.speed,
            start=task.start if isinstance(task.start, str) else list(task.start),
            events=[*train_events, *eval_events],
            allow_disconnect=task.allow_disconnect,
        )

    sim = new_simulation()
    if train_events and policy is None:
        sim.schedule(train_events, origin=0)
    extra: dict = {}
    if strategy.learner:
        from patrol_cli.experiment import training

        if policy is not None:
            training.load_policy(sim, training.policy_path(policy, task.run_id),
                                 learn=task.eval_learning)
        else:
            extra = training.train(sim, task.train, run_dir, resume, progress)
        if task.eval_start == "fresh":
            # New positions, idleness 0, the trained tables; its own generator (a child of
            # the run's seed), so the trained path and --policy evaluate identically.
            sim = training.fresh_start(sim, new_simulation(eval_rng(task)))
        if task.eval_learning:
            training.learning_mode(sim, task.eval_epsilon)
        else:
            training.evaluation_mode(sim)
    series_every = task.series_every if (task.series or task.has_events) else None
    metrics = sim.run(task.eval_cycles, warmup=task.eval_warmup, events=eval_events,
                      series_every=series_every)
    if eval_events:
        extra = {**extra, **recovery.columns(sim.series, eval_events, task.series_every,
                                             task.steady_windows)}
    if strategy.learner and run_dir is not None and policy is None:
        from patrol_cli.experiment import training

        training.save_policy(sim, run_dir, task.train.get("policy", "ranks"))
    refs = bounds.reference_columns(graph, task.weights, task.speed, task.agents)  # type: ignore[arg-type]
    return {**metrics.as_dict(), **sim.extra(), **extra, **refs}, sim


def record_of(task: RunTask, metrics: dict, wall_s: float) -> dict:
    """One row of ``results.csv``."""
    return {
        "spec": task.spec,
        "map": task.map,
        "weights": task.weights,
        "strategy": task.strategy,
        "params": task.params_str,
        "agents": task.agents,
        "seed": task.seed,
        "warmup": task.eval_warmup,
        **metrics,
        "wall_s": round(wall_s, 4),
    }


def execute(
    task: RunTask,
    out_dir: str | None = None,
    resume: bool = False,
    policy: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict:
    """Run one task; with ``out_dir``, inside its run directory with provenance.

    Returns the run's record with a ``status`` key. A run that raises is FAILED
    (traceback in ``run.json``) and does not stop the sweep.
    """
    run_dir = Path(out_dir) / task.run_id if out_dir else None
    if run_dir is not None and resume:
        done = read_completed(run_dir)
        if done is not None:
            return done
    info = _provenance(task)
    if run_dir is not None:
        run_dir.mkdir(parents=True, exist_ok=True)
        atomic.write_text(run_dir / "spec.yaml", yaml.safe_dump(task.resolved(), sort_keys=False))
        _write_json(run_dir / "run.json", {**info, "status": RUNNING})
    reset_peak_rss()
    t0 = time.perf_counter()
    try:
        metrics, sim = simulate(task, run_dir, resume, Path(policy) if policy else None, progress)
    except KeyboardInterrupt:
        if run_dir is not None:
            _write_json(run_dir / "run.json", {**info, "status": INTERRUPTED, "end": _now()})
        raise
    except Exception as e:  # noqa: BLE001 - a failed run is recorded, the sweep goes on
        if run_dir is not None:
            _write_json(
                run_dir / "run.json",
                {
                    **info,
                    "status": FAILED,
                    "end": _now(),
                    "error": f"{type(e).__name__}: {e}",
                    "traceback": traceback.format_exc(),
                },
            )
        return {"status": FAILED, "run_id": task.run_id, "error": f"{type(e).__name__}: {e}"}
    wall = time.perf_counter() - t0
    record = record_of(task, metrics, wall)
    if run_dir is not None:
        if sim.last_window is not None:
            _save_npy(run_dir / "agent_node_visits.npy", sim.last_window.agent_node_visits)
        if sim.series:
            recovery.write_series(run_dir / recovery.SERIES, sim.series)
        _write_json(run_dir / "metrics.json", record)
        cycles = task.eval_cycles + task.eval_warmup + int(metrics.get("train_cycles", 0) or 0)
        _write_json(
            run_dir / "run.json",
            {
                **info,
                "status": COMPLETED,
                "end": _now(),
                "wall_s": wall,
                "cycles_per_s": cycles / wall if wall > 0 else None,
                "peak_rss_mb": peak_rss_mb(),
            },
        )
        if strategies.get(task.strategy).learner:
            from patrol_cli.experiment import training

            training.discard_checkpoint(run_dir, task.train)  # completed: policy + metrics stay
    return {"status": COMPLETED, "run_id": task.run_id, **record}


def mark_interrupted(tasks: Iterable[RunTask], out_dir: str | Path) -> int:
    """After Ctrl-C: every run of ``tasks`` still RUNNING in ``out_dir`` becomes INTERRUPTED.

    A worker stopped inside the compiled loop may not get to write its own status.
    Returns how many were marked.
    """
    marked = 0
    for t in tasks:
        path = Path(out_dir) / t.run_id / "run.json"
        try:
            info = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if info.get("status") == RUNNING:
            _write_json(path, {**info, "status": INTERRUPTED, "end": _now()})
            marked += 1
    return marked


def read_completed(run_dir: Path) -> dict | None:
    """The record of a COMPLETED run directory, or None."""
    try:
        info = json.loads((run_dir / "run.json").read_text())
        if info.get("status") != COMPLETED:
            return None
        record = json.loads((run_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    return {"status": COMPLETED, "run_id": run_dir.name, **record}


def _save_npy(path: Path, array: np.ndarray) -> None:
    import io

    buf = io.BytesIO()
    np.save(buf, array)
    atomic.write_bytes(path, buf.getvalue())


def _write_json(path: Path, data: dict) -> None:
    atomic.write_text(path, json.dumps(data, indent=2, default=_jsonable) + "\n")


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


@lru_cache(maxsize=1)
def _static_provenance() -> dict:
    import importlib.metadata as md
    import subprocess

    here = Path(__file__).resolve().parent.parent
    commit, dirty = None, None
    try:
        commit = (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
            ).stdout.strip()
            or None
        )
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout
        dirty = bool(status.strip()) if commit else None
    except (OSError, subprocess.SubprocessError):
        pass
    versions = {}
    for pkg in ("patrol", "numpy", "numba", "pandas", "networkx", "pydantic"):
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    return {
        "git_commit": commit,
        "git_dirty": dirty,
        "versions": versions,
        "python": platform.python_version(),
        "host": socket.gethostname(),
        "cpu": machine.cpu_model(),
    }


def reset_peak_rss() -> None:
    """Start the process's resident-set high-water mark afresh (Linux; elsewhere nothing).

    A worker runs many tasks; without the reset, each run's peak would be the largest
    so far in its process (``/proc/self/clear_refs``, value 5, Linux >= 4.0). The
    memory earlier runs freed and the heap kept is first given back to the system
    (glibc's ``malloc_trim``, ~0.04 ms; measured: 22 MB after a GBLA Map A run, and
    later runs of a reproduction peaking ~13 MB lower, ``docs/performance.md``,
    round five).
    """
    _malloc_trim()
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _malloc_trim() -> None:
    """Free heap pages back to the system: glibc's ``malloc_trim(0)`` (elsewhere nothing)."""
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):  # not glibc (macOS, musl without it)
        pass


def peak_rss_mb() -> float | None:
    """The process's peak resident set since :func:`reset_peak_rss` (MB; None off Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return None


def _provenance(task: RunTask) -> dict:
    return {"run_id": task.run_id, **_static_provenance(), "pid": os.getpid(), "start": _now()}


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
        params = strategy.resolve_params(dict(t.params))
        if strategy.learner:
            params = {**t.learning, **params}
        graph = load_map("ring:6")
        sim = Simulation(
            graph,
            strategy,
            2,
            np.random.default_rng(0),
            params=strategy.make_params(params),
            weights=t.weights,
        )  # type: ignore[arg-type]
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
) -> list[dict]:
    """Execute tasks serially, with joblib's loky backend, or on a Dask scheduler.

    ``workers == 1`` runs in-process; ``cluster="tcp://host:port"`` sends the same
    :func:`execute` calls to an existing Dask distributed scheduler. Records come
    back in task order whatever the backend, and are identical across backends.
    ``progress`` is called with every finished record; in serial mode
    ``run_progress(task)`` may give a callback for the run's training cycles.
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


def cost(task: RunTask) -> float:
    """A rough cost of a run, for scheduling: decisions to make, tables to touch."""
    cycles = task.eval_cycles + task.eval_warmup
    if strategies.get(task.strategy).learner:
        cycles += int(task.train.get("cycles", 0))
        if task.strategy == "gbla":
            cycles *= 2  # larger tables, more cache misses
    return float(cycles * task.agents)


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
