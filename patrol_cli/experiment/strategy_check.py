"""The proof every strategy carries, for any strategy: ``patrol check-strategy NAME``.

Two checks, the same the built-ins pass in the test suite (``tests/test_sim.py``
and ``tests/test_strategies.py``):

* **kernel == reference**: on a few maps (a ring, a line, a grid, Map B and a
  directed map), both weights, several populations and seeds, the compiled loop
  with the strategy's ``decide`` / ``on_visit`` and the plain-Python loop with
  their twins give the same metrics, the same simulator state, the same strategy
  state (fields named ``scratch*`` are kernel-only work space and skipped) and
  leave the run's generator in the same state;
* **parameters**: the defaults validate; an unknown field, and a value of the wrong
  type for each field, are rejected, and a spec naming the strategy with a bad
  field fails with one line naming ``strategies.0``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from pydantic import ValidationError

from patrol_cli.errors import PatrolError
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.strategy import Strategy

MAPS = ("ring:7", "line:6", "grid:3x4", "map_b", "move_base_arena")
AGENTS = (1, 3, 6)
SEEDS = (0, 1)
WEIGHTS = ("real", "unit")


@dataclass(frozen=True)
class Finding:
    """One check: what was compared and the first difference (empty when equal)."""

    check: str
    problem: str = ""

    @property
    def ok(self) -> bool:
        """True when the check passed."""
        return not self.problem


def _same_metrics(a: dict, b: dict) -> str:
    for key, x in a.items():
        y = b[key]
        both_nan = isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)
        if x != y and not both_nan:
            return f"metric {key}: kernel {x!r}, reference {y!r}"
    return ""


def compare_runs(kernel: Simulation, ref: Simulation) -> str:
    """The first difference between two runs' simulator, strategy and generator state."""
    for name, x, y in zip(kernel.state._fields, kernel.state, ref.state, strict=True):
        if not np.array_equal(x, y):
            return f"simulator state {name} differs"
    for name in cast(Any, kernel.ss)._fields:
        if name.startswith("scratch"):  # kernel-only work space
            continue
        x, y = getattr(kernel.ss, name), getattr(ref.ss, name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(x, y):
                return f"strategy state {name} differs"
        elif x != y:
            return f"strategy state {name} differs"
    if kernel.rng.bit_generator.state != ref.rng.bit_generator.state:
        return "generator state differs (the twins draw different random numbers)"
    return ""


def check_equality(
    strategy: Strategy,
    params: dict | None = None,
    *,
    maps: Iterable[str] = MAPS,
    agents: Iterable[int] = AGENTS,
    seeds: Iterable[int] = SEEDS,
    weights: Iterable[str] = WEIGHTS,
    cycles: int = 400,
    warmup: int = 37,
    progress: Callable[[Finding], None] | None = None,
) -> list[Finding]:
    """Kernel against reference on every map x weights x agents x seed."""
    findings = []
    chosen = strategy.make_params(params)
    for map_name in maps:
        graph = load_map(map_name)
        for w in weights:
            for a in agents:
                if a > graph.n_nodes:
                    continue
                for seed in seeds:
                    label = f"{graph.name} {w} agents={a} seed={seed}"
                    runs = [
                        Simulation(
                            graph,
                            strategy,
                            a,
                            np.random.default_rng(seed),
                            params=chosen,
                            weights=w,  # type: ignore[arg-type]
                            backend=b,
                        )
                        for b in ("kernel", "reference")
                    ]
                    try:
                        ms = [r.run(cycles, warmup).as_dict() for r in runs]
                        problem = _same_metrics(*ms) or compare_runs(*runs)
                    except Exception as e:  # a strategy that crashes fails its check
                        problem = f"{type(e).__name__}: {e}"
                    finding = Finding(label, problem)
                    findings.append(finding)
                    if progress:
                        progress(finding)
    return findings


def _wrong_value(annotation: object) -> object:
    """A value no scalar field accepts (a list); a list field gets a dict."""
    text = str(annotation)
    return {"not": "a list"} if text.startswith(("list", "tuple", "typing.List")) else ["x"]


def check_params(strategy: Strategy, name: str | None = None) -> list[Finding]:
    """The bad-input checks of the strategy's parameter model."""
    from patrol_cli.experiment.spec import parse_spec

    name = name or strategy.name
    findings = []
    try:
        strategy.make_params()
        findings.append(Finding("defaults validate"))
    except ValidationError as e:
        findings.append(Finding("defaults validate", f"the defaults are rejected: {e}"))
    try:
        strategy.make_params({"no_such_parameter": 1})
        findings.append(
            Finding(
                "unknown field rejected",
                "an unknown field is accepted: give the model ConfigDict(extra='forbid'), "
                "or a typo in a spec silently runs the defaults",
            )
        )
    except ValidationError:
        findings.append(Finding("unknown field rejected"))
    for field_name, info in strategy.params.model_fields.items():
        key = info.alias or field_name
        check = f"wrong type rejected: {key}"
        try:
            strategy.make_params({key: _wrong_value(info.annotation)})
            findings.append(Finding(check, f"{key} accepts {_wrong_value(info.annotation)!r}"))
        except ValidationError:
            findings.append(Finding(check))
        if info.description is None:
            findings.append(
                Finding(f"documented: {key}", f"{key} has no description (Field(description=...))")
            )
    data = {
        "name": "check",
        "maps": ["ring:4"],
        "agents": [1],
        "strategies": [{"name": name, "no_such_parameter": 1}],
    }
    try:
        parse_spec(data, "check.yaml")
        findings.append(
            Finding("spec with a bad field fails", "a spec with an unknown field validates")
        )
    except PatrolError as e:
        msg = str(e)
        ok = "\n" not in msg and msg.startswith("check.yaml: strategies.0")
        findings.append(
            Finding("spec with a bad field fails", "" if ok else f"unexpected message: {msg!r}")
        )
    return findings
