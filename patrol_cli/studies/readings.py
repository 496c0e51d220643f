"""The readings study: which reading of Santana et al. (2004) its claims hinge on.

The paper leaves choices open (the discount, the weights of Fig. 4, how evaluation
starts, what the wonderful-life penalty is). Each *reading* changes one choice from
the literal one (the defaults); its runs are *arms* of a few committed specs
(``configs/readings/*.yaml``), grouped by cost, and identical arms are shared between
readings instead of being recomputed (e.g. the C5 runs of the readings that only touch
real weights are the literal ones: Fig. 3 is on unit weights). Every reading is judged
against two baseline sets: the tuned CR and HC (docs/baselines.md) and CR and HC as
first published (the ``almeida2004`` preset of ``hc``). The claims are
:mod:`patrol_cli.reporting.report`'s own functions, fed with a relabelled frame per reading.

The *combined* reading is chosen after the fact by a rule fixed in advance
(:func:`helped`): the product of the choices that each helped alone. Design and rule:
docs/readings.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from patrol_cli import atomic, machine
from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import format_params, load_spec
from patrol_cli.reporting import report, results

LEARNERS = ("bbla", "gbla")
#: hc's params string in each baseline set (CR has no parameters: as published = as here).
BASELINE_SETS = {"as published": "preset=almeida2004", "tuned": ""}
C5_AGENTS = 10
SEEDS = list(range(10))
#: Where the study's committed specs are (``patrol study readings --specs``).
SPECS = Path("configs/readings")
#: The columns that name one run across the study's outputs.
RUN_KEY = ("map", "weights", "strategy", "params", "agents", "seed")


@dataclass(frozen=True)
class Step:
    """One committed spec of the study: its file stem, and the output whose policies it reuses."""

    stem: str
    policy: str | None = None


#: Phase 1, in order: trainings first, then the fresh evaluations of their policies.
PHASE1 = (
    Step("fig4-real"),
    Step("fig4-unit"),
    Step("fig3-wlu"),
    Step("fresh-fig4-real", policy="fig4-real"),
    Step("fresh-fig3-su", policy="fig4-unit"),
    Step("fresh-fig3-wlu", policy="fig3-wlu"),
)
#: The combined reading's arms, run when the readings they combine hold (:func:`combined`).
COMBINED = ("combined-fresh-fig4", "combined-fig3-wlu", "combined-fresh-fig3-wlu")


def output_dirs(out: str | Path) -> list[Path]:
    """Every directory the study may write a result set into, under ``out``."""
    return [Path(out) / stem for stem in (*(s.stem for s in PHASE1), *COMBINED)]


@dataclass(frozen=True)
class Reading:
    """Which arms make a reading: output stems and the learners' extra parameters."""

    key: str
    title: str
    fig4: str = "fig4-real"
    fig4_params: dict = field(default_factory=dict)
    baselines: str = "fig4-real"
    su: str = "fig4-unit"
    wlu: str = "fig3-wlu"
    wlu_params: dict = field(default_factory=dict)
    choice: str | None = None  # the choice it changes, for the combined rule
    note: str = ""

    @property
    def learner_params(self) -> str:
        """The Fig. 4 learners' ``params`` column."""
        return format_params({**self.fig4_params, "reward": "selfish"})


SAME_C5 = "C5 arms = literal's (Fig. 3 is on unit weights, where this choice changes nothing)"
SAME_FIG4 = "C1–C4 arms = literal's (a C5-only reading)"

