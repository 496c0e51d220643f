"""Named parameter presets (``{name: X, preset: P}``) and their precedence."""

from __future__ import annotations

import dataclasses

import pytest
from typer.testing import CliRunner

from patrol_cli import strategies
from patrol_cli.cli import app
from patrol_cli.errors import PatrolError, SpecError
from patrol_cli.experiment import tasks
from patrol_cli.experiment.spec import parse_spec


@pytest.fixture
def with_presets(monkeypatch):
    """hc and gbla with one preset each, for the length of a test."""
    hc = dataclasses.replace(strategies.REGISTRY["hc"], presets={"p": {"w_d": 7.0}})
    gbla = dataclasses.replace(
        strategies.REGISTRY["gbla"], presets={"p": {"gamma": 0.5, "reward": "team"}}
    )
    monkeypatch.setattr(strategies, "REGISTRY", {**strategies.REGISTRY, "hc": hc, "gbla": gbla})


def test_a_preset_expands_and_explicit_values_win(with_presets):
    hc = strategies.get("hc")
    assert hc.resolve_params({"preset": "p"}) == {"w_d": 7.0}
    assert hc.resolve_params({"preset": "p", "w_d": 1.0}) == {"w_d": 1.0}
    assert hc.make_params({"preset": "p"}).w_d == 7.0
    assert hc.resolve_params({"w_d": 2.0}) == {"w_d": 2.0}  # no preset: unchanged


def test_an_unknown_preset_is_a_one_line_error(with_presets):
    with pytest.raises(PatrolError, match="unknown preset 'q' of hc; choose one of: p"):
        strategies.get("hc").make_params({"preset": "q"})
    with pytest.raises(PatrolError, match="choose one of: none"):
        strategies.get("random").make_params({"preset": "q"})  # cr has machado2002 now
    with pytest.raises(SpecError, match=r"strategies\.0 \(hc\): preset: unknown preset"):
        parse_spec(
            {
                "name": "x",
                "maps": ["ring:4"],
                "agents": [1],
                "strategies": [{"name": "hc", "preset": "q"}],
            },
            "s.yaml",
        )


def _learner_params(spec: dict):
    task = tasks.expand(parse_spec(spec))[0]
    strategy = strategies.get(task.strategy)
    return strategy.make_params({**task.learning, **strategy.resolve_params(dict(task.params))})


def test_preset_over_learning_block_under_explicit_and_sweep(with_presets):
    base = {"name": "x", "maps": ["ring:4"], "agents": [1], "learning": {"gamma": 0.7}}
    p = _learner_params({**base, "strategies": [{"name": "gbla", "preset": "p"}]})
    assert (p.gamma, p.reward) == (0.5, "team")  # the preset beats the learning block
    p = _learner_params({**base, "strategies": [{"name": "gbla", "preset": "p", "gamma": 0.6}]})
    assert (p.gamma, p.reward) == (0.6, "team")  # an explicit value beats the preset
    p = _learner_params(
        {**base, "sweep": {"gamma": [0.3]}, "strategies": [{"name": "gbla", "preset": "p"}]}
    )
    assert p.gamma == 0.3  # a sweep value beats the preset


def test_the_preset_is_part_of_the_run_identity(with_presets):
    spec = parse_spec(
        {
            "name": "x",
            "maps": ["ring:4"],
            "agents": [1],
            "strategies": ["hc", {"name": "hc", "preset": "p"}],
        }
    )
    ids = [t.run_id for t in tasks.expand(spec)]
    assert ids == ["ring-4__real__hc__a1__s0", "ring-4__real__hc__a1__s0__preset=p"]


def test_strategies_command_lists_presets(with_presets):
    out = CliRunner().invoke(app, ["strategies"]).output
    assert "presets: p" in out


def test_beyond2_is_beyond_with_half_the_exploration():
    # The second screen's winner changes exactly one field of the frozen preset.
    bbla, gbla = strategies.get("bbla"), strategies.get("gbla")
    one = bbla.resolve_params({"preset": "beyond"})
    two = bbla.resolve_params({"preset": "beyond2"})
    assert two == {**one, "epsilon": 0.05} and "epsilon" not in one
    assert bbla.make_params({"preset": "beyond2"}).epsilon == 0.05
    assert bbla.make_params({"preset": "beyond"}).epsilon == 0.1
    assert gbla.resolve_params({"preset": "beyond2"}) == {**two, "intention_bits": False}
