"""Tables and chosen defaults of the heuristic tuning sweep (configs/tune-heuristics.yaml).

Run the sweep first (``patrol eval configs/tune-heuristics.yaml --workers 2``), then::

    python tools/tune_heuristics.py [results/tune-heuristics/results.csv]

Prints Markdown: for every strategy variant the mean normalized average idleness over
seeds in each (map, agents) cell, the mean over the cells with its standard error (from
the seed-to-seed spread of every cell), and its mean ratio to the best variant of the
cell. Then, per tuned strategy (hcr, hpcc, hc), the defaults to set:

1. a variant that starves a node is not admissible: one that left a node unvisited in a
   sweep run, or does so on a shipped map (maps/*.yaml, 1, 2, 3 and 5 agents, 3 seeds,
   30 000 cycles after 3 000 of warm-up; :func:`starves`), candidates tried best first;
2. among the admissible, the lowest mean over the cells;
3. one-standard-error rule: of the admissible variants within one standard error of it,
   the one with the smallest λ (the plain shortest path is the simplest and fastest
   pathfinder), then the lowest mean.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from patrol_cli import strategies
from patrol_cli.maps import MAPS_DIR, load_map
from patrol_cli.sim import Simulation

TUNED = ("hcr", "hpcc", "hc")
VALUE = "normalized_average_idleness"


def cell_means(df: pd.DataFrame) -> pd.DataFrame:
    """Mean over seeds per variant (rows) and ``<map> r=<agents>`` cell (columns), + summaries."""
    df = df.assign(
        variant=[
            s + (f"[{p}]" if p else "")
            for s, p in zip(df["strategy"], df["params"].fillna(""), strict=True)
        ]
    )
    table = df.pivot_table(
        index=["strategy", "variant"], columns=["map", "agents"], values=VALUE, aggfunc="mean"
    )
    table.columns = [f"{m} r={a}" for m, a in table.columns]
    cells = table.copy()
    var = df.pivot_table(
        index=["strategy", "variant"],
        columns=["map", "agents"],
        values=VALUE,
        aggfunc=lambda x: x.var(ddof=1) / x.size,
    )
    table["mean"] = cells.mean(axis=1)
    table["se"] = var.sum(axis=1).map(math.sqrt) / cells.shape[1]
    table["vs best"] = (cells / cells.min(axis=0)).mean(axis=1)
    return table


def parse_params(text: str) -> dict:
    """``lambda=0.5,w_d=2,w_i=1`` -> ``{"lambda": 0.5, "w_d": 2.0, "w_i": 1.0}``."""
    return {k: float(v) for k, v in (kv.split("=") for kv in text.split(",") if kv)}


def starves(name: str, params: dict, seeds: int = 3) -> list[str]:
    """The (map, agents, seed) runs of the shipped maps in which a node was never visited."""
    strategy = strategies.get(name)
    bad = []
    for path in sorted(MAPS_DIR.glob("*.yaml")):
        graph = load_map(path)
        for agents in (1, 2, 3, 5):
            for seed in range(seeds):
                sim = Simulation(
                    graph,
                    strategy,
                    agents,
                    np.random.default_rng(seed),
                    params=strategy.make_params(params),
                )
                if sim.run(30_000, warmup=3_000).unvisited_nodes:
                    bad.append(f"{path.stem} r={agents} s={seed}")
    return bad


def choose(table: pd.DataFrame, df: pd.DataFrame, name: str) -> tuple[str, list[str]]:
    """The default variant of ``name`` by the rules of the module docstring; and the notes."""
    rows = table.loc[name].sort_values("mean")
    sweep_unvisited = (
        df[df["strategy"] == name].groupby(df["params"].fillna(""))["unvisited_nodes"].sum()
    )
    notes, admissible = [], []
    for variant in rows.index:
        params = variant[len(name) + 1 : -1] if "[" in variant else ""
        if sweep_unvisited.get(params, 0) > 0:
            notes.append(f"`{variant}` left nodes unvisited in the sweep")
            continue
        if not admissible:  # check shipped maps until the first admissible one is found
            bad = starves(name, parse_params(params))
            if bad:
                maps = sorted({b.split()[0] for b in bad})
                counts = ", ".join(
                    f"{m} ({sum(b.startswith(m + ' ') for b in bad)}/12 runs)" for m in maps
                )
                notes.append(f"`{variant}` starves nodes on {counts}")
                continue
        admissible.append(variant)
    best = admissible[0]
    limit = rows.loc[best, "mean"] + rows.loc[best, "se"]
    close = [v for v in admissible if rows.loc[v, "mean"] <= limit]
    lam = {v: parse_params(v[len(name) + 1 : -1]).get("lambda", 0.0) for v in close}
    chosen = min(close, key=lambda v: (lam[v], rows.loc[v, "mean"]))
    notes.append(
        f"lowest admissible mean: `{best}` {rows.loc[best, 'mean']:.3f} ± "
        f"{rows.loc[best, 'se']:.3f}; within one standard error: "
        + ", ".join(f"`{v}`" for v in close)
    )
    return chosen, notes


def markdown(table: pd.DataFrame) -> str:
    """The table as Markdown, cells to three decimals."""
    cols = [c for c in table.columns if c not in ("mean", "se", "vs best")]
    head = ["variant", *cols, "mean ± se", "× best"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (_, variant), row in table.iterrows():
        cells = [f"{row[c]:.3f}" for c in cols]
        cells += [f"**{row['mean']:.3f}** ± {row['se']:.3f}", f"{row['vs best']:.2f}"]
        lines.append(f"| `{variant}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(path: str = "results/tune-heuristics/results.csv") -> None:
    """Print the sweep table and the chosen defaults."""
    df = pd.read_csv(Path(path), dtype={"params": str})
    table = cell_means(df).sort_values(["strategy", "mean"])
    print(markdown(table))
    print("\nChosen defaults (rules in the module docstring):\n")
    for name in TUNED:
        if name not in table.index.get_level_values(0):
            continue
        chosen, notes = choose(table, df, name)
        print(f"- `{name}`: `{chosen}` (mean {table.loc[(name, chosen), 'mean']:.3f})")
        for note in notes:
            print(f"  - {note}")


if __name__ == "__main__":
    main(*sys.argv[1:])
