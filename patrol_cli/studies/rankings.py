r"""RANKINGS.md: the field's published rankings against the board, world by world.

The leaderboard (``configs/leaderboard.yaml``) is run in a sequence of worlds, one
factor of a robot's world added at a time, and each published qualitative ranking is
judged on every board from the per-seed results. Everything here was fixed before any
board outside the ideal world was run (``docs/robots-world.md``).

The worlds (:data:`WORLDS`)
    ``ideal`` (the leaderboard itself); ``readings``, the ideal world with the five field
    strategies whose sources' defaults differ from our reading of their papers run at the
    readings (:data:`READINGS`: the factor "the sources' defaults"); ``seconds``, the
    same world in seconds and
    metres (patrolling_sim's 1 m/s, five cycles per second, each map's metres per
    pixel; one metre per unit on maps without a scale), on which every factor is
    added alone: ``noise`` (M2Bench's uniform jitter, ``frac = 0.15``), ``dwell``
    (3 s at each goal), ``interference`` (2 m, 3 s, 10 s), ``delay`` (messages of
    shared idleness 0.2 s late); then ``robots`` whole (all but the noise, which no
    source sets) and ``robots+noise``. A world in seconds measures 23,000 s after
    2,000 s of warm-up (the ideal board's cycles, as seconds).

The claims (:data:`CLAIMS`)
    From Portugal & Rocha, *Robotics and Autonomous Systems* 61(12), 2013 (GBS,
    SEBS); Portugal & Rocha, *Autonomous Robots* 40(5), 2016 (CBLS); Farinelli,
    Iocchi & Nardi, *Autonomous Robots* 41(6), 2017 (DTA); Portugal, Pippin, Rocha &
    Christensen, IROS 2014 (cyclic against partition). Only the abstracts could be
    read: each claim says whether its ranking is in the abstract or in secondary
    notes, and its scope (maps, team sizes) is ours, fixed in advance: the
    patrolling_sim maps for A-C (the papers' maps come from it), every map for D.

The verdict
    A cell is one (map, team size). "a < b" *holds* in a cell when a's median
    normalized average idleness over the seeds is below b's and a two-sided
    Mann-Whitney test over the seeds gives p < 0.05; it *fails* when the reverse
    holds with p < 0.05; otherwise it *ties*. "a < every b of a set" holds when it
    holds against each, fails when it fails against any. A claim PASSes when it holds
    in at least 80 % of the cells of its scope and fails in none; otherwise it FAILs.
    A5 ("GBS scales with the team") is judged per map: the median raw average
    idleness (normalized × n / r) strictly falls from each team size to the next,
    r >= 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from patrol_cli import atomic, machine
from patrol_cli.errors import PatrolError
from patrol_cli.reporting import results
from patrol_cli.reporting.statistics import mann_whitney
from patrol_cli.sim.world import parse_world

AVG = "normalized_average_idleness"
ALPHA = 0.05
#: The share of its cells a claim must hold in (and fail in none) to PASS.
PASS_SHARE = 0.8

#: The maps patrolling_sim ships: the scope of the claims about its strategies.
PATROLLING_SIM = (
    "1r5",
    "DIAG_floor1",
    "DIAG_labs",
    "broughton",
    "ctcv",
    "cumberland",
    "example",
    "grid",
    "move_base_arena",
)

_SECONDS = {"units": "metres", "speeds": 1.0, "resolution": 5}
_NOISE = {"noise": {"dist": "uniform", "cv": 0.15 / math.sqrt(3)}}
_DWELL = {"dwell": 3.0}
_INTERFERENCE = {"interference": {"distance": 2.0, "stop": 3.0, "refractory": 10.0}}
_DELAY = {"communication": {"delay": 0.2}}

#: The field's strategies at our readings of their papers, where their sources' defaults
#: differ (``docs/robots-world.md``): the ``readings`` board runs these in the ideal world.
READINGS: dict[str, dict[str, Any]] = {
    "gbs": {"g2": "derived"},
    "sebs": {"g2": "derived", "state_factor": "all"},
    "cbls": {"reward_rule": "counts"},
    "dtag": {"units": "cycles"},
    "dtap": {"units": "cycles"},
}

#: The ablation, in order: (name, world block or None for the ideal world, what it adds).
WORLDS: tuple[tuple[str, dict[str, Any] | None, str], ...] = (
    ("ideal", None, "the leaderboard: one speed, integer travel times, perfect sharing"),
    (
        "readings",
        None,
        "the ideal world with GBS, SEBS, CBLS, DTAG and DTAP at our readings of their papers "
        "(g2: derived; state_factor: all; reward_rule: counts; units: cycles), not their "
        "sources' defaults",
    ),
    ("seconds", _SECONDS, "the ideal world in seconds: 1 m/s, 5 cycles/s, each map's scale"),
    ("noise", {**_SECONDS, **_NOISE}, "+ uniform travel-time noise, ±15 % (M2Bench's jitter)"),
    ("dwell", {**_SECONDS, **_DWELL}, "+ a 3 s wait at each goal (patrolling_sim's run_exp.sh)"),
    (
        "interference",
        {**_SECONDS, **_INTERFERENCE},
        "+ patrolling_sim's stop when within 2 m: 3 s, then 10 s without",
    ),
    ("delay", {**_SECONDS, **_DELAY}, "+ idleness messages 0.2 s late (run_exp.sh's delay)"),
    ("robots", {"profile": "robots"}, "dwell + interference + delay together: world: robots"),
    ("robots+noise", {"profile": "robots", **_NOISE}, "world: robots with the noise"),
)
#: The window of a world in seconds, in cycles (23,000 s after 2,000 s at 5 cycles/s).
SECONDS_EVAL = {"cycles": 115_000, "warmup": 10_000}


@dataclass(frozen=True)
class Claim:
    """A published ranking: ``a`` below every strategy of ``bs`` in the cells of its scope."""

    id: str
    text: str
    source: str
    where: str  # "abstract" or "secondary notes"
    a: str
    bs: tuple[str, ...]
    maps: tuple[str, ...] | None  # None: every map
    cells: Callable[[int, int], bool]  # (agents, nodes) -> in scope
    scope: str


def _r2(r: int, n: int) -> bool:
    return r >= 2


CR_FAMILY = ("cr", "hcr", "hpcc")
RAS13 = "Portugal & Rocha, Robotics and Autonomous Systems 61(12), 2013"
AURO16 = "Portugal & Rocha, Autonomous Robots 40(5), 2016"
AURO17 = "Farinelli, Iocchi & Nardi, Autonomous Robots 41(6), 2017"
IROS14 = "Portugal, Pippin, Rocha & Christensen, IROS 2014"

CLAIMS: tuple[Claim, ...] = (
    Claim("A1", "SEBS below GBS", RAS13, "abstract (as its design goal)", "sebs", ("gbs",),
          PATROLLING_SIM, _r2, "patrolling_sim maps, r >= 2"),
    Claim("A2", "GBS below the CR family (CR, HCR, HPCC)", RAS13, "secondary notes", "gbs",
          CR_FAMILY, PATROLLING_SIM, _r2, "patrolling_sim maps, r >= 2"),
    Claim("A3", "SEBS below the CR family", RAS13, "secondary notes", "sebs", CR_FAMILY,
          PATROLLING_SIM, _r2, "patrolling_sim maps, r >= 2"),
    Claim("A5", "GBS's idleness falls as the team grows", RAS13, "secondary notes", "gbs", (),
          PATROLLING_SIM, _r2, "patrolling_sim maps, per map, r >= 2"),
    Claim("B1", "CBLS below the on-line field (CR, HCR, HPCC, CC, GBS, SEBS, DTAG, DTAP)",
          AURO16, "abstract (\"superior results to several state of the art strategies\")",
          "cbls", (*CR_FAMILY, "cc", "gbs", "sebs", "dtag", "dtap"), PATROLLING_SIM,
          lambda r, n: True, "patrolling_sim maps, every r"),
    Claim("B2", "CBLS below SEBS", AURO16, "secondary notes", "cbls", ("sebs",),
          PATROLLING_SIM, lambda r, n: True, "patrolling_sim maps, every r"),
    Claim("C1", "DTAP below SEBS where interference is likely", AURO17, "abstract", "dtap",
          ("sebs",), PATROLLING_SIM, lambda r, n: r / n >= 0.2,
          "patrolling_sim maps, r / n >= 0.2"),
    Claim("C2", "DTAP below DTA-Greedy", AURO17, "abstract (\"baseline\", \"more informed\")",
          "dtap", ("dtag",), PATROLLING_SIM, _r2, "patrolling_sim maps, r >= 2"),
    Claim("D1", "cyclic (SC) below partition (MSP) for small teams", IROS14, "abstract", "sc",
          ("msp",), None, lambda r, n: 2 <= r <= 4, "every map, 2 <= r <= 4"),
    Claim("D2", "partition (MSP) below cyclic (SC) for large teams on unbalanced graphs",
          IROS14, "abstract", "msp", ("sc",), None, lambda r, n: r >= 8,
          "tree-like maps (edges / nodes < 1.3), r >= 8"),
)  # fmt: skip


def tree_like(graph: Any) -> bool:
    """D2's "unbalanced graph": fewer than 1.3 undirected edges per node."""
    m = graph.neighbors.size if graph.directed else graph.neighbors.size / 2
    return m / graph.n_nodes < 1.3


