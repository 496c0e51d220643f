r"""PEER.md: M2Bench's table of heuristics on its Map B, reproduced beside ours.

M2Bench (Wang et al. 2026, ``github.com/SpikeW726/M2Bench``) evaluates its heuristics
on its Map B and ships the curves (``evaluators/results/mapB/<s>/<S>_eval_plot_data.csv``:
the time, then mean and standard deviation over 10 episodes of the instantaneous and the
average graph idleness and of the instantaneous and the worst idleness, all weighted by
its node priorities ``phi``). This study reads them from a checkout, configures our world
from its code, never from its numbers, runs the strategies both projects name, and puts
the two side by side.

Its world, as its code sets it (read at 83a8238)
    Map B of ``graphs/mapB.json`` (our ``map_b``'s edges and lengths, with ``phi`` as
    node priorities; loaded by :mod:`patrol_cli.maps.m2bench`); 6 agents at nodes 0,
    10, 20, 30, 40 and 49 (its ``configs/heuristic/*.yaml`` at 51dd9a8, the commit of
    the Map B curves); speed 1; continuous time, events at arrivals, an edge taking its
    weight (``envs/mdps/patrol_core.py``): here 100 cycles per time unit; decisions on
    arrival; every node's idleness 0 at t = 0 and one idleness shared by all agents; no
    travel-time jitter (``edge_time_jitter_mode: none`` in
    ``evaluators/heuristic_evaluator.py``); 10 episodes of 500 time units. Its average
    graph idleness at the end (AGI) is the time average from t = 0 of the weighted mean
    idleness, our ``weighted_average_idleness`` over the window (0, 500] with no warm-up;
    its worst (WI) is our ``weighted_worst_idleness``. Our 10 runs have seeds 0-9; M2Bench
    seeds nothing, and its deterministic strategies repeat one trajectory 10 times.

Agreement, fixed before the runs
    Ours and theirs agree on a strategy when their means differ by at most two standard
    errors of the difference, ``2 sqrt(sd_a^2/10 + sd_b^2/10)``, or, when both are
    deterministic (both standard deviations below 1e-9), by at most 1 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from patrol_cli import atomic, machine
from patrol_cli.errors import PatrolError
from patrol_cli.reporting import results

#: M2Bench's strategy directories and ours of the same name (None: we have none).
NAMES: dict[str, str | None] = {
    "cr": "cr",
    "hcr": "hcr",
    "hpcc": "hpcc",
    "random": "random",
    "gbs": "gbs",
    "sebs": "sebs",
    "cbls": "cbls",
    "dtagreedy": "dtag",
    "dtassi": "dtap",
    "cc": "cc",
    "msp": "msp",
    "baps": None,
    "er": None,
    "ahpa": None,
}

#: How its rule differs from ours, read in its code (``policies/heuritic/*.py``).
RULES: dict[str, str] = {
    "cr": "its CR is the argmax of the *shared* idleness, first index on ties; ours the "
    "agent's own idleness, random ties (Machado et al. 2002)",
    "hcr": "the same weighted sum of normalized idleness and distance, on the *shared* "
    "idleness with first-index ties; ours on the agent's own idleness, random ties",
    "hpcc": "its path-finder variant; ours the pathfinder of Almeida et al. 2004 on the "
    "agent's own idleness",
    "random": "the same rule: a uniform random neighbour",
    "gbs": "a softmax over G1·I + G2·(I − mean I) with ±5 % noise, no edge cost, no "
    "edge_min; ours Portugal & Rocha's exponential likelihood of idleness per edge cost",
    "sebs": "GBS's utility times one scalar, no intentions exchanged: the argmax of "
    "idleness; ours with the announced intentions of Portugal & Rocha",
    "cbls": "a tabu-list softmax over idleness (its guide: a lightweight variant); ours "
    "Portugal & Rocha's concurrent Bayesian learning",
    "dtagreedy": "greedy task assignment on local scores; ours DTA-Greedy of Farinelli "
    "et al. (idleness and path cost)",
    "dtassi": "noisy local scores, no auction (its guide); ours DTAP's sequential "
    "single-item auctions",
    "cc": "a local idleness-distance variant (its guide); ours the cognitive "
    "coordinator of Machado et al. 2002",
    "msp": "three routes over nodes 0-11 written in its config for every map; ours "
    "Portugal & Rocha's multilevel subgraph partition",
}

AGENTS = 6
STARTS = ["0", "10", "20", "30", "40", "49"]
SEEDS = list(range(10))
RESOLUTION = 100
HORIZON = 500


@dataclass(frozen=True)
class Theirs:
    """One M2Bench strategy's last row: AGI and WI, mean and sd over its episodes."""

    time: float
    agi: float
    agi_sd: float
    wi: float
    wi_sd: float


def read_theirs(checkout: Path) -> dict[str, Theirs]:
    """Every strategy's curve of ``evaluators/results/mapB``: its last row."""
    base = checkout / "evaluators" / "results" / "mapB"
    if not base.is_dir():
        raise PatrolError(f"{checkout}: no evaluators/results/mapB; give an M2Bench checkout")
    out = {}
    for name in NAMES:
        csv = base / name / f"{name.upper()}_eval_plot_data.csv"
        if not csv.is_file():
            continue
        last = pd.read_csv(csv).iloc[-1]
        out[name] = Theirs(
            float(last["time"]),
            float(last["agi_mean"]),
            float(last["agi_std"]),
            float(last["wi_mean"]),
            float(last["wi_std"]),
        )
    if not out:
        raise PatrolError(f"{base}: no <strategy>/<STRATEGY>_eval_plot_data.csv found")
    return out


