"""``patrol eval`` and ``patrol run``: a spec's sweep; they only parse, load and call.

``patrol train`` (:mod:`patrol_cli.cli.train`) runs the same sweep over the learners only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from patrol_cli.errors import PatrolError


def _int_list(text: str | None, option: str) -> list[int] | None:
    if text is None:
        return None
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise PatrolError(f"{option}: expected comma-separated integers, got {text!r}") from None
    if not values:
        raise PatrolError(f"{option}: no values given")
    return values


SpecArg = Annotated[
    Path, typer.Argument(help="YAML experiment spec.", dir_okay=False, show_default=False)
]
OutOpt = Annotated[Path | None, typer.Option("--out", "-o", help="Output directory.")]
SeedsOpt = Annotated[str | None, typer.Option(help="Override seeds, e.g. 0,1,2.")]
AgentsOpt = Annotated[str | None, typer.Option(help="Override population sizes, e.g. 5,10.")]
WorkersOpt = Annotated[
    int, typer.Option(help="Worker processes (1 = serial in-process; 0 = all cores).")
]
ResumeOpt = Annotated[bool, typer.Option(help="Skip runs already COMPLETED in the output.")]


ClusterOpt = Annotated[
    str | None, typer.Option(help="Run on an existing Dask scheduler, e.g. tcp://127.0.0.1:8786.")
]
PolicyOpt = Annotated[
    Path | None,
    typer.Option(help="Evaluate saved learner policies: a run directory or an output directory."),
]
#: ``--rerun-changed``, shared with ``patrol train``.
RerunChangedOpt = Annotated[
    bool,
    typer.Option(
        help="With --resume (implied): redo from scratch the runs whose saved spec.yaml differs "
        "from the spec (otherwise such a run stops the sweep before anything runs)."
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
) -> Path:
    """Expand, check everything, lock the output, run, write results.csv, print the table."""
    from patrol_cli import strategies
    from patrol_cli.experiment.spec import load_spec
    from patrol_cli.experiment.sweep import SweepInterrupted, sweep
    from patrol_cli.experiment.tasks import expand
    from patrol_cli.reporting import results

    spec = load_spec(spec_path)
    tasks = expand(spec, seeds=_int_list(seeds, "--seeds"), agents=_int_list(agents, "--agents"))
    if learners_only:
        tasks = [t for t in tasks if strategies.get(t.strategy).learner]
        if not tasks:
            raise PatrolError(
                f"{spec_path}: strategies: no learning strategy (bbla, gbla) to train"
            )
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


def eval_cmd(
    spec: SpecArg,
    out: OutOpt = None,
    seeds: SeedsOpt = None,
    agents: AgentsOpt = None,
    workers: WorkersOpt = 1,
    resume: ResumeOpt = False,
    cluster: ClusterOpt = None,
    policy: PolicyOpt = None,
    rerun_changed: RerunChangedOpt = False,
) -> None:
    """Evaluate every map x strategy x agents x seed of SPEC and write OUTPUT/results.csv.

    Learners train first unless --policy gives their saved policies.
    """
    _sweep(spec, out, seeds, agents, workers, resume, cluster, policy, rerun_changed=rerun_changed)


def run_cmd(
    spec: SpecArg,
    out: OutOpt = None,
    seeds: SeedsOpt = None,
    agents: AgentsOpt = None,
    workers: WorkersOpt = 0,
    resume: ResumeOpt = False,
    cluster: ClusterOpt = None,
    svg: Annotated[bool, typer.Option(help="Also write SVG figures.")] = False,
    rerun_changed: RerunChangedOpt = False,
) -> None:
    """Train (learners), evaluate, aggregate and plot every run of SPEC."""
    out_dir = _sweep(
        spec, out, seeds, agents, workers, resume, cluster, rerun_changed=rerun_changed
    )
    from patrol_cli.reporting import figures

    for path in figures.write_all(out_dir, svg=svg):
        typer.echo(f"figure -> {path}")