@dataclass
class Verdict:
    """A claim on one board: its cells' counts and whether it PASSes."""

    holds: int
    ties: int
    fails: int

    @property
    def cells(self) -> int:
        """Cells in scope (with both sides played)."""
        return self.holds + self.ties + self.fails

    @property
    def passes(self) -> bool:
        """At least :data:`PASS_SHARE` of the cells hold and none fails."""
        return self.cells > 0 and self.fails == 0 and self.holds >= PASS_SHARE * self.cells

    def text(self) -> str:
        """``PASS 12/3/0`` (holds / ties / fails)."""
        if not self.cells:
            return "n/a"
        return f"{'PASS' if self.passes else 'FAIL'} {self.holds}/{self.ties}/{self.fails}"


def pair(a: np.ndarray, b: np.ndarray) -> int:
    """+1 when ``a`` is below ``b`` (median, p < ALPHA), -1 the reverse, 0 a tie."""
    p = mann_whitney(a, b)
    if not p < ALPHA:
        return 0
    return 1 if np.median(a) < np.median(b) else -1 if np.median(a) > np.median(b) else 0


def judge(df: pd.DataFrame, claim: Claim, nodes: dict[str, int], tree: dict[str, bool]) -> Verdict:
    """The claim on one board's per-seed results (``map, agents, strategy, params, AVG``)."""
    plain = df[df["params"].fillna("") == ""]
    if claim.maps is not None:
        plain = plain[plain["map"].isin(claim.maps)]
    if claim.id == "D2":
        plain = plain[plain["map"].map(tree).fillna(False).astype(bool)]
    if claim.id == "A5":
        return _scaling(plain, claim, nodes)
    holds = ties = fails = 0
    for (m, r), cell in plain.groupby(["map", "agents"], sort=True):
        if not claim.cells(int(r), nodes[str(m)]):
            continue
        by = {s: g[AVG].to_numpy() for s, g in cell.groupby("strategy")}
        if claim.a not in by or any(b not in by for b in claim.bs):
            continue
        outcomes = [pair(by[claim.a], by[b]) for b in claim.bs]
        if any(o < 0 for o in outcomes):
            fails += 1
        elif all(o > 0 for o in outcomes):
            holds += 1
        else:
            ties += 1
    return Verdict(holds, ties, fails)


