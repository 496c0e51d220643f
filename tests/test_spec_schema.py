"""The spec's JSON Schema agrees with the spec's validation; the starter spec validates."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from patrol_cli.cli import app
from patrol_cli.errors import SpecError
from patrol_cli.experiment.schema import example, json_schema
from patrol_cli.experiment.spec import parse_spec

jsonschema = pytest.importorskip("jsonschema")
# Every spec in configs/; a study file (configs/dynamic.yaml: scenarios of specs) is not one,
# nor is a training spec of gnn (a neural: block; tested below).
CONFIGS = sorted(
    p
    for p in (Path(__file__).resolve().parents[1] / "configs").glob("*.yaml")
    if not {"scenarios", "neural"} & set(yaml.safe_load(p.read_text()) or {})
)


def test_the_gnn_training_spec_validates():
    from patrol_cli.experiment.neural import is_neural_spec, load_neural_spec

    path = Path(__file__).resolve().parents[1] / "configs" / "neural-train.yaml"
    assert is_neural_spec(path)
    spec = load_neural_spec(path)
    assert spec.neural.maps.nodes_max == 150 and spec.neural.processes == 2


def test_a_named_world_validates_in_the_schema():
    data = {"name": "t", "maps": ["map_b"], "agents": [2], "strategies": ["cr"], "world": "robots"}
    assert list(_validator().iter_errors(data)) == []
    assert list(_validator().iter_errors({**data, "world": "nowhere"})) != []


def _validator():
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_starter_spec_validates_both_ways():
    data = yaml.safe_load(example())
    spec = parse_spec(data, "starter.yaml")
    assert [s.label for s in spec.strategies] == ["cr", "hc[lambda=1.0]", "sc"]
    assert list(_validator().iter_errors(data)) == []
    assert example().count("\n#") + example().count("  # ") > 10  # it is commented


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_every_shipped_config_validates(path):
    assert list(_validator().iter_errors(yaml.safe_load(path.read_text()))) == []


BASE = {"name": "t", "maps": ["map_b"], "agents": [2]}


@pytest.mark.parametrize(
    ("change", "valid"),
    [
        ({"strategies": ["cr", {"name": "hc", "lambda": 1.0}]}, True),
        ({"strategies": [{"name": "hc", "lamda": 1.0}]}, False),  # a typo in a parameter
        ({"strategies": [{"name": "cr", "w_d": 1.0}]}, False),  # cr has no parameters
        ({"strategies": [{"name": "hcr", "w_d": "far"}]}, False),  # wrong type
        ({"strategies": [{"name": "gbla", "reward": "team", "seeds": [1]}]}, True),
        ({"strategies": [{"name": "gbla", "reward": "greedy"}]}, False),  # not a reward model
        ({"strategies": ["nope"]}, False),
        ({"strategies": ["my_patrol.greedy:STRATEGY"]}, True),  # known at run time only
        ({"strategies": [{"name": "my_patrol.greedy:STRATEGY", "g2": 10}]}, True),
        ({"strategies": ["cr"], "weights": "unit"}, True),
        ({"strategies": ["cr"], "weights": ["real", "unit"]}, True),
        ({"strategies": ["cr"], "weights": "heavy"}, False),
        ({"strategies": ["cr"], "eval": {"cycles": 0}}, False),
        ({"strategies": ["cr"], "colour": "red"}, False),  # unknown field
        ({}, False),  # strategies missing
    ],
)
def test_schema_agrees_with_the_spec(change, valid):
    data = {**BASE, **change}
    assert (not list(_validator().iter_errors(data))) is valid
    names = [s if isinstance(s, str) else s["name"] for s in data.get("strategies", [])]
    if not any(":" in n for n in names):  # the spec itself imports outside strategies
        if valid:
            parse_spec(data, "t.yaml")
        else:
            with pytest.raises(SpecError):
                parse_spec(data, "t.yaml")


def test_spec_commands(tmp_path):
    res = CliRunner().invoke(app, ["spec", "schema", "-o", str(tmp_path / "s.json")])
    assert res.exit_code == 0
    assert json.loads((tmp_path / "s.json").read_text()) == json_schema()
    res = CliRunner().invoke(app, ["spec", "example"])
    assert res.exit_code == 0 and res.stdout == example()
