"""M2Bench's table beside ours: its curves read, its world as a spec, agreement by hand."""

from __future__ import annotations

import numpy as np
import pytest

from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import parse_spec
from patrol_cli.studies import peer


def _checkout(tmp_path, rows):
    base = tmp_path / "m2bench"
    (base / "graphs").mkdir(parents=True)
    (base / "graphs" / "mapB.json").write_text(
        '{"nodes": [0, 1, 2], "edges": [{"from": 0, "to": 1, "weight": 2}, '
        '{"from": 1, "to": 0, "weight": 2}, {"from": 1, "to": 2, "weight": 3}, '
        '{"from": 2, "to": 1, "weight": 3}], "phi": {"0": 0.5}}'
    )
    for name, last in rows.items():
        d = base / "evaluators" / "results" / "mapB" / name
        d.mkdir(parents=True)
        header = "time,igi_mean,igi_std,agi_mean,agi_std,iwi_mean,iwi_std,wi_mean,wi_std"
        (d / f"{name.upper()}_eval_plot_data.csv").write_text(
            f"{header}\n0,0,0,0,0,0,0,0,0\n{last}\n"
        )
    return base


def test_its_last_row_is_read(tmp_path):
    base = _checkout(tmp_path, {"cr": "500.9,40.2,0,28.12,0,157.7,0,164.1,0"})
    t = peer.read_theirs(base)["cr"]
    assert (t.time, t.agi, t.agi_sd, t.wi) == (500.9, 28.12, 0.0, 164.1)


def test_a_checkout_without_curves_is_refused(tmp_path):
    with pytest.raises(PatrolError, match="evaluators/results/mapB"):
        peer.read_theirs(tmp_path)


def test_agreement_within_two_standard_errors():
    t = peer.Theirs(500, 30.0, 5.0, 100, 0)
    # sd 5 on both sides, 10 runs each: SE = sqrt(2.5 + 2.5) = 2.236, so 4.47 apart agree.
    a = 34.0 + 5.0 * np.array([-1, 1] * 5) * np.sqrt(9 / 10)  # mean 34, sd exactly 5
    assert np.std(a, ddof=1) == pytest.approx(5.0)
    assert peer.agree(a, t)
    assert not peer.agree(a + 1.0, t)  # 5 apart


def test_deterministic_sides_agree_within_one_percent():
    t = peer.Theirs(500, 28.12, 0.0, 164, 0)
    assert peer.agree(np.full(10, 28.3), t)
    assert not peer.agree(np.full(10, 28.5), t)


def test_its_world_is_a_valid_spec(tmp_path):
    base = _checkout(tmp_path, {"cr": "500,1,0,1,0,1,0,1,0"})
    d = peer.spec(base, tmp_path / "runs")
    s = parse_spec(d, "peer")
    assert s.world.resolution == 100 and s.eval.cycles == 50_000 and s.eval.warmup == 0
    assert s.agents == [6] and list(s.start) == peer.STARTS and len(s.seeds) == 10
