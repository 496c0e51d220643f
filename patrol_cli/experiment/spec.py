"""Validated YAML experiment specs.

A spec names maps, weights, strategies (by name or with parameters), populations,
seeds and the phases' lengths. Every field is documented; an unknown key, a wrong
type or a bad value is a :class:`~patrol_cli.errors.SpecError` naming the file and
the field path, listing valid choices where there are some.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, get_args, get_origin

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from patrol_cli.errors import PatrolError, SpecError, did_you_mean
from patrol_cli.maps.loading import beside, check_map_name, is_file_reference
from patrol_cli.sim.world import WorldSpec
from patrol_cli.strategies.learners import LearningSchedule


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class EvalSpec(_Model):
    """The measured evaluation phase."""

    cycles: int = Field(23_000, gt=0, description="Measured cycles (the paper: 23,000).")
    warmup: int = Field(0, ge=0, description="Unmeasured cycles run first.")
    start: Literal["continue", "fresh"] = Field(
        "continue",
        description="Learners only. continue: evaluate from where training ended (positions, "
        "idleness, announcements); with --policy there is no training state, so it starts "
        "from the spec's start rule with the run's own generator, idleness 0. fresh: from new "
        "start positions drawn by the spec's start rule, every node's idleness 0, the trained "
        "Q-tables, with the evaluation's own generator (a child of the run's seed), so a "
        "trained run and --policy give the same numbers.",
    )

    learning: bool = Field(
        False,
        description="Learners only: keep learning (Q updates, exploration) during evaluation; "
        "the paper evaluates frozen greedy policies (false).",
    )
    epsilon: float | None = Field(
        None,
        ge=0,
        le=1,
        description="Learners only, with learning: true: exploration during evaluation "
        "(default: the learning block's epsilon).",
    )
    series: bool = Field(
        False,
        description="Write series.csv (windowed idleness every series_every cycles); always "
        "on when the spec has events.",
    )
    series_every: int = Field(100, gt=0, description="Cycles per series.csv window.")
    steady_windows: int = Field(
        10,
        gt=0,
        description="Series windows whose mean is a steady state (before / after an event).",
    )


class AddAgentsSpec(_Model):
    """``add_agents: {count: k, nodes: [...]}``: where the new agents start."""

    count: int = Field(gt=0, description="How many agents join.")
    nodes: list[str] | None = Field(
        None, description="Their start nodes (one per agent); default: drawn uniformly."
    )

    @field_validator("nodes", mode="before")
    @classmethod
    def _ids(cls, v: Any) -> Any:
        return [str(x) for x in v] if isinstance(v, list) else v


class EventSpec(_Model):
    """One scheduled change (rules in patrol_cli/sim/semantics.py)."""

    at: int = Field(ge=0, description="Cycles after the phase's origin (eval: after warm-up).")
    phase: Literal["train", "eval"] = Field("eval", description="train or eval.")
    block_edge: list[str] | None = Field(None, description="[u, v]: the edge becomes unavailable.")
    open_edge: list[str] | None = Field(None, description="[u, v]: the edge is available again.")
    priority: dict[str, float] | None = Field(None, description="{node: value}: new priorities.")
    remove_agents: int | list[int] | None = Field(
        None, description="k (drawn with the run's generator) or a list of agent ids."
    )
    add_agents: int | AddAgentsSpec | None = Field(
        None, description="k (at random nodes) or {count: k, nodes: [...]}."
    )

    @field_validator("block_edge", "open_edge", mode="before")
    @classmethod
    def _edge(cls, v: Any) -> Any:
        if v is None:
            return v
        if not (isinstance(v, list) and len(v) == 2):
            raise ValueError("expected an edge [u, v]")
        return [str(x) for x in v]

    @field_validator("priority", mode="before")
    @classmethod
    def _nodes(cls, v: Any) -> Any:
        return {str(k): x for k, x in v.items()} if isinstance(v, dict) else v

    @model_validator(mode="after")
    def _one_kind(self) -> EventSpec:
        from patrol_cli.sim.events import KINDS

        given = [k for k in KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"an event has exactly one of: {', '.join(KINDS)}")
        if isinstance(self.remove_agents, int) and self.remove_agents < 1:
            raise ValueError("remove_agents: must be >= 1")
        if isinstance(self.add_agents, int) and self.add_agents < 1:
            raise ValueError("add_agents: must be >= 1")
        if self.priority is not None:
            for node, value in self.priority.items():
                if not value > 0:
                    raise ValueError(f"priority.{node}: must be > 0, got {value!r}")
        return self

    @property
    def kind(self) -> str:
        """The event's kind."""
        from patrol_cli.sim.events import KINDS

        return next(k for k in KINDS if getattr(self, k) is not None)


