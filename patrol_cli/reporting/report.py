"""REPORT.md for the paper's experiments: tables, figures, and the claims checked from the numbers.

Every verdict is computed here from ``results.csv``: claims are judged on the
medians over seeds (learner results are heavy-tailed), with the verdict on the
means shown beside. "Best non-adaptive" is the better of the paper's two
baselines, Conscientious Reactive and the Heuristic Coordinator, with their
default (tuned) parameters; the best of the whole non-adaptive family is shown
beside it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from patrol_cli import atomic, machine, strategies
from patrol_cli.errors import PatrolError
from patrol_cli.reporting import figures, results, statistics

PAPER_BASELINES = ("cr", "hc")
AVG = "normalized_average_idleness"
WORST = "normalized_worst_idleness"


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims with its verdicts and the numbers behind them."""

    key: str
    text: str
    median_pass: bool | None
    mean_pass: bool | None
    evidence: str
    significance: str = "n/a"

    @staticmethod
    def verdict(x: bool | None) -> str:
        """PASS / FAIL / n/a."""
        return "n/a" if x is None else ("PASS" if x else "FAIL")


#: The parameters that count as a strategy's defaults in the claims (the paper's
#: learners use the selfish utility, also when a spec says so explicitly).
DEFAULT_PARAMS = ("", "reward=selfish")


def _stat(
    df: pd.DataFrame, strategy: str, agents: int, value: str, how: str, params: str | None = None
) -> float | None:
    x = _samples(df, strategy, agents, value, params)
    if x.size == 0:
        return None
    return float(np.median(x) if how == "median" else np.mean(x))


def _samples(
    df: pd.DataFrame, strategy: str, agents: int, value: str, params: str | None = None
) -> np.ndarray:
    """One value per seed of a strategy (its default parameters unless ``params``)."""
    wanted = DEFAULT_PARAMS if params is None else (params,)
    rows = df[(df["strategy"] == strategy) & (df["agents"] == agents) & df["params"].isin(wanted)]
    return rows[value].to_numpy(dtype=float)


@dataclass(frozen=True)
class Component:
    """One comparison a claim rests on: does it hold, and is it significant at 5 %?"""

    holds: bool
    significant: bool
    p_value: float | None  # Mann–Whitney; None for a bootstrap interval
    where: str


def _versus(a: np.ndarray, b: np.ndarray, where: str) -> Component:
    """The claim "median(a) < median(b)", tested by a two-sided Mann–Whitney U test."""
    p = statistics.mann_whitney(a, b)
    holds = bool(np.median(a) < np.median(b)) if a.size and b.size else False
    return Component(holds, bool(p < statistics.ALPHA), p, where)


def significance(verdict: bool | None, parts: list[Component]) -> str:
    """Whether a verdict is significant at 5 %, with the p-value that decides it.

    A PASS is significant when every comparison it rests on is; a FAIL when at
    least one comparison that fails is (significantly the other way).
    """
    if verdict is None or not parts:
        return "n/a"
    if verdict:
        weakest = [c for c in parts if not c.significant]
        if not weakest:
            ps = [c.p_value for c in parts if c.p_value is not None]
            return "yes" + (f" (every p ≤ {max(ps):.2g})" if ps else "")
        c = weakest[0]
        return "no" + (
            f" (p = {c.p_value:.2g} at {c.where})" if c.p_value is not None else f" ({c.where})"
        )
    failing = [c for c in parts if not c.holds]
    strong = [c for c in failing if c.significant]
    if strong:
        c = min(strong, key=lambda c: c.p_value if c.p_value is not None else 0.0)
        return "yes" + (
            f" (p = {c.p_value:.2g} at {c.where})" if c.p_value is not None else f" ({c.where})"
        )
    if not failing:
        return "n/a"
    ps = [c.p_value for c in failing if c.p_value is not None]
    return "no" + (f" (every failing p ≥ {min(ps):.2g})" if ps else "")


def _best(
    df: pd.DataFrame, agents: int, value: str, how: str, names: tuple[str, ...] | None = None
) -> tuple[str | None, float | None]:
    pool = names or tuple(s for s in df["strategy"].unique() if not _learner(s))
    vals = {s: _stat(df, s, agents, value, how) for s in pool}
    vals = {s: v for s, v in vals.items() if v is not None}
    if not vals:
        return None, None
    s = min(vals, key=vals.__getitem__)
    return s, vals[s]


def _learner(name: str) -> bool:
    return name in strategies.REGISTRY and strategies.REGISTRY[name].learner


def _fmt(x: float | None) -> str:
    return "—" if x is None else f"{x:.3f}"


