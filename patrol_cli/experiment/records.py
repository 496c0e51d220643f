"""Records and ``results.csv``: one row per completed run, the standard columns first."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from patrol_cli import atomic

#: The columns every results.csv starts with, in this order.
COLUMNS = [
    "spec",
    "map",
    "weights",
    "strategy",
    "params",
    "agents",
    "seed",
    "warmup",
    "cycles",
    "average_idleness",
    "worst_idleness",
    "normalized_average_idleness",
    "normalized_worst_idleness",
    "interval_mean",
    "interval_qmean",
    "interval_max",
    "node_idleness_std",
    "unvisited_nodes",
    "decisions",
    "wall_s",
    "run_id",
]
GROUP = ["map", "weights", "strategy", "params", "agents"]


def to_frame(records: list[dict]) -> pd.DataFrame:
    """Completed records as a DataFrame, the standard columns first."""
    rows = [
        {k: v for k, v in r.items() if k not in ("status", "error")}
        for r in records
        if r.get("status", "COMPLETED") == "COMPLETED"
    ]
    df = pd.DataFrame(rows)
    if df.empty:
        return pd.DataFrame(columns=COLUMNS)
    if "params" in df:
        df["params"] = df["params"].fillna("")
    first = [c for c in COLUMNS[:-1] if c in df.columns]
    rest = [c for c in df.columns if c not in first and c != "run_id"]
    return df[first + rest + (["run_id"] if "run_id" in df.columns else [])]


def write_csv(df: pd.DataFrame, path: str | Path) -> None:
    """Write a results table atomically, rows in a stable order."""
    order = [c for c in GROUP + ["seed"] if c in df.columns]
    if order:
        df = df.sort_values(order, kind="stable")
    atomic.write_text(path, df.to_csv(index=False))


def read_csv(path: str | Path) -> pd.DataFrame:
    """Read a results table written by :func:`write_csv`."""
    df = pd.read_csv(path, dtype={"params": str})
    if "params" in df:
        df["params"] = df["params"].fillna("")
    return df