class TrainSpec(_Model):
    """The training phase of learning strategies (ignored by the others)."""

    cycles: int = Field(6_000_000, ge=0, description="Training cycles (the paper: 6 million).")
    log_every: int = Field(100_000, gt=0, description="Cycles per learning-curve point.")
    checkpoint_every: int = Field(
        1_000_000, gt=0, description="Cycles between checkpoints (and at the end)."
    )
    keep_checkpoints: bool = Field(
        False,
        description="Keep checkpoint.npz after the run completes (default: removed; the "
        "policy and metrics stay). Checkpoints always exist while a run trains, for --resume.",
    )
    policy: Literal["ranks", "tables"] = Field(
        "ranks",
        description="What policy.npz keeps: ranks (each action's rank among its state's "
        "actions, and the visit counts: a greedy evaluation reads nothing else, and gives "
        "the same numbers from it; about a fifth of the bytes) or tables (the Q-tables too, "
        "which learning on from the policy, eval: {learning: true} with --policy, needs).",
    )


class LearningSpec(LearningSchedule):
    """Q-learning schedule (Table 1 of Santana et al. 2004); the learners' own model."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class StrategySpec(_Model):
    """A strategy and its parameters (``{name: hc, w_d: 0.5}``)."""

    model_config = ConfigDict(extra="allow")

    name: str = Field(description="Registry name (patrol strategies lists them).")
    seeds: list[int] | None = Field(None, description="Seeds for this strategy only.")

    @property
    def params(self) -> dict[str, Any]:
        """The strategy's own parameters (everything but name and seeds)."""
        return dict(self.model_extra or {})

    @property
    def label(self) -> str:
        """``name`` or ``name[k=v,...]``."""
        return self.name + (f"[{format_params(self.params)}]" if self.params else "")


def format_params(params: dict[str, Any]) -> str:
    """``k=v,k=v`` in key order: the ``params`` column of the results."""
    return ",".join(f"{k}={params[k]}" for k in sorted(params))


