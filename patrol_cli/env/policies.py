"""The project's strategies as policies of the PettingZoo environment.

A strategy decides from the simulator state (Conscientious Reactive, for one,
from each agent's memory of its own visits), not from an observation, so the
adapter attaches the strategy to the environment: from the next ``reset`` on the
environment runs the strategy's ``prepare`` and ``on_visit`` hooks where
:class:`patrol_cli.sim.Simulation` runs them, and :meth:`StrategyPolicy.actions`
calls its ``decide`` for the deciding agents in the cycle's seeded order, with
the environment's generator. An episode driven that way is the ``patrol eval``
run of the same seed, draw for draw:

>>> from patrol_cli import strategies
>>> from patrol_cli.env import parallel_env
>>> env = parallel_env(map="ring:6", agents=2, observation="bbla", max_cycles=60)
>>> cr = policy(env, "cr")
>>> observations, infos = env.reset(seed=0)
>>> while env.agents:
...     observations, *_ = env.step(cr.actions(observations))
>>> import numpy as np
>>> from patrol_cli.maps import load_map
>>> from patrol_cli.sim import Simulation
>>> run = Simulation(load_map("ring:6"), strategies.get("cr"), 2, np.random.default_rng(0))
>>> env.metrics() == run.run(60)
True
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from patrol_cli import strategies
from patrol_cli.env.parallel import PatrolEnv
from patrol_cli.env.vector import LIVE, VectorPatrolEnv
from patrol_cli.errors import PatrolError
from patrol_cli.sim import pcg64, stepping
from patrol_cli.sim.state import COMM, copy_tuple
from patrol_cli.sim.strategy import Setup
from patrol_cli.sim.world import swap_belief_py, world_of
from patrol_cli.strategies.learners import state_q


class StrategyPolicy:
    """A registered strategy acting for the agents of one :class:`PatrolEnv`.

    Args:
        env: The environment (a wrapper is unwrapped).
        name: A registered strategy (``cr``, ``random`` ...).
        params: The strategy's parameters, or None for its defaults.
    """

    def __init__(self, env: ParallelEnv, name: str, params: dict | None = None) -> None:
        base = env.unwrapped
        if not isinstance(base, PatrolEnv):
            raise TypeError(f"a strategy policy needs a PatrolEnv, not {type(base).__name__}")
        self.env = base
        self.strategy = strategies.get(name)
        if self.strategy.learner:
            raise PatrolError(
                f"{name}: a learner keeps its own tables; give the run directory of a "
                "trained one instead (policy(env, 'OUT/<run>'))"
            )
        base.attach_strategy(self.strategy, self.strategy.make_params(params))

    def _state(self) -> tuple:
        ss = self.env.strategy_state
        if ss is None:
            raise PatrolError(
                "reset the environment after creating the policy: the strategy prepares "
                "its state at reset"
            )
        return ss

    def actions(self, observations: dict[str, dict] | None = None) -> dict[str, int]:
        """Actions of every live agent: decisions in the cycle's order, no-ops for the rest.

        Each decision sees the departures of the agents before it in the cycle, as
        in the compiled loop; the environment's state itself is not touched.
        """
        env = self.env
        ss = self._state()
        out = dict.fromkeys(env.agents, env.noop)
        scratch = copy_tuple(env.sim)
        # The graph the strategy decides on: the open one after events.
        g, t = env.decision_graph, env.t
        for name in env.deciding_agents:
            a = env.agent_name_mapping[name]
            k = self._decide(g, scratch, ss, a, t)
            out[name] = env.action_of(a, k)
            stepping.depart(g, scratch, a, k)
        return out

    def act(self, observation: dict, agent: str) -> int:
        """The action of one agent: its strategy's decision, or the no-op in transit.

        Deciding agents one at a time in another order than the cycle's draws the
        tie-breaks in that order; :meth:`actions` keeps the ``patrol eval`` order.
        """
        env = self.env
        ss = self._state()
        a = env.agent_name_mapping[agent]
        if not observation["action_mask"][: env.noop].any():
            return env.noop
        k = self._decide(env.decision_graph, env.sim, ss, a, env.t)
        return env.action_of(a, k)

    def _decide(self, g: Any, sim: Any, ss: Any, a: int, t: int) -> int:
        """The strategy's decision for agent ``a`` on what reached it, as in the compiled loop.

        In a world with communication the agent decides on its own belief of the last
        visits (:func:`patrol_cli.sim.world.swap_belief_py`), swapped back after.
        """
        comm = g.motion[COMM] != 0
        if comm:
            swap_belief_py(sim, a)
        try:
            return int(self.strategy.decide(g, sim, ss, self.env.np_random, a, t))
        finally:
            if comm:
                swap_belief_py(sim, a)

    def for_agent(self, agent: str) -> AgentPolicy:
        """A controller for one agent, with PettingZoo's ``act(observation) -> action``."""
        return AgentPolicy(self, agent)


