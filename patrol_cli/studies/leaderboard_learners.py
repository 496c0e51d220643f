"""LEARNERS.md: the learners, trained per map, beside the leaderboard's non-learners.

The reporting side of ``make leaderboard-learners`` (the runs come from
``configs/leaderboard-learners.yaml``). Every learner cell (map, team size) is a
learner trained on that map at that team size and evaluated there; the report sets
the median over seeds beside, from the main board's ``results.csv``, the best
non-learner of the cell, Single Cycle and the Heuristic Coordinator, and gives each
learner's place on the board: 1 + the number of the board's strategies whose median is
strictly lower.

Run as ``patrol study leaderboard-learners`` (after ``patrol study leaderboard``).
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from patrol_cli import atomic, machine
from patrol_cli.errors import PatrolError
from patrol_cli.reporting import results
from patrol_cli.studies.leaderboard import AVG, WORST, _fmt, prepare

BEST = "best non-learner"


def _read(runs: Path, what: str) -> pd.DataFrame:
    csv = runs / "results.csv"
    if not csv.is_file():
        raise PatrolError(f"{csv}: no results table; run {what} first")
    return prepare(results.read_csv(csv))


def places(learn: pd.DataFrame, board: pd.DataFrame) -> pd.DataFrame:
    """Per learner entry, map and team size: its median, the board's best and its place."""
    lm = learn.groupby(["map", "agents", "entry"], sort=False)[AVG].median().reset_index()
    bm = board.groupby(["map", "agents", "entry"], sort=False)[AVG].median().reset_index()
    rows = []
    for r in lm.itertuples(index=False):
        med = float(getattr(r, AVG))
        cell = bm[(bm["map"] == r.map) & (bm["agents"] == r.agents)]
        if cell.empty:
            continue
        i = int(cell[AVG].to_numpy().argmin())
        best = float(cell[AVG].iloc[i])
        rows.append(
            {
                "map": r.map,
                "agents": r.agents,
                "entry": r.entry,
                "median": med,
                "best": best,
                "best_entry": cell["entry"].iloc[i],
                "place": 1 + int((cell[AVG] < med).sum()),
                "of": len(cell) + 1,
                "ratio": med / best,
            }
        )
    return pd.DataFrame(rows)


def cell_table(learn: pd.DataFrame, board: pd.DataFrame, value: str, entries: list[str]) -> str:
    """One map: learners, then the board's best, SC and HC, × team sizes."""
    agents = sorted(learn["agents"].unique())
    lmed = learn.pivot_table(index="entry", columns="agents", values=value, aggfunc="median")
    lunv = learn.pivot_table(
        index="entry", columns="agents", values="unvisited_nodes", aggfunc="max"
    )
    bmed = board.pivot_table(index="entry", columns="agents", values=value, aggfunc="median")
    avg = board.pivot_table(index="entry", columns="agents", values=AVG, aggfunc="median")
    lines = [
        "| strategy | " + " | ".join(str(a) for a in agents) + " |",
        "|" + "---|" * (len(agents) + 1),
    ]
    for e in entries:
        cells = []
        for a in agents:
            x = lmed.at[e, a] if (e in lmed.index and a in lmed.columns) else np.nan
            text = _fmt(float(x), 3)
            if not np.isnan(x) and lunv.at[e, a] > 0:
                text += " †"
            cells.append(text)
        lines.append(f"| {e} (trained on this map) | " + " | ".join(cells) + " |")
    best_cells = []
    for a in agents:
        if a not in avg.columns:
            best_cells.append("—")
            continue
        name = avg[a].idxmin()
        best_cells.append(f"{_fmt(float(bmed.at[name, a]), 3)} ({name})")
    lines.append(f"| *{BEST} (board)* | " + " | ".join(best_cells) + " |")
    for ref in ("sc", "hc"):
        if ref in bmed.index:
            lines.append(
                f"| *{ref} (board)* | "
                + " | ".join(
                    _fmt(float(bmed.at[ref, a]), 3) if a in bmed.columns else "—" for a in agents
                )
                + " |"
            )
    return "\n".join(lines)


