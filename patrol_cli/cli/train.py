"""``patrol train``: the learning runs of a spec; it only parses, loads and calls."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from patrol_cli.cli.run import RerunChangedOpt, _sweep


def train_cmd(
    spec: Annotated[
        Path, typer.Argument(help="YAML experiment spec.", dir_okay=False, show_default=False)
    ],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Output directory.")] = None,
    seeds: Annotated[str | None, typer.Option(help="Override seeds, e.g. 0,1,2.")] = None,
    agents: Annotated[
        str | None, typer.Option(help="Override population sizes, e.g. 5,10.")
    ] = None,
    workers: Annotated[
        int, typer.Option(help="Worker processes (1 = serial in-process; 0 = all cores).")
    ] = 1,
    resume: Annotated[
        bool,
        typer.Option(help="Skip COMPLETED runs; continue the others from their checkpoints."),
    ] = False,
    rerun_changed: RerunChangedOpt = False,
) -> None:
    """Train and evaluate the learning strategies (bbla, gbla) of SPEC.

    Every run directory gets the saved policy (policy.npz), the learning curve
    (curve.csv), the last checkpoint and the metrics; OUTPUT/results.csv holds the
    evaluations. Evaluate saved policies again with `patrol eval SPEC --policy OUTPUT`.
    """
    _sweep(
        spec, out, seeds, agents, workers, resume, learners_only=True, rerun_changed=rerun_changed
    )
