"""The strategy contract shared by the compiled loop, the reference loop and everything above.

A strategy is a :class:`Strategy` record: a validated parameter model, a
``prepare`` that builds the strategy's own state (a NamedTuple of arrays, handed
to the kernel as ``ss``), the compiled hooks ``decide`` / ``on_visit`` (see
:mod:`patrol_cli.sim.kernel`) and their plain-Python twins for the reference loop.
A new strategy is one module defining ``STRATEGY`` plus one line in
:mod:`patrol_cli.strategies`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict

from patrol_cli.errors import PatrolError
from patrol_cli.maps.graph import Graph
from patrol_cli.sim.kernel import noop_visit
from patrol_cli.sim.state import KGraph, SimState


class NoParams(BaseModel):
    """A strategy without parameters."""

    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True)
class Setup:
    """What ``prepare`` gets to build a strategy's state for one run."""

    graph: Graph
    g: KGraph
    sim: SimState
    params: Any  # the strategy's own parameter model (an instance of Strategy.params)
    rng: np.random.Generator
    active_agents: int | None = None

    @property
    def n_agents(self) -> int:
        """Agent slots: the population, plus the slots of agents added later by events."""
        return int(self.sim.position.size)

    @property
    def n_active(self) -> int:
        """Agents patrolling from the start (the first ``n_active`` slots)."""
        return self.n_agents if self.active_agents is None else int(self.active_agents)


@dataclass(frozen=True)
class Change:
    """What a strategy's ``on_change`` hook gets after an event.

    Attributes:
        graph: The map.
        g: The open graph now (CSR of the edges not blocked), what reactive strategies
            decide on.
        g_full: The map's CSR (the learners decide on it and mask blocked actions).
        sim: The simulator state.
        ss: The strategy's state.
        params: The strategy's parameters.
        rng: The run's generator.
        kind: The event's kind (``block_edge``, ``open_edge``, ``priority``,
            ``remove_agents``, ``add_agents``).
        agents: The agents removed or added.
        active: ``bool[slots]``: the agents patrolling now.
        edge_open: ``bool[m]``: the map's CSR edges open now.
        priority: ``float64[n]``: the node priorities now.
        csr_index: ``int64[m_open]``: the map's CSR index of each edge of ``g``.
    """

    graph: Graph
    g: KGraph
    g_full: KGraph
    sim: SimState
    ss: tuple
    params: Any  # the strategy's own parameter model
    rng: np.random.Generator
    kind: str
    agents: tuple[int, ...]
    active: np.ndarray
    edge_open: np.ndarray
    priority: np.ndarray
    csr_index: np.ndarray


def _noop_visit_py(g, sim, ss, agent, node, phi, t) -> None:
    return None


@dataclass(frozen=True)
class Learning:
    """What a strategy that learns before it is evaluated does with its state ``ss``.

    The training phase (:mod:`patrol_cli.experiment.training`) owns what every learner
    shares: the windows of the learning curve, checkpoints of the whole run state,
    resume and the files. It asks these hooks for what only the strategy knows.

    Attributes:
        set_mode: ``set_mode(ss, learning, epsilon)``: learning on (training, or an
            evaluation that learns on) or off (greedy evaluation); ``epsilon`` is the
            exploration from now on (None: unchanged).
        table: ``table(ss) -> list[int]``: the shape of what is learnt, which
            identifies a checkpoint or a saved policy as this run's.
        messages: ``messages(ss) -> int``: the announcements heard so far.
        copy_tables: ``copy_tables(src, dst)``: ``dst`` knows what ``src`` has learnt
            (a fresh evaluation start); PatrolError when their shapes differ.
        policy_members: ``policy_members(ss, kind) -> {name: member}``: what the saved
            policy holds (:mod:`patrol_cli.sparse_npz` members), of the kind
            ``train.policy`` names; PatrolError for a kind it does not write.
        load_policy: ``load_policy(ss, npz, path, learn)``: put the policy read from the
            open file ``npz`` (at ``path``, for messages) into ``ss``; ``learn``: the
            evaluation learns on. DamagedFileError when the file does not fit.
    """

    set_mode: Callable[[Any, bool, float | None], None]
    table: Callable[[Any], list[int]]
    messages: Callable[[Any], int]
    copy_tables: Callable[[Any, Any], None]
    policy_members: Callable[[Any, str], dict]
    load_policy: Callable[[Any, Any, Any, bool], None]


@dataclass(frozen=True)
class SquareTables:
    """A strategy's ``memory``: ``count`` n x n tables of 8-byte entries.

    :func:`patrol_cli.strategies.paths.all_pairs` gives two (distances, first edges).
    """

    count: int
    what: str = "all-pairs shortest-path tables"

    def __call__(self, nodes: int, edges: int, agents: int) -> tuple[int, str]:
        """``(8 · count · n², why)``."""
        return 8 * self.count * nodes * nodes, f"{self.what}: {self.count} x 8 bytes x n²"


