"""BEYOND.md: the study of the learners beyond the paper, from its results.

Three output directories, one per committed spec:

* ``goal`` (``configs/beyond.yaml``): the frozen preset (``beyond2``) on Maps A and B with
  real weights, 2-25 agents, against Single Cycle, the tuned Heuristic Coordinator and
  Conscientious Reactive; the goal's three tests per population are computed here;
* ``ablation`` (``configs/beyond-ablation.yaml``): Map B, every population, the paper's
  learners, each option alone and the preset;
* ``maps`` (``configs/beyond-maps.yaml``): the preset, unchanged, on every other shipped
  map at 2, 5 and 10 agents against CR, HC and SC.

Every number and verdict is computed from the ``results.csv`` files; the hand-written
notes (``--notes``) are appended as they are.

    patrol study beyond [--workers N] [--resume] [--report-only]
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import pandas as pd

from patrol_cli import atomic, machine
from patrol_cli.errors import PatrolError
from patrol_cli.reporting import figures, results
from patrol_cli.reporting.report import strategy_table

#: The study's specs (under ``configs/``): the goal, the ablation, the other maps.
SPECS = ("beyond", "beyond-ablation", "beyond-maps")

VALUE = "normalized_average_idleness"
PRESET = "preset=beyond"
#: The goal: within 10 % of Single Cycle, better than HC, no starved node.
SC_MARGIN = 1.10


def _load(out_dir: Path) -> pd.DataFrame:
    csv = Path(out_dir) / "results.csv"
    if not csv.is_file():
        raise PatrolError(f"{out_dir}: no results.csv; run the spec first")
    df = results.read_csv(csv)
    df["params"] = df["params"].fillna("").astype(str)
    return df


def _arm(df: pd.DataFrame, strategy: str, params: str = "") -> pd.DataFrame:
    return df[(df["strategy"] == strategy) & (df["params"] == params)]


def _label(strategy: str, params: str) -> str:
    return strategy + (f"[{params}]" if params else "")


def _median(df: pd.DataFrame, agents: int) -> float:
    x = df.loc[df["agents"] == agents, VALUE]
    return float(x.median()) if len(x) else float("nan")


def _starved(df: pd.DataFrame, agents: int) -> int:
    return int((df.loc[df["agents"] == agents, "unvisited_nodes"] > 0).sum())


def _preset_rows(df: pd.DataFrame) -> pd.DataFrame:
    learners = df[df["params"].str.contains(PRESET, regex=False)]
    if learners.empty:
        raise PatrolError("no run of the beyond preset in the results")
    return learners


def goal_table(df: pd.DataFrame) -> tuple[list[str], dict[str, bool]]:
    """Per map and population: the preset against SC and HC, and the goal's verdicts."""
    preset = _preset_rows(df)
    name = _label(preset["strategy"].iloc[0], preset["params"].iloc[0])
    lines = [
        f"Preset: `{name}`. Medians over seeds of the normalized average idleness.",
        "",
        "| map | agents | seeds | preset median [IQR] | SC | HC | CR | preset / SC | "
        "preset / HC | runs with unvisited nodes | ≤ 1.10 SC | < HC | none starved |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---|---|---|",
    ]
    verdict = {"sc": True, "hc": True, "starved": True}
    for m in dict.fromkeys(df["map"]):
        part = df[df["map"] == m]
        p = preset[preset["map"] == m]
        for a in sorted(p["agents"].unique()):
            x = p.loc[p["agents"] == a, VALUE]
            sc, hc, cr = (_median(_arm(part, s), a) for s in ("sc", "hc", "cr"))
            med = float(x.median())
            starved = _starved(p, a)
            ok = (med <= SC_MARGIN * sc, med < hc, starved == 0)
            for key, flag in zip(("sc", "hc", "starved"), ok, strict=True):
                verdict[key] &= flag
            q1, q3 = x.quantile(0.25), x.quantile(0.75)
            marks = ["PASS" if f else "**FAIL**" for f in ok]
            lines.append(
                f"| {m} | {a} | {len(x)} | {med:.3f} [{q1:.3f}, {q3:.3f}] | {sc:.3f} | "
                f"{hc:.3f} | {cr:.3f} | {med / sc:.3f} | {med / hc:.3f} | {starved} | "
                + " | ".join(marks)
                + " |"
            )
    return lines, verdict


def ratio_table(df: pd.DataFrame, reference: str = "sc") -> list[str]:
    """Every arm's median divided by the reference's, per population (unvisited runs)."""
    pops = sorted(df["agents"].unique())
    lines = [
        "| arm | " + " | ".join(f"{a} agents" for a in pops) + " |",
        "|---|" + "---:|" * len(pops),
    ]
    ref = _arm(df, reference)
    arms = df[["strategy", "params"]].drop_duplicates()
    for s, p in arms.itertuples(index=False):
        if s == reference:
            continue
        arm = _arm(df, s, p)
        cells = []
        for a in pops:
            r = _median(arm, a) / _median(ref, a)
            starved = _starved(arm, a)
            cells.append(f"{r:.2f}" + (f" ({starved} starved)" if starved else ""))
        lines.append(f"| `{_label(s, p)}` | " + " | ".join(cells) + " |")
    return lines