READINGS = (
    Reading("literal", "1. literal"),
    Reading(
        "per_decision",
        "2. per-decision discount",
        fig4_params={"discount": "mdp"},
        choice="discount",
        note=SAME_C5,
    ),
    Reading(
        "gamma_mean_step",
        "3. γ per mean step",
        fig4_params={"gamma_per": "mean_step"},
        choice="discount",
        note=SAME_C5,
    ),
    Reading(
        "unit_weights",
        "4. unit weights in Fig. 4 (populations 2, 5, 10)",
        fig4="fig4-unit",
        baselines="fig4-unit",
        choice="weights",
        note="C5 arms = literal's (Fig. 3 is already on unit weights)",
    ),
    Reading(
        "fresh",
        "5. fresh evaluation",
        fig4="fresh-fig4-real",
        su="fresh-fig3-su",
        wlu="fresh-fig3-wlu",
        choice="fresh",
        note="the literal policies, evaluated fresh",
    ),
    Reading(
        "wlu_same_cycle",
        "6a. WLU: same-cycle penalty",
        wlu_params={"wlu": "same_cycle"},
        choice="wlu",
        note=SAME_FIG4,
    ),
    Reading(
        "wlu_half",
        "6b. WLU: λ = 0.5",
        wlu_params={"wlu_penalty": 0.5},
        choice="wlu_penalty",
        note=SAME_FIG4,
    ),
)


@dataclass(frozen=True)
class Row:
    """One line of the table: a reading against one baseline set."""

    reading: Reading
    baselines: str
    claims: list[report.Claim]
    unvisited: int
    learner_runs: int
    populations: list[int]

    @property
    def passes(self) -> int:
        """Claims passed on the medians."""
        return sum(bool(c.median_pass) for c in self.claims)


# --- the frames -------------------------------------------------------------------------------


def _pick(df: pd.DataFrame, strategies: tuple[str, ...], params: str) -> pd.DataFrame:
    return df[df["strategy"].isin(strategies) & (df["params"] == params)]


