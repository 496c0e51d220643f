"""A PettingZoo ``ParallelEnv`` over the simulator core (needs the ``marl`` extra).

No second simulator: the environment holds the core's own arrays
(:mod:`patrol_cli.sim.state`) and steps them with :mod:`patrol_cli.sim.stepping`,
the compiled loop cut open at its decision points. Driven by a project strategy
(:func:`patrol_cli.env.policies.policy`) it reproduces ``patrol eval`` exactly.
Each step is one compiled call (:func:`patrol_cli.sim.stepping.env_step`) that
moves the deciders, runs the next arrival cycle and writes every agent's
observation, mask, reward and info into arrays; Python only wraps them in
PettingZoo's dicts. :func:`patrol_cli.env.vector_env` steps many patrols in one
call (:mod:`patrol_cli.env.vector`). Scheduled events (``events=[...]``) are
applied between a step's departures and its next arrival cycle by the
simulator's own :class:`patrol_cli.sim.simulation.World`.

>>> from patrol_cli.env import parallel_env
>>> env = parallel_env(map="ring:6", agents=2, observation="bbla", max_cycles=50)
>>> observations, infos = env.reset(seed=0)
>>> sorted(observations) == env.possible_agents
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from numba import njit
from pettingzoo import ParallelEnv

from patrol_cli.env.options import (
    BACKENDS,
    Backend,
    EnvOptions,
    IllegalAction,
    Observation,
    OptionsView,
    Reward,
    check_choice,
)
from patrol_cli.errors import PatrolError
from patrol_cli.maps import Graph, load_map
from patrol_cli.maps.graph import Weights
from patrol_cli.sim import pcg64, stepping
from patrol_cli.sim.events import PARKED, Event, added_agents, check_events, events_of
from patrol_cli.sim.kernel import close_window, noop_visit
from patrol_cli.sim.metrics import Metrics, WeightedSums, window_metrics
from patrol_cli.sim.simulation import World, need_hook
from patrol_cli.sim.state import KGraph, copy_tuple, new_acc, new_state
from patrol_cli.sim.state import start_nodes as draw_start_nodes
from patrol_cli.sim.strategy import Setup, Strategy
from patrol_cli.sim.world import Motion, SpeedDistribution

_NO_STRATEGY_STATE = (np.zeros(1, np.int64),)
_NAN = float("nan")


def env_events(
    events: Sequence[dict], graph: Graph, agents: int, max_cycles: int,
    allow_disconnect: bool = False,
) -> list[Event]:  # fmt: skip
    """An environment's ``events=[...]``, validated as a spec's ``events:`` list.

    The same dicts and the same one-line errors (:func:`patrol_cli.experiment.spec.parse_events`,
    :func:`patrol_cli.sim.events.check_events`); every event is an evaluation event
    (``phase: eval``, the episode's cycle 0 is its origin) before ``max_cycles``.
    """
    from patrol_cli.experiment.spec import parse_events

    parsed = parse_events(list(events) if isinstance(events, tuple) else events)
    for i, e in enumerate(parsed):
        if e.phase != "eval":
            raise PatrolError(
                f"events.{i}.phase: the environment has the eval phase only, not {e.phase!r}"
            )
        if e.at >= max_cycles:
            raise PatrolError(f"events.{i}.at: {e.at} is past the episode ({max_cycles} cycles)")
    out = events_of([e.model_dump(exclude_none=True) for e in parsed])
    check_events(graph, out, agents, allow_disconnect)
    return out


class PatrolEnv(OptionsView, ParallelEnv):
    """Multi-agent patrolling of a graph (Santana et al., AAMAS 2004).

    ## Description
    ``agents`` patrollers walk the edges of a map; a node's idleness is the number
    of cycles since any agent last visited it, and the team should keep the
    average idleness low. Time is in integer cycles and follows
    :mod:`patrol_cli.sim.semantics` exactly. Stepping is semi-Markov: ``step``
    takes the actions of the agents that stand on a node and must decide, then
    advances to the next cycle in which some agent arrives at a node (an arrival
    is a visit); agents deciding in the same cycle decide simultaneously.

    ## Action Space
    ``Discrete(max_degree + 1)``: action ``i < degree`` takes the ``i``-th
    out-edge of the current node (neighbours sorted by node index); the last
    action is a no-op. ``observation["action_mask"]`` (``int8``) marks the legal
    actions: the node's neighbours for an agent that must decide (agents never
    wait on a node), only the no-op for an agent in transit, whose action is
    ignored. A deciding agent's action must be legal: by default an illegal one
    raises ``ValueError``; with ``illegal_action="first_legal"`` it is taken as the
    first legal action, the lowest-index open out-edge of the node (agents never
    wait on a node, so no action leaves a deciding agent standing; a deciding agent
    given no action at all still raises). That lets code
    that samples the action space without the mask run, e.g. PettingZoo's
    ``parallel_seed_test``.
    Actions index the out-edges of the *map* at every cycle; an edge blocked by an
    event is masked out until it is opened again.

    ## Observation Space
    ``Dict(observation=..., action_mask=MultiBinary(max_degree + 1))`` with
    ``observation`` by the ``observation`` argument (``D = max_degree``):

    * ``bbla`` -- ``MultiDiscrete([nodes, D + 1, D, D])``, the Black-Box Learner's
      state (§4.4): (i) the node, (ii) the index of the neighbour the agent came
      from (``D`` = none), (iii) / (iv) the index of the neighbour of highest /
      lowest idleness (ties to the lowest index);
    * ``gbla`` -- ``bbla`` plus (v) the bitmask of neighbours that other agents in
      transit have announced as their targets (``2 ** D`` values); agents that
      decide in the same cycle do so simultaneously, so they do not see each other
      (``decisions="sequential"``,
      :class:`~patrol_cli.env.sequential.SequentialDecisions`, asks them one at a
      time in the cycle's order, as the compiled loop does: each sees the targets
      announced before it);
    * ``full`` -- ``Box`` (float32) of every node's idleness normalised by eq. (1)
      (``x agents / nodes``), then every agent's node (where it stands, or the
      node it left) and target (node indices), agents listed from the observer on.

    For an agent in transit, (i)-(v) describe its target node. Features (iii)/(iv)
    range over every neighbour, blocked or not, and idleness is plain (not times
    priority), as in the learners' state (their layout never changes with events).
    With ``remove_agents`` / ``add_agents`` events, a ``full`` observation shows ``-1``
    as the node and target of every slot not in the patrol.

    ## Reward
    Accrued between an agent's decisions and paid when it reaches its next node
    (at truncation, whatever has accrued), discounted by ``gamma ** (t_k - t0)``
    from its decision at ``t0`` (``gamma=1``: undiscounted):

    * ``selfish`` -- the idleness of the node it reaches (eq. 9; a second agent
      arriving there in the same cycle finds 0);
    * ``wonderful_life`` -- the same times ``1 - wlu_penalty`` when another agent
      arrives there in the same cycle or is on its way there;
    * ``team`` -- the idleness found by every visit of any agent during the action.

    Every visit's idleness counts times its node's priority in force at the visit
    (the map's ``priority:``, then ``priority`` events), as the learners' reward
    (:mod:`patrol_cli.strategies.learners`); with every priority 1 that is the paper's
    reward.

    ## Episode End
    No terminal state; every agent is truncated once cycle ``max_cycles`` is
    reached. ``metrics()`` then gives the ``patrol eval`` figures of cycles
    ``(0, max_cycles]``. ``infos[agent]`` holds ``cycle`` (elapsed cycles),
    ``deciding``, ``duration`` (cycles since the agent's last decision),
    ``average_idleness`` and ``worst_idleness`` over the elapsed cycles and
    ``graph_idleness`` (the current mean node idleness), all plain (not weighted).
    ``metrics()``'s weighted columns are the plain ones when every priority is 1
    throughout, else NaN: the environment does not measure them (``patrol eval`` does).

    ## Events
    ``events=[...]`` takes the dicts of a spec's ``events:`` list (``{at: c,
    block_edge: [u, v]}``, ``open_edge``, ``priority``, ``remove_agents``,
    ``add_agents``), validated with a spec's one-line errors; they are evaluation
    events whose origin is the episode's cycle 0, and fire exactly as in
    :class:`patrol_cli.sim.Simulation` (applied by the same
    :class:`patrol_cli.sim.simulation.World`): after every arrival, visit and decision
    of cycle ``c``, i.e. after the departures of the step taken at cycle ``c`` (or the
    step that jumps over it). A removed agent terminates: it is in that step's dicts
    with ``terminations[agent] = True`` (its accrued reward paid) and leaves
    ``agents``. ``possible_agents`` holds a slot for every agent ``add_agents`` adds
    (``agent_<agents>``, ...); an added agent joins ``agents`` in the step that
    crosses its event (reward 0 there), arrives at its node at cycle ``c + 1`` and
    decides then. Metrics normalise by the starting population (eq. 1).

    ## Arguments
    Args:
        map: A map name, file or generator string (``map_b``, ``ring:8``), or a Graph.
        agents: Population size; agent ids are ``"agent_0"``, ``"agent_1"`` ...
        weights: ``real`` (travel time from edge lengths) or ``unit`` (one cycle each).
        observation: ``bbla``, ``gbla`` or ``full``.
        reward: ``selfish``, ``wonderful_life`` or ``team``.
        max_cycles: Truncation cycle.
        start: ``random`` (distinct nodes), ``same`` (one node) or a list of node ids.
        render_mode: ``None`` or ``rgb_array`` (a frame of :mod:`patrol_cli.reporting.animate`).
        events: Scheduled changes (a spec's ``events:`` dicts; see Events above).
        allow_disconnect: Blocked edges may disconnect the graph.
        speed: Length units per cycle.
        gamma: Reward discount per cycle.
        wlu_penalty: Wonderful-life penalty lambda.
        illegal_action: ``raise`` (a ``ValueError`` for a deciding agent's illegal
            action) or ``first_legal`` (it takes its first legal action instead).
        backend: ``kernel`` (each step one compiled call) or ``reference`` (the
            step in Python around :func:`patrol_cli.sim.stepping.next_cycle`, an
            independent path the kernel is tested against; an attached strategy
            always uses it). Both give the same episodes (tested).

    ``observation``, ``reward``, ``max_cycles``, ``start``, ``weights``, ``speed``,
    ``gamma``, ``wlu_penalty`` and ``illegal_action`` are the fields of :attr:`options`, a frozen
    :class:`patrol_cli.env.options.EnvOptions` that validates them (the batch of
    :mod:`patrol_cli.env.vector` plays the same rules).

    ``reset(seed=s)`` makes the run's generator ``numpy.random.default_rng(s)``;
    ``reset(options={"rng": generator})`` uses a given one (e.g. a ``patrol eval``
    run's ``RunTask.rng()``). Every random draw of an episode comes from it. (The
    compiled step draws from a copy of a PCG64 generator's state; reading
    ``np_random``, and the end of an episode, put the draws back into the object.)
    """

    metadata = {
        "name": "patrol_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        map: str | Graph = "map_b",
        agents: int = 10,
        weights: Weights = "real",
        observation: Observation = "gbla",
        reward: Reward = "selfish",
        max_cycles: int = 23_000,
        start: str | list[str] = "random",
        render_mode: str | None = None,
        *,
        speed: float = 1.0,
        gamma: float = 1.0,
        wlu_penalty: float = 1.0,
        illegal_action: IllegalAction = "raise",
        backend: Backend = "kernel",
        events: Sequence[dict] | None = None,
        allow_disconnect: bool = False,
        world: Any = "ideal",
    ) -> None:
        graph = map if isinstance(map, Graph) else load_map(map)
        #: The episode's rules (validated; the keyword arguments above are its fields).
        self.options = options = EnvOptions(
            observation=observation, reward=reward, max_cycles=max_cycles, start=start,
            weights=weights, speed=speed, gamma=gamma, wlu_penalty=wlu_penalty,
            illegal_action=illegal_action, world=world,
        )  # fmt: skip
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise PatrolError(f"render_mode: must be None or 'rgb_array', not {render_mode!r}")
        check_choice("backend", backend, BACKENDS)
        if agents < 1:
            raise PatrolError("agents: a run needs at least one agent")
        if isinstance(options.start, str):
            if options.start == "random" and agents > graph.n_nodes:
                raise PatrolError(
                    f"agents: start 'random' needs distinct nodes, but {agents} agents "
                    f"> {graph.n_nodes} nodes"
                )
            self._start_nodes: tuple[int, ...] | None = None
        else:
            try:
                self._start_nodes = tuple(graph.index_of(v) for v in options.start)
            except KeyError as e:
                raise PatrolError(f"start: node {e.args[0]!r} is not in map {graph.name}") from None
            if len(self._start_nodes) != agents:  # the words of sim.state.start_nodes
                raise PatrolError(
                    f"start: lists {len(self._start_nodes)} nodes for {agents} agents"
                )
        self.events = env_events(events or [], graph, agents, options.max_cycles, allow_disconnect)
        self.allow_disconnect = bool(allow_disconnect)
        self._agent_events = any(e.kind in ("remove_agents", "add_agents") for e in self.events)
        # Weighted metrics are the plain ones only while every priority is 1.
        self._unit_priority = not graph.has_priorities and not any(
            e.kind == "priority" for e in self.events
        )
        slots = int(agents) + added_agents(self.events)
        self.graph = graph
        # The world's graph; a world with a speed distribution draws it again at each reset.
        self.motion = Motion(
            options.world_spec,
            graph,
            options.weights,
            options.speed,
            slots,
            np.random.default_rng(0),
        )
        self.g = self.motion.kgraph(graph)
        self.render_mode = render_mode
        self.start_agents = int(agents)
        self.n_agents = slots  # agent slots: the population and the agents events add
        self.max_degree = graph.max_degree
        self.noop = self.max_degree
        self.possible_agents = [f"agent_{i}" for i in range(slots)]
        self.agents: list[str] = []
        #: Agent id -> slot: the agent's row in ``sim``, ``acc`` and the batch's arrays.
        self.agent_name_mapping = {name: i for i, name in enumerate(self.possible_agents)}
        self._obs_space = self._make_observation_space()
        self._act_space = spaces.Discrete(self.max_degree + 1)
        self._np_random: np.random.Generator | None = None
        # A PCG64 generator's state as a row (sim.pcg64) while the compiled step
        # draws from it: handing numba a Generator costs ~25 us of typing per call.
        self._rng_row = np.zeros(pcg64.STATE, np.uint64)
        self._row_owns_rng = False
        self.sim = new_state(graph.n_nodes, np.zeros(slots, np.int64))
        self.acc = new_acc(graph.n_nodes, slots)
        self.world = World(
            graph, self.g, self.sim, agents, allow_disconnect, edges_in_open_graph=False
        )
        self._due: list[tuple[int, Event]] = []
        self._blocked = self._absent = False
        self._leaving: dict[int, float] = {}
        self._joining: list[int] = []
        self.backend = backend
        self._pending = np.zeros(slots, np.float64)
        self._found = np.zeros(slots, np.int64)
        self._deciding = np.zeros(slots, bool)
        # The compiled step's outputs: scratch the dicts are read from.
        self._actions = np.zeros(slots, np.int64)
        self._rewards = np.zeros(slots, np.float64)
        self._duration = np.zeros(slots, np.int64)
        self._average = np.zeros(1, np.float64)
        self._worst = np.zeros(1, np.int64)
        self._graph_idleness = np.zeros(1, np.float64)
        self._no_features = np.zeros((slots, 5 if self.observation == "gbla" else 4), np.int64)
        self._no_full = np.zeros((slots, 0), np.float32)
        self._closed = False
        self._strategy: Strategy | None = None
        self._strategy_params: Any = None
        self.strategy_state: tuple | None = None
        self._frames: Any = None

    # -- the options ----------------------------------------------------------

    # observation, reward and max_cycles: OptionsView's.

    @property
    def weights(self) -> Weights:
        """``real`` or ``unit`` travel times (``options.weights``)."""
        return self.options.weights

    @property
    def gamma(self) -> float:
        """Reward discount per cycle (``options.gamma``)."""
        return self.options.gamma

    @property
    def wlu_penalty(self) -> float:
        """The wonderful-life penalty lambda (``options.wlu_penalty``)."""
        return self.options.wlu_penalty

    @property
    def start_nodes(self) -> tuple[int, ...] | None:
        """The agents' start node indices when ``start`` lists them; None when drawn at reset."""
        return self._start_nodes

    @property
    def np_random(self) -> np.random.Generator | None:
        """The run's generator (in its current state: the compiled step's draws included)."""
        if self._row_owns_rng:
            pcg64.set_generator(self._np_random, self._rng_row)
            self._row_owns_rng = False
        return self._np_random

    @np_random.setter
    def np_random(self, rng: np.random.Generator | None) -> None:
        self._row_owns_rng = False
        self._np_random = rng

    def _compiled_rng(self) -> Any:
        """What the compiled step draws from: the generator's state row (PCG64), else itself."""
        if self._row_owns_rng:
            return self._rng_row
        rng = self._np_random
        if type(rng.bit_generator) is np.random.PCG64:
            pcg64.to_row(rng, self._rng_row)
            self._row_owns_rng = True
            return self._rng_row
        return rng

    # -- spaces ---------------------------------------------------------------

    def _make_observation_space(self) -> spaces.Dict:
        n, r, d = self.graph.n_nodes, self.n_agents, self.max_degree
        if self.observation == "full":
            idle_high = self.idleness_scale * self.max_cycles
            high = np.concatenate([np.full(n, idle_high), np.full(2 * r, max(n - 1, 1))])
            # -1: a slot not in the patrol (agents removed or not yet added by events).
            low = np.concatenate([np.zeros(n), np.full(2 * r, -1 if self._agent_events else 0)])
            inner: spaces.Space = spaces.Box(
                low.astype(np.float32), high.astype(np.float32), dtype=np.float32
            )
        else:
            nvec = [n, d + 1, d, d] + ([2**d] if self.observation == "gbla" else [])
            inner = spaces.MultiDiscrete(np.array(nvec, np.int64), dtype=np.int64)
        return spaces.Dict({"observation": inner, "action_mask": spaces.MultiBinary(d + 1)})

    @property
    def idleness_scale(self) -> float:
        """What a ``full`` observation multiplies idleness by: agents / nodes.

        Eq. (1)'s normalisation, with the starting population (as the metrics).
        """
        return self.start_agents / self.graph.n_nodes

    @property
    def idleness_cap(self) -> float:
        """The cap of a ``full`` observation's normalised idleness (its float32 space's high)."""
        return float(np.float32(self.idleness_scale * self.max_cycles))

    def observation_space(self, agent: str) -> spaces.Dict:
        """The observation space of ``agent`` (one object, shared by all agents)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Discrete:
        """The action space of ``agent`` (one object, shared by all agents)."""
        return self._act_space

    # -- strategies -----------------------------------------------------------

    def attach_strategy(self, strategy: Strategy, params: Any = None) -> None:
        """Let ``strategy`` keep its state over this env's episodes (for a strategy adapter).

        From the next ``reset`` on, the strategy's ``prepare`` runs right after the
        start positions are drawn and its ``on_visit`` sees every visit, as in
        :class:`patrol_cli.sim.Simulation`; its state is ``strategy_state``.
        """
        for e in self.events:  # before the episode, not when the event fires
            if e.structural:
                need_hook(strategy, e)
        self._strategy = strategy
        self._strategy_params = params if params is not None else strategy.make_params()
        self.strategy_state = None

    @property
    def decision_graph(self) -> KGraph:
        """The graph an attached strategy decides on (see :meth:`action_of`).

        The open graph; the map's for a strategy that masks blocked edges itself.
        """
        if self._strategy is not None and self._strategy.masks_edges:
            return self.g
        return self.world.g

    def action_of(self, agent: int, k: int) -> int:
        """The action of ``agent`` taking edge ``k`` of :attr:`decision_graph` (a CSR index)."""
        if self.decision_graph is not self.g:
            k = int(self.world.csr_index[k])  # the open graph's edge in the map's CSR
        return k - int(self.g.offsets[self.sim.position[agent]])

    # -- the episode ----------------------------------------------------------

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, dict], dict[str, dict]]:
        """Start an episode: draw the start nodes and process cycle 0's arrivals.

        Args:
            seed: Reseeds the run's generator (``numpy.random.default_rng(seed)``);
                None keeps the current one (a fresh one on the first reset).
            options: ``{"rng": numpy.random.Generator}`` to use that generator.

        Returns:
            Observations and infos of every agent.
        """
        rng = (options or {}).get("rng")
        seeded = True
        if rng is not None:
            if not isinstance(rng, np.random.Generator):
                raise TypeError("options['rng'] must be a numpy.random.Generator")
            self.np_random = rng
        elif seed is not None or self.np_random is None:
            self.np_random = np.random.default_rng(seed)
        else:
            seeded = False
        rng = self.np_random
        n, r0 = self.graph.n_nodes, self.start_agents
        start = self.options.start if self._start_nodes is None else self._start_nodes
        starts = draw_start_nodes(n, r0, start, rng)
        if self.n_agents > r0:  # the slots of agents events add, parked until then
            starts = np.concatenate([starts, np.zeros(self.n_agents - r0, np.int64)])
        world = self.options.world_spec
        if isinstance(world.speeds, SpeedDistribution):  # drawn after the start, as a run does
            o = self.options
            self.motion = Motion(world, self.graph, o.weights, o.speed, self.n_agents, rng)
            self.g = self.motion.kgraph(self.graph)
        # An episode without reseeding continues the world's streams (noise, message loss).
        noise, loss = self.sim.noise_rng.copy(), self.sim.comm_rng.copy()
        self.sim = self.motion.prepare_state(new_state(n, starts), n, rng)
        self.sim.arrive_at[r0:] = PARKED
        if not seeded:
            self.sim.noise_rng[:], self.sim.comm_rng[:] = noise, loss
        self.acc = new_acc(n, self.n_agents)
        self.world = World(
            self.graph, self.g, self.sim, r0, self.allow_disconnect, edges_in_open_graph=False
        )
        self._due = [(e.at, e) for e in sorted(self.events, key=lambda e: e.at)]
        self._blocked = False  # some edge is blocked: masks and actions are checked in Python
        self._absent = r0 < self.n_agents  # some slot is not in the patrol
        self._pending[:] = 0.0
        self._closed = False
        if self._strategy is not None:
            setup = Setup(
                self.graph,
                self.decision_graph,
                self.sim,
                self._strategy_params,
                rng,
                active_agents=r0,
            )
            self.strategy_state = self._strategy.prepare(setup)
            self.sim.arrive_at[r0:] = PARKED  # a prepare that placed every slot
        # Events of the cycles before the first arrival (Single Cycle's agents may wait
        # before it), as Simulation.advance applies them: an agent removed or added there
        # is simply not or already in the patrol when the episode starts.
        self._apply_due()
        self.agents = [self.possible_agents[a] for a in np.flatnonzero(self.world.active)]
        self._leaving, self._joining = {}, []
        if self._compiled:
            truncated = self._run_compiled(stepping.env_start, ())
            observations, infos = self._last_observations, self._last_infos
        else:
            truncated = self._next_cycle()
            observations = self._observations()
            infos = self._infos()
        if truncated:  # nobody arrives before max_cycles: an empty episode
            self.agents = []
        return observations, infos

    @property
    def _compiled(self) -> bool:
        return self.backend == "kernel" and self._strategy is None

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Move the deciding agents, then advance to the next cycle with an arrival.

        Events due before that arrival are applied in between (see Events above).

        Args:
            actions: An action for every deciding agent (others are ignored).

        Returns:
            ``observations, rewards, terminations, truncations, infos`` of every agent
            live before the step, and of those added in it.

        Raises:
            ValueError: A deciding agent has no action or an illegal one.
        """
        if not self.agents:
            return {}, {}, {}, {}, {}
        before = self.agents
        fast = self._compiled and not self._due  # one compiled call, which checks the actions
        check = not fast or self._blocked or not self.options.raises
        chosen = self._chosen_actions(actions, check=check)
        if fast:
            truncated = self._run_compiled(stepping.env_step, (chosen,), before)
        else:
            sim, g = self.sim, self.g
            for a in sim.order[: sim.n_order[0]].tolist():
                stepping.depart(g, sim, a, int(g.offsets[sim.position[a]]) + int(chosen[a]))
                self._pending[a] = 0.0
            self._apply_due()
            names = before + [self.possible_agents[a] for a in self._joining]
            if self._compiled:
                truncated = self._run_compiled(stepping.env_start, (), names)
            else:
                truncated = self._next_cycle()
                self._last_observations = self._observations(names)
                self._last_infos = self._infos(names)
                self._rewards[:] = (
                    self._pending if truncated else np.where(self._deciding, self._pending, 0.0)
                )
        names = list(self._last_observations)
        rewards = dict(zip(names, self._rewards[self._rows(names)].tolist(), strict=True))
        terminations = dict.fromkeys(names, False)
        for a, paid in self._leaving.items():  # removed agents terminate, paid what accrued
            name = self.possible_agents[a]
            rewards[name], terminations[name] = paid, True
        for a in self._joining:  # an added agent has taken no action yet
            rewards[self.possible_agents[a]] = 0.0
        truncations = dict.fromkeys(names, truncated)
        if truncated:
            self.agents = []
            self.np_random  # noqa: B018 -- hand the generator its state back at the end
        elif self._leaving or self._joining:
            self.agents = [self.possible_agents[a] for a in np.flatnonzero(self.world.active)]
        self._leaving, self._joining = {}, []
        return self._last_observations, rewards, terminations, truncations, self._last_infos

    def _chosen_actions(self, actions: dict[str, Any], check: bool) -> np.ndarray:
        """The deciding agents' actions into ``int64[slots]``.

        ``check``: legal ones only; an illegal one raises, or becomes the first legal
        action (``illegal_action="first_legal"``).
        """
        chosen = self._actions
        names, sim, g = self.possible_agents, self.sim, self.g
        blocked = self._blocked
        for a in sim.order[: sim.n_order[0]].tolist():
            action = actions.get(names[a])
            if action is None:
                raise ValueError(
                    f"{names[a]} stands on a node at cycle {self.t} and must decide "
                    "(agents never wait on a node)"
                )
            if not check:
                chosen[a] = action
                continue
            action = int(action)
            v = sim.position[a]
            lo = int(g.offsets[v])
            if not 0 <= action < g.offsets[v + 1] - lo or (
                blocked and not self.world.edge_open[lo + action]
            ):
                if self.options.raises:
                    raise ValueError(
                        f"{names[a]}: action {action} is not legal at node "
                        f"{self.graph.node_ids[v]} (mask {self._mask(a).tolist()})"
                    )
                action = int(np.argmax(self._mask(a)))  # the mask's first 1
            chosen[a] = action
        return chosen

    def _apply_due(self) -> None:
        """Apply the events of the cycles before the next arrival (after the departures).

        Each through :meth:`patrol_cli.sim.simulation.World.apply` with the clock at its
        cycle, as :meth:`patrol_cli.sim.Simulation.advance` applies them.
        """
        sim = self.sim
        while self._due and self._due[0][0] < min(int(sim.arrive_at.min()), self.max_cycles):
            c, e = self._due.pop(0)
            sim.t[0] = max(c, int(sim.t[0]))  # nobody arrives in between: the clock moves on
            ss, changed = self.world.apply(
                e, self.np_random, self._strategy, self.strategy_state, self._strategy_params
            )
            if self._strategy is not None:
                self.strategy_state = ss
            if e.kind == "remove_agents":
                for a in changed:
                    self._leaving[a] = float(self._pending[a])
            elif e.kind == "add_agents":
                for a in changed:
                    self._pending[a] = 0.0  # a parked slot shares no team reward
                    self._joining.append(a)
            self._blocked = not self.world.edge_open.all()
            self._absent = not self.world.active.all()

    def _rows(self, names: list[str]) -> Any:
        """The slots of ``names`` (a slice when they are every slot, in order)."""
        if len(names) == self.n_agents:
            return slice(None)
        return np.array([self.agent_name_mapping[n] for n in names], np.int64)

    def _run_compiled(self, fn: Any, head: tuple, names: list[str] | None = None) -> bool:
        """Run ``env_start`` / ``env_step``; build the observation and info dicts of its outputs.

        ``names``: the agents the dicts hold (default: the live agents).
        """
        names = self.agents if names is None else names
        o = self.options
        full = o.observation == "full"
        n_obs = self._obs_space["observation"].shape[0]
        # Fresh arrays each step (an agent's observation stays valid), one per kind.
        features = np.empty((self.n_agents, n_obs), np.int64) if not full else self._no_features
        full_obs = np.empty((self.n_agents, n_obs), np.float32) if full else self._no_full
        mask = np.empty((self.n_agents, self.max_degree + 1), np.int8)
        code = fn(
            self.g, self.sim, self._compiled_rng(), self.acc, *head, o.max_cycles,
            o.reward_code, o.gamma, o.wlu_penalty, self._pending, self._found,
            self._deciding, o.observation_code, self.max_degree, self.idleness_scale,
            self.idleness_cap, features, full_obs, mask, self._rewards, self._duration,
            self._average, self._worst, self._graph_idleness, self.world.priority,
        )  # fmt: skip
        if self._row_owns_rng:
            # Hand the draws back at once: a caller may hold the Generator and draw from it.
            pcg64.set_generator(self._np_random, self._rng_row)
            self._row_owns_rng = False
        if code < 0:
            a = int(stepping.illegal_action(self.g, self.sim, head[0]))
            v = self.sim.position[a]
            legal = np.zeros(self.max_degree + 1, np.int8)
            legal[: self.g.offsets[v + 1] - self.g.offsets[v]] = 1
            raise ValueError(
                f"{self.possible_agents[a]}: action {int(head[0][a])} is not legal at node "
                f"{self.graph.node_ids[v]} (mask {legal.tolist()})"
            )
        if code == 1:
            self._closed = True
        self._mask_blocked(mask)
        if full:
            self._hide_absent(full_obs)
        observation = full_obs if full else features
        rows = self._rows(names)
        self._last_observations = {
            name: {"observation": row, "action_mask": legal}
            for name, row, legal in zip(names, observation[rows], mask[rows], strict=True)
        }
        cycle, average = int(self.sim.t[0]), float(self._average[0])
        worst, graph = int(self._worst[0]), float(self._graph_idleness[0])
        self._last_infos = {
            name: {"cycle": cycle, "average_idleness": average, "worst_idleness": worst,
                   "graph_idleness": graph, "deciding": deciding, "duration": duration}
            for name, deciding, duration in zip(
                names, self._deciding[rows].tolist(), self._duration[rows].tolist(), strict=True)
        }  # fmt: skip
        return code == 1

    def _mask_blocked(self, mask: np.ndarray) -> None:
        """Clear the blocked edges' actions from the deciding agents' rows of ``mask``."""
        if not self._blocked:
            return
        edge_open = self.world.edge_open
        offsets = self.g.offsets
        for a in np.flatnonzero(self._deciding).tolist():
            v = self.sim.position[a]
            lo, hi = int(offsets[v]), int(offsets[v + 1])
            mask[a, : hi - lo] &= edge_open[lo:hi]

    def _hide_absent(self, full_obs: np.ndarray) -> None:
        """``-1`` for the node and target of every slot not in the patrol (``full`` rows)."""
        if not self._absent:
            return
        absent = np.flatnonzero(~self.world.active)
        n, r = self.graph.n_nodes, self.n_agents
        observer = np.arange(r)[:, None]
        j = (absent[None, :] - observer) % r  # agents are listed from the observer on
        full_obs[observer, n + j] = -1.0
        full_obs[observer, n + r + j] = -1.0

    def _next_cycle(self) -> bool:
        """Process the next arrival cycle; True when the episode is over."""
        ss = self.strategy_state if self.strategy_state is not None else _NO_STRATEGY_STATE
        on_visit = self._strategy.on_visit if self._strategy is not None else noop_visit
        if on_visit is noop_visit:  # a strategy without visit hook: its state stays in Python
            ss = _NO_STRATEGY_STATE
        o = self.options
        m = stepping.next_cycle(
            on_visit, self.decision_graph, self.sim, ss, self.np_random, self.acc, 0,
            o.max_cycles, o.reward_code, o.gamma, o.wlu_penalty, self._pending, self._found,
            self.world.priority,
        )  # fmt: skip
        self._deciding[:] = False
        if m == 0 or self.sim.t[0] >= self.max_cycles:
            self.sim.t[0] = self.max_cycles
            close_window(self.sim, self.acc, self.max_cycles, 0)
            self._closed = True
            return True
        self._deciding[self.sim.order[:m]] = True
        return False

    @property
    def t(self) -> int:
        """The current cycle."""
        return int(self.sim.t[0])

    @property
    def deciding_agents(self) -> list[str]:
        """The agents that must decide now, in the cycle's seeded order."""
        if not self.agents:
            return []
        return [self.possible_agents[a] for a in self.sim.order[: self.sim.n_order[0]]]

    def metrics(self) -> Metrics:
        """The ``patrol eval`` metrics of the elapsed cycles (the whole episode once truncated).

        Normalised by the starting population; the weighted columns are NaN unless every
        priority is 1 throughout (see Episode End).
        """
        if self.t < 1:
            raise ValueError("no cycle has elapsed yet")
        acc = copy_tuple(self.acc)
        if not self._closed:
            close_window(self.sim, acc, self.t, 0)
        weighted = None if self._unit_priority else WeightedSums(_NAN, _NAN, _NAN, _NAN, _NAN)
        return window_metrics(
            acc, self.t, weighted, agents=self.start_agents, resolution=self.motion.resolution
        )

    def _totals(self) -> tuple[int, int]:
        if self._closed:
            return int(self.acc.node_integral.sum()), int(self.acc.worst[0])
        integral, worst = stepping.open_totals(self.sim, self.acc, self.t, 0)
        return int(integral), int(worst)

    def average_idleness(self) -> float | None:
        """Mean graph idleness over the elapsed cycles (None before cycle 1)."""
        if self.t < 1:
            return None
        return self._totals()[0] / (self.graph.n_nodes * self.t)

    # -- observations ---------------------------------------------------------

    def _mask(self, a: int) -> np.ndarray:
        mask = np.zeros(self.max_degree + 1, np.int8)
        if self._deciding[a]:
            v = self.sim.position[a]
            lo, hi = int(self.g.offsets[v]), int(self.g.offsets[v + 1])
            mask[: hi - lo] = self.world.edge_open[lo:hi]
        else:
            mask[self.noop] = 1
        return mask

    def _observations(self, names: list[str] | None = None) -> dict[str, dict]:
        names = self.agents if names is None else names
        sim, t = self.sim, self.t
        known = self._known()
        if self.observation == "full":
            idleness = (t - known) * self.idleness_scale
            high = self._obs_space["observation"].high
            idleness = np.minimum(idleness, high[0]).astype(np.float32)
            at = np.where(sim.arrive_at > t, sim.origin, sim.position).astype(np.float32)
            target = sim.position.astype(np.float32)
            table = np.stack(
                [
                    np.concatenate(
                        [idleness[a % idleness.shape[0]], np.roll(at, -a), np.roll(target, -a)]
                    )
                    for a in range(self.n_agents)
                ]
            )
            self._hide_absent(table)
            rows = dict(enumerate(table))
        else:
            features = np.zeros((self.n_agents, 5), np.int64)
            _paper_features(
                self.g.offsets, self.g.neighbors, sim.position, sim.origin, sim.edge,
                sim.arrive_at, known, t, self.max_degree, features,
            )  # fmt: skip
            width = 5 if self.observation == "gbla" else 4
            rows = {a: features[a, :width].copy() for a in range(self.n_agents)}
        return {
            name: {"observation": rows[i], "action_mask": self._mask(i)}
            for name, i in ((name, self.agent_name_mapping[name]) for name in names)
        }

    def _known(self) -> np.ndarray:
        """The last visits the agents know: shared (``[1, n]``), or each one's belief."""
        sim = self.sim
        return sim.belief if sim.belief.shape[0] > 1 else sim.last_visit.reshape(1, -1)

    def _infos(self, names: list[str] | None = None) -> dict[str, dict]:
        names = self.agents if names is None else names
        t = self.t
        integral, worst = self._totals()
        shared = {
            "cycle": t,
            "average_idleness": integral / (self.graph.n_nodes * t) if t > 0 else 0.0,
            "worst_idleness": worst,
            "graph_idleness": float(np.mean(t - self.sim.last_visit)),
        }
        return {
            name: {
                **shared,
                "deciding": bool(self._deciding[self.agent_name_mapping[name]]),
                "duration": int(t - self.sim.depart_at[self.agent_name_mapping[name]]),
            }
            for name in names
        }

    # -- rendering ------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """The current frame as an RGB array (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        if self._frames is None:
            from patrol_cli.reporting.animate import Frames

            self._frames = Frames(self.graph, self.g, self.n_agents)
        return self._frames.draw(self.sim, self.t, self.average_idleness())

    def close(self) -> None:
        """Release the rendering figure."""
        self._frames = None


@njit(cache=True)
def _paper_features(offsets, neighbors, position, origin, edge, arrive_at, known, t, d, out):
    """Santana et al. §4.4 features (i)-(v) of every agent, relative to ``position``.

    The ``reference`` backend's direct scan (every other agent for every
    neighbour); the compiled step counts the agents heading to each node once
    (:func:`patrol_cli.sim.stepping.paper_features`). ``known``: the shared last visits
    (``int64[1, n]``) or each agent's belief (``int64[r, n]``).
    """
    r = position.size
    for a in range(r):
        last_visit = known[a if known.shape[0] > 1 else 0]
        v = position[a]
        lo = offsets[v]
        deg = offsets[v + 1] - lo
        came_from = d  # (ii) "none" before the first move
        if edge[a] >= 0:
            for i in range(deg):
                if neighbors[lo + i] == origin[a]:
                    came_from = i
                    break
        best = 0
        worst = 0
        for i in range(1, deg):
            idle = t - last_visit[neighbors[lo + i]]
            if idle > t - last_visit[neighbors[lo + best]]:
                best = i
            if idle < t - last_visit[neighbors[lo + worst]]:
                worst = i
        intentions = 0
        for b in range(r):
            if b != a and t < arrive_at[b] < PARKED:  # parked agents head nowhere
                for i in range(deg):
                    if neighbors[lo + i] == position[b]:
                        intentions |= 1 << i
        out[a, 0] = v
        out[a, 1] = came_from
        out[a, 2] = best
        out[a, 3] = worst
        out[a, 4] = intentions
