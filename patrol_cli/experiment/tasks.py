"""Run tasks: a spec expanded into runs, each with its seed, parameters and checks.

:func:`expand` (pure) turns a spec into :class:`RunTask` s, one per map x weights x
strategy x agents x seed; :func:`check_tasks` fails fast on what can be checked before
anything is written, the strategy's parameters of every run first: merged and
validated once per task (:attr:`RunTask.model`, by
:meth:`patrol_cli.sim.strategy.Strategy.make_params`) and carried to ``prepare``.
"""

from __future__ import annotations

import hashlib
import itertools
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import Spec, format_params
from patrol_cli.maps import Graph, load_map
from patrol_cli.sim.events import check_events, events_of

COMPLETED, RUNNING, FAILED, INTERRUPTED = "COMPLETED", "RUNNING", "FAILED", "INTERRUPTED"


@dataclass(frozen=True)
class RunTask:
    """One run: everything needed to reproduce it, and nothing else."""

    spec: str
    map: str
    weights: str
    strategy: str
    params: tuple[tuple[str, Any], ...]
    agents: int
    seed: int
    base_seed: int
    speed: float
    start: str | tuple[str, ...]
    eval_cycles: int
    eval_warmup: int
    train: dict = field(default_factory=dict, compare=False, hash=False)
    learning: dict = field(default_factory=dict, compare=False, hash=False)
    eval_start: str = "continue"
    # A changing world (defaults: a static one; left out of spec.yaml when at their default).
    events: tuple = field(default=(), compare=False, hash=False)
    allow_disconnect: bool = False
    eval_learning: bool = False
    eval_epsilon: float | None = None
    series: bool = False
    series_every: int = 100
    steady_windows: int = 10

    @property
    def params_str(self) -> str:
        """The ``params`` column: ``k=v,...`` or empty."""
        return format_params(dict(self.params))

    @property
    def run_id(self) -> str:
        """``<map>__<weights>__<strategy>__a<agents>__s<seed>[__<params>]``, filesystem-safe."""
        rid = f"{_safe(self.map)}__{self.weights}__{self.strategy}__a{self.agents}__s{self.seed}"
        return rid + (f"__{_safe(self.params_str)}" if self.params else "")

    def seed_sequence(self) -> np.random.SeedSequence:
        """The run's seed, derived from the base seed and the run's identity.

        Adding a population or a strategy to a spec never changes another run's seed.
        """
        identity = "|".join(
            [
                self.map,
                self.weights,
                self.strategy,
                self.params_str,
                str(self.agents),
                str(self.seed),
            ]
        )
        digest = hashlib.sha256(identity.encode()).digest()
        words = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))
        return np.random.SeedSequence(entropy=self.base_seed, spawn_key=words)

    def rng(self) -> np.random.Generator:
        """The run's generator: every random draw of the run comes from it."""
        return np.random.Generator(np.random.PCG64(self.seed_sequence()))

    def resolved(self) -> dict:
        """The resolved spec of this run alone (written as ``spec.yaml``)."""
        d = asdict(self)
        d["params"] = dict(self.params)
        d["start"] = list(self.start) if isinstance(self.start, tuple) else self.start
        d["events"] = [dict(e) for e in self.events]
        for name, default in _DYNAMIC_DEFAULTS.items():
            if d[name] == default:
                del d[name]  # a static run's spec.yaml stays as it was
        return d

    @cached_property
    def model(self) -> BaseModel:
        """The strategy's parameters for this run, merged and validated on first use.

        Kept on the task (a new task, e.g. from ``dataclasses.replace``, validates its
        own); PatrolError naming the run when a sweep combines values valid alone.
        """
        strategy = strategies.get(self.strategy)
        try:
            return strategy.make_params(dict(self.params), self.learning)
        except ValidationError as e:
            err = e.errors()[0]
            where = ".".join(str(x) for x in err["loc"])
            msg = err["msg"].removeprefix("Value error, ")
            raise PatrolError(
                f"sweep: run {self.run_id} combines invalid parameters: "
                f"{where + ': ' if where else ''}{msg}"
            ) from None

    @property
    def has_events(self) -> bool:
        """Whether the run meets scheduled events."""
        return bool(self.events)


