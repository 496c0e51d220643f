"""One sweep: check a spec's runs, lock the output, run them, write ``results.csv``.

The command line (``patrol eval`` / ``run`` / ``train``) and every study call
:func:`sweep`, so they check, lock, resume and record the same way.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.experiment import outdirs, preflight, records
from patrol_cli.experiment.pool import run_tasks
from patrol_cli.experiment.runs import mark_interrupted
from patrol_cli.experiment.tasks import COMPLETED, RunTask

RESULTS = outdirs.RESULTS


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the finished runs are kept in ``results.csv``."""

    def __init__(self, kept: int, out_dir: Path) -> None:
        super().__init__(f"interrupted: {kept} finished runs kept in {out_dir}")
        self.kept = kept
        self.out_dir = out_dir


@dataclass
class Sweep:
    """What a sweep ran: its records in task order, and the runs redone from scratch."""

    out_dir: Path
    records: list[dict]
    redone: list[RunTask] = field(default_factory=list)

    @property
    def failed(self) -> list[dict]:
        """The records of runs that did not complete."""
        return [r for r in self.records if r.get("status") != COMPLETED]

    @property
    def results(self) -> Path:
        """The sweep's ``results.csv``."""
        return self.out_dir / RESULTS


def check_workers(workers: int) -> None:
    """``--workers``: 0 (one per core) or a positive count; PatrolError otherwise."""
    if workers < 0:
        raise PatrolError(f"--workers {workers}: must be >= 0 (0 = one per core, 1 = serial)")


def sweep(
    tasks: list[RunTask],
    out_dir: str | Path,
    *,
    source: str,
    workers: int = 1,
    resume: bool = False,
    rerun_changed: bool = False,
    cluster: str | None = None,
    policy: Path | None = None,
    desc: str = "sweep",
    log: Callable[[str], None] | None = None,
    force: bool = False,
    batch: int = 1,
) -> Sweep:
    """Run ``tasks`` into ``out_dir`` and write its ``results.csv``; the sweep's records.

    Everything that can be checked before the first run starts is checked first
    (:func:`patrol_cli.experiment.preflight.locked`, which also holds the output's lock
    until ``results.csv`` is written). ``workers`` 0 means one per core. With
    ``rerun_changed`` (implies ``resume``) runs whose saved spec differs are redone.
    ``out_dir`` holds one result set: one there already is continued (``resume``),
    removed first (``force``: :func:`patrol_cli.experiment.outdirs.clear`), or else
    the sweep stops before anything changes. A progress bar counts runs (and,
    serially, a learner's training cycles) on stderr. On Ctrl-C the finished runs
    are written and :class:`SweepInterrupted` is raised.
    """
    out_dir = Path(out_dir)
    say = log or (lambda text: print(text, file=sys.stderr))
    check_workers(workers)
    resume = resume or rerun_changed
    if resume and force:
        raise PatrolError("--resume and --force: give one (continue the result set, or replace it)")
    if force and policy is not None and outdirs.inside(policy, out_dir):
        raise PatrolError(
            f"--force would remove the saved policies --policy {policy} reads; give another --out"
        )
    n_workers = workers or os.cpu_count() or 1
    done: list[dict] = []
    with preflight.locked(tasks, source, out_dir, policy, resume, rerun_changed) as redo:
        if not resume:
            earlier = outdirs.earlier_results(out_dir)
            if earlier and policy is not None and outdirs.inside(policy, out_dir):
                raise PatrolError(
                    f"{out_dir}: holds the result set whose policies --policy reads; "
                    "give the evaluation another --out"
                )
            if earlier and not force:
                raise outdirs.used(out_dir, earlier)
            outdirs.clear(earlier)
        if redo:
            say(
                f"--rerun-changed: {len(redo)} changed run{'s' * (len(redo) != 1)} "
                f"redone from scratch: {', '.join(t.run_id for t in redo)}"
            )
        with tqdm(total=len(tasks), desc=desc, unit="run", file=sys.stderr, disable=None) as bar:
            cycle_bar: tqdm | None = None

            def tick(record: dict) -> None:
                done.append(record)
                bar.update(1)

            def run_progress(task: RunTask) -> Callable[[int], None] | None:
                # Serial runs: a second bar over the training cycles of each learner run.
                nonlocal cycle_bar
                if not strategies.get(task.strategy).learner or policy is not None:
                    return None
                if cycle_bar is not None:
                    cycle_bar.close()
                cycle_bar = tqdm(
                    total=int(task.train["cycles"]),
                    desc=task.run_id,
                    unit="cycle",
                    unit_scale=True,
                    leave=False,
                    file=sys.stderr,
                    disable=None,
                )
                return cycle_bar.update

            try:
                run_tasks(
                    tasks,
                    out_dir,
                    workers=n_workers,
                    cluster=cluster,
                    resume=resume,
                    policy=policy,
                    progress=tick,
                    run_progress=run_progress if n_workers == 1 else None,
                    batch=batch,
                )
            except KeyboardInterrupt:
                if cycle_bar is not None:
                    cycle_bar.close()
                bar.close()
                mark_interrupted(tasks, out_dir)
                frame = records.to_frame(done)
                if not frame.empty:
                    records.write_csv(frame, out_dir / RESULTS)
                raise SweepInterrupted(len(frame), out_dir) from None
            if cycle_bar is not None:
                cycle_bar.close()
        order = {t.run_id: i for i, t in enumerate(tasks)}
        done.sort(key=lambda r: order.get(r.get("run_id", ""), 0))
        records.write_csv(records.to_frame(done), out_dir / RESULTS)
    return Sweep(out_dir, done, list(redo or []))
