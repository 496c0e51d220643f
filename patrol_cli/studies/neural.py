"""NEURAL.md: the graph-neural patroller, trained on generated maps, on maps it never saw.

The reporting side of ``make reproduce-neural``. Its runs come from
``configs/neural-maps.yaml`` (Maps A and B, the ideal world) and
``configs/neural-maps-robots.yaml`` (the same cells in ``world: robots``), played with
``--batch`` (:mod:`patrol_cli.strategies.neural.batched`); the training curve from the
training's ``curve.csv`` (``make train-neural``).

The goal and its verdicts, fixed before the runs (each per world):

* *average*: in every (map, team size) cell, gnn's median normalized average idleness
  over the seeds is at or below Single Cycle's;
* *worst*: in every cell, gnn's median normalized worst idleness is within 2x SC's;
* *coverage*: no run of gnn leaves a node unvisited in its window.

Against ``gbla[preset=beyond2]``: in every cell both play (the learners' board,
``results/leaderboard/learners``), gnn's median is below beyond2's. On the leaderboard:
gnn's mean rank among the board's strategies over the cells it plays.

How a cycle's agents decide, chosen on held-out generated maps (fixed before their runs,
after the design's greedy arm on Maps A and B had moved in platoons):

* the arms: :data:`ARMS`, ``decide`` (together, in turn) x ``greedy`` (true, drawn);
* the maps: :data:`VALIDATION_MAPS` maps and teams drawn from the training distribution
  with :data:`VALIDATION_SEED`, the ideal world, each arm and SC, HC, CR on each;
* the rule: on the committed policy's table (below), the arm with the lowest median of
  gnn / SC over the maps becomes ``gnn``'s default and plays ``configs/neural-maps*.yaml``;
  an arm within 0.01 of the lowest is preferred if it is greedy (deterministic), then if
  it decides together (the design's).
  Every arm's figures are reported; the design's arm keeps its own section.

Which policy is committed, fixed before the second training stage ran: the first
stage's (``configs/neural-train.yaml``, deciding together) or the second's
(``configs/neural-train-in-turn.yaml``, continued from it deciding in turn). Each is
validated on the same held-out maps with the rule above; the one whose chosen arm has
the lower median gnn / SC is committed, the first stage's on a tie within
:data:`TIE`. Both policies' validation tables are reported.
"""

from __future__ import annotations

import hashlib
import os
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from patrol_cli import atomic, machine
from patrol_cli.errors import PatrolError
from patrol_cli.reporting import results
from patrol_cli.studies.leaderboard import AVG, WORST, prepare, ranks

SPECS = {"ideal": "configs/neural-maps.yaml", "robots": "configs/neural-maps-robots.yaml"}
#: gnn's other arms on the cells of SPECS, read beside their baselines: label -> world -> spec.
ARM_SPECS = {
    "deciding together (the design's first arm)": {"ideal": "configs/neural-maps-together.yaml"},
    "deciding together, moves drawn": {"ideal": "configs/neural-maps-sampled.yaml"},
    "without communication (an ablation)": {"ideal": "configs/neural-maps-alone.yaml"},
}
#: Attrition: 3 of 10 agents leave at cycle 8,000 (the dynamics study's scenario 3).
ATTRITION_SPEC = "configs/neural-attrition.yaml"
ARM_NOTES = {
    "deciding together (the design's first arm)": (
        "The arm the design fixed first: greedy, the agents of a cycle deciding together on "
        "one picture. Its greedy agents that stand on one node in one cycle take the same "
        "edge and move as a platoon from then on (below), which led to the choice of arm "
        "on held-out maps."
    ),
    "deciding together, moves drawn": (
        "Added after the first arm's results, as a diagnosis: the same policy deciding "
        "together, each move drawn from its distribution."
    ),
    "without communication (an ablation)": (
        "`configs/neural-maps-alone.yaml`: every message is lost, so each agent knows only "
        "its own visits, and it sees no other agent (`others: false`); the committed policy, "
        "trained with communication, is not retrained. Read beside the ideal world's "
        "baselines, which communicate perfectly."
    ),
}
#: The training stages, by label: their directories and policies.
TRAIN_DIRS = {"first": "results/neural/train", "second": "results/neural/train-in-turn"}
#: The training ablations (``configs/neural-ablation-*.yaml``, ``make train-neural-ablations``):
#: the first stage's first 20 updates, on the same draws, with one thing changed.
ABLATIONS = {
    "without the critic": "results/neural/ablation-critic",
    "a smaller network (16 wide, 1 round)": "results/neural/ablation-small",
}
ABLATION_UPDATES = 20
#: Where each world's leaderboard writes its runs (make leaderboard, make rankings),
#: relative to the folder the boards were run in.
BOARDS = {"ideal": "results/leaderboard/runs", "robots": "results/rankings/robots/runs"}
GNN, SC = "gnn", "sc"
BEYOND2 = "gbla[preset=beyond2]"