def fig4_claims(df: pd.DataFrame) -> list[Claim]:
    """C1–C4 from the Fig. 4 results of one map (Map B in the paper)."""
    pops = sorted(df["agents"].unique())
    out = []
    parts: list[Component] = []  # the median pass's comparisons, for significance

    def both(fn) -> tuple[bool | None, bool | None, str]:
        parts.clear()
        med, ev_med = fn("median")
        mean, _ = fn("mean")
        return med, mean, ev_med

    def record(how: str, part: Component) -> None:
        if how == "median":
            parts.append(part)

    def samples(name: str, r: int, value: str = AVG) -> np.ndarray:
        return _samples(df, name, r, value)

    def c1(how: str):
        g = _stat(df, "gbla", 10, AVG, how)
        b_name, b = _best(df, 10, AVG, how, PAPER_BASELINES)
        if g is None or b is None:
            return None, "no GBLA or baseline run at 10 agents"
        gain = (b - g) / b
        how_far = f"{gain:.1%} better" if gain >= 0 else f"{-gain:.1%} worse"
        # "more than 35 % better": GBLA below 0.65 x the baseline, seed by seed.
        record(how, _versus(samples("gbla", 10), 0.65 * samples(b_name, 10), "10 agents"))
        return gain > 0.35, f"GBLA {_fmt(g)} vs {b_name} {_fmt(b)}: {how_far}"

    def c2(how: str):
        rows, ok = [], True
        for r in [p for p in pops if p > 2]:
            g = _stat(df, "gbla", r, AVG, how)
            b_name, b = _best(df, r, AVG, how, PAPER_BASELINES)
            if g is None or b is None:
                return None, f"missing runs at {r} agents"
            ok &= g < b
            record(how, _versus(samples("gbla", r), samples(b_name, r), f"{r} agents"))
            rows.append(f"{r}: {_fmt(g)} vs {b_name} {_fmt(b)}")
        return (ok if rows else None), "; ".join(rows)

    def c3(how: str):
        rows, ok, adv = [], True, []
        for r in pops:
            bb = _stat(df, "bbla", r, AVG, how)
            b_name, b = _best(df, r, AVG, how, PAPER_BASELINES)
            if bb is None or b is None:
                return None, f"missing runs at {r} agents"
            ok &= bb <= b
            record(how, _versus(samples("bbla", r), samples(b_name, r), f"{r} agents"))
            adv.append((b - bb) / b)
            rows.append(f"{r}: {_fmt(bb)} vs {b_name} {_fmt(b)} ({adv[-1]:+.0%})")
        shrinks = len(adv) > 1 and adv[-1] < adv[0]
        if how == "median" and len(adv) > 1:
            parts.append(_shrinking(df, pops[0], pops[-1], shrinks))
        return ok and shrinks, "; ".join(rows) + f"; advantage shrinks: {shrinks}"

    def c4(how: str):
        rows, ok = [], True
        for r in pops:
            b_name, b = _best(df, r, WORST, how, PAPER_BASELINES)
            for s in ("bbla", "gbla"):
                v = _stat(df, s, r, WORST, how)
                if v is None or b is None:
                    return None, f"missing runs at {r} agents"
                ok &= v > b
                record(
                    how, _versus(samples(b_name, r, WORST), samples(s, r, WORST), f"{s} {r} agents")
                )
            rows.append(
                f"{r}: BBLA {_fmt(_stat(df, 'bbla', r, WORST, how))}, GBLA "
                f"{_fmt(_stat(df, 'gbla', r, WORST, how))} vs {b_name} {_fmt(b)}"
            )
        return ok, "; ".join(rows)

    texts = {
        "C1": "GBLA's normalized average idleness is more than 35 % better than the best of "
        "CR and HC at 10 agents",
        "C2": "GBLA is better than the best non-adaptive for every population above 2",
        "C3": "BBLA is better than or equal to the best non-adaptive at every population, and "
        "its relative advantage shrinks as the population grows",
        "C4": "both learners are worse than the non-adaptive strategies on worst idleness",
    }
    for key, fn in (("C1", c1), ("C2", c2), ("C3", c3), ("C4", c4)):
        med, mean, ev = both(fn)
        out.append(Claim(key, texts[key], med, mean, ev, significance(med, list(parts))))
    return out


def _shrinking(df: pd.DataFrame, small: int, large: int, shrinks: bool) -> Component:
    """C3's "advantage shrinks": a bootstrap 95 % interval of adv(large) - adv(small).

    adv(r) = (b - bbla) / b on medians, b the better of CR and HC at r (chosen per
    resample); the interval resamples every strategy's seeds independently.
    """
    rng = np.random.default_rng(statistics.BOOT_SEED)

    def med(x: np.ndarray, n: int) -> np.ndarray:
        return np.median(x[rng.integers(0, x.size, (n, x.size))], axis=1)

    n = 2000
    adv = []
    for r in (small, large):
        bb = med(_samples(df, "bbla", r, AVG), n)
        bases = [_samples(df, s, r, AVG) for s in PAPER_BASELINES]
        b = np.min([med(x, n) for x in bases if x.size], axis=0)
        adv.append((b - bb) / b)
    lo, hi = np.percentile(adv[1] - adv[0], [2.5, 97.5])
    significant = bool(hi < 0) if shrinks else bool(lo > 0)
    return Component(
        shrinks, significant, None, f"shrink {small}→{large} agents, 95% CI [{lo:+.3f}, {hi:+.3f}]"
    )


