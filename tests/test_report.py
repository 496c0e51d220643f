"""Claims are computed from the numbers: synthetic results with known verdicts."""

from __future__ import annotations

import pandas as pd
import pytest

from patrol_cli.reporting import report


def _rows(strategy, agents, values, worst=None, params="", map_name="map_b"):
    return [
        {
            "map": map_name,
            "weights": "real",
            "strategy": strategy,
            "params": params,
            "agents": agents,
            "seed": i,
            "normalized_average_idleness": v,
            "average_idleness": v * 50 / agents,
            "normalized_worst_idleness": (worst if worst is not None else v * 3),
            "unvisited_nodes": 0,
        }
        for i, v in enumerate(values)
    ]


def _fig4(gbla10=3.0, bbla_adv=(0.3, 0.2, 0.1, 0.05, 0.0), learner_worst=40.0):
    rows = []
    pops = [2, 5, 10, 15, 25]
    for r, adv in zip(pops, bbla_adv, strict=True):
        base = 5.0
        rows += _rows("cr", r, [base, base, base], worst=20.0)
        rows += _rows("hc", r, [base + 1] * 3, worst=25.0)
        rows += _rows("bbla", r, [base * (1 - adv)] * 3, worst=learner_worst)
        g = gbla10 if r == 10 else base * 0.8
        # A heavy tail: one seed ten times worse moves the mean, not the median.
        rows += _rows("gbla", r, [g, g, g * 10], worst=learner_worst)
    return pd.DataFrame(rows)


def _claims(df):
    return {c.key: c for c in report.fig4_claims(df)}


def test_c1_is_judged_on_the_median_with_the_mean_beside():
    c = _claims(_fig4(gbla10=3.0))["C1"]  # 40 % better than CR's 5.0
    assert c.median_pass is True and c.mean_pass is False
    assert "40.0% better" in c.evidence
    assert _claims(_fig4(gbla10=3.5))["C1"].median_pass is False  # 30 %


def test_c2_c3_c4():
    claims = _claims(_fig4())
    assert claims["C2"].median_pass is True
    assert claims["C3"].median_pass is True
    assert claims["C4"].median_pass is True
    growing = _claims(_fig4(bbla_adv=(0.0, 0.1, 0.2, 0.3, 0.4)))["C3"]
    assert growing.median_pass is False and "advantage shrinks: False" in growing.evidence
    worse = _claims(_fig4(bbla_adv=(0.1, 0.1, -0.2, 0.0, 0.0)))["C3"]
    assert worse.median_pass is False
    assert _claims(_fig4(learner_worst=10.0))["C4"].median_pass is False


def test_missing_runs_give_no_verdict():
    df = _fig4()
    claims = _claims(df[df["strategy"] != "gbla"])
    assert claims["C1"].median_pass is None and claims["C2"].median_pass is None


@pytest.mark.parametrize(
    ("su", "wlu", "gbla_wlu", "expected"),
    [(5.0, 7.0, 9.0, True), (5.0, 4.0, 9.0, False), (5.0, 7.0, 6.0, False)],
)
def test_c5(su, wlu, gbla_wlu, expected):
    rows = (
        _rows("bbla", 10, [su] * 3, params="reward=selfish")
        + _rows("bbla", 10, [wlu] * 3, params="reward=wonderful_life")
        + _rows("gbla", 10, [su * 0.9] * 3, params="reward=selfish")
        + _rows("gbla", 10, [gbla_wlu] * 3, params="reward=wonderful_life")
    )
    assert report.fig3_claim(pd.DataFrame(rows)).median_pass is expected


def test_strategy_table_has_a_row_per_group():
    df = _fig4().assign(sc_predicted_normalized_average=2.0, lower_bound_normalized_average=1.0)
    table = report.strategy_table(df).splitlines()
    assert len(table) == 2 + 4 * 5
    row = "| cr | 2 | 3 | 5.000 [5.000, 5.000] | 5.000 ± 0.000 | 20.00 | 0 | 2.50 | 5.00 |"
    assert row in table


def _spread(df, seeds=10, width=0.02):
    """Every run repeated over ``seeds`` seeds, spread ±width around it (medians kept)."""
    rows = []
    mid = (3 * seeds - 1) / 2  # _rows gives three seeds; all 3 x seeds values distinct
    for _, row in df.iterrows():
        for i in range(seeds):
            j = row["seed"] * seeds + i
            k = 1 + width * (j - mid) / mid
            rows.append(
                {
                    **row,
                    "seed": j,
                    "normalized_average_idleness": row["normalized_average_idleness"] * k,
                    "normalized_worst_idleness": row["normalized_worst_idleness"] * k,
                }
            )
    return pd.DataFrame(rows)


def test_significance_of_the_verdicts():
    # Three seeds: no Mann-Whitney test can reach 5 % (the smallest exact p is 2/20).
    few = _claims(_fig4())
    assert few["C2"].median_pass is True
    assert few["C2"].significance.startswith("no (p = ")
    assert few["C4"].significance == "no (p = 0.1 at bbla 2 agents)"
    # Thirty seeds of the same medians: the PASSes are significant, every comparison.
    many = _claims(_spread(_fig4()))
    assert many["C2"].median_pass is True and many["C2"].significance.startswith("yes (every p")
    assert many["C4"].significance.startswith("yes")
    # C1 passes (40 % better) and the test is against 0.65 x the baseline.
    assert many["C1"].median_pass is True and many["C1"].significance.startswith("yes")
    # A FAIL is significant when a failing comparison is: C4 with learners better on worst.
    fail = _claims(_spread(_fig4(learner_worst=10.0)))["C4"]
    assert fail.median_pass is False and fail.significance.startswith("yes (p = ")
    # C3's shrinking advantage: a bootstrap interval, named in the text.
    # BBLA only equals CR at 25 agents: "better or equal" holds, but not significantly.
    assert many["C3"].median_pass is True
    assert many["C3"].significance == "no (p = 1 at 25 agents)"
    c3 = _claims(_spread(_fig4(bbla_adv=(0.3, 0.2, 0.15, 0.1, 0.05))))["C3"]
    assert c3.median_pass is True and c3.significance.startswith("yes")
    growing = _claims(_spread(_fig4(bbla_adv=(0.0, 0.1, 0.2, 0.3, 0.4))))["C3"]
    assert growing.median_pass is False and "shrink 2→25 agents, 95% CI" in growing.significance
    assert "n/a" == _claims(_fig4().query("strategy != 'gbla'"))["C1"].significance


def test_c5_significance():
    rows = []
    for s, w, v in (
        ("bbla", "selfish", 5.0),
        ("bbla", "wonderful_life", 7.0),
        ("gbla", "selfish", 4.5),
        ("gbla", "wonderful_life", 9.0),
    ):
        rows += _rows(s, 10, [v * (1 + 0.01 * i) for i in range(8)], params=f"reward={w}")
    claim = report.fig3_claim(pd.DataFrame(rows))
    assert claim.median_pass is True
    assert claim.significance == f"yes (every p ≤ {2 / 12870:.2g})"  # exact: 2 / C(16, 8)
