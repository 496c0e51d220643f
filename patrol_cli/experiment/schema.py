"""The spec's JSON Schema (for editors) and a commented starter spec.

The schema is generated from the pydantic models of :mod:`patrol_cli.experiment.spec`, with the
strategies' entries made precise: a built-in (or installed plugin) named with its
parameters is checked against that strategy's own parameter model, so an editor
flags ``{name: hc, lamda: 1}`` as the user types. Strategies named by import path
(``module:ATTRIBUTE``) are only known at run time and accept any parameters here
(``patrol eval`` still validates them).
"""

from __future__ import annotations

import copy
from typing import Any

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import Spec, StrategySpec

IMPORT_PATH = r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$"


def _strategy_entry(name: str, strategy: strategies.Strategy, defs: dict) -> dict:
    params = strategy.params.model_json_schema(by_alias=True, ref_template="#/$defs/{model}")
    defs.update(params.pop("$defs", {}))
    seeds = StrategySpec.model_json_schema()["properties"]["seeds"]
    presets = (
        {
            "preset": {
                "enum": list(strategy.presets),
                "description": "A named parameter set (patrol strategies lists them).",
            }
        }
        if strategy.presets
        else {}
    )
    return {
        "type": "object",
        "title": name,
        "description": strategy.summary,
        "properties": {
            "name": {"const": name},
            "seeds": seeds,
            **presets,
            **params.get("properties", {}),
        },
        "required": ["name"],
        "additionalProperties": False,
    }


def json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a YAML experiment spec."""
    schema = copy.deepcopy(Spec.model_json_schema(by_alias=True))
    defs = schema.setdefault("$defs", {})
    known: dict[str, strategies.Strategy] = dict(strategies.REGISTRY)
    for name in strategies.plugins():
        try:
            known[name] = strategies.get(name)
        except PatrolError:
            continue  # a broken plugin is reported by `patrol strategies`, not here
    entries: list[dict] = [
        {"type": "string", "enum": list(known), "description": "A strategy with its defaults."},
        {
            "type": "string",
            "pattern": IMPORT_PATH,
            "description": "A strategy outside the package: module:ATTRIBUTE.",
        },
        *[_strategy_entry(n, s, defs) for n, s in known.items()],
        {
            "type": "object",
            "description": "A strategy outside the package, with parameters.",
            "properties": {"name": {"type": "string", "pattern": IMPORT_PATH}},
            "required": ["name"],
        },
    ]
    prop = schema["properties"]["strategies"]
    prop["items"] = {"anyOf": entries}
    defs.pop("StrategySpec", None)
    # world: a profile's name, or a block of fields over one (the spec accepts both).
    if "world" in schema["properties"]:
        from patrol_cli.sim.world import PROFILES

        schema["properties"]["world"] = {
            "anyOf": [
                {"type": "string", "enum": list(PROFILES), "description": "A named world."},
                schema["properties"]["world"],
            ]
        }
    # weights: one value or a list (the spec accepts both).
    weights = schema["properties"]["weights"]
    schema["properties"]["weights"] = {
        "description": weights.get("description", ""),
        "default": weights.get("default"),
        "anyOf": [weights["items"], weights],
    }
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return schema


EXAMPLE = """\
# A starter spec: `patrol eval spec.yaml` runs it; `patrol spec schema -o spec.schema.json`
# lets an editor check it as you type (YAML language server:
#   # yaml-language-server: $schema=spec.schema.json  as the file's first line).
name: starter                     # results go to results/<name> unless `output` says otherwise
description: CR, the Heuristic Coordinator and Single Cycle on the paper's Map B
maps: [map_b]                     # shipped maps (patrol maps list), files, or ring:N, grid:RxC
weights: real                     # real: travel time from edge lengths; unit: every edge 1 cycle
strategies:                       # patrol strategies lists them, with every parameter's default
  - cr                            # Conscientious Reactive
  - {name: hc, lambda: 1.0}       # Heuristic Coordinator with a longer detour (default 0.5)
  - sc                            # Single Cycle: the TSP yardstick
  # - {name: gbla, reward: selfish}   # a learner: trains first (see `train:` below)
  # - my_patrol.greedy:STRATEGY       # your own strategy (docs/adding-a-strategy.md)
agents: [1, 5, 10]                # population sizes
seeds: [0, 1, 2]                  # one run per seed; every run's seed derives from base_seed
base_seed: 0
start: random                     # random: distinct nodes; same: one node; or a list of node ids
eval: {cycles: 23000, warmup: 2000}   # measured cycles after unmeasured warm-up (the paper: 23,000)
train: {cycles: 1000000, log_every: 100000, checkpoint_every: 500000}   # learners only
learning: {gamma: 0.9, epsilon: 0.1, alpha_offset: 2, alpha_scale: 15}   # Table 1 of the paper
# sweep: {gamma: [0.8, 0.9]}      # learners: one run per combination of these values
# output: results/starter
"""


def example() -> str:
    """The commented starter spec (validated by the test suite)."""
    return EXAMPLE
