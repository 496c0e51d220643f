"""The screen of the ``beyond`` preset's neighbours: its pre-registered selection rule, computed.

Reads the ``results.csv`` of the screen's stages (stage 1, and stage 2 if it ran) and
prints, per arm, the median / Single Cycle in every (map, population) cell, the runs that
left a node unvisited, and the selection rule's numbers (docs/beyond-notes.md, "The second
search"):

* ``D`` (distance to the goal): the sum over the 10 cells of
  ``max(0, median / (1.10 · SC) - 1, median / HC - 1)``; 0 means every cell meets the goal;
* eligible: no run of the arm left a node unvisited;
* stage 2: the changes of every eligible stage-1 arm with ``D`` below the control's,
  merged into one arm (a field two arms set comes from the arm of lower ``D``), if at
  least two arms qualify;
* the best arm: lowest ``D`` among eligible arms; arms within 0.02 of it are ranked by
  fewer changed fields, then ``D``. It wins (ships as ``beyond2``) only if its ``D`` is at
  most 0.9 times the control's.

    python tools/beyond_screen.py results/beyond/explore-r2 [results/beyond/explore-r2b]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

VALUE = "normalized_average_idleness"
CONTROL = "preset=beyond"
SC_MARGIN = 1.10
WIN = 0.9
TIE = 0.02


def load(dirs: list[Path]) -> pd.DataFrame:
    """The screens' results, concatenated."""
    frames = [pd.read_csv(Path(d) / "results.csv") for d in dirs]
    df = pd.concat(frames, ignore_index=True)
    df["params"] = df["params"].fillna("").astype(str)
    return df


def changes(params: str) -> dict[str, str]:
    """The arm's overrides of the control (every ``key=value`` but the preset)."""
    pairs = dict(p.split("=", 1) for p in params.split(",") if p)
    pairs.pop("preset", None)
    return pairs


def score(df: pd.DataFrame) -> pd.DataFrame:
    """One row per learner arm: per-cell ratios, starved runs, D, eligibility."""
    cells = df[["map", "agents"]].drop_duplicates().sort_values(["map", "agents"])
    med = df.groupby(["strategy", "params", "map", "agents"])[VALUE].median()
    rows = []
    for (s, p), arm in df[df["strategy"].isin(["bbla", "gbla"])].groupby(["strategy", "params"]):
        row = {"arm": f"{s}[{p}]", "params": p, "changes": changes(p), "D": 0.0, "starved": 0}
        for m, a in cells.itertuples(index=False):
            x = med[(s, p, m, a)]
            sc, hc = med[("sc", "", m, a)], med[("hc", "", m, a)]
            starved = int(
                (arm.loc[(arm["map"] == m) & (arm["agents"] == a), "unvisited_nodes"] > 0).sum()
            )
            row[f"{m}/{a}"] = f"{x / sc:.2f}" + (f" ({starved})" if starved else "")
            row["D"] += max(0.0, x / (SC_MARGIN * sc) - 1.0, x / hc - 1.0)
            row["starved"] += starved
        row["eligible"] = row["starved"] == 0
        rows.append(row)
    return pd.DataFrame(rows).sort_values("D").reset_index(drop=True)


def stage2(table: pd.DataFrame) -> dict[str, str] | None:
    """The merged changes of every eligible arm better than the control, or None."""
    d0 = float(table.loc[table["params"] == CONTROL, "D"].iloc[0])
    better = table[table["eligible"] & (table["D"] < d0) & (table["params"] != CONTROL)]
    better = better[better["changes"].map(len) > 0]
    if len(better) < 2:
        return None
    merged: dict[str, str] = {}
    for ch in better.sort_values("D", ascending=False)["changes"]:
        merged.update(ch)  # the lower D is applied last, so it wins a shared field
    return merged


def select(table: pd.DataFrame) -> tuple[str | None, str]:
    """The best eligible arm and whether it wins over the control."""
    d0 = float(table.loc[table["params"] == CONTROL, "D"].iloc[0])
    ok = table[table["eligible"]].copy()
    if ok.empty:
        return None, "no eligible arm"
    best_d = float(ok["D"].min())
    near = ok[ok["D"] <= best_d + TIE].copy()
    near["n_changes"] = near["changes"].map(len)
    best = near.sort_values(["n_changes", "D"]).iloc[0]
    wins = best["params"] != CONTROL and float(best["D"]) <= WIN * d0
    verdict = (
        f"best eligible arm {best['arm']} (D = {best['D']:.3f}; control D = {d0:.3f}, "
        f"threshold {WIN * d0:.3f}): " + ("WINS" if wins else "does not win")
    )
    return (best["arm"] if wins else None), verdict


def main() -> None:
    """Print the arms' table, the stage-2 arm and the verdict."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    args = ap.parse_args()
    table = score(load(args.dirs))
    cols = [c for c in table.columns if "/" in c]
    print("| arm | " + " | ".join(cols) + " | D | eligible |")
    print("|---|" + "---:|" * len(cols) + "---:|---|")
    for _, r in table.iterrows():
        print(
            f"| `{r['arm']}` | "
            + " | ".join(r[c] for c in cols)
            + f" | {r['D']:.3f} | {'yes' if r['eligible'] else 'no'} |"
        )
    merged = stage2(table)
    print(
        f"\nstage 2 (merged changes of the eligible arms better than the control): "
        f"{merged if merged else 'none (fewer than two qualify)'}"
    )
    print(select(table)[1])


if __name__ == "__main__":
    main()