def maps_table(df: pd.DataFrame) -> tuple[list[str], list[str]]:
    """The preset against CR, HC and SC per map and population; where it loses."""
    preset = _preset_rows(df)
    lines = [
        "| map | agents | preset | CR | HC | SC | preset / SC | runs with unvisited "
        "nodes | loses to |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    losses = []
    for m in dict.fromkeys(df["map"]):
        part = df[df["map"] == m]
        p = preset[preset["map"] == m]
        for a in sorted(p["agents"].unique()):
            med = _median(p, a)
            ref = {s: _median(_arm(part, s), a) for s in ("cr", "hc", "sc")}
            lose = [s for s in ("cr", "hc") if ref[s] < med]
            starved = _starved(p, a)
            if lose or starved:
                losses.append(
                    f"{m} at {a} agents"
                    + (f" (to {', '.join(lose)})" if lose else "")
                    + (f" ({starved} runs starve a node)" if starved else "")
                )
            lines.append(
                f"| {m} | {a} | {med:.3f} | {ref['cr']:.3f} | {ref['hc']:.3f} | "
                f"{ref['sc']:.3f} | {med / ref['sc']:.2f} | {starved} | "
                f"{', '.join(lose) or '—'} |"
            )
    return lines, losses


def _figures(out_dir: Path, target: Path, keep: tuple[str, ...]) -> dict[str, str]:
    copied = {}
    for img in figures.write_all(out_dir):
        if img.stem in keep or img.stem.startswith("territories"):
            name = f"{out_dir.name}_{img.name}"
            if img.resolve() != (target / name).resolve():
                atomic.write_bytes(target / name, img.read_bytes())
            copied[f"{out_dir.name}_{img.stem}"] = name
    return copied


def write(
    goal: Path,
    ablation: Path | None,
    maps: Path | None,
    out: Path,
    wall_s: float | None = None,
    notes: Path | None = None,
) -> Path:
    """Draw the figures and write ``out/BEYOND.md``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    g = _load(goal)
    sources = [
        str(d)
        for d in (goal, ablation, maps)
        if d is not None and (Path(d) / "results.csv").is_file()
    ]
    lines = [
        "# Beyond the paper: average reward, idleness levels, coordination",
        "",
        f"Generated {datetime.now(UTC).isoformat(timespec='seconds')} by "
        "`patrol_cli.studies.beyond` (the last step of `make reproduce-beyond`). "
        "Every "
        "number and verdict below is computed from the `results.csv` of: "
        + ", ".join(f"`{d}`" for d in sources)
        + ".",
        "",
        f"- machine: {machine.describe()}",
    ]
    if wall_s is not None:
        lines.append(
            f"- wall time of the runs behind this report: {wall_s:.0f} s ({wall_s / 60:.1f} min)"
        )
    table, verdict = goal_table(g)
    word = {k: "PASS" if v else "FAIL" for k, v in verdict.items()}
    lines += [
        "",
        "## The goal: Maps A and B, real weights",
        "",
        "Within 10 % of the Single-Cycle tour at every population: "
        f"**{word['sc']}**; better than the tuned Heuristic Coordinator at every "
        f"population: **{word['hc']}**; zero runs leaving a node unvisited: "
        f"**{word['starved']}**.",
        "",
        *table,
        "",
    ]
    copied = _figures(goal, out, ("fig4", "curves"))
    for key in ("goal_fig4", "goal_curves"):
        if key in copied:
            lines += [f"![{key}]({copied[key]})", ""]
    terr = [k for k in copied if "territories" in k]
    if terr:
        lines += ["### The preset's territories", ""] + [f"![{k}]({copied[k]})" for k in terr]
        lines.append("")
    preset = _preset_rows(g)
    if "states" in preset:
        sizes = preset.groupby("map", sort=False)[["states", "state_actions"]].first()
        lines += [
            "### The preset's table sizes (per agent)",
            "",
            "| map | states | (state, action) entries |",
            "|---|---:|---:|",
        ]
        lines += [
            f"| {m} | {int(r.states):,} | {int(r.state_actions):,} |" for m, r in sizes.iterrows()
        ]
        lines.append("")
    lines += ["### All arms of the goal run", "", strategy_table(g), ""]
    if ablation is not None and (Path(ablation) / "results.csv").is_file():
        ab = _load(ablation)
        title = "Ablation, real weights (median / Single Cycle)"
        if Path(ablation).name != "ablation":
            # The exploratory sweep that chose the preset stands in for the ablation.
            title = (
                f"Ablation from the exploratory sweep `{Path(ablation).name}` (3 M "
                "training cycles, seeds 0-2; it chose the preset, so it is not an "
                "independent test), real weights, median / Single Cycle"
            )
        lines += [
            f"## {title}",
            "",
            "Each option alone on the paper's learners, then combined. "
            "`(k starved)`: runs that left a node unvisited during evaluation.",
            "",
        ]
        for m in dict.fromkeys(ab["map"]):
            lines += [f"### {m}", "", *ratio_table(ab[ab["map"] == m]), ""]
        copied = _figures(Path(ablation), out, ("fig4",))
        key = f"{Path(ablation).name}_fig4"
        if key in copied:
            lines += [f"![{key}]({copied[key]})", ""]
    if maps is None or not (Path(maps) / "results.csv").is_file():
        lines += [
            "## The preset on the other shipped maps",
            "",
            "Not run in this report: `configs/beyond-maps.yaml` has no results yet.",
            "",
        ]
    else:
        mp = _load(maps)
        table, losses = maps_table(mp)
        lines += [
            "## The preset, unchanged, on every other shipped map",
            "",
            "Real weights, 2, 5 and 10 agents; medians over seeds.",
            "",
            *table,
            "",
            "Where it loses (median above CR or HC, or a starved node): "
            + ("; ".join(losses) if losses else "nowhere")
            + ".",
            "",
        ]
    if notes is not None and Path(notes).is_file():
        lines += ["## Notes", "", Path(notes).read_text().strip(), ""]
    path = out / "BEYOND.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path