def _read(runs: Path) -> pd.DataFrame:
    csv = runs / "results.csv"
    if not csv.is_file():
        raise PatrolError(f"{csv}: no results table; run make reproduce-neural first")
    df = prepare(results.read_csv(csv))
    df.loc[df["strategy"] == GNN, "entry"] = GNN  # whichever policy file it was given
    return df


def goal(df: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, tuple[int, int]]]:
    """Per cell: gnn and SC medians and their ratios; per verdict ``(cells holding, cells)``."""
    rows = []
    for (m, a), cell in df.groupby(["map", "agents"], sort=True):
        med = cell.groupby("entry")[[AVG, WORST]].median()
        if GNN not in med.index or SC not in med.index:
            continue
        unvisited = cell[cell["entry"] == GNN]["unvisited_nodes"]
        rows.append({
            "map": m, "agents": int(a),
            "gnn": med.loc[GNN, AVG], "sc": med.loc[SC, AVG],
            "hc": med.loc["hc", AVG] if "hc" in med.index else np.nan,
            "cr": med.loc["cr", AVG] if "cr" in med.index else np.nan,
            "avg_ratio": med.loc[GNN, AVG] / med.loc[SC, AVG],
            "worst_ratio": med.loc[GNN, WORST] / med.loc[SC, WORST],
            "unvisited_runs": int((unvisited > 0).sum()), "runs": int(unvisited.size),
        })  # fmt: skip
    t = pd.DataFrame(rows)
    n = len(t)
    verdicts = {
        "average": (int((t["avg_ratio"] <= 1.0).sum()), n),
        "worst": (int((t["worst_ratio"] <= 2.0).sum()), n),
        "coverage": (int((t["unvisited_runs"] == 0).sum()), n),
    }
    return t, verdicts


def _verdict(held: int, of: int) -> str:
    return f"{'PASS' if held == of and of else 'FAIL'} ({held} of {of} cells)"


JUDGED = ("average", "worst", "coverage")


