"""``patrol eval`` and ``patrol run``: a spec's sweep; they only parse, load and call.

``patrol train`` (:mod:`patrol_cli.cli.train`) runs the same sweep over the learners only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from patrol_cli.cli.plan import (
    WORKERS,
    AgentsOpt,
    SeedsOpt,
    SpecArg,
    WorkersOpt,
    load_tasks,
    print_plan,
)

__all__ = ["WORKERS", "AgentsOpt", "SeedsOpt", "SpecArg", "WorkersOpt", "eval_cmd", "run_cmd"]

OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out", "-o", help="Output directory (default: the spec's output).", metavar="DIR"
    ),
]
ResumeOpt = Annotated[
    bool,
    typer.Option(
        "--resume", help="Continue the result set in the output directory: skip its COMPLETED runs."
    ),
]
ForceOpt = Annotated[
    bool,
    typer.Option(
        "--force",
        help="Replace the result set in the output directory: remove its results.csv, run "
        "directories and figures first.",
    ),
]
DryRunOpt = Annotated[
    bool,
    typer.Option(
        "--dry-run", help="Print the runs and their estimated time (patrol plan) and exit."
    ),
]


ClusterOpt = Annotated[
    str | None,
    typer.Option(
        help="Run on an existing Dask scheduler, e.g. tcp://127.0.0.1:8786.", metavar="ADDRESS"
    ),
]
PolicyOpt = Annotated[
    Path | None,
    typer.Option(
        help="Evaluate saved learner policies: a run directory or an output directory.",
        metavar="DIR",
    ),
]
BatchOpt = Annotated[
    int,
    typer.Option(
        min=1,
        help="Play this many runs side by side in this process, the network decisions of "
        "their gnn runs in shared batches (faster; the same results).",
        metavar="N",
    ),
]
#: ``--rerun-changed``, shared with ``patrol train``.
RerunChangedOpt = Annotated[
    bool,
    typer.Option(
        "--rerun-changed",
        help="With --resume (implied): redo from scratch the runs whose saved spec.yaml differs "
        "from the spec (otherwise such a run stops the sweep before anything runs).",
    ),
]


def _sweep(
    spec_path: Path,
    out: Path | None,
    seeds: str | None,
    agents: str | None,
    workers: int,
    resume: bool,
    cluster: str | None = None,
    policy: Path | None = None,
    learners_only: bool = False,
    rerun_changed: bool = False,
    force: bool = False,
    dry_run: bool = False,
    batch: int = 1,
) -> Path | None:
    """Expand, check everything, lock the output, run, write results.csv, print the table.

    The output directory, or None after ``dry_run`` (the plan printed, nothing run).
    """
    from patrol_cli.experiment.sweep import SweepInterrupted, check_workers, sweep
    from patrol_cli.reporting import results

    check_workers(workers)
    spec, tasks = load_tasks(spec_path, seeds, agents, learners_only)
    if dry_run:
        print_plan(spec_path, tasks, workers, trained=policy is None)
        return None
    out_dir = out or spec.output_dir()
    try:
        done = sweep(
            tasks,
            out_dir,
            source=str(spec_path),
            workers=workers,
            resume=resume,
            rerun_changed=rerun_changed,
            cluster=cluster,
            policy=policy,
            desc=spec.name,
            log=lambda text: typer.echo(text, err=True),
            force=force,
            batch=batch,
        )
    except SweepInterrupted as e:
        typer.echo(
            f"interrupted: {e.kept} finished runs kept in {e.out_dir}; continue with --resume",
            err=True,
        )
        raise typer.Exit(130) from None
    df = results.to_frame(done.records)
    typer.echo(results.summary_table(df))
    typer.echo(f"\n{len(df)} runs -> {done.results}")
    for r in done.failed:
        typer.echo(f"FAILED {r['run_id']}: {r.get('error')}", err=True)
    if done.failed:
        raise typer.Exit(1)
    return out_dir


def _redraw(out_dir: Path | None) -> None:
    """After ``--resume``: figures already in the output are redrawn from the whole set."""
    from patrol_cli.experiment import outdirs

    if out_dir is None or not any(outdirs.is_figure(p) for p in outdirs.earlier_results(out_dir)):
        return
    from patrol_cli.reporting import figures

    for path in figures.write_all(out_dir):
        typer.echo(f"figure -> {path}")


def eval_cmd(
    spec: SpecArg,
    out: OutOpt = None,
    seeds: SeedsOpt = None,
    agents: AgentsOpt = None,
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    cluster: ClusterOpt = None,
    policy: PolicyOpt = None,
    rerun_changed: RerunChangedOpt = False,
    dry_run: DryRunOpt = False,
    batch: BatchOpt = 1,
) -> None:
    """Evaluate every map x strategy x agents x seed of SPEC; write OUT/results.csv.

    Learners train first unless --policy gives their saved policies. An output
    directory holds one result set: continue it with --resume (its figures are
    redrawn), replace it with --force.
    """
    out_dir = _sweep(
        spec,
        out,
        seeds,
        agents,
        workers,
        resume,
        cluster,
        policy,
        rerun_changed=rerun_changed,
        force=force,
        dry_run=dry_run,
        batch=batch,
    )
    if resume or rerun_changed:
        _redraw(out_dir)


def run_cmd(
    spec: SpecArg,
    out: OutOpt = None,
    seeds: SeedsOpt = None,
    agents: AgentsOpt = None,
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    cluster: ClusterOpt = None,
    svg: Annotated[bool, typer.Option("--svg", help="Also write SVG figures.")] = False,
    rerun_changed: RerunChangedOpt = False,
    dry_run: DryRunOpt = False,
) -> None:
    """Train (learners), evaluate, aggregate and plot every run of SPEC into OUT.

    An output directory holds one result set: continue it with --resume, replace it
    with --force; the figures are drawn from the whole set.
    """
    out_dir = _sweep(
        spec,
        out,
        seeds,
        agents,
        workers,
        resume,
        cluster,
        rerun_changed=rerun_changed,
        force=force,
        dry_run=dry_run,
    )
    if out_dir is None:
        return
    from patrol_cli.reporting import figures

    for path in figures.write_all(out_dir, svg=svg):
        typer.echo(f"figure -> {path}")