def frames(
    reading: Reading, data: dict[str, pd.DataFrame], baseline_set: str
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The Fig. 4 and Fig. 3 frames of a reading, relabelled for :mod:`report`'s claims.

    Fig. 4: the reading's learners (as ``reward=selfish``), CR and the set's HC (as
    the defaults). Fig. 3: SU and WLU learners at 10 agents.
    """
    for stem in {reading.fig4, reading.baselines, reading.su, reading.wlu}:
        if stem not in data:
            raise PatrolError(f"readings: no results for {stem!r} (run the study first)")
    learners = _pick(data[reading.fig4], LEARNERS, reading.learner_params)
    base = data[reading.baselines]
    cr = _pick(base, ("cr",), "")
    hc = _pick(base, ("hc",), BASELINE_SETS[baseline_set])
    fig4 = pd.concat(
        [learners.assign(params="reward=selfish"), cr, hc.assign(params="")], ignore_index=True
    )
    su = _pick(data[reading.su], LEARNERS, "reward=selfish")
    su = su[su["agents"] == C5_AGENTS]
    wlu = _pick(
        data[reading.wlu],
        LEARNERS,
        format_params({**reading.wlu_params, "reward": "wonderful_life"}),
    )
    fig3 = pd.concat([su, wlu.assign(params="reward=wonderful_life")], ignore_index=True)
    return fig4, fig3


def judge(reading: Reading, data: dict[str, pd.DataFrame]) -> list[Row]:
    """The reading's row for each baseline set."""
    rows = []
    for name in BASELINE_SETS:
        fig4, fig3 = frames(reading, data, name)
        claims = report.fig4_claims(fig4) + [report.fig3_claim(fig3)]
        # One run counted once: unit weights' Fig. 4 learners include the 10-agent SU runs.
        learners = pd.concat([fig4[fig4["strategy"].isin(LEARNERS)], fig3]).drop_duplicates(
            [c for c in RUN_KEY if c in fig3.columns]
        )
        rows.append(
            Row(
                reading,
                name,
                claims,
                int((learners["unvisited_nodes"] > 0).sum()),
                len(learners),
                sorted(int(a) for a in fig4["agents"].unique()),
            )
        )
    return rows


def relative_idleness(reading: Reading, data: dict[str, pd.DataFrame]) -> float:
    """Geometric mean over learner x population of median(learner) / median(best tuned CR, HC).

    Weight-invariant (unit and real weights compare), lower is better for the learners.
    """
    fig4, _ = frames(reading, data, "tuned")
    ratios = []
    for r in sorted(fig4["agents"].unique()):
        _, best = report._best(fig4, int(r), report.AVG, "median", report.PAPER_BASELINES)
        for s in LEARNERS:
            v = report._stat(fig4, s, int(r), report.AVG, "median")
            if v is not None and best:
                ratios.append(v / best)
    return float(np.exp(np.mean(np.log(ratios)))) if ratios else math.nan


# --- the combined reading (after the fact, by a rule fixed before) ---------------------------


def helped(reading: Reading, literal: Reading, data: dict[str, pd.DataFrame]) -> bool:
    """The pre-registered rule: a choice helped alone when its reading passes more claims.

    Claims passed on the medians, summed over both baseline sets, against the literal
    reading's; on a tie, a reading that touches C1–C4 helped when it lowers
    :func:`relative_idleness` (a C5-only reading did not).
    """
    mine = sum(r.passes for r in judge(reading, data))
    theirs = sum(r.passes for r in judge(literal, data))
    if mine != theirs:
        return mine > theirs
    if reading.choice in ("wlu", "wlu_penalty"):
        return False
    return relative_idleness(reading, data) < relative_idleness(literal, data)


def combined(
    data: dict[str, pd.DataFrame], specs: Path = SPECS
) -> tuple[Reading, list[tuple[str, dict, str | None]]]:
    """The combined reading, and the specs it still needs: ``(stem, spec, policy stem)``.

    Generated specs are built from the committed ones in ``specs``.

    Its training arms always exist already, except WLU with both the same-cycle penalty
    and lambda = 0.5; a fresh evaluation of another arm is a cheap ``--policy`` run.
    On unit weights the discount choice is dropped: every action takes one cycle, so
    ``mdp`` and ``mean_step`` are the literal discount there.
    """
    by_key = {r.key: r for r in READINGS}
    literal = by_key["literal"]
    good = {r.key for r in READINGS if r.choice and helped(r, literal, data)}
    discount = [by_key[k] for k in ("per_decision", "gamma_mean_step") if k in good]
    discount.sort(
        key=lambda r: (-sum(x.passes for x in judge(r, data)), relative_idleness(r, data))
    )
    unit = "unit_weights" in good
    fresh = "fresh" in good
    fig4_params = {} if unit or not discount else dict(discount[0].fig4_params)
    wlu_params = {
        **(by_key["wlu_same_cycle"].wlu_params if "wlu_same_cycle" in good else {}),
        **(by_key["wlu_half"].wlu_params if "wlu_half" in good else {}),
    }
    chosen = ([discount[0].title] if discount and not unit else []) + [
        by_key[k].title
        for k in ("unit_weights", "fresh", "wlu_same_cycle", "wlu_half")
        if k in good
    ]
    todo: list[tuple[str, dict, str | None]] = []
    train4 = "fig4-unit" if unit else "fig4-real"
    fig4 = train4
    if fresh:
        fig4 = "fresh-fig4-real"
        if unit or fig4_params:
            fig4 = COMBINED[0]
            todo.append(
                (fig4, _learner_spec(specs, train4, fig4_params, "selfish", fresh=True), train4)
            )
    wlu = "fig3-wlu"
    if len(wlu_params) == 2:
        wlu = COMBINED[1]
        todo.append(
            (wlu, _learner_spec(specs, "fig3-wlu", wlu_params, "wonderful_life", fresh=False), None)
        )
    if fresh:
        if wlu_params:
            todo.append(
                (
                    COMBINED[2],
                    _learner_spec(specs, "fig3-wlu", wlu_params, "wonderful_life", fresh=True),
                    wlu,
                )
            )
            wlu = COMBINED[2]
        else:
            wlu = "fresh-fig3-wlu"
    reading = Reading(
        "combined",
        "7. combined (chosen after the fact): "
        + (" + ".join(chosen) if chosen else "no choice helped = literal"),
        fig4=fig4,
        fig4_params=fig4_params,
        baselines=train4,
        su="fresh-fig3-su" if fresh else "fig4-unit",
        wlu=wlu,
        wlu_params=wlu_params,
        note="after the fact: the choices that each helped alone (docs/readings.md)",
    )
    return reading, todo


def _learner_spec(specs: Path, base_stem: str, params: dict, reward: str, fresh: bool) -> dict:
    """A generated spec: ``base_stem``'s spec with only its two learners, given ``params``."""
    base = _committed(Path(specs) / f"{base_stem}.yaml")
    base["name"] = f"readings-combined-{base_stem}" + ("-fresh" if fresh else "")
    base["description"] = (
        "generated by patrol study readings: the combined reading (after the fact)"
    )
    base["strategies"] = [{"name": s, "reward": reward, **params, "seeds": SEEDS} for s in LEARNERS]
    if fresh:
        base["eval"] = {**base.get("eval", {}), "start": "fresh"}
    return base


def _committed(path: Path) -> dict:
    """A committed spec as a mapping; a bad file is one line (load_spec) before anything."""
    load_spec(path)
    return yaml.safe_load(path.read_text())


# --- running -----------------------------------------------------------------------------------


def run_spec(
    spec: Any,
    source: str,
    out_dir: Path,
    workers: int,
    resume: bool,
    policy: Path | None,
    train_cycles: int | None,
) -> pd.DataFrame:
    """Run one spec (a mapping) into ``out_dir``; its results frame. Failures are errors.

    ``train_cycles``: the dry run's override of ``train.cycles``.
    """
    from patrol_cli.studies.committed import run_spec as run

    if train_cycles is not None:
        spec = {**spec, "train": {**spec.get("train", {}), "cycles": train_cycles}}
    return results.to_frame(run(spec, source, out_dir, workers, resume, policy).records)


def run_study(
    out: Path,
    specs: Path = SPECS,
    workers: int = 0,
    resume: bool = False,
    train_cycles: int | None = None,
) -> dict[str, pd.DataFrame]:
    """Phase 1 (the committed specs in ``specs``), then the combined reading's missing arms."""
    specs, out = Path(specs), Path(out)
    data: dict[str, pd.DataFrame] = {}
    for step in PHASE1:
        path = specs / f"{step.stem}.yaml"
        data[step.stem] = run_spec(
            _committed(path),
            str(path),
            out / step.stem,
            workers,
            resume,
            out / step.policy if step.policy else None,
            train_cycles,
        )
    _, todo = combined(data, specs)
    for stem, spec, policy in todo:
        atomic.write_text(out / f"{stem}.yaml", yaml.safe_dump(spec, sort_keys=False))
        data[stem] = run_spec(
            spec,
            str(out / f"{stem}.yaml"),
            out / stem,
            workers,
            resume,
            out / policy if policy else None,
            train_cycles,
        )
    return data


def load_study(out: Path) -> dict[str, pd.DataFrame]:
    """Every ``<stem>/results.csv`` under ``out``."""
    return {p.parent.name: results.read_csv(p) for p in sorted(Path(out).glob("*/results.csv"))}


# --- the report ----------------------------------------------------------------------------------


def _cell(c: report.Claim) -> str:
    return (
        f"**{report.Claim.verdict(c.median_pass)}** (mean {report.Claim.verdict(c.mean_pass)})"
        f"<br>{c.evidence}"
    )


def table(rows: list[Row]) -> str:
    """The readings table: reading x baseline set -> C1..C5, unvisited runs."""
    lines = [
        "| reading | baselines | C1 | C2 | C3 | C4 | C5 | passed (median) | "
        "learner runs with a node unvisited |",
        "|---|---|---|---|---|---|---|---:|---:|",
    ]
    for r in rows:
        cells = " | ".join(_cell(c) for c in r.claims)
        lines.append(
            f"| {r.reading.title} | {r.baselines} | {cells} | {r.passes}/5 | "
            f"{r.unvisited}/{r.learner_runs} |"
        )
    return "\n".join(lines)


def conclusion(rows: list[Row]) -> list[str]:
    """Two computed lines: the best reading against each baseline set."""
    out = []
    for name in BASELINE_SETS:
        mine = [r for r in rows if r.baselines == name]
        best = max(r.passes for r in mine)
        tops = [r for r in mine if r.passes == best]
        passed = sorted({c.key for r in tops for c in r.claims if c.median_pass})
        out.append(
            f"Against the baselines {name}, the most claims any reading passes on the "
            f"medians is {best}/5 ({', '.join(passed) or 'none'}), by: "
            + "; ".join(r.reading.title for r in tops)
            + "."
        )
    return out


def effects(data: dict[str, pd.DataFrame], readings: list[Reading]) -> str:
    """The numbers behind the claims: medians [IQR] of the cells the claims turn on."""
    lines = [
        "| reading | GBLA 10 agents | BBLA 10 agents | GBLA worst pop. (median) | "
        "C5 BBLA SU / WLU | C5 GBLA SU / WLU | relative idleness |",
        "|---|---|---|---|---|---|---:|",
    ]

    def q(df: pd.DataFrame, s: str, r: int, col: str = report.AVG) -> str:
        x = df[(df["strategy"] == s) & (df["agents"] == r)][col].astype(float)
        if x.empty:
            return "—"
        return f"{x.median():.3f} [{x.quantile(0.25):.3f}, {x.quantile(0.75):.3f}]"

    for rd in readings:
        fig4, fig3 = frames(rd, data, "tuned")
        g = fig4[fig4["strategy"] == "gbla"].groupby("agents")[report.AVG].median()
        worst = f"{g.max():.3f} at {int(g.idxmax())}" if not g.empty else "—"
        su, wl = (fig3[fig3["params"] == p] for p in ("reward=selfish", "reward=wonderful_life"))
        c5 = [
            f"{q(su, s, C5_AGENTS, 'average_idleness')} / {q(wl, s, C5_AGENTS, 'average_idleness')}"
            for s in LEARNERS
        ]
        lines.append(
            f"| {rd.title} | {q(fig4, 'gbla', 10)} | {q(fig4, 'bbla', 10)} | {worst} | "
            f"{c5[0]} | {c5[1]} | {relative_idleness(rd, data):.3f} |"
        )
    return "\n".join(lines)


def _median_unvisited(df: pd.DataFrame, strategy: str, agents: int, col: str = report.AVG) -> str:
    x = df[(df["strategy"] == strategy) & (df["agents"] == agents)]
    if x.empty:
        return "—"
    return f"{x[col].astype(float).median():.3f} ({int((x['unvisited_nodes'] > 0).sum())}/{len(x)})"


def _better(df: pd.DataFrame, strategy: str, agents: int, base: pd.DataFrame) -> str:
    v = report._stat(df, strategy, agents, report.AVG, "median")
    b = (
        report._stat(base, base["strategy"].iloc[0], agents, report.AVG, "median")
        if not base.empty
        else None
    )
    return "—" if v is None or not b else f"{100 * (b - v) / b:+.1f} %"


def by_population(data: dict[str, pd.DataFrame], readings: list[Reading]) -> str:
    """Medians by population (runs with a node unvisited / runs), and GBLA's margins.

    One block per reading that has its own Fig. 4 arms (the C5-only readings share
    the literal's). Margin: (baseline - GBLA) / baseline on the medians, positive when
    GBLA is better.
    """
    lines = [
        "| reading | agents | GBLA | BBLA | CR | HC tuned | HC as published | "
        "GBLA vs CR | GBLA vs HC tuned | GBLA vs HC as published |",
        "|---|---:|---|---|---|---|---|---:|---:|---:|",
    ]
    for rd in readings:
        if rd.choice in ("wlu", "wlu_penalty"):
            continue
        tuned, _ = frames(rd, data, "tuned")
        pub, _ = frames(rd, data, "as published")
        for r in sorted(int(a) for a in tuned["agents"].unique()):
            cr = tuned[tuned["strategy"] == "cr"]
            hct, hcp = (f[f["strategy"] == "hc"] for f in (tuned, pub))
            lines.append(
                f"| {rd.title} | {r} | {_median_unvisited(tuned, 'gbla', r)} | "
                f"{_median_unvisited(tuned, 'bbla', r)} | {_median_unvisited(tuned, 'cr', r)} | "
                f"{_median_unvisited(tuned, 'hc', r)} | {_median_unvisited(pub, 'hc', r)} | "
                f"{_better(tuned, 'gbla', r, cr)} | {_better(tuned, 'gbla', r, hct)} | "
                f"{_better(tuned, 'gbla', r, hcp)} |"
            )
    return "\n".join(lines)


def c5_arms(data: dict[str, pd.DataFrame], readings: list[Reading]) -> str:
    """C5's arms at 10 agents: median average idleness (runs with a node unvisited / runs)."""
    lines = ["| reading | BBLA SU | BBLA WLU | GBLA SU | GBLA WLU |", "|---|---|---|---|---|"]
    for rd in readings:
        _, fig3 = frames(rd, data, "tuned")
        su, wl = (fig3[fig3["params"] == p] for p in ("reward=selfish", "reward=wonderful_life"))
        cells = [
            _median_unvisited(f, s, C5_AGENTS, "average_idleness")
            for s in LEARNERS
            for f in (su, wl)
        ]
        lines.append(f"| {rd.title} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def figure(data: dict[str, pd.DataFrame], readings: list[Reading]):
    """Median learner / median best tuned baseline by population, one line per reading."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 6.0), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, s in zip(axes, ("gbla", "bbla"), strict=True):
        for rd in readings:
            if rd.choice in ("wlu", "wlu_penalty"):
                continue
            fig4, _ = frames(rd, data, "tuned")
            xs, ys = [], []
            for r in sorted(fig4["agents"].unique()):
                v = report._stat(fig4, s, int(r), report.AVG, "median")
                _, b = report._best(fig4, int(r), report.AVG, "median", report.PAPER_BASELINES)
                if v is not None and b:
                    xs.append(int(r))
                    ys.append(v / b)
            ax.plot(xs, ys, marker="o", label=rd.title)
        pub = []
        fig4, _ = frames(readings[0], data, "as published")
        for r in sorted(fig4["agents"].unique()):
            _, b_pub = report._best(fig4, int(r), report.AVG, "median", report.PAPER_BASELINES)
            _, b_tun = report._best(
                frames(readings[0], data, "tuned")[0],
                int(r),
                report.AVG,
                "median",
                report.PAPER_BASELINES,
            )
            pub.append((int(r), b_pub / b_tun if b_pub and b_tun else math.nan))
        ax.plot(
            *zip(*pub, strict=True),
            linestyle=":",
            color="grey",
            label="best published baseline / best tuned (literal, real weights)",
        )
        ax.axhline(1.0, color="black", linewidth=0.8)
        ax.axhline(0.65, color="black", linewidth=0.8, linestyle="--")
        ax.set_yscale("log")
        ax.set_xlabel("agents")
        ax.set_title(f"{s.upper()}: median / best tuned CR, HC (Map B; dashed: C1's 0.65)")
    axes[0].set_ylabel("normalized average idleness ratio")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=8)
    return fig


#: The commit that fixed the study's design before its first full run (docs/readings.md).
DESIGN_COMMIT = "5961ead"

#: The paper's training length: a study with any other is a dry run.
FULL_TRAIN_CYCLES = 6_000_000


def trained_cycles(data: dict[str, pd.DataFrame]) -> list[int]:
    """The distinct ``train_cycles`` of the study's trained runs (from the results)."""
    values: set[int] = set()
    for df in data.values():
        if "train_cycles" in df.columns:
            values |= {int(v) for v in df["train_cycles"].dropna().unique()}
    return sorted(values)


def write(
    out: Path,
    data: dict[str, pd.DataFrame],
    wall_s: float | None = None,
    notes: Path | None = None,
    specs: Path = SPECS,
    generated_by: str = "`patrol study readings` (`make reproduce-readings`)",
) -> Path:
    """``out/READINGS.md`` and its figure from the study's results.

    Whether it is a full run is read from the results (their ``train_cycles``), not
    from how the command was called: anything else than 6 000 000 everywhere is a dry
    run, said at the top, and the hand-written notes (written for the full run) are
    left out.
    """
    from patrol_cli.reporting import figures

    out = Path(out)
    cycles = trained_cycles(data)
    dry = cycles != [FULL_TRAIN_CYCLES]
    comb, _ = combined(data, specs)
    readings = [*READINGS, comb]
    rows = [row for rd in readings for row in judge(rd, data)]
    figures.save(figure(data, readings), out / "readings")
    n_runs = sum(len(df) for df in data.values())
    lines = ["# Which reading of Santana et al. (2004) reproduces it", ""]
    if dry:
        shown = ", ".join(str(c) for c in cycles) or "none recorded"
        lines += [
            f"**DRY RUN: train.cycles = {shown}, not the paper's 6 000 000. "
            "These numbers mean nothing.**",
            "",
        ]
    lines += [
        f"Generated {datetime.now(UTC).isoformat(timespec='seconds')} by "
        f"{generated_by} from the results of the committed specs `{Path(specs).as_posix()}/*.yaml` "
        "(design, baselines as published and the combined rule: `docs/readings.md`). Every "
        "verdict is computed from the `results.csv` of the arms, with "
        "`patrol_cli/reporting/report.py`'s "
        f"claim functions. Design, readings and published baselines committed before the "
        f"first full run: {DESIGN_COMMIT}.",
        "",
        f"- runs: {n_runs} in {len(data)} outputs: "
        + ", ".join(f"{k} {len(v)}" for k, v in data.items()),
        f"- machine: {machine.describe()}",
    ]
    if wall_s is not None:
        lines.append(f"- total wall time: {wall_s:.0f} s ({wall_s / 60:.1f} min)")
    lines += [
        "",
        "## Conclusion",
        "",
        *conclusion(rows),
        "",
        "## Claims by reading (Map B; verdict on the medians, mean beside)",
        "",
        table(rows),
        "",
        "Notes on the arms: "
        + "; ".join(f"*{rd.title}*: {rd.note}" for rd in readings if rd.note)
        + ".",
        "",
        "## The numbers behind the claims (median [IQR] over seeds; tuned baselines)",
        "",
        effects(data, readings),
        "",
        "Relative idleness: geometric mean over learner x population of the learner's "
        "median over the best tuned baseline's median (lower: better learners).",
        "",
        "## By population (Map B; median normalized average idleness, runs with a node "
        "unvisited / runs)",
        "",
        by_population(data, readings),
        "",
        "## C5's arms at 10 agents (Map B, unit weights; median average idleness, runs "
        "with a node unvisited / runs)",
        "",
        c5_arms(data, readings),
        "",
        "![readings](readings.png)",
        "",
    ]
    if notes is not None and Path(notes).is_file() and not dry:
        lines += ["## What the claims depend on", "", Path(notes).read_text().strip(), ""]
    path = out / "READINGS.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path
