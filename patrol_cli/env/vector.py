"""Many patrols stepped together: a batched environment for deep multi-agent RL.

``B`` independent patrols of one map and population, each the episode a
:class:`patrol_cli.env.parallel.PatrolEnv` would play with its own seed, advanced by one
compiled call per :meth:`VectorPatrolEnv.step` (:func:`_step_batch`). Arrays in,
arrays out; every per-environment step is the single environment's own compiled
step (:mod:`patrol_cli.sim.stepping`), so the two cannot drift apart.

The generators: numba would unbox B ``numpy.random.Generator`` objects at every
call (microseconds each), so each environment's PCG64 state is a row of one
``uint64[B, 6]`` array, advanced draw for draw as numpy does
(:mod:`patrol_cli.sim.pcg64`). Environment ``b``'s generator starts as
``numpy.random.default_rng(env_seed(b))``; it keeps running across auto-resets,
as a ``PatrolEnv`` reset without a seed does.

>>> from patrol_cli.env import vector_env
>>> venv = vector_env(map="ring:6", agents=2, num_envs=3, observation="bbla", max_cycles=50,
...                   seed=0)
>>> observations, infos = venv.reset()
>>> observations["observation"].shape, observations["action_mask"].shape
((3, 2, 4), (3, 2, 3))
>>> import numpy as np
>>> actions = np.zeros((3, 2), np.int64)  # out-edge 0 is legal everywhere
>>> observations, rewards, terminations, truncations, infos = venv.step(actions)
>>> rewards.shape, infos["cycle"].shape
((3, 2), (3,))
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit

from patrol_cli.env.options import EnvOptions, IllegalAction, Observation, OptionsView, Reward
from patrol_cli.env.parallel import PatrolEnv
from patrol_cli.errors import PatrolError
from patrol_cli.maps import Graph
from patrol_cli.maps.graph import Weights
from patrol_cli.sim import pcg64, stepping
from patrol_cli.sim.kernel import close_window
from patrol_cli.sim.metrics import Metrics, window_metrics
from patrol_cli.sim.state import Acc, SimState, copy_tuple
from patrol_cli.sim.world import SpeedDistribution

try:
    from gymnasium.vector import AutoresetMode

    _NEXT_STEP: Any = AutoresetMode.NEXT_STEP
except ImportError:  # gymnasium < 1.0 has no autoreset modes
    _NEXT_STEP = "NextStep"

#: An environment's status between two steps.
LIVE, RESET, STARTED = 0, 1, 2


def vector_env(
    map: str | Graph = "map_b",
    agents: int = 10,
    num_envs: int = 64,
    weights: Weights = "real",
    observation: Observation = "gbla",
    reward: Reward = "selfish",
    max_cycles: int = 23_000,
    start: str | list[str] = "random",
    seed: int | None = None,
    **kwargs: Any,
) -> VectorPatrolEnv:
    """A batch of ``num_envs`` patrols; the arguments are those of :class:`VectorPatrolEnv`."""
    return VectorPatrolEnv(
        map=map, agents=agents, num_envs=num_envs, weights=weights, observation=observation,
        reward=reward, max_cycles=max_cycles, start=start, seed=seed, **kwargs,
    )  # fmt: skip


class VectorPatrolEnv(OptionsView, VectorEnv):
    """``num_envs`` patrols of :class:`~patrol_cli.env.parallel.PatrolEnv` in one compiled call.

    Every environment follows the single environment's rules exactly
    (observations, masks, rewards, semi-Markov steps: each ``step`` moves an
    environment to its next cycle in which some agent arrives and must decide).
    Arrays are batched on a leading environment axis, then agents:

    * observations: ``{"observation": [B, agents, ...], "action_mask": int8[B, agents,
      max_degree + 1]}`` (``observation_space`` is Gymnasium's ``batch_space`` of
      ``single_observation_space``, one environment's agents stacked);
    * actions: ``int[B, agents]``, out-edge indices as in the single environment
      (only the deciding agents' are read; others may hold anything, e.g. the no-op);
    * rewards ``float64[B, agents]``, terminations / truncations ``bool[B, agents]``;
    * infos: ``cycle``, ``average_idleness``, ``worst_idleness``, ``graph_idleness``
      ``[B]`` and ``deciding``, ``duration`` ``[B, agents]``, as the single env's;
      ``episodes`` (finished so far), ``final_average_idleness`` and
      ``final_worst_idleness`` ``[B]``, the figures of each environment's last
      finished episode (NaN / -1 before the first), kept across the auto-reset.

    Autoreset is Gymnasium's ``NEXT_STEP`` mode (``metadata["autoreset_mode"]``):
    the step that ends an episode returns its last observation, and its infos
    hold the episode's final metrics (``cycle == max_cycles``); :meth:`metrics`
    gives them in full until the next step. On the next ``step`` that
    environment ignores its actions, resets itself (its generator runs on) and
    returns its first observation, rewards 0 and no truncation.

    The returned arrays are the environment's own buffers, overwritten by the
    next ``step`` (no copies; ``copy=True`` returns copies, as Gymnasium's
    ``copy`` option does).

    A registered strategy drives a batch through
    :func:`patrol_cli.env.policies.vector_policy` (its hooks run through
    ``on_start`` / ``on_cycle``); the batch then replays ``patrol eval``'s runs.

    Args:
        map: A map name, file or generator string, or a Graph.
        agents: Population size of every environment.
        num_envs: ``B``, the number of environments.
        weights: ``real`` or ``unit``.
        observation: ``bbla``, ``gbla`` or ``full``.
        reward: ``selfish``, ``wonderful_life`` or ``team``.
        max_cycles: Truncation cycle of every episode.
        start: ``random``, ``same`` or a list of node ids.
        seed: The seed of the first :meth:`reset` without one.
        speed: Length units per cycle.
        gamma: Reward discount per cycle.
        wlu_penalty: Wonderful-life penalty lambda.
        illegal_action: ``raise`` (a ``ValueError``, no environment moved) or
            ``first_legal`` (a deciding agent's illegal action is taken as its first
            legal one, the lowest-index out-edge; the caller's array is not changed).
        copy: Return copies of the output arrays.
        events: Not supported (a one-line error); :func:`patrol_cli.env.parallel_env` takes
            events.

    The rules (``observation`` ... ``wlu_penalty``, ``illegal_action``) are the fields of
    :attr:`options`, the single environment's :class:`patrol_cli.env.options.EnvOptions`.
    """

    metadata = {"autoreset_mode": _NEXT_STEP, "name": "patrol_vector_v0"}

    def __init__(
        self,
        map: str | Graph = "map_b",
        agents: int = 10,
        num_envs: int = 64,
        weights: Weights = "real",
        observation: Observation = "gbla",
        reward: Reward = "selfish",
        max_cycles: int = 23_000,
        start: str | list[str] = "random",
        seed: int | None = None,
        *,
        speed: float = 1.0,
        gamma: float = 1.0,
        wlu_penalty: float = 1.0,
        illegal_action: IllegalAction = "raise",
        copy: bool = False,
        events: object = None,
        world: object = "ideal",
    ) -> None:
        if events is not None:
            raise PatrolError(
                "vector_env: events are not supported (parallel_env(events=...) "
                "takes a spec's events list)"
            )
        if num_envs < 1:
            raise PatrolError("num_envs: must be positive")
        # One environment validates the arguments and owns the spaces and the graph.
        self.single = PatrolEnv(
            map=map, agents=agents, weights=weights, observation=observation, reward=reward,
            max_cycles=max_cycles, start=start, speed=speed, gamma=gamma,
            wlu_penalty=wlu_penalty, illegal_action=illegal_action, world=world,
        )  # fmt: skip
        one = self.single
        if one.motion.communicates:
            raise PatrolError(
                "vector_env: world.communication: the batch shares idleness perfectly; "
                "parallel_env runs a delay, a loss or a range"
            )
        if isinstance(one.options.world_spec.speeds, SpeedDistribution):
            raise PatrolError(
                "vector_env: world.speeds: a distribution draws each episode's speeds; "
                "the batch shares one graph: give the speeds as a number or a list"
            )
        #: The episode's rules, the single environment's (every environment plays them).
        self.options: EnvOptions = one.options
        self.graph, self.g = one.graph, one.g
        self.num_envs = B = int(num_envs)
        self.n_agents = r = one.n_agents
        self.max_degree = d = one.max_degree
        self.noop = d
        self.seed = seed
        self.copy = copy
        n = self.graph.n_nodes
        # The single environment's public spaces, as Gymnasium's vector envs read them.
        inner = one.observation_space(one.possible_agents[0])["observation"]
        if isinstance(inner, spaces.Box):
            joint: spaces.Space = spaces.Box(
                np.broadcast_to(inner.low, (r, *inner.shape)),
                np.broadcast_to(inner.high, (r, *inner.shape)), dtype=inner.dtype,
            )  # fmt: skip
        else:
            joint = spaces.MultiDiscrete(np.tile(inner.nvec, (r, 1)), dtype=inner.dtype)
        self.single_observation_space = spaces.Dict(
            {"observation": joint, "action_mask": spaces.MultiBinary((r, d + 1))}
        )
        self.single_action_space = spaces.MultiDiscrete(np.full(r, d + 1), dtype=np.int64)
        self.observation_space = batch_space(self.single_observation_space, B)
        self.action_space = spaces.MultiDiscrete(np.full((B, r), d + 1), dtype=np.int64)
        # The B environments' state: the core's records with a leading env axis.
        z = np.zeros
        self.state = SimState(
            t=np.full(B, -1, np.int64), position=z((B, r), np.int64),
            origin=z((B, r), np.int64), edge=np.full((B, r), -1, np.int64),
            depart_at=z((B, r), np.int64), arrive_at=z((B, r), np.int64),
            last_visit=z((B, n), np.int64), order=z((B, r), np.int64), n_order=z(B, np.int64),
            leave_at=z((B, r), np.int64), calm_until=z((B, r), np.int64),
            noise_rng=z((B, pcg64.STATE), np.uint64), belief=z((B, 1, 1), np.int64),
            mail=z((B, 1, 4), np.int64), mail_ends=z((B, 2), np.int64),
            comm_rng=z((B, pcg64.STATE), np.uint64),
        )  # fmt: skip
        self.acc = Acc(
            node_integral=z((B, n), np.int64), node_visits=z((B, n), np.int64),
            agent_node_visits=z((B, r, n), np.int64), worst=z(B, np.int64),
            interval_count=z(B, np.int64), interval_sum=z(B, np.int64),
            interval_sq=z(B, np.float64), interval_max=z(B, np.int64), decisions=z(B, np.int64),
        )  # fmt: skip
        self.rng_state = z((B, pcg64.STATE), np.uint64)
        self.status = np.full(B, RESET, np.int8)
        self.pending = z((B, r), np.float64)
        self.found = z((B, r), np.int64)
        self._start_mode = self.options.start_code
        listed = one.start_nodes
        self._start_nodes = z(r, np.int64) if listed is None else np.asarray(listed, np.int64)
        # Output buffers.
        width = inner.shape[0]
        full = self.observation == "full"
        self._features = z((B, r, 0 if full else width), np.int64)
        self._full = z((B, r, width if full else 0), np.float32)
        self._mask = z((B, r, d + 1), np.int8)
        self._rewards = z((B, r), np.float64)
        self._terminations = z((B, r), bool)
        self._truncations = z((B, r), bool)
        self._deciding = z((B, r), bool)
        self._duration = z((B, r), np.int64)
        self._average = z(B, np.float64)
        self._worst = z(B, np.int64)
        self._graph_idleness = z(B, np.float64)
        self._episodes = z(B, np.int64)
        self._final_average = np.full(B, np.nan)
        self._final_worst = np.full(B, -1, np.int64)
        self._observations = {
            "observation": self._full if full else self._features,
            "action_mask": self._mask,
        }
        self._infos = {
            "cycle": self.state.t, "average_idleness": self._average,
            "worst_idleness": self._worst, "graph_idleness": self._graph_idleness,
            "deciding": self._deciding, "duration": self._duration,
            "episodes": self._episodes, "final_average_idleness": self._final_average,
            "final_worst_idleness": self._final_worst,
        }  # fmt: skip
        # A full observation's idleness normalisation and cap, the single env's.
        self._idleness_scale, self._idleness_cap = one.idleness_scale, one.idleness_cap
        # The rewards' node priorities (the map's; a batch takes no events).
        self._priority = one.graph.priorities.astype(np.float64)
        self._no_actions = z((B, r), np.int64)
        self._seeded = False
        #: Called with the indices of environments whose start state is placed,
        #: before their cycle 0 (a strategy's ``prepare``, see
        #: :class:`patrol_cli.env.policies.VectorStrategyPolicy`).
        self.on_start: Callable[[np.ndarray], None] | None = None
        #: Called after every reset and step, once every environment has made
        #: its cycle's visits (``state.order[b, :state.n_order[b]]``, idleness found
        #: in ``found``): a strategy's ``on_visit``.
        self.on_cycle: Callable[[], None] | None = None

    # -- seeds ----------------------------------------------------------------

    def env_seed(self, b: int, seed: int | None = None) -> np.random.SeedSequence:
        """Environment ``b``'s seed for a batch seed: ``SeedSequence(seed, spawn_key=(b,))``.

        ``numpy.random.default_rng(env_seed(b))`` is its generator (the ``b``-th
        child of ``SeedSequence(seed)``, as ``spawn`` would make it).
        """
        seed = self.seed if seed is None else seed
        return np.random.SeedSequence(seed, spawn_key=(b,))

    def generator(self, b: int) -> np.random.Generator:
        """A ``numpy.random.Generator`` in environment ``b``'s current state (a copy)."""
        return pcg64.to_generator(self.rng_state[b])

    def _seed(self, seed: int | Sequence[int] | None) -> None:
        if seed is None and self._seeded:
            return  # the generators run on
        if seed is None:
            seed = self.seed
        if seed is None:  # fresh entropy, once
            seed = int(np.random.SeedSequence().entropy)
            self.seed = seed
        if isinstance(seed, int | np.integer):
            self.seed = int(seed)
            sources = [self.env_seed(b, int(seed)) for b in range(self.num_envs)]
        else:
            sources = list(seed)
            if len(sources) != self.num_envs:
                raise ValueError(f"seed: {len(sources)} seeds for {self.num_envs} environments")
        for b, s in enumerate(sources):
            rng = np.random.default_rng(s)
            pcg64.to_row(rng, self.rng_state[b])
            self.state.noise_rng[b] = self.single.motion.noise_row(rng)
        self._seeded = True

    # -- episodes -------------------------------------------------------------

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Start a new episode in every environment.

        Args:
            seed: An int seeds environment ``b`` with :meth:`env_seed` ``(b, seed)``;
                a list gives each its own (``default_rng(seed[b])``, the
                generator of ``PatrolEnv.reset(seed=seed[b])``); None keeps the
                generators running (the constructor's seed at the first reset).
            options: Unused (Gymnasium's signature).

        Returns:
            Observations and infos.
        """
        self._seed(seed)
        self.status[:] = RESET
        self._episodes[:] = 0
        self._final_average[:] = np.nan
        self._final_worst[:] = -1
        self._run(self._no_actions)
        out = self._outputs()
        return out[0], out[4]

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Move every environment's deciding agents, then advance each to its next decision.

        Args:
            actions: ``int[B, agents]``; a deciding agent's action must be legal (or
                becomes its first legal one: ``illegal_action="first_legal"``).

        Returns:
            ``observations, rewards, terminations, truncations, infos``.

        Raises:
            ValueError: A deciding agent's action is not legal, or the shape is wrong
                (then no environment has moved).
        """
        if not self._seeded:
            raise RuntimeError("reset the environment before stepping it")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, self.n_agents):
            raise ValueError(
                f"actions: shape {actions.shape}, expected {(self.num_envs, self.n_agents)}"
            )
        if actions.dtype != np.int64:
            actions = actions.astype(np.int64)
        if not self.options.raises:
            actions = self._first_legal(actions)
        self._run(actions)
        return self._outputs()

    def _run(self, actions: np.ndarray) -> None:
        if self.on_start is not None and (self.status == RESET).any():
            _place_batch(
                self.state,
                self.acc,
                self.rng_state,
                self.status,
                self._start_mode,
                self._start_nodes,
                self.pending,
                self.found,
            )
            self.on_start(np.flatnonzero(self.status == STARTED))
        o = self.options
        bad = _step_batch(
            self.g, self.state, self.acc, self.rng_state, self.status, actions,
            self._start_mode, self._start_nodes, o.max_cycles, o.reward_code, o.gamma,
            o.wlu_penalty, self.pending, self.found, self._deciding, o.observation_code,
            self.max_degree, self._idleness_scale, self._idleness_cap, self._features,
            self._full, self._mask, self._rewards, self._truncations, self._duration,
            self._average, self._worst, self._graph_idleness, self._priority,
        )  # fmt: skip
        if bad < 0:
            ended = self._truncations[:, 0]
            if ended.any():  # kept until the environment's next episode ends
                self._episodes += ended
                self._final_average[ended] = self._average[ended]
                self._final_worst[ended] = self._worst[ended]
            if self.on_cycle is not None:
                self.on_cycle()
        if bad >= 0:
            b, a = divmod(int(bad), self.n_agents)
            v = self.state.position[b, a]
            degree = int(self.g.offsets[v + 1] - self.g.offsets[v])
            raise ValueError(
                f"environment {b}, agent_{a}: action {int(actions[b, a])} is not legal at node "
                f"{self.graph.node_ids[v]} (legal: 0..{degree - 1}); no environment moved"
            )

    def _first_legal(self, actions: np.ndarray) -> np.ndarray:
        """``actions`` with every deciding agent's illegal one replaced by out-edge 0.

        A batch has no events, so every out-edge is open and 0 is the first legal
        action; environments about to reset ignore their actions anyway.
        """
        offsets, position = self.g.offsets, self.state.position
        degree = offsets[position + 1] - offsets[position]
        illegal = self._deciding & ((actions < 0) | (actions >= degree))
        return np.where(illegal, 0, actions) if illegal.any() else actions

    def _outputs(self) -> tuple:
        out = (
            self._observations,
            self._rewards,
            self._terminations,
            self._truncations,
            self._infos,
        )
        if self.copy:
            return (
                {k: v.copy() for k, v in out[0].items()}, out[1].copy(), out[2].copy(),
                out[3].copy(), {k: v.copy() for k, v in out[4].items()},
            )  # fmt: skip
        return out

    # -- one environment ------------------------------------------------------

    def env_state(self, b: int) -> SimState:
        """Environment ``b``'s simulator state: views into the batch's arrays."""
        st = self.state
        return SimState(*(x[b : b + 1] if x.ndim == 1 else x[b] for x in st))

    def env_acc(self, b: int) -> Acc:
        """Environment ``b``'s accumulators: views into the batch's arrays."""
        return Acc(*(x[b : b + 1] if x.ndim == 1 else x[b] for x in self.acc))

    def metrics(self, b: int) -> Metrics:
        """The ``patrol eval`` metrics of environment ``b``'s elapsed cycles.

        Right after the step that ends an episode: the whole episode's.
        """
        t = int(self.state.t[b])
        if t < 1:
            raise ValueError(f"environment {b}: no cycle has elapsed yet")
        acc = copy_tuple(self.env_acc(b))
        if self.status[b] != RESET:  # the window is still open
            close_window(self.env_state(b), acc, t, 0)
        return window_metrics(acc, t, resolution=self.single.motion.resolution)


# -- the compiled batch -----------------------------------------------------------------------


@njit(cache=True, inline="always")
def _env(st, b):
    """Environment ``b``'s ``SimState``: views of the batch's rows."""
    return SimState(
        st.t[b : b + 1],
        st.position[b],
        st.origin[b],
        st.edge[b],
        st.depart_at[b],
        st.arrive_at[b],
        st.last_visit[b],
        st.order[b],
        st.n_order[b : b + 1],
        st.leave_at[b],
        st.calm_until[b],
        st.noise_rng[b],
        st.belief[b],
        st.mail[b],
        st.mail_ends[b],
        st.comm_rng[b],
    )


@njit(cache=True, inline="always")
def _acc(acc, b):
    """Environment ``b``'s ``Acc``: views of the batch's rows."""
    return Acc(
        acc.node_integral[b],
        acc.node_visits[b],
        acc.agent_node_visits[b],
        acc.worst[b : b + 1],
        acc.interval_count[b : b + 1],
        acc.interval_sum[b : b + 1],
        acc.interval_sq[b : b + 1],
        acc.interval_max[b : b + 1],
        acc.decisions[b : b + 1],
    )


@njit(cache=True)
def _place(sim, acc, row, start_mode, start_nodes, pending, found):
    """A new episode's start state (``new_state``, ``new_acc``), start nodes drawn as numpy does.

    ``start_mode`` (:attr:`patrol_cli.env.options.EnvOptions.start_code`) 0:
    ``permutation(nodes)[:agents]``; 1: every agent on ``randint(nodes)``; 2: ``start_nodes``.
    """
    n = sim.last_visit.size
    r = sim.position.size
    if start_mode == 0:
        starts = pcg64.permutation(row, n)[:r]
    elif start_mode == 1:
        starts = np.full(r, pcg64.randint(row, n), np.int64)
    else:
        starts = start_nodes
    sim.t[0] = -1
    sim.position[:] = starts
    sim.origin[:] = starts
    sim.edge[:] = -1
    sim.depart_at[:] = 0
    sim.arrive_at[:] = 0
    sim.last_visit[:] = 0
    sim.order[:] = 0
    sim.n_order[0] = 0
    sim.leave_at[:] = 0
    sim.calm_until[:] = 0  # the noise generator runs on, as the run's generator does
    acc.node_integral[:] = 0
    acc.node_visits[:] = 0
    acc.agent_node_visits[:] = 0
    acc.worst[0] = 0
    acc.interval_count[0] = 0
    acc.interval_sum[0] = 0
    acc.interval_sq[0] = 0.0
    acc.interval_max[0] = 0
    acc.decisions[0] = 0
    pending[:] = 0.0
    found[:] = 0


@njit(cache=True)
def _place_batch(st, acc, rng, status, start_mode, start_nodes, pending, found):
    """Place the start state of every environment due to reset (they become ``STARTED``)."""
    for b in range(status.size):
        if status[b] == RESET:
            _place(_env(st, b), _acc(acc, b), rng[b], start_mode, start_nodes, pending[b], found[b])
            status[b] = STARTED


@njit(cache=True)
def _step_batch(
    g,
    st,
    acc,
    rng,
    status,
    actions,
    start_mode,
    start_nodes,
    t_end,
    reward_model,
    gamma,
    wlu_penalty,
    pending,
    found,
    deciding,
    mode,
    d,
    scale,
    high,
    features,
    full,
    mask,
    rewards,
    truncations,
    duration,
    average,
    worst,
    graph,
    priority,
):
    """One step of every environment: live ones move, finished ones start a new episode.

    Returns:
        ``b * agents + a`` for the first illegal action (agent ``a`` of environment
        ``b``; then nothing moved), else -1.
    """
    n_envs, r = st.position.shape
    for b in range(n_envs):
        if status[b] == LIVE:
            a = stepping.illegal_action(g, _env(st, b), actions[b])
            if a >= 0:
                return b * r + a
    for b in range(n_envs):
        sim = _env(st, b)
        acc_b = _acc(acc, b)
        if status[b] == RESET:
            _place(sim, acc_b, rng[b], start_mode, start_nodes, pending[b], found[b])
            status[b] = STARTED
        if status[b] == LIVE:
            stepping.depart_all(g, sim, actions[b], pending[b])
        over = stepping.advance(
            g,
            sim,
            rng[b],
            acc_b,
            t_end,
            reward_model,
            gamma,
            wlu_penalty,
            pending[b],
            found[b],
            deciding[b],
            priority,
        )
        stepping.observe(
            g,
            sim,
            acc_b,
            over,
            mode,
            d,
            scale,
            high,
            pending[b],
            deciding[b],
            features[b],
            full[b],
            mask[b],
            rewards[b],
            duration[b],
            average[b : b + 1],
            worst[b : b + 1],
            graph[b : b + 1],
        )
        if status[b] == STARTED and not over:
            rewards[b, :] = 0.0  # a first step pays nothing (Gymnasium's reset step)
        truncations[b, :] = over
        status[b] = RESET if over else LIVE
    return -1
