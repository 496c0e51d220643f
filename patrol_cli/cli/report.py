"""``patrol plot`` and ``patrol report``: figures and REPORT.md from output directories."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from patrol_cli.errors import PatrolError


def plot_cmd(
    output: Annotated[Path, typer.Argument(help="An output directory with results.csv.",
                                           file_okay=False)],
    svg: Annotated[bool, typer.Option(help="Also write SVG figures.")] = False,
    run: Annotated[str | None, typer.Option(
        help="Run directory name for the territories figure (default: one per map).")] = None,
    style: Annotated[str, typer.Option(
        help="fig4/worst: lines (medians with IQR bars per strategy) or paper (the paper's "
        "Fig. 4: one bar group per population).")] = "lines",
    mean: Annotated[bool, typer.Option(
        "--mean", help="fig4/worst: also draw the mean with its 95 % CI.")] = False,
) -> None:
    """Draw fig4, worst, fig3, curves and territories from an output directory."""
    from patrol_cli.reporting import figures

    if style not in ("lines", "paper"):
        raise PatrolError(f"--style: lines or paper, not {style!r}")
    for path in figures.write_all(output, svg=svg, territory_run=run, style=style,
                                  show_mean=mean):
        typer.echo(f"figure -> {path}")


def report_cmd(
    fig3: Annotated[Path, typer.Option(help="Output directory of the Fig. 3 spec.")],
    fig4: Annotated[Path, typer.Option(help="Output directory of the Fig. 4 spec.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Where REPORT.md goes.")],
    wall: Annotated[float | None, typer.Option(help="Total wall time (s) to record.")] = None,
    notes: Annotated[Path | None, typer.Option(
        help="Markdown file appended as 'What we learned'.")] = None,
) -> None:
    """Write REPORT.md: tables, figures and the paper's claims checked from the numbers."""
    from patrol_cli.reporting import report

    path = report.write_report(fig3, fig4, out, wall_s=wall, notes=notes)
    typer.echo(f"report -> {path}")
