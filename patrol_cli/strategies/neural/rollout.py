r"""Patrols played by the network, turned into training samples.

An :class:`Episode` is one patrol of a generated map (:mod:`.training_maps`), in the
ideal world or another, stepped by the compiled loop's visit phase
(:func:`patrol_cli.sim.stepping.visit_phase`) with the network deciding between its
calls, as :func:`.strategy.run_segment` does in evaluation. :func:`play` runs many
episodes side by side, the decisions of all of them batched: a cycle's at once, or
(in turn) each episode's first deciding agent, then its second, and so on.

The objective (per semi-Markov step, discounted)
    Agent ``a``'s step k runs from its decision at ``t_k`` to its next at
    ``t_{k+1}``, when it visits node v. Take v's visits ``j`` at times ``t_j`` and
    their intervals ``φ_j = t_j − t_{j−1}``. A visit splits one interval into two:
    without visit j, v's idleness would have run on over ``φ_j + φ_{j+1}``, and the
    idleness integral ``Σ φ(φ−1)/2`` would have been larger by exactly ``φ_j φ_{j+1}``.
    So the step's reward is the visit's own contribution to the team's objective (a
    difference reward, Wolpert & Tumer 2002), ``R_k = γ_k φ_j φ_{j+1} r / (S² n)``, and
    a visit that another agent makes in the same cycle is worth 0. ``S`` is the even
    revisit interval (:mod:`.features`), ``γ_k = exp(−(t_{k+1} − t_k) / (H S))`` the
    discount of a step by its duration (``H``: the horizon in revisit intervals), and
    ``r / n`` makes a return's size independent of the map and team: an agent decides
    about ``n / r`` times per revisit interval, each visit worth about 1 in an even patrol.
    Maximising the discounted sum of a team's difference rewards pursues the average
    idleness itself, which the paper measures; discounting rather than an average
    reward keeps TorchRL's advantage estimator, and the horizon H is in units of the
    map's own revisit time, so one setting serves every map and team.

    A visit whose next visit falls after the episode's end is credited with the
    interval up to the end (censored); steps decided in the last ``tail`` revisit
    intervals of an episode are played but not learnt from.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from patrol_cli.maps.graph import Graph
from patrol_cli.sim import stepping
from patrol_cli.sim.state import COMM, new_acc, new_node_acc, new_state, start_nodes
from patrol_cli.sim.world import Motion, WorldSpec
from patrol_cli.strategies.neural.batch import Decision
from patrol_cli.strategies.neural.features import global_features, map_view, node_features


@dataclass
class Samples:
    """Decisions and what followed them, one row per decision, rows of one agent in order."""

    decisions: list[Decision] = field(default_factory=list)
    action: list[int] = field(default_factory=list)
    log_prob: list[float] = field(default_factory=list)
    value: list[float] = field(default_factory=list)
    reward: list[float] = field(default_factory=list)
    gamma: list[float] = field(default_factory=list)
    next_value: list[float] = field(default_factory=list)
    done: list[bool] = field(default_factory=list)
    t: list[int] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.action)

    def select(self, rows: list[int]) -> None:
        """Keep ``rows``, in that order."""
        for name in ("decisions", "action", "log_prob", "value", "reward", "gamma",
                     "next_value", "done", "t"):  # fmt: skip
            column = getattr(self, name)
            setattr(self, name, [column[r] for r in rows])


class Episode:
    """One patrol of a map by ``agents`` agents, for ``intervals`` revisit intervals."""

    def __init__(self, graph: Graph, agents: int, world: WorldSpec, rng: np.random.Generator,
                 intervals: float, horizon: float, tail: float) -> None:  # fmt: skip
        self.graph, self.agents, self.world = graph, agents, world
        n = graph.n_nodes
        self.rng = rng
        self.motion = Motion(world, graph, "real", 1.0, agents, rng)
        self.g = self.motion.kgraph(graph)
        self.sim = self.motion.prepare_state(
            new_state(n, start_nodes(n, agents, "random", rng)), n, rng
        )
        self.view = map_view(graph.offsets, graph.neighbors, self.motion.travel)
        self.s = self.view.scale(agents)
        self.t_end = max(1, int(round(intervals * self.s)))
        self.learn_until = self.t_end - tail * self.s
        self.tau = horizon * self.s
        self.unit = agents / (n * self.s**2)  # a reward is φ_j φ_{j+1} times this
        self.acc = new_acc(n, agents)
        self.nacc = new_node_acc(n)
        self.found = np.zeros(agents, np.int64)
        self.comm = self.g.motion[COMM] != 0.0
        self.priority = np.ones(n)
        # Bookkeeping of the rewards: each node's last visit and the row it ends.
        self.node_last = np.zeros(n, np.int64)
        self.node_phi = np.zeros(n, np.float64)
        self.node_row = np.full(n, -1, np.int64)
        self.agent_row = np.full(agents, -1, np.int64)  # the agent's open decision
        self.agent_t = np.zeros(agents, np.int64)
        self.done = False

    def step(self) -> int:
        """Visits of the next arrival cycle; returns how many agents decide (0: the end)."""
        m = stepping.visit_phase(self.g, self.sim, self.rng, self.acc, self.nacc, self.t_end,
                                 0, self.found)  # fmt: skip
        if m == 0:
            stepping.end_segment(self.g, self.sim, self.acc, self.nacc, self.t_end, 0)
            self.done = True
        return m

    def deciders(self) -> np.ndarray:
        """The agents deciding in the current cycle, in the loop's order."""
        return self.sim.order[: int(self.sim.n_order[0])].copy()

    def decisions(self, agents: np.ndarray, in_turn: bool = False) -> list[Decision]:
        """The decision inputs of ``agents``, deciding now (``in_turn``: :mod:`.features`)."""
        sim, t = self.sim, int(self.sim.t[0])
        args = (sim.position, sim.origin, sim.depart_at, sim.arrive_at, self.agents,
                self.priority, in_turn)  # fmt: skip
        x_true = node_features(self.view, sim.last_visit, t, *args)
        g_true = global_features(self.view, x_true, self.agents)
        out = []
        for a in agents:
            if self.comm:
                x = node_features(self.view, sim.belief[a], t, *args)
                glob = global_features(self.view, x, self.agents)
            else:
                x, glob = x_true, g_true
            out.append(Decision(self.view, x, glob, int(sim.position[a]), x_true, g_true))
        return out

    def depart(self, agents: np.ndarray, chosen: np.ndarray) -> None:
        """Send ``agents`` along their ``chosen`` out-edges (indices at their nodes), in order."""
        ks = (self.g.offsets[self.sim.position[agents]] + chosen).astype(np.int64)
        for a, k in zip(agents, ks, strict=True):
            stepping.depart(self.g, self.sim, a, k)