class AgentPolicy:
    """One agent's controller: ``act(observation) -> action``."""

    def __init__(self, policy: StrategyPolicy, agent: str) -> None:
        self.policy = policy
        self.agent = agent

    def act(self, observation: dict) -> int:
        """The agent's action for its observation."""
        return self.policy.act(observation, self.agent)


class LearnerPolicy:
    """A saved BBLA / GBLA policy acting from the environment's observations.

    The tables of a trained run (``policy.npz``), read as ``patrol eval --policy``
    reads them, and its resolved spec (``spec.yaml``: strategy, parameters, map,
    population, weights). Each deciding agent's state is read off its observation,
    features (i)-(iv) and, for GBLA, (v) (§4.4; the environment's "none" for (ii) is
    the tables' ``degree``); it then chooses as the evaluation does: two draws
    ``u, v`` from the environment's generator, the greedy action (epsilon 0), ties
    broken by ``v``, ``avoid_announced`` skipping the announced neighbours. Decisions
    come in the cycle's seeded order, so on an environment with sequential
    decisions (:class:`patrol_cli.env.sequential.SequentialDecisions`) an episode reset with
    the run's generator is the ``patrol eval --policy`` run, draw for draw (tested).
    On the plain environment the agents deciding in the same cycle do not see each
    other's targets, so a GBLA policy then plays another game (measured on Map B
    in ``tests/test_env_learners.py``).

    Args:
        env: The environment, ``bbla`` or ``gbla`` observations (a wrapper is unwrapped).
        run_dir: A run directory of ``patrol train`` / ``patrol run`` (``spec.yaml`` and
            ``policy.npz``), or its ``policy.npz``.
    """

    def __init__(self, env: ParallelEnv, run_dir: str | Path) -> None:
        from patrol_cli.experiment import training
        from patrol_cli.experiment.tasks import cached_map
        from patrol_cli.sim import Simulation

        base = env.unwrapped
        if not isinstance(base, PatrolEnv):
            raise TypeError(f"a learner policy needs a PatrolEnv, not {type(base).__name__}")
        if base.events:
            # Its greedy choice reads no mask: it would take blocked edges.
            raise PatrolError(
                "events: a saved learner policy drives an environment without events "
                "(patrol eval runs a trained learner with events)"
            )
        path = Path(run_dir)
        run = path.parent if path.is_file() else path
        task = _run_spec(run / "spec.yaml")
        strategy = strategies.get(str(task.get("strategy")))
        where = run / "spec.yaml"
        if not strategy.learner:
            raise PatrolError(f"{where}: strategy: {strategy.name} is not a learner (bbla, gbla)")
        params = strategy.make_params(dict(task.get("params", {})), task.get("learning", {}))
        if params.state != "paper":
            raise PatrolError(
                f"{where}: learning.state: {params.state} reads idleness levels, which the "
                "environment's observations do not carry (only state: paper)"
            )
        self.intentions = strategy.name == "gbla" and bool(getattr(params, "intention_bits", True))
        self.coordinate = params.coordination != "none"
        if base.observation == "full" or (
            (self.intentions or self.coordinate) and base.observation != "gbla"
        ):
            needs = "gbla" if self.intentions or self.coordinate else "bbla or gbla"
            raise PatrolError(
                f"{where}: a {strategy.name} policy reads {needs} observations; the "
                f"environment gives {base.observation}"
            )
        graph = cached_map(str(task.get("map_file") or task["map"]))
        if int(task["agents"]) != base.n_agents:
            raise PatrolError(
                f"{where}: agents: trained with {task['agents']}, the environment has "
                f"{base.n_agents}"
            )
        label = str(task.get("world", "ideal"))
        start = task.get("start", "random")
        sim = Simulation(graph, strategy, base.n_agents, np.random.default_rng(0), params=params,
                         weights=task["weights"], speed=float(task["speed"]),
                         start=start if isinstance(start, str) else list(start),
                         world=world_of(label))  # fmt: skip
        if graph.n_nodes != base.graph.n_nodes or not np.array_equal(
            sim.g_full.travel, base.g.travel
        ):
            raise PatrolError(
                f"{where}: map: trained on {task['map']} ({task['weights']} weights, speed "
                f"{task['speed']}, world {label}); the environment's map {base.graph.name} "
                f"in world {base.options.world_spec.label()} differs"
            )
        training.load_policy(sim, path)
        self.env = base
        self.strategy = strategy
        self.ss = sim.ss
        self.offsets = np.asarray(base.g.offsets)

    def _decide(self, a: int, observation: np.ndarray, rng: np.random.Generator) -> int:
        """Agent ``a``'s greedy action index in the state its observation shows."""
        rng.random()  # u: the evaluation draws it too (epsilon 0: it never explores)
        v_draw = rng.random()
        node, came, hi, lo = (int(x) for x in observation[:4])
        k = int(self.offsets[node + 1] - self.offsets[node])
        came = min(came, k)  # the environment's "none" is max_degree, the tables' is k
        local = (came * k + hi) * k + lo
        announced = int(observation[4]) if observation.size > 4 else 0
        if self.intentions:
            local = (local << k) | announced
        values = state_q(self.ss, a, node, local)
        free = [i for i in range(k) if not (self.coordinate and (announced >> i) & 1)]
        candidates = free or list(range(k))  # avoid_announced, unless every one is announced
        best = max(values[i] for i in candidates)
        tied = [i for i in candidates if values[i] == best]
        return tied[min(int(v_draw * len(tied)), len(tied) - 1)]

    def actions(self, observations: dict[str, dict]) -> dict[str, int]:
        """Actions of every observed agent: decisions in the cycle's order, no-ops for the rest."""
        env = self.env
        out = dict.fromkeys(observations, env.noop)
        rng = env.np_random
        for name in env.deciding_agents:
            o = observations.get(name)
            if o is not None and o["action_mask"][: env.noop].any():
                out[name] = self._decide(env.agent_name_mapping[name], o["observation"], rng)
        return out