def write_learners(runs: Path, board_runs: Path, out: Path, wall_s: float | None = None) -> Path:
    """Read both results tables; write ``out/LEARNERS.md``."""
    learn = _read(runs, "configs/leaderboard-learners.yaml (make leaderboard-learners)")
    board = _read(board_runs, "the leaderboard (make leaderboard)")
    board = board[board["map"].isin(set(learn["map"])) & board["agents"].isin(set(learn["agents"]))]
    if board.empty:
        raise PatrolError(
            f"{board_runs / 'results.csv'}: no run on the learners' maps and team sizes"
        )
    entries = list(dict.fromkeys(learn["entry"]))
    maps = list(dict.fromkeys(learn["map"]))
    pl = places(learn, board)
    train = int(learn["train_cycles"].iloc[0]) if "train_cycles" in learn.columns else None
    lines = [
        "# Learners on the leaderboard: trained per map",
        "",
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by "
        "`make leaderboard-learners` from `configs/leaderboard-learners.yaml`; the "
        "non-learners' numbers are the main board's (`make leaderboard`, "
        "[LEADERBOARD.md](LEADERBOARD.md)).",
        "",
        f"- {len(learn)} runs: {len(entries)} learners × {len(maps)} maps × team sizes "
        f"{', '.join(str(a) for a in sorted(learn['agents'].unique()))} × "
        f"{learn['seed'].nunique()} seeds"
        + (f"; each trained for {train:,} cycles" if train else "")
        + " **on the map and team size of its cell** (a learner's table does not travel "
        f"between maps); evaluated for {int(learn['cycles'].iloc[0])} cycles after "
        f"{int(learn['warmup'].iloc[0])} of warm-up; weights "
        f"{', '.join(sorted(learn['weights'].unique()))}; random distinct starts.",
        f"- machine: {machine.describe()}",
    ]
    if wall_s is not None:
        lines.append(
            f"- wall time of `make leaderboard-learners` (training, evaluation, this "
            f"report): {wall_s:.0f} s ({wall_s / 60:.1f} min)"
        )
    lines += [
        f"- sum of the runs' own wall times: {learn['wall_s'].sum():.0f} s",
        "",
        "Values are medians over seeds of the normalized average idleness (eq. 1 of Santana "
        "et al. 2004). †: a node was left unvisited in some seed's window. *Place*: where the "
        "learner's median would stand among the board's strategies in that cell (1 = best).",
        "",
        "## Place on the board",
        "",
        "| learner | mean place | best | worst | cells | median / board's best (median) |",
        "|---|---|---|---|---|---|",
    ]
    for e in entries:
        part = pl[pl["entry"] == e]
        if part.empty:
            continue
        lines.append(
            f"| {e} | {part['place'].mean():.2f} of {int(part['of'].iloc[0])} | "
            f"{int(part['place'].min())} | {int(part['place'].max())} | {len(part)} | "
            f"{part['ratio'].median():.2f} |"
        )
    lines.append("")
    for m in maps:
        lp, bp = learn[learn["map"] == m], board[board["map"] == m]
        lines += [
            f"## {m}",
            "",
            "**median normalized average idleness**",
            "",
            cell_table(lp, bp, AVG, entries),
            "",
            "**median normalized worst idleness**",
            "",
            cell_table(lp, bp, WORST, entries),
            "",
        ]
        sub = pl[pl["map"] == m]
        lines += [
            "Place on the board: "
            + "; ".join(
                f"{r.entry} at {r.agents} agents {r.place}" for r in sub.itertuples(index=False)
            )
            + ".",
            "",
        ]
    path = out / "LEARNERS.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path


__all__ = ["places", "write_learners"]