def _scaling(df: pd.DataFrame, claim: Claim, nodes: dict[str, int]) -> Verdict:
    holds = fails = 0
    own = df[(df["strategy"] == claim.a) & (df["agents"] >= 2)]
    for m, part in own.groupby("map", sort=True):
        med = part.groupby("agents")[AVG].median().sort_index()
        if med.size < 2:
            continue
        raw = med * nodes[str(m)] / med.index.to_numpy()
        if bool(np.all(np.diff(raw.to_numpy()) < 0)):
            holds += 1
        else:
            fails += 1
    return Verdict(holds, 0, fails)


def world_spec(base: Any, name: str, world: dict[str, Any] | None, out: Path) -> Any:
    """The leaderboard's spec in one world of the ablation, writing under ``out``.

    ``readings`` runs only the strategies of :data:`READINGS`, at those parameters; its
    board is the ideal one's with theirs in place (:func:`readings_board`).
    """
    if name == "readings":
        from patrol_cli.experiment.spec import StrategySpec

        return base.model_copy(
            update={
                "name": "leaderboard-readings",
                "strategies": [StrategySpec(name=k, **v) for k, v in READINGS.items()],
                "output": str(out / name / "runs"),
            }
        )
    if world is None:
        return base
    return base.model_copy(
        update={
            "name": f"leaderboard-{name}",
            "world": parse_world(world),
            "eval": base.eval.model_copy(update=SECONDS_EVAL),
            "output": str(out / name / "runs"),
        }
    )


def readings_board(ideal: pd.DataFrame, readings: pd.DataFrame) -> pd.DataFrame:
    """The ideal board with the :data:`READINGS` strategies' runs at those parameters.

    Their rows take the place of the same strategies' default rows, under the plain
    name, so every claim and rank reads them as the strategy.
    """
    keep = ideal[~(ideal["strategy"].isin(list(READINGS)) & (ideal["params"].fillna("") == ""))]
    return pd.concat([keep, readings.assign(params="")], ignore_index=True)