_DYNAMIC_DEFAULTS = {
    "events": [],
    "allow_disconnect": False,
    "eval_learning": False,
    "eval_epsilon": None,
    "series": False,
    "series_every": 100,
    "steady_windows": 10,
}


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_.=," else "-" for c in text)


def expand(
    spec: Spec, seeds: list[int] | None = None, agents: list[int] | None = None
) -> list[RunTask]:
    """Every map x weights x strategy x agents x seed of the spec, in that order (pure).

    Nothing is validated here: :func:`check_tasks` does, so errors name the spec's file.
    """
    start = spec.start if isinstance(spec.start, str) else tuple(spec.start)
    keys = list(spec.sweep)
    combos = [
        dict(zip(keys, values, strict=True))
        for values in itertools.product(*(spec.sweep[k] for k in keys))
    ]
    tasks = []
    for map_name in spec.maps:
        for weights in spec.weights:
            for s in spec.strategies:
                learner = strategies.get(s.name).learner
                for combo in combos if learner else [{}]:
                    params = {**combo, **s.params}
                    for a in agents or spec.agents:
                        if (
                            spec.skip_crowded
                            and start == "random"
                            and a > cached_map(map_name).n_nodes
                        ):
                            continue
                        for seed in seeds or s.seeds or spec.seeds:
                            tasks.append(
                                _task(spec, map_name, weights, s.name, params, a, seed, start)
                            )
    return tasks


def _task(
    spec: Spec,
    map_name: str,
    weights: str,
    strategy: str,
    params: dict,
    agents: int,
    seed: int,
    start: str | tuple[str, ...],
) -> RunTask:
    return RunTask(
        spec=spec.name,
        map=map_name,
        weights=weights,
        strategy=strategy,
        params=tuple(sorted(params.items())),
        agents=agents,
        seed=seed,
        base_seed=spec.base_seed,
        speed=spec.speed,
        start=start,
        eval_cycles=spec.eval.cycles,
        eval_warmup=spec.eval.warmup,
        train=spec.train.model_dump(),
        learning=spec.learning.model_dump(),
        eval_start=spec.eval.start,
        events=tuple(e.model_dump(exclude_none=True) for e in spec.events),
        allow_disconnect=spec.allow_disconnect,
        eval_learning=spec.eval.learning,
        eval_epsilon=spec.eval.epsilon,
        series=spec.eval.series,
        series_every=spec.eval.series_every,
        steady_windows=spec.eval.steady_windows,
    )


@lru_cache(maxsize=64)
def cached_map(name: str) -> Graph:
    """Load each map once per process."""
    return load_map(name)


def check_tasks(tasks: Iterable[RunTask]) -> None:
    """Fail fast, before anything is written, on bad maps, populations or parameters.

    Parameters are checked per run: a sweep can combine values that are valid alone.
    Events are checked against every map they meet (edges, connectivity, nodes, agents).
    """
    checked: set[tuple[str, int]] = set()
    for t in tasks:
        t.model  # noqa: B018 (merged and validated here, once: PatrolError naming the run)
        graph = cached_map(t.map)
        if t.start == "random" and t.agents > graph.n_nodes:
            raise PatrolError(
                f"agents: {t.agents} agents on {t.map} ({graph.n_nodes} nodes) cannot start on "
                "distinct nodes; use start: same or fewer agents"
            )
        if t.events and (t.map, t.agents) not in checked:
            checked.add((t.map, t.agents))
            try:
                check_events(graph, events_of(t.events), t.agents, t.allow_disconnect)
            except PatrolError as e:
                raise PatrolError(f"{t.map}: {e}") from None


def eval_rng(task: RunTask) -> np.random.Generator:
    """The generator of a fresh evaluation (``eval.start: fresh``), for all its draws.

    A spawned child of the run's seed sequence: start positions and every later draw
    of the evaluation come from it, whatever training (or loading a policy) drew before.
    """
    return np.random.Generator(np.random.PCG64(task.seed_sequence().spawn(1)[0]))


def cost(task: RunTask) -> float:
    """A rough cost of a run, for scheduling: decisions to make, tables to touch."""
    cycles = task.eval_cycles + task.eval_warmup
    if strategies.get(task.strategy).learner:
        cycles += int(task.train.get("cycles", 0))
        if task.strategy == "gbla":
            cycles *= 2  # larger tables, more cache misses
    return float(cycles * task.agents)