def _goal_lines(t: pd.DataFrame, verdicts: dict[str, tuple[int, int]],
                judged: tuple[str, ...] = JUDGED) -> list[str]:  # fmt: skip
    lines = [
        "| map | agents | gnn | SC | HC | CR | gnn / SC | worst gnn / SC "
        "| runs with a node unvisited |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in t.itertuples(index=False):
        lines.append(
            f"| {r.map} | {r.agents} | {r.gnn:.2f} | {r.sc:.2f} | "
            f"{r.hc:.2f} | {r.cr:.2f} | {r.avg_ratio:.2f} | {r.worst_ratio:.2f} | "
            f"{r.unvisited_runs} of {r.runs} |"
        )
    said = {
        "average": f"- average at or below SC's in every cell: {_verdict(*verdicts['average'])}; "
        f"gnn / SC from {t['avg_ratio'].min():.2f} to {t['avg_ratio'].max():.2f} "
        f"(median {t['avg_ratio'].median():.2f})",
        "worst": f"- worst within 2x SC's in every cell: {_verdict(*verdicts['worst'])}; "
        f"up to {t['worst_ratio'].max():.2f}x",
        "coverage": f"- no run leaves a node unvisited: {_verdict(*verdicts['coverage'])}; "
        f"{int(t['unvisited_runs'].sum())} of {int(t['runs'].sum())} runs do",
    }
    return [*lines, "", *(said[k] for k in judged)]


def curve_figure(curves: dict[str, pd.DataFrame], path: Path) -> None:
    """The training curves, stage after stage: idleness over S, and the policy's entropy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    start = 0
    for i, (label, curve) in enumerate(curves.items()):
        x = curve["update"] + start
        roll = curve["idleness_over_s"].rolling(10, min_periods=1).mean()
        ax[0].plot(x, curve["idleness_over_s"], lw=0.6, alpha=0.4, color=f"C{i}")
        ax[0].plot(x, roll, lw=1.6, color=f"C{i}", label=f"{label} (mean of 10)")
        ax[1].plot(x, curve["entropy"], color=f"C{i}", label=label)
        start = int(x.max())
    ax[0].set(xlabel="update", ylabel="average idleness / S", title="training episodes")
    ax[0].legend(fontsize=8)
    ax[1].set(xlabel="update", ylabel="entropy (nats)", title="policy entropy")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: The held-out generated maps: drawn from the training distribution with a seed no
#: training uses (trainings draw from [seed, process, update]).
VALIDATION_SEED = 20261222
VALIDATION_MAPS = 24
#: gnn's ways of deciding, by label: its parameters besides the policy.
ARMS = {
    "gnn": {"decide": "together", "greedy": True},
    "gnn drawn": {"decide": "together", "greedy": False},
    "gnn in turn": {"decide": "in_turn", "greedy": True},
    "gnn in turn drawn": {"decide": "in_turn", "greedy": False},
}
BASELINES = ("cr", "hc", "sc")
#: The tolerance of both rules above: arms (or stages) this close to the best tie with it.
TIE = 0.01


def validation(
    policy: Path,
    maps: int = VALIDATION_MAPS,
    seed: int = VALIDATION_SEED,
    intervals: float = 8.0,
    arms: dict[str, dict] | None = None,
) -> pd.DataFrame:
    """Gnn's arms and three baselines on held-out generated maps, ideal world.

    Each map and team is drawn from the training distribution; each strategy runs
    ``intervals`` revisit intervals S and is measured over the second half; the
    figure is the average idleness over S (0.5 for r agents evenly spaced on a
    Hamiltonian cycle of mean edges). One column per baseline and per arm.
    """
    from patrol_cli import strategies
    from patrol_cli.sim import Simulation
    from patrol_cli.strategies.neural.features import map_view
    from patrol_cli.strategies.neural.training_maps import MapDistribution, draw_map, draw_team

    arms = ARMS if arms is None else arms
    entries = [(b, b, {}) for b in BASELINES]
    entries += [(label, GNN, {"policy": str(policy), **p}) for label, p in arms.items()]
    dist = MapDistribution()
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(maps):
        graph = draw_map(dist, rng)
        agents = draw_team(dist, graph.n_nodes, rng)
        s = map_view(graph.offsets, graph.neighbors, graph.travel_time()).scale(agents)
        t_end = int(intervals * s)
        row: dict = {"map": graph.name, "agents": agents}
        for label, name, params in entries:
            strategy = strategies.get(name)
            sim = Simulation(graph, strategy, agents, np.random.default_rng(i),
                             params=strategy.make_params(params))  # fmt: skip
            sim.advance(t_end // 2, measure_from=t_end // 2)
            acc = sim.advance(t_end)
            row[label] = float(acc.node_integral.sum()) / (graph.n_nodes * (t_end - t_end // 2)) / s
        rows.append(row)
    return pd.DataFrame(rows)


def chosen_arm(v: pd.DataFrame, arms: dict[str, dict] | None = None) -> str:
    """The rule of the module docstring: the lowest median gnn / SC, ties to greedy, together."""
    arms = ARMS if arms is None else arms
    med = {label: float((v[label] / v[SC]).median()) for label in arms}
    best = min(med.values())
    tied = [label for label in arms if med[label] <= best + TIE]
    return min(tied, key=lambda a: (not arms[a]["greedy"], arms[a]["decide"] != "together"))


def _validation_lines(v: pd.DataFrame, arms: dict[str, dict] | None = None) -> list[str]:
    arms = ARMS if arms is None else arms
    names = [*BASELINES, *arms]
    lines = ["| map | agents | " + " | ".join(names) + " |",
             "|---|---|" + "---|" * len(names)]  # fmt: skip
    for _, r in v.iterrows():
        vals = " | ".join(f"{r[n]:.2f}" for n in names)
        lines.append(f"| {r['map']} | {r['agents']} | {vals} |")
    means = " | ".join(f"{v[n].mean():.2f}" for n in names)
    lines += [f"| mean | | {means} |", "", "| arm | median gnn / SC | below SC | "
              "worst gnn / SC |", "|---|---|---|---|"]  # fmt: skip
    for label in arms:
        ratio = v[label] / v[SC]
        lines.append(f"| {label} | {ratio.median():.2f} | {int((ratio < 1).sum())} of "
                     f"{len(v)} | {ratio.max():.2f} |")  # fmt: skip
    chosen = chosen_arm(v, arms)
    lines += ["", f"- chosen by the rule fixed before these runs: **{chosen}** "
              f"({', '.join(f'{k}={x}' for k, x in arms[chosen].items())})"]  # fmt: skip
    return lines


def shared_moves(policy: Path, arm: dict, map_name: str = "map_a", agents: int = 25,
                 warmup: int = 2000, cycles: int = 2000) -> tuple[int, int]:  # fmt: skip
    """Decisions that take the same edge in the same cycle as another agent's, of all.

    The platoon measure: agents that stand on one node in one cycle and decide alike move
    together from then on.
    """
    from patrol_cli import strategies
    from patrol_cli.maps import load_map
    from patrol_cli.sim import Simulation

    gnn = strategies.get(GNN)
    params = gnn.make_params({"policy": str(policy), **arm})
    sim = Simulation(load_map(map_name), gnn, agents, np.random.default_rng(0), params=params)
    sim.advance(warmup, measure_from=warmup)
    st = sim.state
    shared = total = 0
    for _ in range(cycles):
        sim.advance(int(st.t[0]) + 1)
        moved = np.flatnonzero(st.depart_at == st.t[0])
        if moved.size:
            _, counts = np.unique(st.edge[moved], return_counts=True)
            shared += int(counts[counts > 1].sum())
            total += int(moved.size)
    return shared, total


def versus_learner(df: pd.DataFrame, learners: Path) -> list[str]:
    """Gnn against ``gbla[preset=beyond2]`` in the cells both play."""
    csv = learners / "results.csv"
    if not csv.is_file():
        return [f"Not compared: no learners' results at `{csv}` (make leaderboard-learners)."]
    lr = prepare(results.read_csv(csv))
    lr = lr[lr["entry"] == BEYOND2]
    mine = df[df["entry"] == GNN].groupby(["map", "agents"])[AVG].median()
    theirs = lr.groupby(["map", "agents"])[AVG].median()
    both = mine.index.intersection(theirs.index)
    if both.empty:
        return ["Not compared: gnn and beyond2 share no (map, team size) cell."]
    lines = ["| map | agents | gnn | beyond2 | gnn / beyond2 |", "|---|---|---|---|---|"]
    wins = 0
    for m, a in both:
        g, b = float(mine[(m, a)]), float(theirs[(m, a)])
        wins += g < b
        lines.append(f"| {m} | {a} | {g:.2f} | {b:.2f} | {g / b:.2f} |")
    lines += ["", f"- gnn below beyond2 in every cell both play: {_verdict(wins, len(both))}"]
    return lines


def board_lines(board_runs: Path, mine: pd.DataFrame) -> list[str]:
    """The mean rank of gnn among the board's strategies, over the board's cells it plays.

    Only its runs with the board's seeds count, so every entry of a cell has the same runs
    behind its median.
    """
    csv_b = board_runs / "results.csv"
    if not csv_b.is_file():
        return [f"Not ranked: no board at `{csv_b}` (make leaderboard, make rankings)."]
    board = prepare(results.read_csv(csv_b))
    mine = mine[(mine["entry"] == GNN) & mine["seed"].isin(set(board["seed"]))]
    cells = set(zip(mine["map"], mine["agents"], strict=True))
    board = board[[c in cells for c in zip(board["map"], board["agents"], strict=True)]]
    rk = ranks(pd.concat([board, mine], ignore_index=True))
    table = rk.groupby("entry")["rank"].mean().sort_values()
    board_cells = set(zip(board["map"], board["agents"], strict=True))
    lines = [f"Over the {len(cells & board_cells)} cells of the board gnn plays "
             f"({', '.join(sorted({m for m, _ in cells & board_cells}))}; the board's seeds "
             f"{', '.join(str(x) for x in sorted(board['seed'].unique()))}):", "",
             "| place | strategy | mean rank |", "|---|---|---|"]  # fmt: skip
    for i, (e, v) in enumerate(table.items(), 1):
        lines.append(f"| {i} | {'**gnn**' if e == GNN else e} | {v:.2f} |")
    place = 1 + int((table.drop(GNN) < table[GNN]).sum()) if GNN in table.index else 0
    lines += ["", f"- a better mean rank than every other strategy: "
              f"{'PASS' if place == 1 else 'FAIL'} (gnn {place} of {len(table)})"]  # fmt: skip
    return lines


def _header(policy: Path, wall_s: float | None, batch_stats: dict[str, float] | None) -> list[str]:
    lines = [
        "# The graph-neural patroller on maps it never saw",
        "",
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by `make reproduce-neural` "
        "(patrol_cli/studies/neural.py) from `configs/neural-maps*.yaml`; the policy was "
        "trained by `make train-neural` (`configs/neural-train*.yaml`) on generated maps only. "
        "The design is in [docs/neural.md](../../docs/neural.md).",
        "",
        f"- machine: {machine.describe()}",
    ]
    if policy.is_file():
        digest = hashlib.sha256(policy.read_bytes()).hexdigest()[:16]
        shown = os.path.relpath(policy) if policy.is_absolute() else str(policy)
        lines.append(
            f"- policy: `{shown}` ({policy.stat().st_size / 1024:.0f} KiB, sha256 {digest}…)"
        )
    if wall_s is not None:
        lines.append(f"- wall time of the evaluation and this report: {wall_s:.0f} s")
    if batch_stats:
        lines.append(
            f"- batched evaluation: {batch_stats['decisions']:,.0f} network decisions in "
            f"{batch_stats['passes']:,.0f} forward passes, "
            f"{batch_stats['decisions'] / max(batch_stats['seconds'], 1e-9):,.0f} decisions/s "
            "over the runs' wall time"
        )
    return lines


def _training_lines(curves: dict[str, pd.DataFrame], out: Path) -> list[str]:
    if not curves:
        return []
    curve_figure(curves, out / "neural_curve.png")
    lines = ["", "## Training", ""]
    for label, curve in curves.items():
        last = curve.tail(10)
        lines.append(
            f"- {label}: {len(curve)} updates, {int(curve['samples'].sum()):,} learnt "
            f"decisions, {curve['seconds'].sum() / 60:.0f} min of updates; the episodes' mean "
            "idleness over S (from their all-zero start, the ideal and the robots world "
            f"together) went from {curve['idleness_over_s'].head(10).mean():.2f} "
            f"(first 10 updates) to {last['idleness_over_s'].mean():.2f} (last 10); entropy "
            f"{curve['entropy'].head(10).mean():.2f} -> {last['entropy'].mean():.2f} nats."
        )
    return [*lines, "", "![training curve](neural_curve.png)"]


def stage_validations(stages: dict[str, Path], out: Path, maps: int) -> dict[str, pd.DataFrame]:
    """Each training stage's policy on the held-out maps (``out/validation-<stage>.csv``).

    A whole table (``maps`` rows, every arm) newer than its policy file is read, not
    recomputed; so is the committed table of a stage whose policy file is absent (a
    clone that did not train).
    """
    found = {}
    for stage, policy in stages.items():
        csv = out / f"validation-{stage}.csv"
        table = pd.read_csv(csv) if csv.is_file() else None
        whole = table is not None and len(table) == maps and {*BASELINES, *ARMS} <= set(table)
        if policy.is_file() and not (whole and csv.stat().st_mtime > policy.stat().st_mtime):
            found[stage] = validation(policy, maps)
            atomic.write_text(csv, found[stage].to_csv(index=False))
        elif whole:
            found[stage] = table
    return found


def committed_stage(validations: dict[str, pd.DataFrame]) -> str:
    """The policy rule of the module docstring: the lower chosen-arm median, ties to the first."""

    def score(v: pd.DataFrame) -> float:
        return float((v[chosen_arm(v)] / v[SC]).median())

    stages = list(validations)
    best = min(score(validations[k]) for k in stages)
    return next(k for k in stages if score(validations[k]) <= best + TIE)


def default_arm() -> str:
    """The label in :data:`ARMS` of ``gnn``'s default parameters."""
    from patrol_cli.strategies.neural.strategy import GNNParams

    fields = GNNParams.model_fields
    mine = {k: fields[k].default for k in ("decide", "greedy")}
    return next((label for label, p in ARMS.items() if p == mine), str(mine))


def _rule_lines(validations: dict[str, pd.DataFrame], stages: dict[str, Path],
                policy: Path) -> list[str]:  # fmt: skip
    """Whether the committed policy and gnn's defaults are the ones the rules pick."""
    stage = committed_stage(validations)
    chosen, default = chosen_arm(validations[stage]), default_arm()
    lines = [f"- committed by the rule: the **{stage}** stage's policy; its chosen arm: "
             f"**{chosen}**; gnn's default: {default} "
             f"({'as the rule says' if chosen == default else 'NOT the rule''s arm'})"]  # fmt: skip
    source = stages.get(stage)
    if source is not None and source.is_file() and policy.is_file():
        same = source.read_bytes() == policy.read_bytes()
        lines.append(f"- the evaluated policy is the {stage} stage's: "
                     f"{'yes' if same else 'NO, another file'}")  # fmt: skip
    return lines


def _validation_section(validations: dict[str, pd.DataFrame], maps: int,
                        stages: dict[str, Path], policy: Path) -> list[str]:  # fmt: skip
    if not validations:
        return []
    lines = [
        "",
        "## Held-out generated maps: how a cycle's agents decide, and which policy",
        "",
        f"{maps} maps and teams drawn from the training distribution with a seed no training "
        "uses, ideal world; average idleness over S in the second half of 8 revisit "
        "intervals (0.5: agents evenly spaced on a Hamiltonian cycle). gnn's four arms: "
        "deciding together or in turn, greedy or drawn. The rules that pick `gnn`'s default "
        "arm and the committed policy were fixed before these runs "
        "(`patrol_cli/studies/neural.py`). Figures in `validation-*.csv`.",
    ]
    for stage, v in validations.items():
        lines += ["", f"### The {stage} stage's policy", "", *_validation_lines(v)]
    return [*lines, "", *_rule_lines(validations, stages, policy)]


def _world_lines(world: str, df: pd.DataFrame, boards: dict[str, Path] | None) -> list[str]:
    t, verdicts = goal(df)
    lines = [
        "",
        f"## Maps A and B, world: {world}",
        "",
        f"gnn at its defaults (the committed policy; arm: {default_arm()}). Median over "
        "10 seeds of the normalized average idleness (eq. 1 of Santana et al. 2004); "
        "*worst gnn / SC*: the ratio of the medians of the normalized worst idleness.",
        "",
        *_goal_lines(t, verdicts),
    ]
    if boards and world in boards:
        lines += ["", f"**On the {world} leaderboard**", "", *board_lines(boards[world], df)]
    return lines


def _arm_lines(label: str, note: str, runs: dict[str, Path],
               frames: dict[str, pd.DataFrame]) -> list[str]:  # fmt: skip
    lines = ["", f"## Another arm: {label}", "", note]
    for world, path in runs.items():
        if world not in frames or not (path / "results.csv").is_file():
            continue
        base = frames[world][frames[world]["strategy"] != GNN]
        t, verdicts = goal(pd.concat([base, _read(path)], ignore_index=True))
        lines += ["", f"**world: {world}**", "", *_goal_lines(t, verdicts)]
    return lines


def _platoon_lines(policy: Path) -> list[str]:
    lines = ["", "## Platoons", "",
             "Decisions that take the edge another agent takes in the same cycle (Map A, "
             "25 agents, 2,000 cycles after 2,000), by arm:", ""]  # fmt: skip
    for label, params in ARMS.items():
        shared, total = shared_moves(policy, params)
        lines.append(f"- {label}: {shared:,} of {total:,} ({shared / max(total, 1):.0%})")
    return lines


def attrition_lines(runs: Path) -> list[str]:
    """Gnn against the baselines when 3 of 10 agents leave (:data:`ATTRITION_SPEC`).

    The verdict, fixed before the runs: on each map, gnn's median normalized average
    idleness over the window with the loss is at or below SC's, and no run of gnn leaves
    a node unvisited.
    """
    if not (runs / "results.csv").is_file():
        return []
    t, verdicts = goal(_read(runs))
    held = sum(1 for r in t.itertuples() if r.avg_ratio <= 1.0 and r.unvisited_runs == 0)
    judged = ("average", "coverage")
    return [
        "",
        "## Attrition",
        "",
        f"`{ATTRITION_SPEC}`: at cycle 8,000 of the evaluation 3 of the 10 agents, drawn "
        "with the run's generator, leave; medians over 10 seeds of the whole window "
        "(before and after the loss), ideal world.",
        "",
        *_goal_lines(t, verdicts, judged),
        "",
        f"- at or below SC with every node visited, on every map: {_verdict(held, len(t))}",
    ]


def ablation_lines(first: Path, ablations: dict[str, Path], out: Path, maps: int) -> list[str]:
    """The training ablations beside the first stage's first updates on the same draws.

    The figures, fixed before the runs: each training's mean idleness over S and entropy
    over its updates 11-20, and its policy after update 20 on the held-out maps (the
    median gnn / SC of the greedy arms, together and in turn). No verdict.
    """
    curves = {label: d / "curve.csv" for label, d in ablations.items()}
    if not any(c.is_file() for c in curves.values()):
        return []
    lines = [
        "",
        "## Ablations of the training",
        "",
        f"The first stage's spec for its first {ABLATION_UPDATES} updates, on the same "
        "draws of maps, teams and worlds, with one thing changed "
        "(`configs/neural-ablation-*.yaml`); the first stage's own updates 11-20 beside them.",
        "",
        "| training | idleness / S, updates 11-20 | entropy | held-out gnn / SC, together "
        "| in turn |",
        "|---|---|---|---|---|",
    ]
    rows = {"the first stage (critic, 64 wide, 3 rounds)": (first / "curve.csv", None)}
    for label, d in ablations.items():
        rows[label] = (curves[label], d / "policy.pt")
    for label, (csv, policy) in rows.items():
        if not csv.is_file():
            lines.append(f"| {label} | not run | | | |")
            continue
        c = pd.read_csv(csv)
        c = c[(c["update"] > 10) & (c["update"] <= ABLATION_UPDATES)]
        held = ["(its update-20 policy was not kept)" if policy is None else "not validated", ""]
        if policy is not None:
            key = policy.parent.name
            v = stage_validations({key: policy}, out, maps).get(key)
            if v is not None:
                held = [f"{(v[a] / v[SC]).median():.2f}" for a in ("gnn", "gnn in turn")]
        lines.append(f"| {label} | {c['idleness_over_s'].mean():.3f} | "
                     f"{c['entropy'].mean():.2f} | {held[0]} | {held[1]} |")  # fmt: skip
    return lines


def write_neural(
    maps_runs: dict[str, Path],
    train_dirs: dict[str, Path],
    policy: Path,
    out: Path,
    learners: Path,
    boards: dict[str, Path] | None = None,
    batch_stats: dict[str, float] | None = None,
    wall_s: float | None = None,
    validation_maps: int = VALIDATION_MAPS,
    arm_runs: dict[str, dict[str, Path]] | None = None,
    stages: dict[str, Path] | None = None,
    attrition: Path | None = None,
    ablations: dict[str, Path] | None = None,
) -> Path:
    """Write ``out/NEURAL.md`` (and its figure) from the runs and the training curves.

    ``train_dirs``: each training stage's directory (its ``curve.csv``), by label;
    ``arm_runs``: gnn's other arms (:data:`ARM_SPECS`' keys), read beside the baselines of
    ``maps_runs``; ``stages``: each stage's policy file, validated on the held-out maps
    (default: the committed policy alone).
    """
    frames = {w: _read(p) for w, p in maps_runs.items() if (p / "results.csv").is_file()}
    if not frames:
        raise PatrolError("no results of configs/neural-maps*.yaml: run make reproduce-neural")
    curves = {label: pd.read_csv(d / "curve.csv") for label, d in train_dirs.items()
              if (d / "curve.csv").is_file()}  # fmt: skip
    stages = stages or {"committed": policy}
    validations = stage_validations(stages, out, validation_maps)
    lines = [*_header(policy, wall_s, batch_stats), *_training_lines(curves, out),
             *_validation_section(validations, validation_maps, stages, policy)]  # fmt: skip
    for world, df in frames.items():
        lines += _world_lines(world, df, boards)
    if "ideal" in frames:
        lines += ["", "## Against gbla[preset=beyond2]", "",
                  *versus_learner(frames["ideal"], learners)]  # fmt: skip
    if attrition is not None:
        lines += attrition_lines(attrition)
    for label, runs in (arm_runs or {}).items():
        lines += _arm_lines(label, ARM_NOTES.get(label, ""), runs, frames)
    if policy.is_file() and arm_runs:
        lines += _platoon_lines(policy)
    if ablations and train_dirs:
        first = next(iter(train_dirs.values()))
        lines += ablation_lines(first, ablations, out, validation_maps)
    lines += [
        "",
        "## Not measured in this report",
        "",
        "- gnn's mean rank on the whole leaderboards (every shipped map and team size, "
        "both worlds): above, only the board's cells of Maps A and B;",
    ]
    path = out / "NEURAL.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path


__all__ = [
    "ABLATIONS",
    "ARMS",
    "ARM_SPECS",
    "ATTRITION_SPEC",
    "SPECS",
    "TRAIN_DIRS",
    "board_lines",
    "chosen_arm",
    "committed_stage",
    "goal",
    "validation",
    "versus_learner",
    "write_neural",
]