def measure_following(path: Path) -> Path:
    """The follow share (:mod:`patrol_cli.studies.following`) in the ideal and robots worlds."""
    from patrol_cli.studies import following

    robots = parse_world("robots")
    rows = following.measure(
        {
            "ideal": (parse_world(None), 23_000, 2_000),
            "robots": (robots, SECONDS_EVAL["cycles"], SECONDS_EVAL["warmup"]),
        }
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(path, pd.DataFrame(rows).to_csv(index=False))
    return path


def write_rankings(
    boards: dict[str, Path],
    out: Path,
    wall_s: float | None = None,
    following: Path | None = None,
    notes: Path | None = None,
) -> Path:
    """Judge every claim on every board (``{world: runs directory}``); write RANKINGS.md.

    ``following``: the follow share's table (:func:`measure_following`), when measured;
    ``notes``: Markdown appended as "What the numbers say", when the file exists.
    """
    from patrol_cli.maps import load_map

    frames = {}
    for name, runs in boards.items():
        csv = runs / "results.csv"
        if not csv.is_file():
            raise PatrolError(f"{csv}: no results table; run the board of world {name!r} first")
        frames[name] = results.read_csv(csv)
    if "readings" in frames:
        if "ideal" not in frames:
            raise PatrolError("--worlds: the readings board completes the ideal one; add ideal")
        frames["readings"] = readings_board(frames["ideal"], frames["readings"])
    maps = sorted({m for df in frames.values() for m in df["map"].unique()})
    graphs = {m: load_map(m) for m in maps}
    nodes = {m: g.n_nodes for m, g in graphs.items()}
    tree = {m: tree_like(g) for m, g in graphs.items()}
    names = list(boards)
    verdicts = {(c.id, w): judge(frames[w], c, nodes, tree) for c in CLAIMS for w in names}
    lines = [
        "# The published rankings, world by world",
        "",
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by `make rankings` "
        "(`patrol study rankings`), from the leaderboard's spec run in each world below.",
        "",
        f"- machine: {machine.describe()}",
    ]
    if wall_s is not None:
        lines.append(f"- wall time (runs and this report): {wall_s:.0f} s ({wall_s / 60:.1f} min)")
    lines += [
        "",
        "Each cell: the verdict and the counts of cells where the ranking holds / ties / "
        f"fails (two-sided Mann–Whitney over the seeds, p < {ALPHA}); PASS when it holds in "
        f"at least {PASS_SHARE:.0%} of its cells and fails in none. A5 counts maps. The design, "
        "the claims and this rule were fixed before any world but the ideal one was run: "
        "`docs/robots-world.md`, `patrol_cli/studies/rankings.py`.",
        "",
        "## The worlds",
        "",
        "| world | what it adds |",
        "|---|---|",
        *(f"| {n} | {what} |" for n, _, what in WORLDS if n in boards),
        "",
        "## The claims",
        "",
        "| id | claim | source (where) | scope | " + " | ".join(names) + " |",
        "|---|---|---|---|" + "---|" * len(names),
    ]
    for c in CLAIMS:
        cells = " | ".join(verdicts[(c.id, w)].text() for w in names)
        lines.append(f"| {c.id} | {c.text} | {c.source} ({c.where}) | {c.scope} | {cells} |")
    lines += ["", "## Mean rank per world", ""]
    lines += _rank_lines(frames)
    if following is not None and following.is_file():
        lines += ["", *_following_lines(pd.read_csv(following))]
    if notes is not None and notes.is_file():
        lines += ["", "## What the numbers say", "", notes.read_text().strip()]
    path = out / "RANKINGS.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path


def _following_lines(df: pd.DataFrame) -> list[str]:
    from patrol_cli.studies.following import WINDOW

    worlds = list(dict.fromkeys(df["world"]))
    med = df.groupby(["map", "agents", "strategy", "world"])["follow_share"].mean()
    out = [
        "## Platoons: the follow share",
        "",
        "The share of a strategy's moves u -> v that another agent made within the "
        f"{WINDOW} cycles of the ideal world before (the same seconds in a world in seconds), "
        f"mean over seeds {', '.join(str(s) for s in sorted(df['seed'].unique()))} "
        "(`patrol_cli/studies/following.py`).",
        "",
        "| map | agents | strategy | " + " | ".join(worlds) + " |",
        "|---|---|---|" + "---|" * len(worlds),
    ]
    for (m, r, s), _ in df.groupby(["map", "agents", "strategy"], sort=True):
        cells = " | ".join(f"{med[(m, r, s, w)]:.0%}" for w in worlds)
        out.append(f"| {m} | {r} | {s} | {cells} |")
    return out


def _rank_lines(frames: dict[str, pd.DataFrame]) -> list[str]:
    from patrol_cli.studies.leaderboard import prepare, rank_table, ranks

    tables = {w: rank_table(ranks(prepare(df)))["mean rank"] for w, df in frames.items()}
    first = next(iter(tables.values()))
    order = list(first.index)
    names = list(tables)
    out = [
        "Mean over (map, team size) cells of each strategy's rank by median normalized "
        "average idleness (1 = best), every map.",
        "",
        "| strategy | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for e in order:
        row = " | ".join(f"{tables[w].get(e, float('nan')):.2f}" for w in names)
        out.append(f"| {e} | {row} |")
    return out


__all__ = ["CLAIMS", "READINGS", "WORLDS", "judge", "readings_board", "write_rankings"]
