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
from dataclasses import asdict, dataclass, field, replace
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import Spec, format_params
from patrol_cli.maps import Graph, load_map
from patrol_cli.sim.events import added_agents, check_events, events_of
from patrol_cli.sim.world import (
    MAX_CYCLES,
    SpeedDistribution,
    WorldSpec,
    noise_factors,
    nominal_speed,
    to_cycles,
    world_of,
)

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
    # The world agents move in, as its label (patrol_cli.sim.world.WorldSpec.label).
    world: str = "ideal"
    # Where a map file named relative to its spec lies (absolute), when ``map`` is one;
    # ``map``, as the spec wrote it, stays the run's identity (its id and seed).
    map_file: str = field(default="", compare=False, hash=False)

    @property
    def map_source(self) -> str:
        """What the map is loaded from: :attr:`map_file`, else :attr:`map` itself."""
        return self.map_file or self.map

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
    "world": "ideal",
    "map_file": "",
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
        map_file = spec.map_file(map_name)
        for weights in spec.weights:
            for s in spec.strategies:
                learner = strategies.get(s.name).learner
                for combo in combos if learner else [{}]:
                    params = {**combo, **s.params}
                    for a in agents or spec.agents:
                        if (
                            spec.skip_crowded
                            and start == "random"
                            and a > cached_map(map_file or map_name).n_nodes
                        ):
                            continue
                        for seed in seeds or s.seeds or spec.seeds:
                            task = _task(spec, map_name, weights, s.name, params, a, seed, start)
                            tasks.append(replace(task, map_file=map_file))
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
        world=spec.world.label(),
    )


@lru_cache(maxsize=64)
def cached_map(name: str) -> Graph:
    """Load each map once per process."""
    return load_map(name)


def check_tasks(tasks: Iterable[RunTask]) -> None:
    """Fail fast, before anything is written, on bad maps, populations or parameters.

    Parameters are checked per run: a sweep can combine values that are valid alone.
    Events are checked against every map they meet (edges, connectivity, nodes, agents),
    the world against every map it meets (:func:`check_world`), and every run's memory
    against the machine's (:func:`check_memory`).
    """
    checked: set[tuple[str, int]] = set()
    worlds: set[tuple[Any, ...]] = set()
    memory: set[tuple[Any, ...]] = set()
    for t in tasks:
        t.model  # noqa: B018 (merged and validated here, once: PatrolError naming the run)
        graph = cached_map(t.map_source)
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
        slots = t.agents + added_agents(events_of(t.events)) if t.events else t.agents
        key = (t.map, t.map_source, t.weights, t.speed, t.world, slots)
        if key not in worlds:
            worlds.add(key)
            check_world(world_of(t.world), graph, t.map, t.weights, t.speed, slots)
        if (t.strategy, t.map, t.map_source, slots) not in memory:
            memory.add((t.strategy, t.map, t.map_source, slots))
            check_memory(t.strategy, graph, t.map, slots)


