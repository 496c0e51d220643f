r"""One run: train (learners), evaluate, and write its run directory with provenance.

:func:`simulate` runs a :class:`~patrol_cli.experiment.tasks.RunTask` and returns its
metrics; :func:`execute` (top-level, picklable) does so inside the run's directory
(``spec.yaml``, ``run.json``, ``metrics.json``) and returns its record, the row of
``results.csv`` (:mod:`patrol_cli.experiment.records`).
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from patrol_cli import atomic, strategies
from patrol_cli.experiment import bounds, recovery
from patrol_cli.experiment.provenance import now, peak_rss_mb, provenance, reset_peak_rss
from patrol_cli.experiment.tasks import (
    COMPLETED,
    FAILED,
    INTERRUPTED,
    RUNNING,
    RunTask,
    cached_map,
    eval_rng,
)
from patrol_cli.sim import Simulation
from patrol_cli.sim.events import events_of
from patrol_cli.sim.world import world_of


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
    graph = cached_map(task.map_source)
    params = task.model
    rng = task.rng()
    events = events_of(task.events)
    train_events = [e for e in events if e.phase == "train"] if strategy.learner else []
    eval_events = [e for e in events if e.phase == "eval"]
    world = world_of(task.world)

    def new_simulation(rng: np.random.Generator = rng) -> Simulation:
        return Simulation(
            graph,
            strategy,
            task.agents,
            rng,
            params=params,
            weights=task.weights,  # type: ignore[arg-type]
            speed=task.speed,
            start=task.start if isinstance(task.start, str) else list(task.start),
            events=[*train_events, *eval_events],
            allow_disconnect=task.allow_disconnect,
            world=world,
        )

    sim = new_simulation()
    if train_events and policy is None:
        sim.schedule(train_events, origin=0)
    extra: dict = {}
    if strategy.learner:
        from patrol_cli.experiment import training

        if policy is not None:
            training.load_policy(
                sim, training.policy_path(policy, task.run_id), learn=task.eval_learning
            )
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
    metrics = sim.run(
        task.eval_cycles, warmup=task.eval_warmup, events=eval_events, series_every=series_every
    )
    if eval_events:
        extra = {
            **extra,
            **recovery.columns(sim.series, eval_events, task.series_every, task.steady_windows),
        }
    if strategy.learner and run_dir is not None and policy is None:
        from patrol_cli.experiment import training

        training.save_policy(sim, run_dir, task.train.get("policy", "ranks"))
    if world.ideal:
        refs = bounds.reference_columns(graph, task.weights, task.speed, task.agents)  # type: ignore[arg-type]
    else:
        refs = bounds.reference_columns(
            graph, task.weights, task.speed, task.agents,  # type: ignore[arg-type]
            travel=sim.g_full.travel, resolution=sim.resolution, fastest=sim.motion.fastest,
        )  # fmt: skip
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
        **({"world": task.world} if task.world != "ideal" else {}),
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
    info = provenance(task)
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
            _write_json(run_dir / "run.json", {**info, "status": INTERRUPTED, "end": now()})
        raise
    except Exception as e:  # noqa: BLE001 - a failed run is recorded, the sweep goes on
        if run_dir is not None:
            _write_json(
                run_dir / "run.json",
                {
                    **info,
                    "status": FAILED,
                    "end": now(),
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
                "end": now(),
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
            _write_json(path, {**info, "status": INTERRUPTED, "end": now()})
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