@dataclass(frozen=True)
class Strategy:
    """One registered strategy.

    Attributes:
        name: Registry name (``cr``, ``hc``, ``gbla`` ...).
        summary: One line for ``--help`` and tables.
        params: Pydantic model of the strategy's parameters, with documented defaults.
        prepare: Builds the strategy state ``ss`` for a run (may also adjust the
            start state, e.g. Single Cycle's placement).
        decide: Compiled ``decide(g, sim, ss, rng, agent, t) -> k``.
        decide_py: Plain-Python twin for the reference loop.
        on_visit: Compiled ``on_visit(g, sim, ss, agent, node, phi, t)``.
        on_visit_py: Plain-Python twin.
        learner: True for strategies with a training phase (set when ``learning`` is
            given; training needs ``learning``).
        extra: Per-run figures the strategy reports (from ``ss``), e.g. the SC tour.
        presets: Named parameter sets (``{name: hc, preset: machado2002}`` in a spec),
            each a mapping of parameter values; see :meth:`resolve_params`.
        run_segment: Optional compiled ``run_segment(g, sim, ss, rng, acc, t_end,
            measure_from, nacc)``: :func:`patrol_cli.sim.kernel.event_loop` with this
            strategy's hooks inlined (for hooks too large for LLVM to inline; same
            results as ``kernel.run_segment(on_visit, decide, ...)``, tested).
        on_change: ``on_change(change) -> ss`` after every event: re-plan on
            the open graph, release removed agents, set up added ones. None: the strategy
            supports ``priority`` events only.
        masks_edges: True when ``decide`` runs on the map's CSR and skips blocked edges
            itself (the learners: their state layout must not change); otherwise it runs
            on the open graph.
        priorities: How the strategy uses node priorities (``patrol strategies``).
        messages: What its agents tell each other: ``idleness`` (the shared last visits,
            which a world's communication delays, loses and limits: each agent then
            decides on its own belief), ``intentions``, ``bids``, ``plans``, ``targets``
            (exchanged perfectly in every world); ``()`` for a strategy whose agents
            share nothing, which communication cannot change (tested).
        learning: What the strategy trains and saves (:class:`Learning`); None for a
            strategy that does not learn.
        memory: ``memory(nodes, edges, agents) -> (bytes, why)``: what the strategy's
            own tables take on a map beyond the simulator's state (e.g.
            :class:`SquareTables`), so a run that cannot fit is refused before it
            starts; None when they grow at most linearly with the map.
    """

    name: str
    summary: str
    params: type[BaseModel]
    prepare: Callable[[Setup], Any]
    decide: Any
    decide_py: Callable
    on_visit: Any = noop_visit
    on_visit_py: Callable = _noop_visit_py
    learner: bool = False
    extra: Callable[[Any], dict] | None = None
    presets: dict[str, dict[str, Any]] = field(default_factory=dict)
    run_segment: Any = None
    on_change: Callable[[Change], Any] | None = None
    masks_edges: bool = False
    priorities: str = "ignored (no published priority-aware form found)"
    messages: tuple[str, ...] = ("idleness",)
    learning: Learning | None = None
    memory: Callable[[int, int, int], tuple[int, str]] | None = None

    def __post_init__(self) -> None:
        if self.learning is not None:
            object.__setattr__(self, "learner", True)

    def resolve_params(self, values: dict | None = None) -> dict[str, Any]:
        """Expand a ``preset`` key: the preset's values, then the other values over them.

        Explicit parameters (and a spec's ``sweep:`` values) override the preset's.
        """
        values = dict(values or {})
        name = values.pop("preset", None)
        if name is None:
            return values
        if name not in self.presets:
            known = ", ".join(self.presets) if self.presets else "none"
            raise PatrolError(
                f"preset: unknown preset {name!r} of {self.name}; choose one of: {known}"
            )
        return {**self.presets[name], **values}

    def make_params(self, values: dict | None = None, learning: dict | None = None) -> BaseModel:
        """The strategy's validated parameters: the one place they are merged.

        A learner's parameters are the spec's ``learning:`` block, under the preset's
        values, under the strategy's own (and a sweep's); other strategies ignore
        ``learning``. Raises pydantic's ``ValidationError`` on a bad value.
        """
        resolved = self.resolve_params(values)
        if self.learner and learning:
            resolved = {**learning, **resolved}
        return self.params(**resolved)


def keep_state(change: Change) -> tuple:
    """``on_change`` of a reactive strategy: it reads the open graph as it is, keeps its state."""
    return change.ss