def _run_spec(path: Path) -> dict:
    """A run directory's resolved spec (``spec.yaml``, written by the runner)."""
    import yaml

    if not path.exists():
        raise PatrolError(f"{path}: no run spec (a run directory of patrol train or patrol run)")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise PatrolError(f"{path}: not YAML ({e})") from None
    keys = ("strategy", "map", "weights", "speed", "agents")
    if not isinstance(data, dict) or not set(keys) <= data.keys():
        raise PatrolError(f"{path}: not a run spec ({', '.join(keys)} expected)")
    return data


def policy(
    env: ParallelEnv, name: str | os.PathLike, params: dict | None = None
) -> StrategyPolicy | LearnerPolicy:
    """A policy of ``env``: a registered strategy, or the saved learner of a run directory.

    ``name`` is a strategy name (``cr``, ``hc`` ...; create the policy before
    ``reset``) or a path: a run directory of ``patrol train`` / ``patrol run`` or
    its ``policy.npz`` (:class:`LearnerPolicy`).
    """
    path = Path(name)
    if isinstance(name, os.PathLike) or "/" in name or path.suffix == ".npz" or path.is_dir():
        return LearnerPolicy(env, path)
    return StrategyPolicy(env, name, params)


class VectorStrategyPolicy:
    """A registered strategy acting for every agent of a :class:`VectorPatrolEnv` batch.

    Each environment gets its own strategy state. The strategy's hooks run where
    :class:`patrol_cli.sim.Simulation` runs them: ``prepare`` once an episode's
    start nodes are drawn (the batch's ``on_start``), ``on_visit`` for the
    cycle's visitors in the cycle's order (``on_cycle``, after the compiled
    step, before anyone decides: exact for hooks that read only their arguments
    and their own state, as every registered one does), ``decide`` in
    :meth:`actions`, each environment's generator moved in and out of numpy.
    A correctness tool (Python per decision), not a fast path.

    Args:
        venv: The batch (create the policy before ``reset``).
        name: A registered strategy that is not a learner.
        params: The strategy's parameters, or None for its defaults.
    """

    def __init__(self, venv: VectorPatrolEnv, name: str, params: dict | None = None) -> None:
        from patrol_cli.sim.kernel import noop_visit

        self.venv = venv
        self.strategy = strategies.get(name)
        if self.strategy.learner:
            raise PatrolError(f"{name}: a learner keeps its own tables; it cannot drive a batch")
        self.params = self.strategy.make_params(params)
        self.states: list[tuple | None] = [None] * venv.num_envs
        self._hooked = self.strategy.on_visit is not noop_visit
        venv.on_start = self._prepare
        venv.on_cycle = self._visits

    def _prepare(self, envs: np.ndarray) -> None:
        venv = self.venv
        for b in envs.tolist():
            rng = venv.generator(b)
            setup = Setup(venv.graph, venv.g, venv.env_state(b), self.params, rng)
            self.states[b] = self.strategy.prepare(setup)
            pcg64.to_row(rng, venv.rng_state[b])

    def _visits(self) -> None:
        if not self._hooked:
            return
        venv, st = self.venv, self.venv.state
        for b in range(venv.num_envs):
            sim, t = venv.env_state(b), int(st.t[b])
            for a in st.order[b, : st.n_order[b]].tolist():
                self.strategy.on_visit(
                    venv.g, sim, self.states[b], a, int(st.position[b, a]), int(venv.found[b, a]), t
                )

    def actions(self) -> np.ndarray:
        """``int64[B, agents]``: every deciding agent's decision, in its cycle's order.

        Each decision sees the departures of the agents before it in the cycle, as
        in the compiled loop; the batch's state is not touched, its generators are.
        """
        venv, g = self.venv, self.venv.g
        out = np.full((venv.num_envs, venv.n_agents), venv.noop, np.int64)
        for b in np.flatnonzero(venv.status == LIVE).tolist():
            ss = self.states[b]
            if ss is None:
                raise PatrolError("reset the batch after creating the policy")
            rng = venv.generator(b)
            scratch = copy_tuple(venv.env_state(b))
            t = int(scratch.t[0])
            for a in scratch.order[: scratch.n_order[0]].tolist():
                k = int(self.strategy.decide(g, scratch, ss, rng, a, t))
                out[b, a] = k - int(g.offsets[scratch.position[a]])
                stepping.depart(g, scratch, a, k)
            pcg64.to_row(rng, venv.rng_state[b])
        return out


def vector_policy(
    venv: VectorPatrolEnv, name: str, params: dict | None = None
) -> VectorStrategyPolicy:
    """The registered strategy ``name`` driving every environment of a batch."""
    return VectorStrategyPolicy(venv, name, params)
