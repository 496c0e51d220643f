"""The dynamic-world study: who recovers from scripted changes, and how fast.

``configs/dynamic.yaml`` holds a ``base`` spec (map, population, seeds, phases, the
strategies), the arms that keep learning during evaluation (``learning_on``) and the
``scenarios``, each a list of events. For every scenario two specs are run, each into
its own directory: ``<out>/<scenario>/off`` (every strategy; the learners evaluate
frozen greedy policies, as in the paper) and ``<out>/<scenario>/on`` (the learners only,
with ``eval: {learning: true}``). The learners train inside each spec: a run's seed
depends on its map, strategy, parameters, population and seed only, so both specs
train the same tables. The report, ``DYNAMIC.md``, is computed from the results:
per scenario a recovery table (median and IQR over seeds of the per-event columns of
``patrol_cli.experiment.recovery``) and a timeline (``patrol_cli.reporting.timeline``).

    patrol study dynamics --config configs/dynamic.yaml [--workers N] [--resume]
    patrol study dynamics --config configs/dynamic.yaml --report-only [--wall S]
"""

from __future__ import annotations

import copy
import math
import os
import platform
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from patrol_cli import atomic
from patrol_cli.errors import PatrolError
from patrol_cli.reporting import results
from patrol_cli.sim.events import events_of

ARM_ORDER = ("bbla", "bbla+learning", "gbla", "gbla+learning", "cr", "hc", "sc")
FIGURES = ("steady_before", "peak", "recovery_cycles", "steady_after")


def load_study(path: str | Path) -> dict[str, Any]:
    """The study file (``base``, ``learning_on``, ``scenarios``, ``output``)."""
    path = Path(path)
    try:
        study = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise PatrolError(f"{path}: cannot read the study: {e}") from None
    for key in ("base", "scenarios"):
        if not isinstance(study, dict) or key not in study:
            raise PatrolError(f"{path}: missing key {key!r}")
    if not isinstance(study["scenarios"], dict) or not study["scenarios"]:
        raise PatrolError(f"{path}: scenarios: expected a mapping of named scenarios")
    for name, scenario in study["scenarios"].items():
        if not isinstance(scenario, dict) or not isinstance(scenario.get("events"), list):
            raise PatrolError(f"{path}: scenarios.{name}.events: expected a list of events")
    return study


def specs(study: dict[str, Any]) -> list[tuple[str, str, dict]]:
    """``(scenario, off|on, spec mapping)`` of every spec the study runs."""
    out = []
    on = study.get("learning_on", {})
    for name, scenario in study["scenarios"].items():
        base = copy.deepcopy(study["base"])
        base["name"] = f"{study.get('name', 'dynamic')}-{name}"
        base["events"] = scenario["events"]
        if "allow_disconnect" in scenario:
            base["allow_disconnect"] = scenario["allow_disconnect"]
        out.append((name, "off", base))
        if on.get("strategies"):
            learning = copy.deepcopy(base)
            learning["name"] += "-learning"
            learning["strategies"] = on["strategies"]
            learning["eval"] = {**learning.get("eval", {}), "learning": True}
            if on.get("epsilon") is not None:
                learning["eval"]["epsilon"] = on["epsilon"]
            out.append((name, "on", learning))
    return out


def output_dirs(study: dict[str, Any], out: str | Path) -> list[Path]:
    """Every directory the study writes a result set into: ``out/<scenario>/<off|on>``."""
    return [Path(out) / name / mode for name, mode, _ in specs(study)]


def run(study: dict[str, Any], config: str, out: Path, workers: int, resume: bool) -> None:
    """Run every spec of the study into ``out/<scenario>/<off|on>``."""
    from patrol_cli.studies.committed import run_spec

    for name, mode, spec in specs(study):
        run_spec(
            spec, f"{config} (scenario {name}, learning {mode})", out / name / mode, workers, resume
        )


def _frame(out: Path, name: str) -> pd.DataFrame:
    parts = []
    for mode in ("off", "on"):
        csv = out / name / mode / "results.csv"
        if csv.is_file():
            df = results.read_csv(csv)
            df["arm"] = df["strategy"] + ("+learning" if mode == "on" else "")
            df["mode"] = mode
            parts.append(df)
    if not parts:
        raise PatrolError(f"{out / name}: no results.csv; run the study first")
    return pd.concat(parts, ignore_index=True)


def _series(out: Path, name: str, df: pd.DataFrame) -> pd.DataFrame:
    from patrol_cli.reporting.timeline import read_series

    rows = []
    for _, r in df.iterrows():
        path = out / name / r["mode"] / r["run_id"] / "series.csv"
        s = read_series(path)
        s["arm"] = r["arm"]
        s["seed"] = r["seed"]
        rows.append(s)
    return pd.concat(rows, ignore_index=True)


def _q(x: pd.Series) -> str:
    x = x.dropna()
    if x.empty:
        return "–"
    q1, med, q3 = x.quantile([0.25, 0.5, 0.75])
    return f"{med:.4g} [{q1:.4g}, {q3:.4g}]"


