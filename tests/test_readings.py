"""The readings table from a synthetic results set with known verdicts (no simulation)."""

from __future__ import annotations

import pandas as pd
import pytest

from patrol_cli.studies import readings

POPS = [2, 5, 10, 15, 25]


def _rows(strategy, agents, values, params="", weights="real", unvisited=0):
    return [
        {
            "map": "map_b",
            "weights": weights,
            "strategy": strategy,
            "params": params,
            "agents": agents,
            "seed": i,
            "normalized_average_idleness": v,
            "average_idleness": v * 50 / agents,
            "normalized_worst_idleness": 100.0,
            "unvisited_nodes": unvisited if i == 0 else 0,
        }
        for i, v in enumerate(values)
    ]


def _baselines(pops, weights="real"):
    rows = []
    for r in pops:
        rows += _rows("cr", r, [5.0] * 3, weights=weights)
        rows += _rows("hc", r, [4.0] * 3, weights=weights)  # tuned
        rows += _rows("hc", r, [8.0] * 3, "preset=almeida2004", weights=weights)
    return rows


def _learners(params, gbla10, pops=POPS, weights="real", other=4.5, unvisited=0):
    """BBLA at `other` everywhere; GBLA at `gbla10` at 10 agents, `other` elsewhere."""
    rows = []
    for r in pops:
        rows += _rows("bbla", r, [other] * 3, params, weights, unvisited)
        rows += _rows("gbla", r, [gbla10 if r == 10 else other] * 3, params, weights)
    return rows


def _c5(su=5.0, wlu=7.0, gbla_wlu=9.0, wlu_params="reward=wonderful_life"):
    return _rows("bbla", 10, [wlu] * 3, wlu_params, "unit") + _rows(
        "gbla", 10, [gbla_wlu] * 3, wlu_params, "unit"
    )


def _su(pops=(2, 5, 10), su=5.0):
    return _learners("reward=selfish", su * 0.9, list(pops), "unit", other=su)


@pytest.fixture
def data():
    literal = _learners("reward=selfish", 3.0, unvisited=2)  # 25 % better than HC 4, 40 % than CR
    mdp = _learners("discount=mdp,reward=selfish", 2.0)  # 50 % better than HC 4
    mean = _learners("gamma_per=mean_step,reward=selfish", 3.0, other=4.4)  # ties literal
    fig4_real = pd.DataFrame(literal + mdp + mean + _baselines(POPS))
    fig4_unit = pd.DataFrame(_su() + _baselines([2, 5, 10], "unit"))
    # WLU: literal SU 5.0 beats WLU 7.0, GBLA-WLU 9.0 > BBLA-WLU: C5 passes (bbla SU 5 < 7,
    # gbla SU 4.5 < 9); same-cycle: BBLA-WLU 4.0 beats SU: C5 fails; lambda 0.5 passes.
    fig3 = pd.DataFrame(
        _c5()
        + _c5(wlu=4.0, wlu_params="reward=wonderful_life,wlu=same_cycle")
        + _c5(wlu_params="reward=wonderful_life,wlu_penalty=0.5")
    )
    fresh4 = pd.DataFrame(_learners("reward=selfish", 6.0))  # worse: C1 fails everywhere
    fresh_su = pd.DataFrame(_su(pops=(10,)))
    fresh_wlu = pd.DataFrame(_c5())
    return {
        "fig4-real": fig4_real,
        "fig4-unit": fig4_unit,
        "fig3-wlu": fig3,
        "fresh-fig4-real": fresh4,
        "fresh-fig3-su": fresh_su,
        "fresh-fig3-wlu": fresh_wlu,
    }


def _reading(key):
    return next(r for r in readings.READINGS if r.key == key)


def _verdicts(rows):
    return {r.baselines: [c.median_pass for c in r.claims] for r in rows}


