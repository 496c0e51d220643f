"""``gnn``: the graph-neural patroller as a strategy of the runner.

Every agent that reaches a node scores the node's out-edges with the policy network
on what it knows (:mod:`.features`) and draws one from the run's generator (the
default) or takes the likeliest (``greedy``). The agents of one cycle decide
``together``, in one batch, on the picture at the cycle's start: an agent that decided
before another in the same cycle is seen at its node, not yet on its way, so the
batch equals deciding one agent at a time (the reference twin, :func:`decide_py`;
tested). Or they decide ``in_turn``, in the loop's order, each seeing those before it
on their way to their targets (announced intentions, as GBLA's): agents that stand on
one node in one cycle then see different pictures, and a greedy policy need not send
them down one edge together. The segment loop is
:func:`patrol_cli.sim.stepping.visit_phase`, the compiled event loop's visits, with
the decisions in Python between its calls.

The network needs the ``neural`` extra (torch); without it, preparing a run is a
one-line error saying what to install.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from patrol_cli.errors import PatrolError
from patrol_cli.sim import stepping
from patrol_cli.sim.state import COMM, PARKED
from patrol_cli.sim.strategy import Change, Setup, Strategy
from patrol_cli.strategies.neural.features import (
    MapView,
    global_features,
    map_view,
    node_features,
)

#: The committed policy, trained on generated maps only (``make reproduce-neural``).
DEFAULT_POLICY = Path(__file__).with_name("gnn.pt")
INSTALL = "make install-neural (torch CPU, TorchRL)"


class GNNParams(BaseModel):
    """Parameters of ``gnn``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    policy: str | None = Field(
        None, description="policy file (torch.save of weights); default: the committed one"
    )
    greedy: bool = Field(
        False, description="take the likeliest edge; false: draw it from the policy"
    )
    decide: Literal["together", "in_turn"] = Field(
        "in_turn",
        description="the agents of a cycle decide together on one picture, or in turn, "
        "each seeing the targets of those before it",
    )
    others: bool = Field(
        True,
        description="see the other agents (their targets, where they stand); false: each "
        "agent sees itself alone, knowing only the team's size (an ablation)",
    )
    device: str = Field("cpu", description="torch device: cpu, or cuda where a GPU is present")

    @model_validator(mode="after")
    def _loads(self) -> GNNParams:
        """The policy file is read (weights only) and checked when the parameters are."""
        load(self)
        return self


class GNNState(NamedTuple):
    """A run's state: the map as the network sees it and the loaded policy."""

    view: MapView
    policy: Any  # patrol_cli.strategies.neural.policy.Policy
    greedy: bool
    priority: np.ndarray
    in_turn: bool
    others: bool
    #: The reference twin's decisions of the current cycle: ``(t, agents) -> probabilities``.
    memo: dict


def policy_path(params: GNNParams) -> Path:
    return Path(params.policy) if params.policy else DEFAULT_POLICY


def load(params: GNNParams) -> Any:
    """The run's :class:`~.policy.Policy` (PatrolError when torch or the file is missing)."""
    try:
        from patrol_cli.strategies.neural.policy import cached_policy
    except ModuleNotFoundError as e:
        raise PatrolError(f"gnn needs the neural extra ({e.name} is missing): {INSTALL}") from None
    path = policy_path(params)
    if params.policy is None and not path.is_file():
        raise PatrolError(
            f"{path}: the committed policy is missing; train one (make train-neural) "
            "or give gnn a policy: FILE"
        )
    if params.device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise PatrolError(f"device {params.device!r}: no CUDA device here")
    from patrol_cli.strategies.neural.batched import batched_policy

    shared = batched_policy((str(path.resolve()), params.device),
                            lambda: cached_policy(path, params.device))  # fmt: skip
    return shared if shared is not None else cached_policy(path, params.device)


def prepare(setup: Setup) -> GNNState:
    params = setup.params
    g = setup.g
    priority = np.asarray(setup.graph.priorities, np.float64)
    return GNNState(map_view(g.offsets, g.neighbors, g.travel, priority), load(params),
                    bool(params.greedy), priority, params.decide == "in_turn", bool(params.others),
                    {})  # fmt: skip


def on_change(change: Change) -> GNNState:
    ss = GNNState(*change.ss)
    g = change.g
    priority = np.asarray(change.priority, np.float64)
    view = map_view(g.offsets, g.neighbors, g.travel, priority)
    return ss._replace(view=view, priority=priority, memo={})  # decisions before it are stale