def _visits(ep: Episode, samples: Samples, agents: np.ndarray) -> None:
    """Close the steps the arriving ``agents`` end, and credit the visits they split."""
    t = int(ep.sim.t[0])
    for a in agents:
        v = int(ep.sim.position[a])
        phi = float(t - ep.node_last[v])
        prev = ep.node_row[v]
        if prev >= 0:  # the previous visit of v is worth its interval times this one
            samples.reward[prev] += samples.gamma[prev] * ep.node_phi[v] * phi * ep.unit
        row = ep.agent_row[a]
        if row >= 0:
            samples.gamma[row] = float(np.exp(-(t - ep.agent_t[a]) / ep.tau))
            ep.node_row[v] = row
        else:
            ep.node_row[v] = -1
        ep.node_last[v] = t
        ep.node_phi[v] = phi


def _finish(ep: Episode, samples: Samples) -> None:
    """The censored rewards, the bootstrap values and each agent's last row's end."""
    for v in np.flatnonzero(ep.node_row >= 0):
        row = ep.node_row[v]
        rest = ep.t_end - ep.node_last[v]
        samples.reward[row] += samples.gamma[row] * ep.node_phi[v] * rest * ep.unit
    ep.node_row[:] = -1


def play(episodes: list[Episode], act, samples: Samples, in_turn: bool = False) -> None:
    """Play ``episodes`` to their ends, every decision a row of ``samples``.

    ``act(decisions) -> (chosen, log_prob, value)`` decides for a batch: every cycle's
    deciding agents of all episodes together, or (``in_turn``) the first of each
    episode's deciders, then the second, each seeing those before it on their way.
    Rows of one agent are linked in order by ``next_value`` and closed with ``done`` at
    its last learnt step, which bootstraps from the value of the step after it.
    """
    per_agent: dict[tuple[int, int], list[int]] = {}
    live = [i for i, ep in enumerate(episodes) if ep.step()]
    while live:
        groups: dict[int, list[np.ndarray]] = {}
        for i in live:
            ep = episodes[i]
            agents = ep.deciders()
            _visits(ep, samples, agents)
            groups[i] = [agents[k : k + 1] for k in range(agents.size)] if in_turn else [agents]
        for turn in range(max(len(gs) for gs in groups.values())):
            owners = [(i, gs[turn]) for i, gs in groups.items() if turn < len(gs)]
            batch: list[Decision] = []
            for i, agents in owners:
                batch.extend(episodes[i].decisions(agents, in_turn))
            chosen, log_prob, value = act(batch)
            j = 0
            for i, agents in owners:
                ep = episodes[i]
                t = int(ep.sim.t[0])
                for a in agents:
                    row = len(samples)
                    samples.decisions.append(batch[j])
                    samples.action.append(int(chosen[j]))
                    samples.log_prob.append(float(log_prob[j]))
                    samples.value.append(float(value[j]))
                    samples.reward.append(0.0)
                    samples.gamma.append(1.0)
                    samples.next_value.append(0.0)
                    samples.done.append(False)
                    samples.t.append(t)
                    per_agent.setdefault((i, int(a)), []).append(row)
                    ep.agent_row[a] = row
                    ep.agent_t[a] = t
                    j += 1
                ep.depart(agents, chosen[j - len(agents) : j])
        still = []
        for i in live:
            if episodes[i].step():
                still.append(i)
            else:
                _finish(episodes[i], samples)
        live = still
    keep: list[int] = []
    for (i, _), rows in per_agent.items():
        for a, b in zip(rows[:-1], rows[1:], strict=True):
            samples.next_value[a] = samples.value[b]
        # The last row never ends by a visit: it only bootstraps the one before.
        learnt = [r for r in rows[:-1] if samples.t[r] < episodes[i].learn_until]
        if learnt:
            samples.done[learnt[-1]] = True
            keep.extend(learnt)  # an agent's rows stay together, in order
    samples.select(keep)