def test_literal_passes_c1_only_against_the_published_baselines(data):
    rows = readings.judge(_reading("literal"), data)
    v = _verdicts(rows)
    # as published: best of CR 5.0 and HC 8.0 is CR: GBLA 3.0 is 40 % better -> C1 PASS
    assert v["as published"][0] is True and "40.0% better" in rows[0].claims[0].evidence
    assert v["tuned"][0] is False  # against HC 4.0: 25 % better
    assert v["tuned"][4] is True  # C5
    assert rows[0].unvisited == 5 and rows[0].learner_runs == 30 + 6 + 6  # 5 BBLA pops, seed 0


def test_unvisited_counts_each_run_once(data):
    """Regression: on unit weights the 10-agent SU runs are both Fig. 4
    learners and C5's SU arm; they are one set of runs. 2 learners x 3 populations x 3 seeds
    in Fig. 4 (SU at 10 agents among them) + 2 x 3 WLU runs = 24, not 30."""
    for row in readings.judge(_reading("unit_weights"), data):
        assert row.learner_runs == 18 + 6
    literal = readings.judge(_reading("literal"), data)[0]
    assert literal.learner_runs == 30 + 6 + 6  # real weights: no run is in both parts


def test_each_reading_reads_its_own_arms(data):
    assert _verdicts(readings.judge(_reading("per_decision"), data))["tuned"][0] is True
    assert _verdicts(readings.judge(_reading("fresh"), data))["as published"][0] is False
    assert _verdicts(readings.judge(_reading("wlu_same_cycle"), data))["tuned"][4] is False
    unit = readings.judge(_reading("unit_weights"), data)[1]
    assert unit.populations == [2, 5, 10]
    # unit SU: GBLA 4.5 at 10 vs HC 4.0 -> C1 fails; C5 is the literal one (passes)
    assert [c.median_pass for c in unit.claims][0] is False and unit.claims[4].median_pass


def test_the_combined_rule(data):
    literal = _reading("literal")
    assert readings.helped(_reading("per_decision"), literal, data)  # +2 passes (C1 tuned)
    assert not readings.helped(_reading("fresh"), literal, data)  # loses C1 published
    assert not readings.helped(_reading("wlu_same_cycle"), literal, data)  # loses C5
    assert not readings.helped(_reading("wlu_half"), literal, data)  # C5-only tie
    # gamma per mean step: the same passes as literal, better relative idleness -> helped
    assert readings.helped(_reading("gamma_mean_step"), literal, data)
    comb, todo = readings.combined(data)
    # both discount readings helped; per-decision passes more, so it is the one taken
    assert comb.fig4_params == {"discount": "mdp"} and comb.fig4 == "fig4-real"
    assert "after the fact" in comb.title and todo == []
    assert _verdicts(readings.judge(comb, data))["tuned"][0] is True


def test_table_and_conclusion_are_computed(data):
    rows = [row for rd in readings.READINGS for row in readings.judge(rd, data)]
    text = readings.table(rows)
    assert text.count("\n") == 1 + 2 * len(readings.READINGS)
    assert "| 1. literal | as published | **PASS** (mean PASS)<br>GBLA 3.000 vs cr 5.000" in text
    lines = readings.conclusion(rows)
    assert len(lines) == 2
    assert lines[1].startswith("Against the baselines tuned, the most claims any reading passes")
    assert "2. per-decision discount" in lines[1]


def test_missing_outputs_are_a_user_error(data):
    from patrol_cli.errors import PatrolError

    del data["fresh-fig4-real"]
    with pytest.raises(PatrolError, match="fresh-fig4-real"):
        readings.judge(_reading("fresh"), data)


def test_report_quotes_the_readings_conclusion(tmp_path):
    from patrol_cli.reporting import report

    (tmp_path / "readings").mkdir()
    (tmp_path / "readings" / "READINGS.md").write_text(
        "# x\n\n## Conclusion\n\nLine one.\nLine two.\n\n## Claims\n\nnot this\n"
    )
    lines = report.readings_summary(tmp_path / "paper", tmp_path / "paper")
    assert "[../readings/READINGS.md](../readings/READINGS.md)" in "\n".join(lines)
    assert [x for x in lines if x.startswith(">")] == ["> Line one.  ", "> Line two.  "]
    assert report.readings_summary(tmp_path / "nowhere" / "paper", tmp_path) == []