def check_world(world: WorldSpec, graph: Graph, name: str, weights: str, speed: float,
                slots: int) -> None:  # fmt: skip
    """What a world needs of a map, and the sizes it allocates there, as one PatrolError.

    A ``communication.distance`` needs the map's coordinates. One action (the longest
    edge at the slowest speed, stretched by the largest noise, with the dwell and a
    stop) and the mailbox (``slots`` agents times the delay's cycles, plus one) may span
    at most :data:`~patrol_cli.sim.world.MAX_CYCLES` cycles.
    """
    c = world.communication
    if c.distance is not None and graph.coords is None:
        raise PatrolError(f"world.communication.distance: map {name} has no coordinates; use hops")
    scale = graph.scale if graph.scale is not None and world.units == "metres" else 1.0
    per_unit = 1.0 / scale
    v = world.speeds
    if v is None:
        slowest = nominal_speed(world, speed, scale)
    elif isinstance(v, SpeedDistribution):
        slowest = v.low * per_unit
    else:
        slowest = min(v[:slots] if isinstance(v, list) else [v]) * per_unit
    if weights == "unit":
        edge = nominal_speed(world, speed, scale)
    else:
        edge = float(graph.lengths.max()) if graph.lengths.size else 1.0
    xmax = noise_factors(world.noise)[1]
    stop = world.interference.stop if world.interference is not None else 0.0
    waits = to_cycles(world.dwell, world.resolution) + to_cycles(stop, world.resolution)
    longest = edge * world.resolution / slowest * xmax + waits + 1
    if longest > MAX_CYCLES:
        field = (
            "world.resolution" if world.resolution != 1
            else "world.speeds" if v is not None else "speed"
        )  # fmt: skip
        raise PatrolError(
            f"{field}: one action on {name} can take {longest:.3g} cycles (its longest "
            f"edge at the slowest speed, with noise, dwell and stop), beyond the limit of "
            f"{MAX_CYCLES:.0e}; lower the resolution or raise the speeds"
        )
    if not c.perfect:
        mail = slots * (to_cycles(c.delay, world.resolution) + 1) + 1
        if mail > MAX_CYCLES:
            raise PatrolError(
                f"world.communication.delay: {slots} agents need a mailbox of {mail:.3g} "
                f"visits at this delay and resolution, beyond the limit of {MAX_CYCLES:.0e}"
            )


#: What a run takes whatever its strategy: the interpreter with numpy, numba and the
#: compiled loops (measured: 150-200 MB), plus per node and edge (the map, its CSR
#: arrays, the Single-Cycle walk and its candidate set) and per agent and node (the
#: agents' memories of the last visits).
RUN_BASE_BYTES = 200 * 2**20
RUN_BYTES_PER_NODE_AND_EDGE = 200
RUN_BYTES_PER_AGENT_NODE = 16


def run_memory(strategy: str, graph: Graph, agents: int) -> tuple[int, str]:
    """An estimate of one run's memory in bytes, and what dominates it."""
    n, m = graph.n_nodes, graph.neighbors.size
    base = (
        RUN_BASE_BYTES
        + RUN_BYTES_PER_NODE_AND_EDGE * (n + m)
        + RUN_BYTES_PER_AGENT_NODE * agents * n
    )
    own = strategies.get(strategy).memory
    if own is None:
        return base, "the simulator's state"
    extra, why = own(n, m, agents)
    return base + extra, f"{why} = {extra / 1e9:.3g} GB"


def check_memory(strategy: str, graph: Graph, name: str, agents: int) -> None:
    """A run that would need more memory than the machine has, as one PatrolError."""
    from patrol_cli import machine

    have = machine.memory_bytes()
    need, why = run_memory(strategy, graph, agents)
    if have is None or need <= have:
        return
    raise PatrolError(
        f"{strategy} on {name} ({graph.n_nodes} nodes, {agents} agents) needs about "
        f"{need / 1e9:.3g} GB of memory, more than this machine's {have / 1e9:.3g} GB "
        f"({why}); use a smaller map or a strategy without n x n tables (cr, random, sc)"
    )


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


