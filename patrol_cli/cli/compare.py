"""``patrol compare``: two result sets, median differences and their significance."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from patrol_cli.errors import PatrolError


def compare_cmd(
    out_a: Annotated[
        Path, typer.Argument(help="Output directory A (the reference).", show_default=False)
    ],
    out_b: Annotated[
        Path, typer.Argument(help="Output directory B (compared with A).", show_default=False)
    ],
    metric: Annotated[
        str, typer.Option(help="A results.csv column.")
    ] = "normalized_average_idleness",
    against: Annotated[
        str | None,
        typer.Option(
            help="Compare every strategy of B with this strategy of A (e.g. hc, or "
            "'hc\\[w_d=0.5]' with parameters). Default: the same strategy on both sides."
        ),
    ] = None,
    markdown: Annotated[
        Path | None,
        typer.Option(
            "--markdown", "-o", dir_okay=False, help="Also write the table as Markdown here."
        ),
    ] = None,
    boot: Annotated[int, typer.Option(min=100, help="Bootstrap resamples.")] = 10_000,
    seed: Annotated[int, typer.Option(help="Seed of the bootstrap's generator.")] = 0,
) -> None:
    """Compare two result sets: median differences, bootstrap intervals, Mann–Whitney p.

    For each map x weights x agents x strategy: the difference of medians, B - A.

    With its bootstrap 95 % interval and a two-sided Mann–Whitney U p (significant: p < 0.05).

    To test every strategy of a study against a baseline: patrol compare OUT OUT --against hc.
    """
    from patrol_cli import atomic
    from patrol_cli.reporting import results, statistics

    frames = []
    for out in (out_a, out_b):
        csv = out / "results.csv"
        if not csv.is_file():
            raise PatrolError(f"{out}: no results.csv; run `patrol eval` or `patrol run` first")
        df = results.read_csv(csv)
        missing = [c for c in [*statistics.KEYS, "strategy"] if c not in df.columns]
        if missing:
            raise PatrolError(f"{csv}: no column {missing[0]!r}; is it a patrol results.csv?")
        if metric not in df.columns:
            raise PatrolError(
                f"{csv}: --metric: no column {metric!r}; choose one of: "
                f"{', '.join(c for c in df.columns if df[c].dtype.kind == 'f')}"
            )
        frames.append(df)
    table = statistics.compare(*frames, value=metric, against=against, n_boot=boot, seed=seed)
    if against is not None and out_a.resolve() == out_b.resolve():
        table = table[table["b"] != against].reset_index(drop=True)  # not the baseline itself
    if table.empty:
        what = f"strategy {against!r} in {out_a}" if against else "map, agents and strategy"
        raise PatrolError(f"{out_b}: nothing to compare: no group shares its {what}")
    typer.echo(f"{metric}: B = {out_b} against A = {out_a}")
    typer.echo(statistics.to_text(table))
    if markdown is not None:
        atomic.write_text(
            markdown,
            f"`{metric}`: B = `{out_b}` against A = `{out_a}`\n\n"
            + statistics.to_markdown(table)
            + "\n",
        )
        typer.echo(f"markdown -> {markdown}")