class Spec(_Model):
    """An experiment: every map x weights x strategy x agents x seed."""

    name: str = Field(description="Experiment name; default output is results/<name>.")
    description: str = Field("", description="One line about the experiment.")
    maps: list[str] = Field(
        min_length=1,
        description="Map names, file paths (relative ones from the spec's folder) or generators "
        "(ring:N).",
    )
    weights: list[Literal["real", "unit"]] = Field(
        ["real"], description="real: travel time from lengths; unit: every edge one cycle."
    )
    speed: float = Field(1.0, gt=0, description="Length units walked per cycle.")
    strategies: list[StrategySpec] = Field(min_length=1, description="Strategies to run.")
    agents: list[int] = Field(min_length=1, description="Population sizes.")
    seeds: list[int] = Field([0], min_length=1, description="Seed indices of each run.")
    base_seed: int = Field(0, ge=0, description="Base of every run's derived seed.")
    start: Literal["random", "same"] | list[str] = Field(
        "random", description="random: distinct nodes; same: one node; or a list of node ids."
    )
    skip_crowded: bool = Field(
        False,
        description="Skip (map, agents) pairs with more agents than nodes (start: random) "
        "instead of failing; for one spec over maps of many sizes (the leaderboard).",
    )
    eval: EvalSpec = Field(default_factory=EvalSpec, description="Evaluation phase.")
    train: TrainSpec = Field(default_factory=TrainSpec, description="Training phase (learners).")
    learning: LearningSpec = Field(default_factory=LearningSpec, description="Q-learning schedule.")
    sweep: dict[str, list[Any]] = Field(
        default_factory=dict,
        description="Learning parameters to sweep for learners, e.g. {gamma: [0.8, 0.9]}.",
    )
    output: str | None = Field(None, description="Output directory (default results/<name>).")
    events: list[EventSpec] = Field(
        default_factory=list,
        description="Scheduled changes: blocked / reopened edges, priorities, agents removed "
        "and added.",
    )
    allow_disconnect: bool = Field(
        False, description="Blocked edges may disconnect the graph (each node keeps an edge)."
    )
    world: WorldSpec = Field(
        default_factory=WorldSpec,
        description="The world agents move in: a profile (ideal, noisy, robots) or its fields "
        "(units, speeds, resolution, noise, dwell, interference, communication).",
    )

    @field_validator("sweep")
    @classmethod
    def _learning_fields(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for key, values in v.items():
            if key not in LearningSpec.model_fields and key != "reward":
                raise ValueError(
                    f"sweep.{key}: not a learning parameter; choose from: "
                    f"{', '.join([*LearningSpec.model_fields, 'reward'])}"
                )
            if not values:
                raise ValueError(f"sweep.{key}: give at least one value")
        return v

    @field_validator("start", mode="before")
    @classmethod
    def _start_ids(cls, v: Any) -> Any:
        # Node ids are strings in maps; users write them as integers ([0, 5]).
        if isinstance(v, str):
            if v not in ("random", "same"):
                raise ValueError(f"expected random, same or a list of node ids, got {v!r}")
            return v
        if isinstance(v, list) and all(
            isinstance(x, str | int) and not isinstance(x, bool) for x in v
        ):
            return [str(x) for x in v]
        raise ValueError("expected random, same or a list of node ids, e.g. [0, 5]")

    @field_validator("weights", mode="before")
    @classmethod
    def _one_or_many(cls, v: Any) -> Any:
        return [v] if isinstance(v, str) else v

    @field_validator("strategies", mode="before")
    @classmethod
    def _names_or_mappings(cls, v: Any) -> Any:
        if isinstance(v, list):
            return [{"name": s} if isinstance(s, str) else s for s in v]
        return v

    @field_validator("agents")
    @classmethod
    def _positive(cls, v: list[int]) -> list[int]:
        if any(a < 1 for a in v):
            raise ValueError("every population size must be >= 1")
        return v

    @model_validator(mode="after")
    def _known_strategies(self) -> Spec:
        from patrol_cli import strategies as registry

        for i, s in enumerate(self.strategies):
            try:
                strategy = registry.get(s.name)  # built-in, import path or plugin
            except PatrolError as e:
                raise ValueError(f"strategies.{i}.name: {e}") from None
            try:
                # Merged as every run merges them: options combine with the learning block.
                strategy.make_params(s.params, self.learning.model_dump())
            except ValidationError as e:
                raise ValueError(
                    f"strategies.{i} ({s.name}): {_first_error(e, strategy.params)}"
                ) from None
            except PatrolError as e:
                raise ValueError(f"strategies.{i} ({s.name}): {e}") from None
        return self

    @model_validator(mode="after")
    def _known_maps(self) -> Spec:
        for i, name in enumerate(self.maps):
            try:
                check_map_name(name)
            except PatrolError as e:
                raise ValueError(f"maps.{i}: {e}") from None
        return self

    @model_validator(mode="after")
    def _events_in_phase(self) -> Spec:
        from patrol_cli import strategies as registry

        for i, e in enumerate(self.events):
            cycles = self.eval.cycles if e.phase == "eval" else self.train.cycles
            if e.at >= cycles:
                raise ValueError(
                    f"events.{i}.at: {e.at} is past the {e.phase} phase ({cycles} cycles)"
                )
            if e.kind == "priority":
                continue
            for s in self.strategies:
                strategy = registry.get(s.name)
                if strategy.on_change is None:
                    raise ValueError(
                        f"events.{i}: strategy {s.name!r} does not support {e.kind} events"
                    )
        return self

    #: The folder of the spec's file (absolute), where its relative map files lie;
    #: None for a spec given as a mapping (its map files are read from the working directory).
    _folder: Path | None = PrivateAttr(default=None)

    def output_dir(self) -> Path:
        """Where results go."""
        return Path(self.output) if self.output else Path("results") / self.name

    def map_file(self, name: str) -> str:
        """Where the map file ``name`` (as the spec writes it) lies; ``""`` for any other map.

        A relative path is taken from the spec's folder, wherever patrol runs from; the
        run still names the map as the spec wrote it, so its id and seed do not depend
        on the working directory.
        """
        if self._folder is None or not is_file_reference(name) or Path(name).is_absolute():
            return ""
        return beside(name, self._folder)


def _first_error(e: ValidationError, model: type[BaseModel]) -> str:
    """One line for the first error of validating ``model`` (a strategy's parameters)."""
    err = _reported(e)
    loc = ".".join(str(x) for x in err["loc"])
    msg = err["msg"]
    if err.get("type") == "extra_forbidden":
        msg = _unknown_field(err["loc"], model)
    return f"{loc}: {msg}" if loc else msg


def _reported(e: ValidationError) -> Any:
    """The first unknown field's error, else the first error.

    A misspelt field is also a missing one: the spelling is the error to name.
    """
    errors = e.errors()
    return next((err for err in errors if err.get("type") == "extra_forbidden"), errors[0])


def parse_spec(data: Any, source: str = "<spec>") -> Spec:
    """Validate a spec mapping; errors name ``source`` and the field path."""
    if not isinstance(data, dict):
        raise SpecError(f"{source}: a spec must be a YAML mapping of fields")
    try:
        return Spec.model_validate(data)
    except ValidationError as e:
        raise SpecError(f"{source}: {_describe(e)}") from None
    except PatrolError as e:
        raise SpecError(f"{source}: {e}") from None


def _describe(e: ValidationError, model: type[BaseModel] | None = None) -> str:
    """One line for ``e``; ``model``: the one validated (default :class:`Spec`)."""
    err = _reported(e)
    loc = ".".join(str(x) for x in err["loc"])
    kind = err.get("type", "")
    if kind == "extra_forbidden":
        return f"{loc}: {_unknown_field(err['loc'], model)}"
    if kind == "literal_error":
        return f"{loc}: {err['msg']}"
    msg = err["msg"].removeprefix("Value error, ")
    return f"{loc}: {msg}" if loc else msg


def _unknown_field(loc: tuple, model: type[BaseModel] | None = None) -> str:
    """``unknown field; did you mean 'x'? valid fields here: ...`` for the field at ``loc``."""
    valid = _valid_fields(loc, model)
    hint = did_you_mean(str(loc[-1]), valid)
    return f"unknown field; {hint}valid fields here: {', '.join(valid)}"


def _valid_fields(loc: tuple, model: type[BaseModel] | None = None) -> list[str]:
    model = Spec if model is None else model
    for part in loc[:-1]:
        field = model.model_fields.get(str(part))
        ann = getattr(field, "annotation", None) if field else None
        if get_origin(ann) is list:  # events.0.<field>: the list's item model
            ann = get_args(ann)[0]
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            model = ann
    return [f.alias or name for name, f in model.model_fields.items()]


class _Events(_Model):
    events: list[EventSpec]


def parse_events(events: Any) -> list[EventSpec]:
    """Validate an ``events:`` list given outside a spec (the environment's).

    Errors are a spec's one line, the field path from ``events`` on
    (``events.0.block_edge: expected an edge [u, v]``).
    """
    try:
        return _Events.model_validate({"events": events}).events
    except ValidationError as e:
        raise SpecError(_describe(e, _Events)) from None


def read_yaml(path: str | Path) -> Any:
    """A spec file's YAML, unvalidated; one-line SpecError when unreadable or not YAML."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise SpecError(f"{path}: cannot read spec ({e.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise SpecError(f"{path}: not valid YAML{where}") from None


def load_spec(path: str | Path) -> Spec:
    """Read and validate a YAML spec file."""
    path = Path(path)
    data = read_yaml(path)
    spec = parse_spec(data, str(path))
    spec._folder = path.parent.resolve()
    return spec


#: The command-line option that overrides each spec field.
OVERRIDE_OPTIONS = {"seeds": "--seeds", "agents": "--agents"}


def with_overrides(spec: Spec, **values: list[int] | None) -> Spec:
    """``spec`` with command-line values for some of its fields, validated as the spec is.

    Args:
        spec: A validated spec.
        **values: New values by field name (``seeds``, ``agents``); None keeps the spec's.

    Raises:
        SpecError: A value the spec's model refuses: one line naming the option
            (``--agents 0: every population size must be >= 1``).
    """
    given = {k: v for k, v in values.items() if v is not None}
    if not given:
        return spec
    try:
        new = Spec.model_validate({**spec.model_dump(), **given})
        new._folder = spec._folder
        return new
    except ValidationError as e:
        err = e.errors()[0]
        field = str(err["loc"][0]) if err["loc"] else ""
        msg = err["msg"].removeprefix("Value error, ")
        if field in given:
            option = OVERRIDE_OPTIONS.get(field, f"--{field}")
            value = ",".join(str(x) for x in given[field])
            raise SpecError(f"{option} {value}: {msg}") from None
        raise SpecError(_describe(e)) from None
