r"""Array containers the compiled loop eats: the graph, the simulator state, the accumulators.

All are ``NamedTuple``\\ s of numpy arrays, so numba compiles them as records and
every field stays mutable in place. Scalars that change live in one-element arrays.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from patrol_cli.errors import PatrolError

#: ``arrive_at`` of an agent that is not (or no longer) in the patrol: never reached
#: (the kernel's calendar leaves it out).
PARKED = np.int64(2**62)


class KGraph(NamedTuple):
    """The graph as the kernel sees it (CSR, travel times in cycles)."""

    offsets: np.ndarray  # int64[n+1]
    neighbors: np.ndarray  # int64[m]
    travel: np.ndarray  # int64[m], cycles per CSR edge


class SimState(NamedTuple):
    """Everything that evolves in a run, apart from the strategy's own state.

    An agent with ``arrive_at[a] <= t[0]`` stands on ``position[a]``; otherwise it
    is on CSR edge ``edge[a]`` from ``origin[a]`` (left at ``depart_at[a]``) to
    ``position[a]``.
    """

    t: np.ndarray  # int64[1]: every event at or before t[0] is processed
    position: np.ndarray  # int64[r]: current node, or target while in transit
    origin: np.ndarray  # int64[r]: node the agent last left (its start node before)
    edge: np.ndarray  # int64[r]: CSR edge being walked; -1 before the first decision
    depart_at: np.ndarray  # int64[r]
    arrive_at: np.ndarray  # int64[r]: cycle of the next arrival (= decision)
    last_visit: np.ndarray  # int64[n]
    order: np.ndarray  # int64[r]: scratch, the arriving agents of the current cycle
    n_order: np.ndarray  # int64[1]: how many entries of order are valid


class Acc(NamedTuple):
    """Accumulators of one measured window; see :mod:`patrol_cli.sim.metrics`."""

    node_integral: np.ndarray  # int64[n]: sum of I_v(t) over the window's cycles
    node_visits: np.ndarray  # int64[n]
    agent_node_visits: np.ndarray  # int64[r, n]
    worst: np.ndarray  # int64[1]
    interval_count: np.ndarray  # int64[1]
    interval_sum: np.ndarray  # int64[1]
    interval_sq: np.ndarray  # float64[1]
    interval_max: np.ndarray  # int64[1]
    decisions: np.ndarray  # int64[1]


class NodeAcc(NamedTuple):
    """Per-node accumulators of one window, for the priority-weighted metrics.

    With these and ``Acc.node_integral`` any priority vector weights a window after
    the fact: weighted figures are sums and maxima over nodes of ``p_v`` x a node's own.
    """

    node_worst: np.ndarray  # int64[n]: max of I_v(t) over the window's cycles
    node_interval_sum: np.ndarray  # int64[n]: sum of the visit intervals at v
    node_interval_sq: np.ndarray  # float64[n]: sum of their squares
    node_interval_max: np.ndarray  # int64[n]: the longest


def new_node_acc(n_nodes: int) -> NodeAcc:
    """Zeroed per-node accumulators for one window."""
    return NodeAcc(
        node_worst=np.zeros(n_nodes, np.int64),
        node_interval_sum=np.zeros(n_nodes, np.int64),
        node_interval_sq=np.zeros(n_nodes, np.float64),
        node_interval_max=np.zeros(n_nodes, np.int64),
    )


def kgraph(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray) -> KGraph:
    """Pack CSR arrays as contiguous int64 for the kernel."""
    as64 = np.ascontiguousarray
    return KGraph(
        as64(offsets, dtype=np.int64), as64(neighbors, dtype=np.int64), as64(travel, np.int64)
    )


def new_state(n_nodes: int, starts: np.ndarray) -> SimState:
    """The state at t = 0: agents on their start nodes, about to arrive there at cycle 0."""
    starts = np.asarray(starts, dtype=np.int64)
    r = starts.size
    if r < 1:
        raise PatrolError("agents: a run needs at least one agent")
    return SimState(
        t=np.full(1, -1, np.int64),
        position=starts.copy(),
        origin=starts.copy(),
        edge=np.full(r, -1, np.int64),
        depart_at=np.zeros(r, np.int64),
        arrive_at=np.zeros(r, np.int64),
        last_visit=np.zeros(n_nodes, np.int64),
        order=np.zeros(r, np.int64),
        n_order=np.zeros(1, np.int64),
    )


def new_acc(n_nodes: int, n_agents: int) -> Acc:
    """Zeroed accumulators for one window."""
    return Acc(
        node_integral=np.zeros(n_nodes, np.int64),
        node_visits=np.zeros(n_nodes, np.int64),
        agent_node_visits=np.zeros((n_agents, n_nodes), np.int64),
        worst=np.zeros(1, np.int64),
        interval_count=np.zeros(1, np.int64),
        interval_sum=np.zeros(1, np.int64),
        interval_sq=np.zeros(1, np.float64),
        interval_max=np.zeros(1, np.int64),
        decisions=np.zeros(1, np.int64),
    )


def copy_tuple(tup: NamedTuple) -> NamedTuple:
    """A deep copy of a NamedTuple of arrays (and scalars)."""
    cls: Any = type(tup)
    return cls(*(np.array(x, copy=True) if isinstance(x, np.ndarray) else x for x in tup))


def start_nodes(
    n_nodes: int, n_agents: int, start: str | list[int], rng: np.random.Generator
) -> np.ndarray:
    """Start nodes for ``start: random | same`` or an explicit list of node indices.

    ``random`` draws distinct nodes; ``same`` puts every agent on one drawn node.
    """
    if isinstance(start, str):
        if start == "random":
            if n_agents > n_nodes:
                raise PatrolError(
                    f"agents: start 'random' needs distinct nodes, but {n_agents} agents "
                    f"> {n_nodes} nodes"
                )
            return rng.permutation(n_nodes)[:n_agents].astype(np.int64)
        if start == "same":
            return np.full(n_agents, randint(rng, n_nodes), np.int64)
        raise PatrolError(f"start: must be 'random', 'same' or a list of node ids, not {start!r}")
    nodes = np.asarray(list(start), dtype=np.int64)
    if nodes.size != n_agents:
        raise PatrolError(f"start: lists {nodes.size} nodes for {n_agents} agents")
    return nodes


def randint(rng: np.random.Generator, k: int) -> int:
    """``randint(k)`` exactly as the kernel draws it (see semantics)."""
    return min(int(rng.random() * k), k - 1)