#: Measured speed of a run, in millions of agent-cycles per wall second (cycles run,
#: training included, times agents, over the run's wall time): the lower quartile, the
#: median and the upper quartile over the runs of the committed studies (16,000 runs,
#: 2-core VM, loky workers). Real weights walk long edges, so fewer decisions fall in a
#: cycle than with unit weights.
RATES: dict[tuple[str, str], tuple[float, float, float]] = {
    ("bbla", "real"): (33.0, 46.0, 51.0),
    ("bbla", "unit"): (8.3, 9.3, 10.0),
    ("cbls", "real"): (4.9, 21.0, 40.0),
    ("cc", "real"): (30.0, 46.0, 83.0),
    ("cgg", "real"): (48.0, 73.0, 120.0),
    ("cr", "real"): (32.0, 49.0, 84.0),
    ("dtag", "real"): (8.3, 20.0, 49.0),
    ("dtap", "real"): (3.0, 5.3, 19.0),
    ("fba", "real"): (2.2, 3.7, 18.0),
    ("gbla", "real"): (22.0, 35.0, 45.0),
    ("gbla", "unit"): (5.1, 7.4, 8.3),
    ("gbs", "real"): (25.0, 37.0, 92.0),
    # gnn: a network per cycle (measured one run alone on a loaded machine; --batch is
    # faster): 0.0011 M agent-cycles/s on grid:7x7 at 5 agents, 0.0037 on it at 25.
    ("gnn", "real"): (0.001, 0.004, 0.012),
    ("grav", "real"): (2.3, 6.2, 23.0),
    ("hc", "real"): (12.0, 18.0, 50.0),
    ("hc", "unit"): (3.4, 3.7, 3.9),
    ("hcr", "real"): (22.0, 32.0, 80.0),
    ("hpcc", "real"): (11.0, 19.0, 60.0),
    ("msp", "real"): (21.0, 39.0, 63.0),
    ("random", "real"): (44.0, 65.0, 110.0),
    ("sc", "real"): (43.0, 69.0, 110.0),
    ("sebs", "real"): (12.0, 24.0, 65.0),
}
#: A strategy measured with real weights only runs this much slower with unit weights
#: (the ratio of the strategies measured with both: 0.20 to 0.24).
UNIT_SLOWDOWN = 0.2
#: A strategy without a measured rate (a plugin): the widest spread of the table.
UNKNOWN_RATE = (2.2, 20.0, 120.0)
#: Seconds every run costs besides its cycles (set-up, files, reference columns).
RUN_OVERHEAD_S = 0.02
#: Seconds a process spends on each strategy's first run, (low, likely, high): numba
#: loads or compiles its event loop (measured: 0.03 to 8 s; a cold cache, up to a minute).
COMPILE_S = (0.5, 5.0, 8.0)
#: The same for a learner, whose tables make more to compile.
LEARNER_COMPILE_S = (5.0, 20.0, 40.0)
#: Seconds a trained learner run spends on its files: checkpoints, the policy (large
#: tables, compressed), the curve.
LEARNER_FILES_S = (1.0, 3.0, 6.0)
#: Seconds to start ``patrol`` (imports) before the first run.
START_S = 3.0


def estimate_s(task: RunTask, trained: bool = True) -> tuple[float, float, float]:
    """A run's wall time in seconds, (low, likely, high), from :data:`RATES`.

    ``trained``: a learner trains first (not when its saved policy is loaded).
    The first run of each strategy in a process also pays :data:`COMPILE_S`
    (:func:`estimate_sweep_s` adds it).
    """
    cycles = task.eval_cycles + task.eval_warmup
    files = (RUN_OVERHEAD_S,) * 3
    if trained and strategies.get(task.strategy).learner:
        cycles += int(task.train.get("cycles", 0))
        files = tuple(RUN_OVERHEAD_S + x for x in LEARNER_FILES_S)  # type: ignore[assignment]
    rates = RATES.get((task.strategy, task.weights))
    if rates is None and task.weights == "unit" and (task.strategy, "real") in RATES:
        rates = tuple(r * UNIT_SLOWDOWN for r in RATES[(task.strategy, "real")])  # type: ignore[assignment]
    low, mid, high = rates or UNKNOWN_RATE
    work = cycles * task.agents / 1e6
    return (work / high + files[0], work / mid + files[1], work / low + files[2])


def estimate_sweep_s(
    tasks: list[RunTask], workers: int, trained: bool = True
) -> tuple[float, float, float]:
    """A sweep's wall time in seconds, (low, likely, high), with ``workers`` processes.

    :data:`START_S`, plus :data:`COMPILE_S` (:data:`LEARNER_COMPILE_S`) per strategy
    (every worker meets each, at about the same time), plus the runs'
    :func:`estimate_s` shared among the workers.
    """
    runs = [estimate_s(t, trained) for t in tasks]
    n = max(min(workers, len(tasks)), 1)
    kinds = {t.strategy for t in tasks}
    learners = sum(strategies.get(k).learner for k in kinds)
    low, mid, high = (
        START_S
        + (len(kinds) - learners) * COMPILE_S[i]
        + learners * LEARNER_COMPILE_S[i]
        + sum(r[i] for r in runs) / n
        for i in range(3)
    )
    return low, mid, high