def _recovery(part: pd.DataFrame, key: str) -> str:
    """Median [IQR] of the recovery time, Kaplan–Meier: a run not recovered is censored.

    A run that did not recover by the next event took longer than the cycles it was
    watched; it stays in the estimate as such, so the median is over every seed. A
    quantile the estimate never reaches (too many censored) reads ``> followed``.
    """
    from patrol_cli.reporting.statistics import kaplan_meier_quantile

    recovered = part[key + "recovered"].fillna(0).astype(bool).to_numpy()
    followed = part[key + "followed_cycles"].to_numpy(dtype=float)
    times = np.where(recovered, part[key + "recovery_cycles"].to_numpy(dtype=float), followed)
    if len(times) == 0:
        return "–"
    q1, med, q3 = (kaplan_meier_quantile(times, recovered, q) for q in (0.25, 0.5, 0.75))
    show = [f"{x:.4g}" if math.isfinite(x) else f"> {followed.max():.4g}" for x in (med, q1, q3)]
    return f"{show[0]} [{show[1]}, {show[2]}]"


def recovery_table(df: pd.DataFrame, weighted: bool) -> list[str]:
    """Markdown rows: per event and arm, the medians [IQR] of the recovery figures."""
    prefix = "weighted_" if weighted else ""
    events = sorted(
        {
            int(c[5:].split("_")[0])
            for c in df.columns
            if c.startswith("event") and c.endswith("_kind")
        }
    )
    lines = [
        "| event | arm | steady before | peak | recovery (cycles) | not recovered | "
        "steady after | whole-window average |",
        "|---|---|---|---|---|---|---|---|",
    ]
    whole = "weighted_average_idleness" if weighted else "average_idleness"
    for i in events:
        key = f"event{i}_"
        kind = df[key + "kind"].dropna().iloc[0]
        at = int(df[key + "at"].dropna().iloc[0])
        for arm in [a for a in ARM_ORDER if a in set(df["arm"])]:
            part = df[df["arm"] == arm]
            rec = part[key + prefix + "recovery_cycles"]
            lines.append(
                f"| {i}: {kind} at {at} | {arm} | {_q(part[key + prefix + 'steady_before'])} | "
                f"{_q(part[key + prefix + 'peak'])} | {_recovery(part, key + prefix)} | "
                f"{int(rec.isna().sum())}/{len(rec)} | "
                f"{_q(part[key + prefix + 'steady_after'])} | {_q(part[whole])} |"
            )
    return lines


def write(
    study: dict[str, Any],
    out: Path,
    wall_s: float | None,
    notes: Path | None,
    config: str = "configs/dynamic.yaml",
) -> Path:
    """DYNAMIC.md and the timelines (``timeline_<scenario>.png``) into ``out``."""
    from patrol_cli.reporting.timeline import timeline

    base = study["base"]
    lines = [
        "# A changing world: recovery after scripted events",
        "",
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M UTC} by `make reproduce-dynamic` "
        f"from `{config}`; machine {platform.node()}, {os.cpu_count()} cores"
        + (f"; wall time {wall_s:.0f} s." if wall_s is not None else "."),
        "",
        f"Map {', '.join(base['maps'])}, {', '.join(map(str, base['agents']))} agents, "
        f"{len(base['seeds'])} seeds, weights {base.get('weights', 'real')}; learners trained "
        f"{base.get('train', {}).get('cycles', 6_000_000):,} cycles, then "
        f"{base['eval']['cycles']:,} measured cycles after {base['eval'].get('warmup', 0):,} of "
        "warm-up. Arms: every strategy with the paper's frozen evaluation, and the learners "
        "again with learning kept on (`+learning`, epsilon "
        f"{study.get('learning_on', {}).get('epsilon', 'of the learning block')}). "
        "Figures per event (definitions in `patrol_cli/experiment/recovery.py`): the steady "
        "state before "
        f"and after (mean of the last {base['eval'].get('steady_windows', 10)} windows of "
        f"{base['eval'].get('series_every', 100)} cycles before the event / before the next "
        "one), the peak window, and the recovery time: cycles from the event to the end of the "
        "first window from which the moving average of the last 5 windows (fewer just after "
        "the event) stays within the run's own control limits around the post-event steady "
        "state (3 standard deviations of its pre-event windows, for a mean of that many "
        "windows, at least 1 % of the level; Shewhart's limits). A run that does not get "
        "there by the next event is counted under *not recovered* and, in the recovery "
        "column, censored at the cycles it was watched "
        "(Kaplan–Meier; `> n` where the estimate never reaches the quantile). Each cell: "
        "median [IQR] over every seed. Timelines: the median window over seeds, IQR band, "
        "events as dashed lines.",
        "",
    ]
    for name, scenario in study["scenarios"].items():
        df = _frame(out, name)
        weighted = scenario.get("value", "average_idleness").startswith("weighted")
        value = "weighted_average_idleness" if weighted else "average_idleness"
        lines += [f"## {scenario.get('title', name)}", "", scenario.get("description", ""), ""]
        lines += recovery_table(df, weighted)
        series = _series(out, name, df)
        events = [(e.at, e.kind) for e in events_of(scenario["events"])]
        fig = timeline(
            series,
            value,
            events,
            title=scenario.get("title", name),
            arms=[a for a in ARM_ORDER if a in set(series["arm"])],
        )
        png = out / f"timeline_{name}.png"
        fig.savefig(png, dpi=110)
        lines += ["", f"![timeline: {name}](timeline_{name}.png)", ""]
        failed = df[df.get("status", "COMPLETED") != "COMPLETED"] if "status" in df else df[:0]
        if len(failed):
            lines += [f"{len(failed)} runs failed.", ""]
    if notes is not None and notes.is_file():
        lines += ["## What the numbers say", "", notes.read_text().strip(), ""]
    path = out / "DYNAMIC.md"
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path