def fig3_claim(df: pd.DataFrame) -> Claim:
    """C5: SU beats WLU for both learners, and GBLA-WLU is worse than BBLA-WLU (Fig. 3)."""
    r = int(df["agents"].mode().iloc[0])

    def get(s: str, reward: str, how: str) -> float | None:
        return _stat(df, s, r, "average_idleness", how, params=f"reward={reward}")

    verdicts, evidence = [], ""
    parts: list[Component] = []
    for how in ("median", "mean"):
        v = {
            (s, w): get(s, w, how) for s in ("bbla", "gbla") for w in ("selfish", "wonderful_life")
        }
        if any(x is None for x in v.values()):
            verdicts.append(None)
            evidence = "missing BBLA/GBLA x SU/WLU runs"
            continue
        if how == "median":

            def x(s: str, w: str) -> np.ndarray:
                return _samples(df, s, r, "average_idleness", params=f"reward={w}")

            parts = [
                _versus(x("bbla", "selfish"), x("bbla", "wonderful_life"), "BBLA SU<WLU"),
                _versus(x("gbla", "selfish"), x("gbla", "wonderful_life"), "GBLA SU<WLU"),
                _versus(
                    x("bbla", "wonderful_life"), x("gbla", "wonderful_life"), "BBLA-WLU<GBLA-WLU"
                ),
            ]
        ok = (
            v["bbla", "selfish"] < v["bbla", "wonderful_life"]
            and v["gbla", "selfish"] < v["gbla", "wonderful_life"]
            and v["gbla", "wonderful_life"] > v["bbla", "wonderful_life"]
        )
        verdicts.append(ok)
        if how == "median":
            evidence = (
                f"{r} agents, average idleness: BBLA SU {_fmt(v['bbla', 'selfish'])}, "
                f"BBLA WLU {_fmt(v['bbla', 'wonderful_life'])}, GBLA SU "
                f"{_fmt(v['gbla', 'selfish'])}, GBLA WLU "
                f"{_fmt(v['gbla', 'wonderful_life'])}"
            )
    return Claim(
        "C5",
        "SU beats WLU for both learners, and GBLA-WLU is worse than BBLA-WLU",
        verdicts[0],
        verdicts[1],
        evidence,
        significance(verdicts[0], parts),
    )


def strategy_table(df: pd.DataFrame) -> str:
    """Markdown: per strategy x agents, median [IQR], mean ± 95 % CI, unvisited runs, references."""
    avg = results.summarize(df, AVG)
    wst = results.summarize(df, WORST)
    unvisited = (
        df.assign(bad=df["unvisited_nodes"] > 0)
        .groupby(results.GROUP, sort=False)["bad"]
        .sum()
        .reset_index()
    )
    lines = [
        "| strategy | agents | seeds | norm. avg median [IQR] | norm. avg mean ± 95% CI | "
        "norm. worst median | runs with unvisited nodes | / SC prediction | "
        "/ lower bound |",
        "|---|---:|---:|---|---|---:|---:|---:|---:|",
    ]
    refs = (
        df.groupby(results.GROUP, sort=False)[
            [
                c
                for c in ("sc_predicted_normalized_average", "lower_bound_normalized_average")
                if c in df
            ]
        ]
        .first()
        .reset_index()
    )
    for i, row in avg.iterrows():
        w = wst.iloc[i]
        bad = int(unvisited.iloc[i]["bad"])
        ref = refs.iloc[i]
        sc = ref.get("sc_predicted_normalized_average")
        lb = ref.get("lower_bound_normalized_average")
        name = row["strategy"] + (f"[{row['params']}]" if row["params"] else "")
        lines.append(
            f"| {name} | {row['agents']} | {int(row['n'])} | {row['median']:.3f} "
            f"[{row['q1']:.3f}, {row['q3']:.3f}] | {row['mean']:.3f} ± {row['ci95']:.3f} | "
            f"{w['median']:.2f} | {bad} | "
            f"{row['median'] / sc if sc else float('nan'):.2f} | "
            f"{row['median'] / lb if lb else float('nan'):.2f} |"
        )
    return "\n".join(lines)


