r"""The world agents move in: speeds, time, noise, dwell, interference and messages.

The ideal world of :mod:`patrol_cli.sim.semantics` (one speed, integer travel times, no
noise, no interference) is the default; a spec's ``world:`` block changes it. Every
motion is applied when an agent leaves a node, in one function,
:func:`patrol_cli.sim.kernel.leave` (its plain-Python twin is :func:`leave_py`), and
every message when a node is visited (:func:`patrol_cli.sim.kernel.send`), so the
compiled loop, the reference loop and the environments share them.

Time
    ``resolution`` cycles make one *time unit* of the map (default 1). An agent of speed
    ``s`` takes ``max(1, ceil(L · resolution / s))`` cycles on an edge of length ``L``
    (``weights: unit`` makes every ``L`` the nominal speed: one time unit at the nominal
    speed). Strategies plan with the nominal travel times, at the nominal speed: the
    mean of the ``speeds`` list's items (of the whole list, whichever items the agents
    take: ``[1, 2, 3]`` is 2.0 for two agents walking at 1 and 2), a distribution's
    ``(low + high) / 2``, the one speed given, else the spec's ``speed``; each agent
    walks at its own. Every idleness figure is reported in time units (cycles /
    resolution); ``eval.cycles``, ``warmup`` and an event's ``at`` stay in cycles.

Noise
    Each traversal's duration is ``max(1, round(base · X))``, drawn when the agent
    leaves, with ``E[X] = 1`` and the given coefficient of variation: ``uniform`` is
    ``1 + sqrt(3)·cv·(2u − 1)`` (M2Bench's multiplicative jitter, Wang et al. 2026,
    ``patrol_core.py``: ``U(1 − frac, 1 + frac)`` is ``cv = frac / sqrt(3)``; so
    ``cv <= 1/sqrt(3)``); ``lognormal`` is ``exp(mu + sigma·z)``, ``sigma² = ln(1 + cv²)``,
    ``mu = −sigma²/2``, ``z`` one Box–Muller normal (two draws) clipped to ±6. Rounding to
    the nearest cycle, not up, keeps the mean and makes ``cv → 0`` the ideal world. The
    draws come from a generator of their own, keyed off the run's seed
    (:func:`child_seed`), so noise never shifts the run's other draws (the arrival
    order, a strategy's choices).

Dwell
    An agent reaching its goal waits ``dwell`` time units there, then visits and decides:
    patrolling_sim's ``/goal_reached_wait`` (``PatrolAgent.cpp`` ``goalDoneCallback``;
    its monitor counts the visit when the robot reports the goal, after the wait). The
    dwell is the end of the action: ``arrive_at`` is the reach plus the dwell.

Interference
    patrolling_sim's rule (``PatrolAgent.cpp:602-693``, ``INTERFERENCE_DISTANCE 2``): a
    robot within 2 m of a robot with a lower ID cancels its goal, stops 3 s and resends
    it; it checks again no sooner than 10 s after; robot 0 never stops. On the graph it is
    checked when an agent leaves node ``u`` at cycle ``t``: it is *near* a lower-indexed
    agent ``b`` that is heading to ``u`` and will reach it within ``distance`` (in
    cycles at nominal speed) or is standing there (``t >= arrive_at[b] − dwell −
    distance``), or that left ``u`` at most ``distance`` cycles ago or has not left yet
    (``origin[b] = u``, ``t <= leave_at[b] + distance``). A near agent leaves ``stop``
    later, its goal kept, and is not stopped again before ``t + refractory``. The
    source measures straight-line distance continuously; here proximity is measured
    at nodes only: two agents crossing mid-edge do not interfere.

Communication
    Every visit is news to every other agent: lost with probability ``loss`` (a generator
    of its own), out of range beyond ``hops`` edges or ``distance`` between the nodes'
    coordinates (where the receiver stands, at its goal from its arrival there, or the
    node it left), and delivered ``delay`` time units later. Each agent then holds its
    own belief of the last visits (``SimState.belief``), updated by its own visits at
    once; while it decides, the kernel swaps it in for ``sim.last_visit``, so a strategy
    that reads the shared idleness decides on what reached it, and the idleness it finds
    at a visit is its belief's. The metrics stay those of the true visits. A strategy
    whose agents share nothing (``Strategy.messages == ()``) runs without messages.
    Intentions, bids, plans, targets and CBLS's team-wide visit counts and mean idleness
    are still exchanged perfectly. An agent that joins (``add_agents``) starts with the
    true last visits as its belief. The sources' messages are lossless and global
    (patrolling_sim's one topic); ``loss`` and a range are extensions.

Limits
    Every field is finite (no ``.inf``, no ``.nan``). A duration (``dwell``,
    ``interference.stop`` and ``refractory``, ``communication.delay``), one action (the
    longest edge at the slowest speed, with the largest noise, the dwell and a stop) and
    the mailbox (agents × (delay + 1) visits) span at most :data:`MAX_CYCLES` (10^8)
    cycles: the kernel allocates the calendar of an action and the mailbox whole. The
    durations are checked here, the action, the mailbox and a ``distance`` on a map
    without coordinates by :func:`patrol_cli.experiment.tasks.check_world`, before any
    run.

Profiles
    ``ideal`` (the default), ``noisy`` (M2Bench's uniform jitter at the middle of its
    5–25 % sweep, ``frac = 0.15``) and ``robots`` (patrolling_sim as of 2014-05 onward,
    the world of the CBLS and DTA papers: 1 m/s, the 2 m / 3 s / 10 s interference, a
    3 s goal wait and messages 0.2 s late as in its ``run_exp.sh``, five cycles per
    second as its 5 Hz local planner). There the sender sleeps the delay before it
    publishes, and so stands still for it; that stand-still is not modelled (the
    message is late, the sender walks on). ``robots`` is given in metres and seconds
    and converted with the map's ``scale`` (metres per length unit; one when the map
    gives none). No source sets a travel-time noise for its robots (Stage executes
    velocities exactly; the variation comes from navigation), so ``robots`` has none:
    add ``noise:`` to it to study one.
"""

