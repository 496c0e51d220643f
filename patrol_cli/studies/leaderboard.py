"""LEADERBOARD.md: every strategy on every map at every team size, from one ``results.csv``.

The reporting side of ``make leaderboard`` (the runs come from
``configs/leaderboard.yaml`` through :func:`patrol_cli.experiment.sweep.sweep`, as
every spec's). Everything here is
computed from the results table:

* per map, three tables strategy × team size of the median over seeds of the
  normalized average idleness, the normalized worst idleness and the visit-interval
  quadratic mean (time units: cycles in the ideal world), the best strategy of each
  column in bold, with the Single-Cycle prediction and the lower bound
  (:mod:`patrol_cli.experiment.bounds`) as rows;
  a cell marked † had a node left unvisited in at least one seed's window;
* across maps, the rank of every strategy in every (map, team size) cell by median
  normalized average idleness (1 = best, ties share the mean rank), summarised as
  mean rank, its standard deviation, the median and the best and worst rank, and a
  heatmap of the mean rank per map.

Run as ``patrol study leaderboard [--workers N] [--resume] [--report-only]``.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from patrol_cli import atomic, machine
from patrol_cli.errors import PatrolError
from patrol_cli.reporting import results

AVG = "normalized_average_idleness"
WORST = "normalized_worst_idleness"
QMEAN = "interval_qmean"
METRICS = (
    (
        AVG,
        "median normalized average idleness",
        "sc_predicted_normalized_average",
        "lower_bound_normalized_average",
    ),
    (WORST, "median normalized worst idleness", "sc_predicted_normalized_worst", None),
    (QMEAN, "median visit-interval quadratic mean (time units)", "sc_period", None),
)


def label(strategy: str, params: str) -> str:
    """``name`` or ``name[k=v]``."""
    return strategy + (f"[{params}]" if params else "")


def prepare(df: pd.DataFrame) -> pd.DataFrame:
    """Add the ``entry`` column (strategy with parameters) and the SC period C/r."""
    df = df.copy()
    df["params"] = df["params"].fillna("").astype(str)
    df["entry"] = [label(s, p) for s, p in zip(df["strategy"], df["params"], strict=True)]
    df["sc_period"] = df["sc_tour_cycles"] / df["agents"]
    if "world" in df.columns:  # a period in the world's time units, as the intervals are
        from patrol_cli.sim.world import world_of

        res = {w: world_of(w).resolution for w in df["world"].fillna("ideal").unique()}
        df["sc_period"] /= df["world"].fillna("ideal").map(res)
    return df


def medians(df: pd.DataFrame, value: str) -> pd.DataFrame:
    """Median over seeds, entries × team sizes, for one map."""
    return df.pivot_table(
        index="entry", columns="agents", values=value, aggfunc="median", sort=False
    )


def ranks(df: pd.DataFrame) -> pd.DataFrame:
    """Rank of every entry in every (map, agents) cell by median normalized average idleness."""
    med = df.groupby(["map", "agents", "entry"], sort=False)[AVG].median().reset_index()
    med["rank"] = med.groupby(["map", "agents"])[AVG].rank(method="average")
    return med


def rank_table(rk: pd.DataFrame) -> pd.DataFrame:
    """Mean rank with its spread per entry, best first."""
    g = rk.groupby("entry")["rank"]
    table = pd.DataFrame(
        {
            "mean rank": g.mean(),
            "std": g.std(ddof=1).fillna(0.0),
            "median": g.median(),
            "best": g.min(),
            "worst": g.max(),
            "cells": g.size(),
        }
    )
    return table.sort_values(["mean rank", "median"], kind="stable")


def _fmt(x: float, digits: int) -> str:
    return "—" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{digits}f}"


def map_table(
    df: pd.DataFrame, value: str, sc_col: str, lb_col: str | None, order: list[str]
) -> str:
    """One map's Markdown table: entries × team sizes, best per column bold, reference rows."""
    med = medians(df, value).reindex(order)
    unvisited = df.pivot_table(
        index="entry", columns="agents", values="unvisited_nodes", aggfunc="max", sort=False
    ).reindex(order)
    cols = sorted(med.columns)
    digits = 1 if value == QMEAN else 3
    head = "| strategy | " + " | ".join(f"{a}" for a in cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 1)]
    best = {a: med[a].min() for a in cols}
    for entry in order:
        cells = []
        for a in cols:
            x = med.at[entry, a]
            if np.isnan(x):
                cells.append("—")
                continue
            text = _fmt(float(x), digits)
            if unvisited.at[entry, a] > 0:
                text += " †"
            cells.append(f"**{text}**" if np.isclose(x, best[a], rtol=0, atol=0) else text)
        lines.append(f"| {entry} | " + " | ".join(cells) + " |")
    refs = df.groupby("agents")[[sc_col] + ([lb_col] if lb_col else [])].first()
    name = "SC period C/r" if sc_col == "sc_period" else "SC prediction"
    lines.append(
        f"| *{name}* | "
        + " | ".join(f"*{_fmt(float(refs.at[a, sc_col]), digits)}*" for a in cols)
        + " |"
    )
    if lb_col:
        lines.append(
            "| *lower bound* | "
            + " | ".join(f"*{_fmt(float(refs.at[a, lb_col]), digits)}*" for a in cols)
            + " |"
        )
    return "\n".join(lines)