def decisions(ss: GNNState, sim: Any, agents: np.ndarray, t: int, own_beliefs: bool,
              swapped: int = -1, alone: bool = False) -> list:  # fmt: skip
    """The :class:`~.batch.Decision` of each of ``agents`` deciding at cycle ``t``.

    ``own_beliefs``: each decides on its row of ``sim.belief``, except agent ``swapped``,
    whose belief the reference loop has swapped into ``sim.last_visit``. Agents that
    departed in this cycle are seen on their way if ``ss.in_turn``; with ``ss.others``
    false, an agent's features count no agent but itself. ``alone``: each decision
    gets its own copy of shared features, so the network embeds its ego graph alone, as
    when it decides by itself (:func:`waves`).
    """
    from patrol_cli.strategies.neural.batch import Decision

    live = int(np.count_nonzero(sim.arrive_at < PARKED))
    moves = (sim.position, sim.origin, sim.depart_at, sim.arrive_at)
    out = []
    shared = None
    for a in agents:
        seen = moves if ss.others else tuple(m[a : a + 1] for m in moves)
        args = (*seen, live, ss.priority, ss.in_turn)
        if own_beliefs:
            known = sim.last_visit if a == swapped else sim.belief[a]
            x = node_features(ss.view, known, t, *args)
        elif ss.others:
            if shared is None:
                shared = node_features(ss.view, sim.last_visit, t, *args)
            x = shared.copy() if alone else shared
        else:
            x = node_features(ss.view, sim.last_visit, t, *args)
        glob = global_features(ss.view, x, live)
        out.append(Decision(ss.view, x, glob, int(sim.position[a]), x, glob))
    return out


def waves(ss: GNNState, sim: Any, agents: np.ndarray) -> list[np.ndarray]:
    """``agents``, deciding in turn, cut into runs that can decide in one batch.

    Agent j's decision reads the features of its ego graph alone; an earlier agent's
    departure changes them only at its node and its target, so it cannot change j's
    decision unless its node lies within one hop more than j's ego graph. A wave
    extends while each next agent is that far from every agent already in it; each
    decision then equals deciding one agent at a time (tested against the twin).
    """
    from patrol_cli.strategies.neural.batch import ego

    if not ss.others:  # nobody sees anybody: one wave
        return [agents]
    hops = ss.policy.net.arch.hops + 1
    out: list[np.ndarray] = []
    start = 0
    for j in range(1, agents.size + 1):
        if j < agents.size:
            near = ego(ss.view, int(sim.position[agents[j]]), hops).nodes
            if not np.isin(sim.position[agents[start:j]], near).any():
                continue
        out.append(agents[start:j])
        start = j
    return out


def decide_py(g, sim, ss: GNNState, rng, agent: int, t: int) -> int:
    """One agent's decision: the reference loop's, one agent at a time.

    Together: at the cycle's first decision the network scores every agent of the
    cycle (``sim.order``) on the picture at the cycle's start, as :func:`run_segment`
    does; each agent then takes its row and draws from ``rng`` in its turn. In turn:
    the agent is scored on the picture with the agents before it departed. (The
    reference loop has swapped the agent's belief in, if any.)
    """
    from patrol_cli.strategies.neural.policy import choose

    v = int(sim.position[agent])
    width = int(g.offsets[v + 1] - g.offsets[v])
    if ss.in_turn:
        comm = g.motion[COMM] != 0.0
        p = ss.policy.probabilities(decisions(ss, sim, np.array([agent]), t, comm, agent))
        return int(g.offsets[v]) + int(choose(p[:, :width], ss.greedy, rng)[0])
    order = tuple(int(a) for a in sim.order[: sim.n_order[0]])
    key = (t, order)
    if key not in ss.memo:
        ss.memo.clear()
        comm = g.motion[COMM] != 0.0
        ds = decisions(ss, sim, np.array(order), t, comm, swapped=agent)
        ss.memo[key] = ss.policy.probabilities(ds)
    p = ss.memo[key][order.index(agent)]
    return int(g.offsets[v]) + int(choose(p[None, :width], ss.greedy, rng)[0])


def run_segment(g, sim, ss: GNNState, rng, acc, t_end, measure_from, nacc) -> None:
    """The compiled loop's visits, with each cycle's decisions in one batch or in turn."""
    found = np.zeros(sim.position.size, np.int64)
    comm = g.motion[COMM] != 0.0
    while stepping.visit_phase(g, sim, rng, acc, nacc, t_end, measure_from, found):
        m = int(sim.n_order[0])
        agents = sim.order[:m].copy()
        t = int(sim.t[0])
        if ss.in_turn:
            for wave in waves(ss, sim, agents):
                ds = decisions(ss, sim, wave, t, comm, alone=True)
                chosen = ss.policy.act(ds, ss.greedy, rng)
                for a, c in zip(wave, chosen, strict=True):
                    stepping.depart(g, sim, a, g.offsets[sim.position[a]] + c)
            continue
        chosen = ss.policy.act(decisions(ss, sim, agents, t, comm), ss.greedy, rng)
        ks = g.offsets[sim.position[agents]] + chosen
        stepping.depart_order(g, sim, ks.astype(np.int64))
    stepping.end_segment(g, sim, acc, nacc, t_end, measure_from)


GNN = Strategy(
    name="gnn",
    summary="Graph-neural patroller: one GNN policy for every map, trained on generated maps",
    params=GNNParams,
    prepare=prepare,
    decide=decide_py,
    decide_py=decide_py,
    run_segment=run_segment,
    on_change=on_change,
    messages=("idleness", "targets"),
    priorities="node feature: priority over the mean priority (trained with priority 1)",
)

__all__ = ["DEFAULT_POLICY", "GNN", "GNNParams", "GNNState", "decide_py", "run_segment"]
