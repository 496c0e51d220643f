"""Is a difference real? Median differences with bootstrap intervals and Mann–Whitney tests.

Patrolling results are heavy-tailed over seeds (a learner that starves a node in one
seed moves the mean, not the median), so two sets of runs are compared by the
difference of their medians, with a percentile bootstrap 95 % interval (each sample
resampled independently, from a generator made from a fixed seed, so a report is
reproducible), and by the two-sided Mann–Whitney U test (no normality assumed).
:func:`compare` is ``patrol compare``; :func:`difference` is used by every report,
:mod:`patrol_cli.reporting.report`'s claims included.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

#: Significance level of every verdict.
ALPHA = 0.05
#: Bootstrap resamples (percentile interval).
N_BOOT = 10_000
BOOT_SEED = 0
#: Permutations of a Mann–Whitney test with ties (exact below this many splits).
N_PERM = 9_999


@dataclass(frozen=True)
class Difference:
    """B compared with A: ``diff = median(B) - median(A)`` (negative: B lower)."""

    n_a: int
    n_b: int
    median_a: float
    median_b: float
    diff: float
    ci_low: float
    ci_high: float
    p_value: float

    @property
    def significant(self) -> bool:
        """Mann–Whitney p below :data:`ALPHA`."""
        return bool(self.p_value < ALPHA)

    def as_dict(self) -> dict:
        """Plain dict (a table row)."""
        return {**asdict(self), "significant": self.significant}


def mann_whitney(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Mann–Whitney U p-value (exact or permutation up to 50 runs a side).

    NaN when a sample is empty; 1.0 when every value of both samples is equal.
    """
    from scipy.stats import PermutationMethod, mannwhitneyu

    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size == 0 or b.size == 0:
        return math.nan
    if np.all(a == a[0]) and np.all(b == a[0]):
        return 1.0
    # Exact without ties (the usual case: idleness means are seldom equal); with ties
    # (worst idleness is an integer) the permutation distribution of U, enumerated when
    # there are at most N_PERM splits, else sampled from a seeded generator: the normal
    # approximation is far off at the 3-10 seeds of a study.
    tied = np.unique(np.concatenate([a, b])).size < a.size + b.size
    if max(a.size, b.size) > 50:
        method: object = "asymptotic"
    elif not tied:
        method = "exact"
    else:
        method = PermutationMethod(n_resamples=N_PERM, rng=np.random.default_rng(BOOT_SEED))
    return float(mannwhitneyu(a, b, alternative="two-sided", method=method).pvalue)


def bootstrap_median_diff(
    a: np.ndarray, b: np.ndarray, n_boot: int = N_BOOT, seed: int = BOOT_SEED, level: float = 0.95
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``median(b) - median(a)``, samples resampled apart."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size == 0 or b.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    ma = np.median(a[rng.integers(0, a.size, (n_boot, a.size))], axis=1)
    mb = np.median(b[rng.integers(0, b.size, (n_boot, b.size))], axis=1)
    tail = (1 - level) / 2 * 100
    lo, hi = np.percentile(mb - ma, [tail, 100 - tail])
    return float(lo), float(hi)


def difference(a, b, n_boot: int = N_BOOT, seed: int = BOOT_SEED) -> Difference:
    """B against A: medians, their difference with a bootstrap 95 % interval, the p-value."""
    a = np.asarray(a, float)[~np.isnan(np.asarray(a, float))]
    b = np.asarray(b, float)[~np.isnan(np.asarray(b, float))]
    med_a = float(np.median(a)) if a.size else math.nan
    med_b = float(np.median(b)) if b.size else math.nan
    lo, hi = bootstrap_median_diff(a, b, n_boot, seed)
    return Difference(
        int(a.size), int(b.size), med_a, med_b, med_b - med_a, lo, hi, mann_whitney(a, b)
    )


KEYS = ["map", "weights", "agents"]


def _label(df: pd.DataFrame) -> pd.Series:
    params = df["params"].fillna("").astype(str) if "params" in df else ""
    return df["strategy"].astype(str) + np.where(params != "", "[" + params + "]", "")


def compare(
    a: pd.DataFrame,
    b: pd.DataFrame,
    value: str = "normalized_average_idleness",
    against: str | None = None,
    n_boot: int = N_BOOT,
    seed: int = BOOT_SEED,
) -> pd.DataFrame:
    """Per map x weights x agents x strategy: B's runs against A's.

    Without ``against`` a strategy of B is compared with the same strategy (and
    parameters) of A; with ``against="hc"`` every strategy of B is compared with
    ``hc`` of A (give the same directory twice to compare strategies within one study).
    Rows in B's order; groups missing on one side are left out.
    """
    for name, df in (("A", a), ("B", b)):
        missing = [c for c in [*KEYS, "strategy", value] if c not in df.columns]
        if missing:
            raise ValueError(f"results {name} have no column {missing[0]!r}")
    a = a.assign(label=_label(a))
    b = b.assign(label=_label(b))
    groups_a = {k: g[value].to_numpy(float) for k, g in a.groupby([*KEYS, "label"], sort=False)}
    rows = []
    for (m, w, r, label), g in b.groupby([*KEYS, "label"], sort=False):
        key_a = (m, w, r, against if against is not None else label)
        if key_a not in groups_a:
            continue
        d = difference(groups_a[key_a], g[value].to_numpy(float), n_boot, seed)
        rows.append(
            {"map": m, "weights": w, "agents": int(r), "a": key_a[3], "b": label, **d.as_dict()}
        )
    return pd.DataFrame(
        rows,
        columns=[
            "map",
            "weights",
            "agents",
            "a",
            "b",
            "n_a",
            "n_b",
            "median_a",
            "median_b",
            "diff",
            "ci_low",
            "ci_high",
            "p_value",
            "significant",
        ],
    )


def _p(p: float) -> str:
    if math.isnan(p):
        return "—"
    return f"{p:.4f}" if p >= 1e-4 else f"{p:.1e}"


def _cells(row: pd.Series) -> list[str]:
    return [
        str(row["map"]),
        str(row["weights"]),
        str(row["agents"]),
        str(row["a"]),
        str(row["b"]),
        f"{row['n_a']}/{row['n_b']}",
        f"{row['median_a']:.3f}",
        f"{row['median_b']:.3f}",
        f"{row['diff']:+.3f}",
        f"[{row['ci_low']:+.3f}, {row['ci_high']:+.3f}]",
        _p(row["p_value"]),
        "yes" if row["significant"] else "no",
    ]


HEADER = [
    "map",
    "weights",
    "agents",
    "A",
    "B",
    "runs A/B",
    "median A",
    "median B",
    "B − A",
    "95% CI (bootstrap)",
    "p (Mann–Whitney)",
    "significant at 5%",
]


def to_markdown(table: pd.DataFrame) -> str:
    """The comparison as a Markdown table."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "|".join(["---"] * 5 + ["---:"] * 7) + "|"]
    lines += ["| " + " | ".join(_cells(row)) + " |" for _, row in table.iterrows()]
    return "\n".join(lines)


def to_text(table: pd.DataFrame) -> str:
    """The comparison as an aligned terminal table."""
    rows = [HEADER] + [_cells(row) for _, row in table.iterrows()]
    widths = [max(len(r[i]) for r in rows) for i in range(len(HEADER))]
    return "\n".join(
        "  ".join(
            c.rjust(w) if i >= 5 else c.ljust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ).rstrip()
        for r in rows
    )