def heatmap(rk: pd.DataFrame, order: list[str]):
    """Figure: mean rank of every entry (rows) on every map (columns), annotated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = rk.pivot_table(index="entry", columns="map", values="rank", aggfunc="mean")
    table = table.reindex(order)
    fig, ax = plt.subplots(figsize=(1.0 + 0.62 * table.shape[1], 1.2 + 0.42 * table.shape[0]))
    im = ax.imshow(table.to_numpy(), cmap="viridis_r", aspect="auto")
    ax.set_xticks(range(table.shape[1]), table.columns, rotation=60, ha="right")
    ax.set_yticks(range(table.shape[0]), table.index)
    for i in range(table.shape[0]):
        for j in range(table.shape[1]):
            x = table.iat[i, j]
            if not np.isnan(x):
                ax.text(
                    j,
                    i,
                    f"{x:.1f}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if x > np.nanmean(table.to_numpy()) else "black",
                )
    fig.colorbar(im, ax=ax, label="mean rank over team sizes (1 = best)")
    ax.set_title("Mean rank by median normalized average idleness")
    fig.tight_layout()
    return fig


def write_leaderboard(
    runs: Path, out: Path, wall_s: float | None = None, made_by: str = "make leaderboard"
) -> Path:
    """Read ``runs/results.csv``; write ``out/LEADERBOARD.md`` and ``out/leaderboard_ranks.png``.

    ``made_by`` is the command the report names (the board in another world comes from
    ``make rankings``).
    """
    csv = runs / "results.csv"
    if not csv.is_file():
        raise PatrolError(f"{csv}: no results table; run the leaderboard spec first")
    df = results.read_csv(csv)
    missing = [
        c for c in ("sc_tour_cycles", "lower_bound_normalized_average", AVG) if c not in df.columns
    ]
    if missing:
        raise PatrolError(f"{csv}: missing columns {', '.join(missing)}")
    df = prepare(df)
    rk = ranks(df)
    table = rank_table(rk)
    order = list(table.index)
    from patrol_cli.reporting import figures

    fig = heatmap(rk, order)
    figures.save(fig, out / "leaderboard_ranks")

    n_runs = len(df)
    maps = list(dict.fromkeys(df["map"]))
    lines = [
        "# Leaderboard: every strategy, every shipped map, every team size",
        "",
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by `{made_by}` "
        "from `configs/leaderboard.yaml` (edit it to add a strategy: one line).",
        "",
        f"- {n_runs} runs: {df['entry'].nunique()} strategies × {len(maps)} maps × team sizes "
        f"{', '.join(str(a) for a in sorted(df['agents'].unique()))} (each where the map has at "
        f"least that many nodes) × {df['seed'].nunique()} seeds; "
        f"{int(df['cycles'].iloc[0])} measured cycles after {int(df['warmup'].iloc[0])} of "
        f"warm-up; weights {', '.join(sorted(df['weights'].unique()))}; random distinct starts.",
        f"- world: {_world(df)}",
        f"- machine: {machine.describe()}",
    ]
    if wall_s is not None:
        lines.append(
            f"- wall time of `{made_by}` (runs and this report): {wall_s:.0f} s "
            f"({wall_s / 60:.1f} min)"
        )
    lines += [
        f"- sum of the runs' own wall times: {df['wall_s'].sum():.0f} s",
        "",
        "Values are medians over seeds. Idleness is normalized by agents / nodes (eq. 1 of "
        "Santana et al. 2004); the interval quadratic mean is in the world's time units "
        "(cycles in the ideal world). **Bold**: best in its column. †: a node was left "
        "unvisited in some seed's window. *SC prediction*: agents evenly spaced on the "
        "Single-Cycle walk of C cycles; *lower bound*: no strategy can do better (see "
        "`patrol_cli/experiment/bounds.py`); *SC period C/r*: Single Cycle's revisit interval. "
        + (
            "The learners, trained per map, are in [LEARNERS.md](LEARNERS.md) "
            "(`make leaderboard-learners`)."
            if (out / "LEARNERS.md").is_file()
            else "Learners are not on this board (they need training per map; "
            "`make leaderboard-learners` writes LEARNERS.md)."
        ),
        "",
        "## Across maps: rank by median normalized average idleness",
        "",
        "Rank 1 is the best strategy of a (map, team size) cell; the statistics are over all "
        f"{int(table['cells'].max())} cells a strategy played.",
        "",
        "| strategy | mean rank | std | median | best | worst | cells |",
        "|---|---|---|---|---|---|---|",
    ]
    for entry, row in table.iterrows():
        lines.append(
            f"| {entry} | {row['mean rank']:.2f} | {row['std']:.2f} | "
            f"{row['median']:.1f} | {row['best']:.0f} | {row['worst']:.0f} | "
            f"{int(row['cells'])} |"
        )
    lines += ["", "![Mean rank per map](leaderboard_ranks.png)", ""]
    for m in maps:
        part = df[df["map"] == m]
        lines += [
            f"## {m}",
            "",
            f"{int(part['sc_tour_cycles'].iloc[0])}-cycle Single-Cycle walk.",
            "",
        ]
        present = [e for e in order if e in set(part["entry"])]
        for value, title, sc_col, lb_col in METRICS:
            lines += [f"**{title}**", "", map_table(part, value, sc_col, lb_col, present), ""]
    path = out / "LEADERBOARD.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path


def _world(df: pd.DataFrame) -> str:
    """The runs' world (``patrol_cli.sim.world``): ideal unless the table says otherwise."""
    if "world" not in df.columns:
        return "ideal (one speed, integer travel times, no noise, perfect sharing)"
    worlds = sorted(str(w) for w in df["world"].fillna("ideal").unique())
    return ", ".join(f"`{w}`" for w in worlds) + " (see `patrol_cli/sim/world.py`)"


__all__ = ["rank_table", "ranks", "write_leaderboard"]