def write_report(
    fig3_dir: Path,
    fig4_dir: Path,
    out: Path,
    wall_s: float | None = None,
    notes: Path | None = None,
) -> Path:
    """Draw the figures of both experiments and write ``out/REPORT.md``."""
    out = Path(out)
    f3 = _load(fig3_dir)
    f4 = _load(fig4_dir)
    images = [
        p
        for p in figures.write_all(fig4_dir)
        if p.stem in ("fig4", "worst") or p.stem.startswith("territories")
    ]
    images += [p for p in figures.write_all(fig3_dir) if p.stem in ("fig3", "curves")]
    copied = {}
    for img in images:
        target = out / f"{img.parent.name}_{img.name}"
        if img.resolve() != target.resolve():
            atomic.write_bytes(target, img.read_bytes())
        copied[f"{img.parent.name}_{img.stem}"] = target.name
    maps = list(dict.fromkeys(f4["map"]))
    # The paper's Fig. 4 is Map B; other maps get their tables, not claims.
    maps.sort(key=lambda m: m != "map_b")
    claims = fig4_claims(f4[(f4["map"] == maps[0]) & (f4["weights"] == "real")])
    claims.append(fig3_claim(f3))
    lines = [
        "# Reproduction report: Santana et al., *Multi-Agent Patrolling with RL* (AAMAS 2004)",
        "",
        f"Generated {datetime.now(UTC).isoformat(timespec='seconds')} by "
        "`make reproduce-paper` from the committed specs `configs/paper-fig3.yaml` and "
        "`configs/paper-fig4.yaml`. Every number and verdict below is computed from "
        f"`{fig3_dir}/results.csv` and `{fig4_dir}/results.csv`.",
        "",
        f"- runs: {len(f3)} (Fig. 3) + {len(f4)} (Fig. 4)",
        f"- machine: {machine.describe()}",
    ]
    if wall_s is not None:
        lines.append(
            f"- total wall time of `make reproduce-paper`: {wall_s:.0f} s ({wall_s / 60:.1f} min)"
        )
    lines += [
        "",
        f"## Claims (judged on medians over seeds; map {maps[0]} for C1–C4)",
        "",
        "| claim | statement | median verdict | mean verdict | significant at 5 % | measured |",
        "|---|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(
            f"| {c.key} | {c.text} | **{Claim.verdict(c.median_pass)}** | "
            f"{Claim.verdict(c.mean_pass)} | {c.significance} | {c.evidence} |"
        )
    lines += [
        "",
        "Significance: two-sided Mann–Whitney U tests over seeds of every comparison "
        "a verdict rests on (C3's shrinking advantage: a bootstrap 95 % interval); a PASS "
        "is significant when all its comparisons are, a FAIL when one failing comparison "
        "is (`patrol_cli/reporting/statistics.py`).",
    ]
    lines += readings_summary(out, path_from=out)
    for m in maps:
        part = f4[f4["map"] == m]
        lines += ["", f"## Fig. 4 — {m}", "", strategy_table(part), ""]
    for key in ("fig4_fig4", "fig4_worst"):
        if key in copied:
            lines += [f"![{key}]({copied[key]})", ""]
    lines += ["## Fig. 3 — reward models", "", strategy_table(f3), ""]
    for key in ("fig3_fig3", "fig3_curves"):
        if key in copied:
            lines += [f"![{key}]({copied[key]})", ""]
    terr = [k for k in copied if "territories" in k]
    if terr:
        lines += ["## Territories (§5.3)", ""] + [f"![{k}]({copied[k]})" for k in terr] + [""]
    if notes is not None and notes.is_file():
        lines += ["## What we learned", "", notes.read_text().strip(), ""]
    path = out / "REPORT.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path


def readings_summary(out: Path, path_from: Path) -> list[str]:
    """A link to the readings study and its two-line conclusion, when READINGS.md exists.

    READINGS.md (``make reproduce-readings``) sits in ``<out>/../readings/``; the lines
    are copied from its computed ``## Conclusion`` section.
    """
    path = Path(out).parent / "readings" / "READINGS.md"
    if not path.is_file():
        return []
    text = path.read_text().splitlines()
    try:
        start = text.index("## Conclusion") + 1
    except ValueError:
        return []
    found = []
    for line in text[start:]:
        if line.startswith("## "):
            break
        if line.strip():
            found.append(line.strip())
    link = os.path.relpath(path, Path(path_from))
    return [
        "",
        "## Which reading of the paper reproduces it",
        "",
        f"The readings study ([{link}]({link}), `make reproduce-readings`) judges C1–C5 "
        "under each reading of the paper's open choices, against the baselines as first "
        "published and as tuned. Its conclusion:",
        "",
        *(f"> {x}  " for x in found[:2]),
        "",
    ]


def _load(out_dir: Path) -> pd.DataFrame:
    csv = Path(out_dir) / "results.csv"
    if not csv.is_file():
        raise PatrolError(f"{out_dir}: no results.csv; run the spec first")
    return results.read_csv(csv)