def _with_training(data, cycles):
    return {
        k: v.assign(train_cycles=cycles) if k in ("fig4-real", "fig4-unit", "fig3-wlu") else v
        for k, v in data.items()
    }


@pytest.mark.parametrize(
    ("cycles", "dry"), [(1000, True), pytest.param(6_000_000, False, marks=pytest.mark.slow)]
)
def test_write_reads_a_dry_run_from_the_results(tmp_path, data, cycles, dry):
    """Regression: --report-only after a dry run is still a dry run:
    the banner and the left-out notes follow the results' train_cycles, not the command."""
    notes = tmp_path / "notes.md"
    notes.write_text("HAND-WRITTEN NOTE\n")
    path = readings.write(
        tmp_path,
        _with_training(data, cycles),
        notes=notes,
        generated_by="`patrol study readings --report-only`",
    )
    text = path.read_text()
    assert ("DRY RUN: train.cycles = 1000" in text) is dry
    assert ("HAND-WRITTEN NOTE" in text) is not dry
    assert "by `patrol study readings --report-only` from the results" in text
    assert readings.trained_cycles(_with_training(data, cycles)) == [cycles]


def test_a_broken_committed_spec_is_one_line_not_a_traceback(tmp_path):
    """Regression: the committed spec is loaded by load_spec first."""
    from patrol_cli.errors import PatrolError

    (tmp_path / "fig4-real.yaml").write_text("name: [unclosed\n")
    with pytest.raises(PatrolError, match="fig4-real.yaml"):
        readings.run_study(tmp_path / "out", specs=tmp_path)
    assert not (tmp_path / "out").exists()


def test_wall_is_only_for_report_only(tmp_path):
    from typer.testing import CliRunner

    from patrol_cli.cli import app

    res = CliRunner().invoke(
        app, ["study", "readings", "--out", str(tmp_path / "out"), "--wall", "5"]
    )
    assert res.exit_code == 2 and "--wall" in res.stderr
    assert not (tmp_path / "out").exists()


def test_run_spec_compares_resume_under_the_lock(tmp_path):
    """Regression: with another process on the output directory, the
    resume comparison is not made (the lock stops first) and nothing is written."""
    import subprocess
    import sys

    from patrol_cli.errors import PatrolError

    out = tmp_path / "out"
    spec = {
        "name": "x",
        "maps": ["ring:6"],
        "strategies": ["cr"],
        "agents": [2],
        "eval": {"cycles": 50},
    }
    readings.run_spec(spec, "x.yaml", out, 1, False, None, None)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    code = (
        "import sys, time\nfrom patrol_cli.experiment import outdirs\n"
        "with outdirs.lock(sys.argv[1]):\n    print('held', flush=True)\n    time.sleep(60)\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        changed = {**spec, "eval": {"cycles": 60}}  # resume alone would stop on eval.cycles
        with pytest.raises(PatrolError, match="in use by another patrol process"):
            readings.run_spec(changed, "x.yaml", out, 1, True, None, None)
        after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
        assert {p: b for p, b in after.items() if p.name != ".patrol.lock"} == before
    finally:
        holder.kill()
        holder.wait()


def test_by_population_and_c5_tables_are_computed(data):
    """The notes' numbers come from computed tables (fixture: literal
    GBLA 3.0 at 10 agents against CR 5.0, tuned HC 4.0, published HC 8.0)."""
    rds = [_reading("literal"), _reading("fresh")]
    text = readings.by_population(data, rds)
    row = next(x for x in text.splitlines() if x.startswith("| 1. literal | 10 |"))
    assert "| 3.000 (0/3) |" in row and row.endswith("| +40.0 % | +25.0 % | +62.5 % |")
    assert "| 4.500 (1/3) |" in text  # BBLA: one of three seeds left a node unvisited
    c5 = readings.c5_arms(data, rds).splitlines()
    # average idleness = normalized x 50 / 10 agents in the fixture
    assert c5[2] == "| 1. literal | 25.000 (0/3) | 35.000 (0/3) | 22.500 (0/3) | 45.000 (0/3) |"
