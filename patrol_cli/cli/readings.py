"""``patrol readings``: the pre-registered readings study (issue #9); it only parses and calls."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer


def readings_cmd(
    out: Annotated[Path, typer.Option("--out", "-o", help="Output directory.")] = Path(
        "results/readings"),
    specs: Annotated[Path, typer.Option(help="Directory of the study's committed specs.",
                                        file_okay=False)] = Path("configs/readings"),
    workers: Annotated[
        int, typer.Option(help="Worker processes (1 = serial in-process; 0 = all cores).")
    ] = 0,
    resume: Annotated[
        bool, typer.Option(help="Skip runs already COMPLETED in the output.")
    ] = False,
    train_cycles: Annotated[int | None, typer.Option(
        help="Dry run: override every spec's train.cycles (the report says DRY RUN).")] = None,
    report_only: Annotated[bool, typer.Option(
        help="Only write READINGS.md from the results already in OUTPUT.")] = False,
    wall: Annotated[float | None, typer.Option(
        help="Only with --report-only: the study's wall time (s) to record (a full run "
        "measures its own).")] = None,
    notes: Annotated[Path | None, typer.Option(
        help="Markdown appended as 'What the claims depend on'.")] = Path("docs/readings-notes.md"),
) -> None:
    """Run every reading of the paper (configs/readings) and write OUTPUT/READINGS.md.

    Phase 1 runs the committed specs; then the combined reading (chosen after the fact
    by the rule in docs/readings.md) runs whatever arms it still needs.
    """
    from patrol_cli.errors import PatrolError
    from patrol_cli.studies import readings

    t0 = time.perf_counter()
    if report_only:
        if train_cycles is not None:
            raise PatrolError("--train-cycles: only for a run; --report-only reads the "
                              "training cycles from the results")
        data = readings.load_study(out)
        by = f"`patrol readings --report-only` (results already in {out.as_posix()})"
    else:
        if wall is not None:
            raise PatrolError("--wall: only with --report-only (a run measures its own wall "
                              "time)")
        data = readings.run_study(out, specs, workers, resume, train_cycles)
        wall = time.perf_counter() - t0
        by = ("`patrol readings` (what `make reproduce-readings` runs)" if train_cycles is None
              else f"`patrol readings --train-cycles {train_cycles}`")
    path = readings.write(out, data, wall_s=wall, notes=notes, specs=specs, generated_by=by)
    typer.echo(f"readings -> {path}")
