"""``patrol plot`` and ``patrol report``: figures and REPORT.md from output directories."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from patrol_cli.errors import PatrolError


def plot_cmd(
    outputs: Annotated[
        list[Path],
        typer.Argument(
            help="An output directory with results.csv; or 'timeline' and one or more of them.",
            metavar="OUTPUT | timeline OUTPUT...",
        ),
    ],
    svg: Annotated[bool, typer.Option(help="Also write SVG figures.")] = False,
    run: Annotated[
        str | None,
        typer.Option(help="Run directory name for the territories figure (default: one per map)."),
    ] = None,
    style: Annotated[
        str,
        typer.Option(
            help="fig4/worst: lines (medians with IQR bars per strategy) or paper (the paper's "
            "Fig. 4: one bar group per population)."
        ),
    ] = "lines",
    mean: Annotated[
        bool, typer.Option("--mean", help="fig4/worst: also draw the mean with its 95 % CI.")
    ] = False,
    value: Annotated[
        str,
        typer.Option(
            help="timeline: the series.csv column to draw (average_idleness, worst_idleness, "
            "weighted_average_idleness, weighted_worst_idleness, agents)."
        ),
    ] = "average_idleness",
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="timeline: the figure's path without suffix (default: "
            "OUTPUT/timeline of the first directory).",
            dir_okay=False,
        ),
    ] = None,
) -> None:
    """Draw fig4, worst, fig3, curves and territories from an output directory.

    patrol plot timeline OUTPUT... draws the runs' windowed idleness instead
    (their series.csv: runs with events or eval: {series: true}) over the
    evaluation's cycles: per strategy the median over seeds and its IQR band,
    each event a dashed line; several directories' runs share one figure.
    """
    from patrol_cli.reporting import figures

    if outputs[0] == Path("timeline"):  # ./timeline is a directory of that name
        _timeline(outputs[1:], value, out, svg)
        return
    if len(outputs) > 1:
        raise PatrolError(
            f"OUTPUT: one output directory, not {len(outputs)} (patrol plot timeline takes many)"
        )
    output = outputs[0]
    if style not in ("lines", "paper"):
        raise PatrolError(f"--style: lines or paper, not {style!r}")
    for path in figures.write_all(output, svg=svg, territory_run=run, style=style, show_mean=mean):
        typer.echo(f"figure -> {path}")


def report_cmd(
    fig3: Annotated[Path, typer.Option(help="Output directory of the Fig. 3 spec.")],
    fig4: Annotated[Path, typer.Option(help="Output directory of the Fig. 4 spec.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Where REPORT.md goes.")],
    wall: Annotated[float | None, typer.Option(help="Total wall time (s) to record.")] = None,
    notes: Annotated[
        Path | None, typer.Option(help="Markdown file appended as 'What we learned'.")
    ] = None,
) -> None:
    """Write REPORT.md: tables, figures and the paper's claims checked from the numbers."""
    from patrol_cli.reporting import report

    path = report.write_report(fig3, fig4, out, wall_s=wall, notes=notes)
    typer.echo(f"report -> {path}")


def _timeline(outputs: list[Path], value: str, out: Path | None, svg: bool) -> None:
    """``patrol plot timeline``: the timeline of the runs of ``outputs``."""
    from patrol_cli.reporting.figures import save
    from patrol_cli.reporting.timeline import VALUES, load_runs, timeline

    if not outputs:
        raise PatrolError("timeline: give one or more output directories")
    if value not in VALUES:
        raise PatrolError(f"--value: one of {', '.join(VALUES)}, not {value!r}")
    series, events = load_runs(outputs)
    fig = timeline(series, value, events, title=", ".join(p.name for p in outputs))
    for path in save(fig, out if out is not None else outputs[0] / "timeline", svg):
        typer.echo(f"figure -> {path}")
