"""``patrol train``: the learning runs of a spec; it only parses, loads and calls."""

from __future__ import annotations

from typing import Annotated

import typer

from patrol_cli.cli.run import (
    WORKERS,
    AgentsOpt,
    DryRunOpt,
    ForceOpt,
    OutOpt,
    RerunChangedOpt,
    SeedsOpt,
    SpecArg,
    WorkersOpt,
    _redraw,
    _sweep,
)


def train_cmd(
    spec: SpecArg,
    out: OutOpt = None,
    seeds: SeedsOpt = None,
    agents: AgentsOpt = None,
    workers: WorkersOpt = WORKERS,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Continue the result set in the output directory: skip its COMPLETED runs, "
            "continue the others from their checkpoints.",
        ),
    ] = False,
    force: ForceOpt = False,
    rerun_changed: RerunChangedOpt = False,
    dry_run: DryRunOpt = False,
    device: Annotated[
        str,
        typer.Option(help="gnn training: torch device (cpu, or cuda where a GPU is present)."),
    ] = "cpu",
    processes: Annotated[
        int | None,
        typer.Option(
            min=1,
            help="gnn training: processes under torch.distributed (default: the spec's).",
        ),
    ] = None,
) -> None:
    """Train and evaluate the learning strategies (bbla, gbla) of SPEC into OUT.

    Every run directory gets the saved policy (policy.npz), the learning curve
    (curve.csv), the last checkpoint and the metrics; OUT/results.csv holds the
    evaluations. Evaluate the saved policies again into another directory with
    `patrol eval SPEC --policy OUT --out OTHER`.

    A spec with a top-level `neural:` block trains the graph-neural patroller (gnn)
    on generated maps instead: OUT gets policy.pt, checkpoint.pt, curve.csv and
    tensorboard/; --resume continues from the checkpoint. Evaluate it with a spec
    naming `{name: gnn, policy: OUT/policy.pt}`.
    """
    from patrol_cli.experiment import neural

    if neural.is_neural_spec(spec):
        policy = neural.train_neural(
            neural.load_neural_spec(spec), out, device=device, resume=resume,
            processes=processes,
        )  # fmt: skip
        typer.echo(f"policy -> {policy}")
        return
    out_dir = _sweep(
        spec,
        out,
        seeds,
        agents,
        workers,
        resume,
        learners_only=True,
        rerun_changed=rerun_changed,
        force=force,
        dry_run=dry_run,
    )
    if resume or rerun_changed:
        _redraw(out_dir)
