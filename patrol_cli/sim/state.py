r"""Array containers the compiled loop eats: the graph, the simulator state, the accumulators.

All are ``NamedTuple``\\ s of numpy arrays, so numba compiles them as records and
every field stays mutable in place. Scalars that change live in one-element arrays.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from patrol_cli.errors import PatrolError
from patrol_cli.sim.pcg64 import STATE

#: ``arrive_at`` of an agent that is not (or no longer) in the patrol: never reached
#: (the kernel's calendar leaves it out).
PARKED = np.int64(2**62)

# The slots of ``KGraph.motion`` (see :mod:`patrol_cli.sim.world`): whether the world is
# not the ideal one, the noise's kind and two parameters, in cycles the dwell, the
# interference stop, its refractory period and its distance (-1: no interference); and
# whether agents share idleness by messages, their delay in cycles and loss probability;
# the cycles per time unit, and the seconds per cycle of a robot of the sources (strategies
# whose sources set durations in seconds read them; see patrol_cli.sim.world).
(ACTIVE, NOISE, NOISE_A, NOISE_B, DWELL, STOP, REFRACTORY, NEAR, COMM, DELAY, LOSS,
 RESOLUTION, SECONDS) = range(13)  # fmt: skip
MOTION = 13
NO_NOISE, UNIFORM, LOGNORMAL = 0, 1, 2
#: Lognormal noise: the normal draw is clipped to this many standard deviations.
Z_CLIP = 6.0
IDEAL_MOTION = np.array([0, NO_NOISE, 0, 0, 0, 0, 0, -1, 0, 0, 0, 1, 1], np.float64)
IDEAL_MOTION.setflags(write=False)


class KGraph(NamedTuple):
    """The graph as the kernel sees it: CSR, travel times in cycles, the world's motion.

    ``travel`` is the nominal travel time strategies plan with (the spec's speed and
    the world's resolution). The other three fields are the world of
    :mod:`patrol_cli.sim.world`: in the ideal world ``motion[ACTIVE]`` is 0 and the
    kernel reads ``travel`` alone.
    """

    offsets: np.ndarray  # int64[n+1]
    neighbors: np.ndarray  # int64[m]
    travel: np.ndarray  # int64[m], cycles per CSR edge
    agent_travel: np.ndarray  # int64[r, m]: each agent's own travel (int64[1, m] when ideal)
    motion: np.ndarray  # float64[MOTION]: the world's parameters (sim.world)
    longest: np.ndarray  # int64[1]: the most cycles one action can take
    reach: np.ndarray  # bool[n, n]: a message from u reaches an agent at w (bool[1, 1]: all)


class SimState(NamedTuple):
    """Everything that evolves in a run, apart from the strategy's own state.

    An agent with ``arrive_at[a] <= t[0]`` stands on ``position[a]``; otherwise it
    is on CSR edge ``edge[a]`` from ``origin[a]`` (decided at ``depart_at[a]``) to
    ``position[a]``. In a world with waits (a dwell, an interference stop) it leaves
    ``origin[a]`` at ``leave_at[a] >= depart_at[a]``; in the ideal world it leaves
    when it decides and ``leave_at`` is not kept.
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
    leave_at: np.ndarray  # int64[r]: cycle the agent leaves origin (a world with waits)
    calm_until: np.ndarray  # int64[r]: no interference stop before this cycle
    noise_rng: np.ndarray  # uint64[STATE]: the travel-time noise's own PCG64 generator
    belief: np.ndarray  # int64[r, n]: each agent's last visits as it knows them (messages)
    mail: np.ndarray  # int64[Q, 3 + words]: visits in flight: (due, node, visited at, to bits)
    mail_ends: np.ndarray  # int64[2]: head and tail of the ring ``mail`` (Q a power of 2)
    comm_rng: np.ndarray  # uint64[STATE]: the message loss's own PCG64 generator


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


def kgraph(
    offsets: np.ndarray,
    neighbors: np.ndarray,
    travel: np.ndarray,
    agent_travel: np.ndarray | None = None,
    motion: np.ndarray | None = None,
    longest: int | None = None,
    reach: np.ndarray | None = None,
) -> KGraph:
    """Pack CSR arrays as contiguous int64 for the kernel; without a world, the ideal one."""
    as64 = np.ascontiguousarray
    travel = as64(travel, np.int64)
    if agent_travel is None:
        agent_travel = travel.reshape(1, -1)
    if motion is None:
        motion = IDEAL_MOTION
    if longest is None:
        longest = int(travel.max()) if travel.size else 1
    return KGraph(
        as64(offsets, dtype=np.int64),
        as64(neighbors, dtype=np.int64),
        travel,
        as64(agent_travel, np.int64),
        np.array(motion, np.float64),
        np.array([longest], np.int64),
        np.ones((1, 1), np.bool_) if reach is None else np.ascontiguousarray(reach, np.bool_),
    )


def new_state(n_nodes: int, starts: np.ndarray) -> SimState:
    """The state at t = 0: agents on their start nodes, about to arrive there at cycle 0.

    Without messages (:func:`with_mail` adds them) every agent knows every visit.
    """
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
        leave_at=np.zeros(r, np.int64),
        calm_until=np.zeros(r, np.int64),
        noise_rng=np.zeros(STATE, np.uint64),
        belief=np.zeros((1, 1), np.int64),
        mail=np.zeros((1, 4), np.int64),
        mail_ends=np.zeros(2, np.int64),
        comm_rng=np.zeros(STATE, np.uint64),
    )


def with_mail(sim: SimState, n_nodes: int, capacity: int) -> SimState:
    """``sim`` with a belief per agent and a mailbox of ``capacity`` (a power of 2) visits."""
    r = sim.position.size
    words = (r + 63) >> 6
    return sim._replace(
        belief=np.zeros((r, n_nodes), np.int64), mail=np.zeros((capacity, 3 + words), np.int64)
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
