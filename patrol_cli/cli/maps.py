"""``patrol maps``: list, show and import maps.

The commands only parse, load and call into :mod:`patrol_cli.maps`. A
``PatrolError`` becomes one line on stderr and exit code 2; a ``MapWarning``
becomes one ``warning: ...`` line on stderr.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

from patrol_cli.errors import PatrolError
from patrol_cli.maps import Graph, MapWarning, import_map, list_maps, load_map
from patrol_cli.maps.info import map_summary

maps_app = typer.Typer(
    help="List, inspect and import patrol maps (own YAML, SimPatrol XML, patrolling_sim .graph).",
    no_args_is_help=True,
)


@contextmanager
def _user_errors() -> Iterator[None]:
    """Report map warnings as ``warning:`` lines and user errors as one line, exit 2."""
    caught: list[warnings.WarningMessage] = []
    error: PatrolError | None = None
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", MapWarning)
            try:
                yield
            except PatrolError as exc:
                error = exc
    finally:
        # Outside catch_warnings, so that re-shown warnings reach the real stderr.
        for w in caught:
            if issubclass(w.category, MapWarning):
                typer.echo(f"warning: {w.message}", err=True)
            else:
                warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    if error is not None:
        typer.echo(str(error), err=True)
        raise typer.Exit(2)


@maps_app.command("list")
def list_command() -> None:
    """List the shipped maps: name, nodes, edges, directed, description."""
    with _user_errors():
        graphs = [load_map(name) for name in list_maps()]
    if not graphs:
        typer.echo("no maps found", err=True)
        return
    width = max(len(g.name) for g in graphs)
    typer.echo(f"{'name':<{width}}  {'nodes':>5}  {'edges':>5}  directed  description")
    for g in graphs:
        directed = "yes" if g.directed else "no"
        typer.echo(
            f"{g.name:<{width}}  {g.n_nodes:>5}  {g.n_edges:>5}  {directed:<8}  {g.description}"
        )


@maps_app.command("show")
def show_command(
    name: Annotated[
        str,
        typer.Argument(
            metavar="NAME",
            help="Map name, file (.yaml/.xml/.graph) or ring:N, line:N, grid:RxC, roads:RxC[:S].",
        ),
    ],
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object instead of text.")
    ] = False,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Also draw the map to this image file.")
    ] = None,
    labels: Annotated[bool, typer.Option(help="Write node ids on the plot.")] = False,
) -> None:
    """Summarise one map: sizes, degrees, lengths, diameter; optionally draw it."""
    with _user_errors():
        graph = load_map(name)
        summary = map_summary(graph)
        if plot is not None:
            _save_plot(graph, plot, labels)
    if as_json:
        typer.echo(json.dumps(summary))
        return
    for key, value in summary.items():
        if isinstance(value, bool):
            value = "yes" if value else "no"
        elif isinstance(value, float):
            value = f"{value:g}"
        typer.echo(f"{key + ':':<14}{value}")
    if plot is not None:
        typer.echo(f"{'plot:':<14}{plot}")


def _save_plot(graph: Graph, out: Path, labels: bool) -> None:
    from patrol_cli.reporting.drawing import draw_map

    fig = draw_map(graph, labels=labels)
    try:
        fig.savefig(out, dpi=120)
    except (OSError, ValueError) as exc:
        raise PatrolError(f"{out}: cannot write plot: {exc}") from None


@maps_app.command("import")
def import_command(
    source_file: Annotated[
        str, typer.Argument(metavar="FILE", help="Map to import: .yaml, .xml (SimPatrol), .graph.")
    ],
    output: Annotated[
        Path, typer.Option("--out", "-o", "--output", help="Where to write the map (.yaml).")
    ],
    name: Annotated[str | None, typer.Option(help="Name of the imported map.")] = None,
    description: Annotated[str | None, typer.Option(help="One line about the map.")] = None,
    source: Annotated[str | None, typer.Option(help="Where the map comes from.")] = None,
) -> None:
    """Load a map with any loader, validate it, and write it in patrol's YAML format."""
    with _user_errors():
        graph = import_map(source_file, output, name=name, description=description, source=source)
    directed = "directed" if graph.directed else "undirected"
    typer.echo(
        f"wrote {output}: {graph.name}, {graph.n_nodes} nodes, {graph.n_edges} edges, {directed}"
    )