from __future__ import annotations

import json
import math
from typing import Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from patrol_cli.errors import PatrolError
from patrol_cli.sim.pcg64 import STATE, random_py, to_row
from patrol_cli.sim.state import (
    ACTIVE,
    COMM,
    DELAY,
    DWELL,
    IDEAL_MOTION,
    LOGNORMAL,
    LOSS,
    NEAR,
    NO_NOISE,
    NOISE,
    NOISE_A,
    NOISE_B,
    PARKED,
    REFRACTORY,
    RESOLUTION,
    SECONDS,
    STOP,
    UNIFORM,
    Z_CLIP,
    KGraph,
    SimState,
    kgraph,
    with_mail,
)

#: The most cycles a world may make one duration (``dwell``, ``interference.stop`` and
#: ``refractory``, ``communication.delay``: checked by :class:`WorldSpec`), one action
#: (the longest edge at the slowest speed, with noise, dwell and stop) or its mailbox
#: (agents x (delay + 1) visits) span (checked per map by
#: :func:`patrol_cli.experiment.tasks.check_world`): the kernel allocates a calendar
#: of the longest action and the mailbox whole.
MAX_CYCLES = 10**8


class _Block(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def _field_error(model: str, loc: tuple[str, ...], message: str, value: Any) -> ValidationError:
    """A validation error at ``loc`` inside ``model`` (its path joins the caller's)."""
    kind = PydanticCustomError("world_value", "{message}", {"message": message})
    return ValidationError.from_exception_data(
        model, [InitErrorDetails(type=kind, loc=loc, input=value)]
    )


def _positive_speed(x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise ValueError(f"every speed must be a positive number, not {x!r}")
    if not (x > 0 and math.isfinite(x)):
        raise ValueError(f"every speed must be a positive number, not {x}")
    return float(x)


class Noise(_Block):
    """Travel-time noise: each traversal's duration times X, E[X] = 1, CV ``cv``."""

    dist: Literal["uniform", "lognormal"] = Field("uniform", description="X's distribution.")
    cv: float = Field(0.0, ge=0, description="Coefficient of variation of X (0: no noise).")

    @model_validator(mode="after")
    def _uniform_positive(self) -> Noise:
        if self.dist == "uniform" and self.cv > 1 / math.sqrt(3):
            raise ValueError(f"cv: uniform noise needs cv <= 1/sqrt(3) = 0.577, not {self.cv}")
        return self


class Interference(_Block):
    """patrolling_sim's stop-when-close rule (see the module docstring)."""

    distance: float = Field(2.0, ge=0, description="Nearer than this (length units) interferes.")
    stop: float = Field(3.0, gt=0, description="Time units the higher-indexed agent stops.")
    refractory: float = Field(10.0, ge=0, description="Time units before it can stop again.")


class Communication(_Block):
    """The messages that share idleness: delay, loss and range (see the module docstring)."""

    delay: float = Field(0, ge=0, description="Time units from a visit to its message arriving.")
    loss: float = Field(0, ge=0, le=1, description="Probability that a message is lost.")
    hops: int | None = Field(None, ge=0, description="Range in hops (none: unlimited).")
    distance: float | None = Field(
        None,
        ge=0,
        description="Range between the nodes' coordinates, in their unit (metres on the "
        "patrolling_sim maps).",
    )

    @property
    def perfect(self) -> bool:
        """Every message at once, to everyone: the ideal world's sharing."""
        return self.delay == 0 and self.loss == 0 and self.hops is None and self.distance is None


class SpeedDistribution(_Block):
    """Every agent's speed drawn from ``uniform(low, high)`` with the run's generator."""

    dist: Literal["uniform"] = "uniform"
    low: float = Field(gt=0)
    high: float = Field(gt=0)

    @model_validator(mode="after")
    def _ordered(self) -> SpeedDistribution:
        if self.high < self.low:
            raise ValueError(f"high: {self.high} is below low {self.low}")
        return self


#: The named worlds, as the fields they set (``robots`` in metres and seconds).
PROFILES: dict[str, dict[str, Any]] = {
    "ideal": {},
    "noisy": {"noise": {"dist": "uniform", "cv": 0.15 / math.sqrt(3)}},
    "robots": {
        "units": "metres",
        "speeds": 1.0,
        "resolution": 5,
        "dwell": 3.0,
        "interference": {"distance": 2.0, "stop": 3.0, "refractory": 10.0},
        "communication": {"delay": 0.2},
    },
}


class WorldSpec(_Block):
    """A spec's ``world:`` block: a profile's name, or fields over a profile."""

    profile: str = Field("ideal", description="ideal, noisy or robots; fields below override it.")
    units: Literal["map", "metres"] = Field(
        "map",
        description="map: lengths in the map's units; metres: speeds in m/s and distances in "
        "m, converted with the map's scale, times in seconds.",
    )
    speeds: float | list[float] | SpeedDistribution | None = Field(
        None,
        description="One speed, a list (agent i takes item i mod len) or a distribution; "
        "default: the spec's speed.",
    )
    resolution: float = Field(1, gt=0, description="Cycles per time unit.")
    noise: Noise = Field(default_factory=Noise, description="Travel-time noise.")
    dwell: float = Field(0, ge=0, description="Time units an agent waits at each goal.")
    interference: Interference | None = Field(None, description="Stop when close (or none).")
    communication: Communication = Field(
        default_factory=Communication, description="Messages of shared idleness."
    )

    @model_validator(mode="before")
    @classmethod
    def _profile(cls, v: Any) -> Any:
        if v is None:
            v = "ideal"
        if isinstance(v, str):
            v = {"profile": v}
        if not isinstance(v, dict):
            raise ValueError("expected a profile name (ideal, noisy, robots) or a mapping")
        name = v.get("profile", "ideal")
        if name not in PROFILES:
            raise ValueError(f"profile: unknown world {name!r}; choose from {', '.join(PROFILES)}")
        merged = dict(PROFILES[name])
        for key, value in v.items():  # a block given in part keeps the profile's other fields
            old = merged.get(key)
            merged[key] = (
                {**old, **value} if isinstance(old, dict) and isinstance(value, dict) else value
            )
        return merged

    @field_validator("speeds", mode="before")
    @classmethod
    def _speeds(cls, v: Any) -> Any:
        """One error for the shape given: a distribution's field, a list's item, a number."""
        if v is None or isinstance(v, SpeedDistribution):
            return v
        if isinstance(v, dict):
            return SpeedDistribution.model_validate(v)
        if isinstance(v, list):
            if not v:
                raise ValueError("give at least one speed")
            return [_positive_speed(x) for x in v]
        if isinstance(v, int | float) and not isinstance(v, bool):
            return _positive_speed(v)
        raise ValueError(
            "expected a speed, a list of speeds or {dist: uniform, low: ..., high: ...}, "
            f"not {v!r}"
        )

    @model_validator(mode="after")
    def _bounded(self) -> WorldSpec:
        """No duration beyond :data:`MAX_CYCLES` cycles (the kernel allocates by them)."""
        durations: list[tuple[tuple[str, ...], float]] = [(("dwell",), self.dwell)]
        if self.interference is not None:
            f = self.interference
            durations += [(("interference", "stop"), f.stop),
                          (("interference", "refractory"), f.refractory)]  # fmt: skip
        durations.append((("communication", "delay"), self.communication.delay))
        for loc, value in durations:
            cycles = value * self.resolution
            if cycles > MAX_CYCLES:
                raise _field_error(
                    "WorldSpec",
                    loc,
                    f"{value:g} time units at resolution {self.resolution:g} are {cycles:.3g} "
                    f"cycles, beyond the limit of {MAX_CYCLES:.0e}",
                    value,
                )
        return self

    @property
    def ideal(self) -> bool:
        """Whether this is the ideal world exactly (nothing for the kernel to do)."""
        return (
            self.units == "map"
            and self.speeds is None
            and self.resolution == 1
            and self.noise.cv == 0
            and self.dwell == 0
            and self.interference is None
            and self.communication.perfect
        )

    def label(self) -> str:
        """The world as one results column: its profile's name, with the fields it overrides.

        ``ideal``, ``robots``, ``robots{"dwell":0.0}``: equal labels are equal worlds.
        """
        mine = self.model_dump(exclude={"profile"})
        base = WorldSpec(profile=self.profile).model_dump(exclude={"profile"})
        changed = {k: v for k, v in mine.items() if v != base[k]}
        if not changed:
            return self.profile
        return self.profile + json.dumps(changed, sort_keys=True, separators=(",", ":"))


IDEAL = WorldSpec()


def parse_world(value: Any) -> WorldSpec:
    """A world from a spec's value: None, a profile's name, a mapping or a WorldSpec."""
    return value if isinstance(value, WorldSpec) else WorldSpec.model_validate(value)


def world_of(label: str) -> WorldSpec:
    """The world of a :meth:`WorldSpec.label` (a run's ``world`` column)."""
    name, brace, rest = label.partition("{")
    fields = json.loads(brace + rest) if brace else {}
    return WorldSpec.model_validate({"profile": name, **fields})


def nominal_speed(world: WorldSpec, speed: float, scale: float = 1.0) -> float:
    """The speed strategies plan with, in length units per time unit.

    The mean of the ``speeds`` list's items (the whole list's, whichever items the
    agents take), a distribution's ``(low + high) / 2`` or the one speed the world
    gives, else the spec's ``speed``; in ``units: metres`` each is m/s, divided by the
    map's ``scale`` (metres per length unit).
    """
    per_unit = 1.0 / scale if world.units == "metres" else 1.0
    v = world.speeds
    if v is None:
        return float(speed) * per_unit
    if isinstance(v, SpeedDistribution):
        return (v.low + v.high) / 2 * per_unit
    values = v if isinstance(v, list) else [v]
    return float(np.mean(values)) * per_unit


def agent_speeds(world: WorldSpec, n_slots: int, speed: float, rng: np.random.Generator,
                 scale: float = 1.0) -> np.ndarray:  # fmt: skip
    """Every agent slot's speed in length units per time unit (drawn in slot order)."""
    per_unit = 1.0 / scale if world.units == "metres" else 1.0
    v = world.speeds
    if v is None:
        return np.full(n_slots, nominal_speed(world, speed, scale))
    if isinstance(v, SpeedDistribution):
        draws = [v.low + (v.high - v.low) * rng.random() for _ in range(n_slots)]
        return np.array(draws) * per_unit
    values = v if isinstance(v, list) else [v]
    return np.array([values[a % len(values)] for a in range(n_slots)], float) * per_unit


#: The speed of patrolling_sim's robots (``max_vel_x``, 2014-05 onward), m/s: what a
#: world in the map's units takes a robot to walk at, to give its cycles in seconds.
ROBOT_SPEED = 1.0


def seconds_per_cycle(world: WorldSpec, graph: Any, speed: float) -> float:
    """Seconds of a robot of the sources per cycle of ``world`` on ``graph``.

    In ``units: metres`` a time unit is a second. In the map's units a time unit is the
    time to walk the nominal speed's length units, of ``graph.scale`` metres each (1
    when the map gives none), at :data:`ROBOT_SPEED`. A strategy whose source gives a duration in
    seconds takes ``seconds / SECONDS`` cycles.
    """
    if world.units == "metres":
        return 1.0 / world.resolution
    scale = graph.scale if graph.scale is not None else 1.0
    return nominal_speed(world, speed, scale) * scale / ROBOT_SPEED / world.resolution


def travel_cycles(lengths: np.ndarray, speed: float, resolution: float) -> np.ndarray:
    """``max(1, ceil(L · resolution / speed))`` per edge, as the map's travel times."""
    cycles = np.ceil(np.round(lengths * resolution / speed, 9))
    return np.maximum(cycles, 1).astype(np.int64)


def noise_factors(noise: Noise) -> tuple[float, float]:
    """The smallest and largest factor X one traversal's noise can draw (1, 1 without).

    Uniform: ``1 ± sqrt(3)·cv``; lognormal: ``exp(mu ± Z_CLIP·sigma)``, its normal draw
    clipped (:func:`patrol_cli.sim.kernel.noisy`).
    """
    if noise.cv == 0:
        return 1.0, 1.0
    if noise.dist == "uniform":
        a = math.sqrt(3) * noise.cv
        return 1 - a, 1 + a
    sigma = math.sqrt(math.log1p(noise.cv * noise.cv))
    mu = -sigma * sigma / 2
    return math.exp(mu - Z_CLIP * sigma), math.exp(mu + Z_CLIP * sigma)


def to_cycles(time_units: float, resolution: float) -> int:
    """A duration in time units as whole cycles, rounded up (0 stays 0)."""
    return int(math.ceil(round(time_units * resolution, 9)))


class Motion:
    """One run's world as kernel arrays (the world fields of a :class:`KGraph`).

    Args:
        world: The world.
        graph: The map (its lengths, and its ``scale`` for a world in metres).
        weights: ``real`` or ``unit``.
        speed: The spec's speed.
        n_slots: Agent slots (a speed each).
        rng: The run's generator (a speed distribution draws from it, slot by slot).
    """

    def __init__(self, world: WorldSpec, graph: Any, weights: str, speed: float,
                 n_slots: int, rng: np.random.Generator) -> None:  # fmt: skip
        self.world = world
        self.resolution = float(world.resolution)
        if world.ideal:  # the ideal world, from the very same arrays
            self.travel = graph.travel_time(weights, speed)
            self.speeds = np.full(n_slots, float(speed))
            self.agent_travel = self.travel.reshape(1, -1)
            self.motion = IDEAL_MOTION.copy()
            self.motion[SECONDS] = seconds_per_cycle(world, graph, speed)
            self.longest = int(self.travel.max()) if self.travel.size else 1
            self.fastest = self.travel
            return
        scale = graph.scale if graph.scale is not None else 1.0
        nominal = nominal_speed(world, speed, scale)
        lengths = np.full(graph.lengths.size, nominal) if weights == "unit" else graph.lengths
        self.travel = travel_cycles(lengths, nominal, self.resolution)
        self.speeds = agent_speeds(world, n_slots, speed, rng, scale)
        self.agent_travel = np.stack(
            [travel_cycles(lengths, s, self.resolution) for s in self.speeds]
        )
        per_metre = 1.0 / scale if world.units == "metres" else 1.0
        m = np.array(IDEAL_MOTION)
        m[ACTIVE] = 1
        m[RESOLUTION] = self.resolution
        m[SECONDS] = seconds_per_cycle(world, graph, speed)
        xmin, xmax = noise_factors(world.noise)
        if world.noise.cv > 0:
            cv = world.noise.cv
            if world.noise.dist == "uniform":
                m[NOISE], m[NOISE_A] = UNIFORM, math.sqrt(3) * cv
            else:
                sigma = math.sqrt(math.log1p(cv * cv))
                m[NOISE], m[NOISE_A], m[NOISE_B] = LOGNORMAL, -sigma * sigma / 2, sigma
        m[DWELL] = to_cycles(world.dwell, self.resolution)
        if world.interference is not None:
            f = world.interference
            m[STOP] = to_cycles(f.stop, self.resolution)
            m[REFRACTORY] = to_cycles(f.refractory, self.resolution)
            m[NEAR] = to_cycles(f.distance * per_metre / nominal, self.resolution)
        c = world.communication
        if not c.perfect:
            m[COMM], m[DELAY], m[LOSS] = 1, to_cycles(c.delay, self.resolution), c.loss
            self.reach = reach(graph, c.hops, c.distance)
            # Visits in flight: at most r a cycle, for DELAY + 1 cycles.
            need = n_slots * (int(m[DELAY]) + 1) + 1 if m[DELAY] > 0 else 1
            self.mail_capacity = 1 << max(0, (need - 1).bit_length())
        self.motion = m
        worst = int(self.agent_travel.max()) if self.agent_travel.size else 1
        self.longest = int(math.floor(worst * xmax + 0.5)) + int(m[DWELL]) + int(m[STOP]) + 1
        # The fewest cycles an action along each edge can take: the fastest agent, the
        # noise's smallest factor, the dwell (what a lower bound on idleness may assume).
        quickest = self.agent_travel.min(axis=0) if self.agent_travel.size else self.travel
        self.fastest = np.maximum(1, np.floor(quickest * xmin + 0.5)).astype(np.int64) + int(
            m[DWELL]
        )

    #: ``bool[n, n]``: who hears whom (``[1, 1]``: everyone everyone).
    reach: np.ndarray = np.ones((1, 1), np.bool_)
    #: The mailbox's size (a power of 2; 1 without a delay).
    mail_capacity: int = 1

    @property
    def communicates(self) -> bool:
        """Whether agents share idleness by messages (each with a belief of its own)."""
        return bool(self.motion[COMM])

    def kgraph(self, graph: Any) -> KGraph:
        """The map's kernel graph in this world."""
        return kgraph(
            graph.offsets, graph.neighbors, self.travel, self.agent_travel, self.motion,
            self.longest, self.reach,
        )  # fmt: skip

    def prepare_state(self, sim: SimState, n_nodes: int, rng: np.random.Generator) -> SimState:
        """``sim`` with this world's generators and, when agents communicate, their mail."""
        sim.noise_rng[:] = self.noise_row(rng)
        if not self.communicates:
            return sim
        sim = with_mail(sim, n_nodes, self.mail_capacity)
        if self.motion[LOSS] > 0:
            to_row(np.random.Generator(np.random.PCG64(child_seed(rng, COMM_KEY))), sim.comm_rng)
        return sim

    def noise_row(self, rng: np.random.Generator) -> np.ndarray:
        """The noise generator's state row (zeros when the world has no noise)."""
        row = np.zeros(STATE, np.uint64)
        if self.motion[NOISE] != NO_NOISE:
            to_row(np.random.Generator(np.random.PCG64(child_seed(rng, NOISE_KEY))), row)
        return row


#: The spawn keys that mark the world's generators among a run's seeds.
NOISE_KEY = 0x6E6F697365  # "noise"
COMM_KEY = 0x6C6F7373  # "loss"


def child_seed(rng: np.random.Generator, key: int) -> np.random.SeedSequence:
    """The seed of one of the world's generators: a child of the run's seed, keyed apart.

    ``SeedSequence(entropy, spawn_key=(*key, KEY))`` of the run's seed sequence: no
    draw from the run's generator and no ``spawn`` (whose children a fresh evaluation
    uses), so the stream is the same however the run was started.
    """
    seq = getattr(rng.bit_generator, "seed_seq", None)
    if not isinstance(seq, np.random.SeedSequence):
        raise PatrolError("world: travel-time noise and message loss need a seeded generator")
    return np.random.SeedSequence(
        seq.entropy, spawn_key=(*seq.spawn_key, key), pool_size=seq.pool_size
    )


def reach(graph: Any, hops: int | None, distance: float | None) -> np.ndarray:
    """``bool[n, n]``: node pairs within ``hops`` edges (either way) and ``distance``.

    ``distance`` is between the nodes' coordinates, in their unit (metres on the
    patrolling_sim maps); ``[1, 1]`` of True when neither limits anything.
    """
    n = graph.n_nodes
    ok = np.ones((n, n), np.bool_)
    if hops is not None:
        adj: list[set[int]] = [set() for _ in range(n)]
        for u in range(n):
            for w in graph.neighbors[graph.offsets[u] : graph.offsets[u + 1]]:
                adj[u].add(int(w))
                adj[int(w)].add(u)
        for u in range(n):
            seen = {u}
            frontier = {u}
            for _ in range(hops):
                frontier = {w for x in frontier for w in adj[x]} - seen
                seen |= frontier
            row = np.zeros(n, np.bool_)
            row[list(seen)] = True
            ok[u] &= row
    if distance is not None:
        if graph.coords is None:
            raise PatrolError(
                f"world.communication.distance: map {graph.name} has no coordinates; use hops"
            )
        d = np.linalg.norm(graph.coords[:, None, :] - graph.coords[None, :, :], axis=2)
        ok &= d <= distance + 1e-9
    return ok if not ok.all() else np.ones((1, 1), np.bool_)


# -- the plain-Python twins of the kernel's departure (patrol_cli.sim.kernel) -------------


def noisy_py(base: int, kind: int, p1: float, p2: float, row: np.ndarray) -> int:
    """Twin of :func:`patrol_cli.sim.kernel.noisy`."""
    if kind == UNIFORM:
        x = 1.0 + p1 * (2.0 * random_py(row) - 1.0)
    else:
        u1 = random_py(row)
        u2 = random_py(row)
        z = math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)
        z = min(max(z, -Z_CLIP), Z_CLIP)
        x = math.exp(p1 + p2 * z)
    return max(1, int(math.floor(base * x + 0.5)))


def near_py(sim: Any, a: int, u: int, t: int, near: int, dwell: int) -> bool:
    """Twin of :func:`patrol_cli.sim.kernel.interferes`."""
    for b in range(a):
        if sim.arrive_at[b] >= PARKED:
            continue
        if sim.position[b] == u and t >= sim.arrive_at[b] - dwell - near:
            return True
        if sim.origin[b] == u and t <= sim.leave_at[b] + near:
            return True
    return False


def send_py(g: Any, sim: Any, a: int, v: int, t: int) -> None:
    """Twin of :func:`patrol_cli.sim.kernel.send`."""
    w = g.motion
    delay, loss = int(w[DELAY]), float(w[LOSS])
    ranged = g.reach.shape[0] > 1
    to = []
    for b in range(sim.arrive_at.size):
        if b == a or sim.arrive_at[b] >= PARKED:
            continue
        if ranged:
            at = sim.position[b] if sim.arrive_at[b] - int(w[DWELL]) <= t else sim.origin[b]
            if not g.reach[v, at]:
                continue
        if loss > 0.0 and random_py(sim.comm_rng) < loss:
            continue
        to.append(b)
    if delay == 0:
        for b in to:
            sim.belief[b, v] = max(int(sim.belief[b, v]), t)
        return
    i = int(sim.mail_ends[1])
    row = [t + delay, v, t] + [0] * (sim.mail.shape[1] - 3)
    for b in to:
        row[3 + b // 64] |= 1 << (b % 64)
    sim.mail[i] = np.array([x - (1 << 64) if x >= 1 << 63 else x for x in row], np.int64)
    sim.mail_ends[1] = (i + 1) % sim.mail.shape[0]


def deliver_py(sim: Any, t: int) -> None:
    """Twin of :func:`patrol_cli.sim.kernel.deliver`."""
    q = sim.mail.shape[0]
    i = int(sim.mail_ends[0])
    while i != sim.mail_ends[1] and sim.mail[i, 0] <= t:
        v, tv = int(sim.mail[i, 1]), int(sim.mail[i, 2])
        for b in range(sim.belief.shape[0]):
            if (int(sim.mail[i, 3 + b // 64]) >> (b % 64)) & 1:
                sim.belief[b, v] = max(int(sim.belief[b, v]), tv)
        i = (i + 1) % q
    sim.mail_ends[0] = i


def swap_belief_py(sim: Any, a: int) -> None:
    """Twin of :func:`patrol_cli.sim.kernel.swap_belief`."""
    row = sim.belief[a].copy()
    sim.belief[a] = sim.last_visit
    sim.last_visit[:] = row


def leave_py(g: Any, sim: Any, a: int, k: int, t: int) -> tuple[int, int]:
    """Twin of :func:`patrol_cli.sim.kernel.leave`: ``(leave cycle, arrival cycle)``."""
    w = g.motion
    if w[ACTIVE] == 0:
        return t, t + int(g.travel[k])
    start = t
    near = int(w[NEAR])
    if near >= 0 and t >= sim.calm_until[a] and near_py(sim, a, int(sim.position[a]), t, near,
                                                        int(w[DWELL])):  # fmt: skip
        start += int(w[STOP])
        sim.calm_until[a] = t + int(w[REFRACTORY])
    d = int(g.agent_travel[a, k])
    if w[NOISE] != NO_NOISE:
        d = noisy_py(d, int(w[NOISE]), float(w[NOISE_A]), float(w[NOISE_B]), sim.noise_rng)
    sim.leave_at[a] = start
    return start, start + d + int(w[DWELL])