def spec(checkout: Path, out: Path) -> dict:
    """Our spec of its world (see the module docstring)."""
    graph = checkout / "graphs" / "mapB.json"
    if not graph.is_file():
        raise PatrolError(f"{checkout}: no graphs/mapB.json; give an M2Bench checkout")
    return {
        "name": "m2bench-mapB",
        "description": "M2Bench's Map B world: 6 agents at its starts, phi, 500 time units",
        "maps": [str(graph.resolve())],
        "weights": "real",
        "strategies": sorted({s for s in NAMES.values() if s is not None}),
        "agents": [AGENTS],
        "seeds": SEEDS,
        "start": STARTS,
        "world": {"resolution": RESOLUTION},
        "eval": {"cycles": HORIZON * RESOLUTION, "warmup": 0},
        "output": str(out),
    }


def agree(a: np.ndarray, b: Theirs, n_b: int = 10) -> bool:
    """Whether our runs ``a`` and their mean agree (see the module docstring)."""
    sd_a = float(np.std(a, ddof=1)) if a.size > 1 else 0.0
    if sd_a < 1e-9 and b.agi_sd < 1e-9:
        return abs(float(np.mean(a)) - b.agi) <= 0.01 * abs(b.agi)
    se = math.sqrt(sd_a**2 / a.size + b.agi_sd**2 / n_b)
    return abs(float(np.mean(a)) - b.agi) <= 2 * se


def write_peer(runs: Path, checkout: Path, out: Path, commit: str = "",
               wall_s: float | None = None) -> Path:  # fmt: skip
    """Our runs (``runs/results.csv``) beside M2Bench's curves; write ``out/PEER.md``."""
    theirs = read_theirs(checkout)
    csv = runs / "results.csv"
    if not csv.is_file():
        raise PatrolError(f"{csv}: no results table; run the study first")
    df = results.read_csv(csv)
    lines = [
        "# A peer's table reproduced: M2Bench's heuristics on its Map B",
        "",
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by `make peer` "
        f"(`patrol study peer`) from an M2Bench checkout{f' at {commit}' if commit else ''}.",
        "",
        f"- machine: {machine.describe()}",
    ]
    if wall_s is not None:
        lines.append(f"- wall time: {wall_s:.0f} s")
    lines += [
        "",
        "Its world, configured from its code (see `patrol_cli/studies/peer.py`): its Map B "
        f"with `phi` as priorities, {AGENTS} agents at nodes {', '.join(STARTS)}, speed 1, "
        f"{RESOLUTION} cycles per time unit, no jitter, {HORIZON} time units from t = 0. "
        "AGI: the time average from t = 0 of the phi-weighted mean idleness; WI: the "
        "largest phi-weighted idleness. Theirs: mean ± sd over its 10 episodes at its last "
        f"row; ours: mean ± sd [min–max] over {len(SEEDS)} seeds. *Agree*: means within two "
        "standard errors of the difference (1 % when both are deterministic).",
        "",
        "| M2Bench | ours | its AGI | our AGI | agree | its WI | our WI | rule |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, t in sorted(theirs.items(), key=lambda kv: kv[1].agi):
        ours = NAMES[name]
        part = df[df["strategy"] == ours] if ours else df.iloc[0:0]
        if part.empty:
            lines.append(
                f"| {name.upper()} | — | {t.agi:.2f} ± {t.agi_sd:.2f} | — | — | {t.wi:.1f} | — "
                f"| {RULES.get(name, 'not in patrol')} |"
            )
            continue
        a = part["weighted_average_idleness"].to_numpy(float)
        w = part["weighted_worst_idleness"].to_numpy(float)
        lines.append(
            f"| {name.upper()} | {ours} | {t.agi:.2f} ± {t.agi_sd:.2f} | {a.mean():.2f} ± "
            f"{a.std(ddof=1):.2f} [{a.min():.2f}–{a.max():.2f}] | "
            f"{'yes' if agree(a, t) else 'no'} | {t.wi:.1f} | {w.mean():.1f} | {RULES[name]} |"
        )
    order_theirs = [n for n, _ in sorted(theirs.items(), key=lambda kv: kv[1].agi) if NAMES[n]]
    mean_ours = df.groupby("strategy")["weighted_average_idleness"].mean()
    order_ours = sorted((NAMES[n] for n in order_theirs), key=lambda s: mean_ours.get(s, np.inf))
    lines += [
        "",
        f"Its order: {' < '.join(NAMES[n] or n for n in order_theirs)}.",
        f"Ours, the same strategies in the same world: {' < '.join(order_ours)}.",
        "",
        "Where the rule is the same (Random) the numbers are comparable as they stand; "
        "elsewhere a strategy of the same name is another rule, and the table measures the "
        "difference between the two rules in one world, not a reproduction.",
    ]
    path = out / "PEER.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path


__all__ = ["NAMES", "agree", "read_theirs", "spec", "write_peer"]
