"""What a graph-neural patroller sees: node features of one agent's view, without torch.

One agent deciding at node ``v`` at cycle ``t`` sees the map (its CSR and nominal
travel times), the idleness of every node as it knows it (the shared last visits, or
its own belief in a world with messages, :mod:`patrol_cli.sim.world`), the node
priorities, and the targets of the agents in transit (announced intentions,
exchanged perfectly in every world, as GBLA's are). Everything is made free of the
map's scale, so one network serves every map and team:

* times are divided by ``S = n · mean travel / r``, the interval at which r agents
  spread evenly over a closed walk of the n nodes would revisit each node;
* edge lengths by the map's mean travel time.

Node features (:data:`NODE_FEATURES`, columns of :func:`node_features`):

0. ``min(I_v / S, CAP)``, the idleness;
1. ``log1p(I_v / S)``;
2. the priority over the mean priority;
3. how many agents are heading to v (in transit), at most 3;
4. ``exp(-eta_v / S)``, eta_v the cycles until the first of them arrives (0: none);
5. how many agents stand at v (among them those deciding now), at most 3;
6. the out-degree over 4;
7.-10. the idleness averaged over 2, 4, 8 and 16 rounds of neighbour averaging
   (a diffusion that carries where idle regions lie further than the network's layers
   reach);
11. the largest idleness within 8 hops, decayed by 0.9 per hop.

When the agents of one cycle decide *together*, those that decided in this cycle are
seen where they stood when the cycle began (at their node, heading nowhere): every
agent of the cycle decides on the same picture, so a batched decision and one agent at
a time agree (tested). When they decide *in turn* (``in_turn``), an agent that decided
earlier in the cycle is seen on its way to its target, as an announced intention.

Global features (:data:`GLOBAL_FEATURES`): ``r / n``, ``log(n) / 5``, the mean and the
largest idleness over S (capped).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from patrol_cli.sim.state import PARKED

NODE_FEATURES = 12
GLOBAL_FEATURES = 4
#: Names the features above; a policy file trained on another layout is refused.
LAYOUT = (
    "nodes: idle/S, log1p, priority, heading, exp(-eta/S), here, degree/4, diffused 2/4/8/16, "
    "max 8 hops x0.9; global: r/n, log(n)/5, mean idle, max idle; S = n mean travel / r"
)
#: Idleness over S above this is clipped (a node unvisited for ten revisit intervals).
CAP = 10.0
_DIFFUSION = np.array([2, 4, 8, 16])
_MAX_HOPS, _MAX_DECAY = 8, 0.9


@dataclass(frozen=True)
class MapView:
    """The fixed part of what agents on one map see: its graph, padded for batching.

    Attributes:
        n: Nodes.
        offsets, neighbors, travel: The CSR and nominal travel times (cycles).
        nbr: ``int64[n, D]`` each node's in-neighbours, padded with ``n`` (D the largest
            in-degree).
        nbr_w: ``float32[n, D]`` their edge's travel time over the mean, 0 for padding.
        nbr_mask: ``bool[n, D]``.
        nbr_count: ``int64[n]`` the in-degrees.
        edge_src: ``int64[m]`` each CSR edge's tail (``neighbors`` holds its head).
        edge_w: ``float32[m]`` its travel time over the mean.
        out_degree: ``int64[n]``.
        priority: ``float64[n]`` over its mean.
        mean_travel: Mean travel time of an edge (cycles).
    """

    n: int
    offsets: np.ndarray
    neighbors: np.ndarray
    travel: np.ndarray
    nbr: np.ndarray
    nbr_w: np.ndarray
    nbr_mask: np.ndarray
    nbr_count: np.ndarray
    edge_src: np.ndarray
    edge_w: np.ndarray
    out_degree: np.ndarray
    priority: np.ndarray
    mean_travel: float
    #: Ego graphs cut so far (:func:`patrol_cli.strategies.neural.batch.ego`), by (node, hops).
    egos: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def max_in_degree(self) -> int:
        """The largest in-degree (the width of ``nbr``)."""
        return int(self.nbr.shape[1])

    @property
    def max_out_degree(self) -> int:
        """The largest out-degree: the most moves an agent can have."""
        return int(self.out_degree.max())

    def scale(self, agents: int) -> float:
        """S: the even revisit interval of ``agents`` agents, in cycles."""
        return self.n * self.mean_travel / max(1, agents)


def map_view(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray,
             priority: np.ndarray | None = None) -> MapView:  # fmt: skip
    """The :class:`MapView` of a CSR graph with its travel times in cycles."""
    n = offsets.size - 1
    src = np.repeat(np.arange(n), np.diff(offsets))
    dst = np.asarray(neighbors, np.int64)
    mean_travel = float(np.mean(travel))
    in_deg = np.bincount(dst, minlength=n)
    width = max(1, int(in_deg.max()))
    nbr = np.full((n, width), n, np.int64)
    nbr_w = np.zeros((n, width), np.float32)
    order = np.argsort(dst, kind="stable")
    slot = np.arange(dst.size) - np.repeat(np.cumsum(in_deg) - in_deg, in_deg)
    nbr[dst[order], slot] = src[order]
    nbr_w[dst[order], slot] = np.asarray(travel, np.float64)[order] / mean_travel
    p = np.ones(n) if priority is None else np.asarray(priority, np.float64)
    return MapView(
        n=n,
        offsets=np.asarray(offsets, np.int64),
        neighbors=dst,
        travel=np.asarray(travel, np.int64),
        nbr=nbr,
        nbr_w=nbr_w,
        nbr_mask=nbr < n,
        nbr_count=(nbr < n).sum(axis=1).astype(np.int64),
        edge_src=src,
        edge_w=(np.asarray(travel, np.float64) / mean_travel).astype(np.float32),
        out_degree=np.diff(offsets).astype(np.int64),
        priority=p / p.mean(),
        mean_travel=mean_travel,
    )


def _neighbour_mean(view: MapView, x: np.ndarray) -> np.ndarray:
    padded = np.append(x, 0.0)
    total = np.zeros(view.n)
    for j in range(view.nbr.shape[1]):  # slot by slot, the compiled loop's order
        total += padded[view.nbr[:, j]]
    return total / np.maximum(1, view.nbr_mask.sum(axis=1))


def node_features_py(
    view: MapView,
    known: np.ndarray,
    t: int,
    position: np.ndarray,
    origin: np.ndarray,
    depart_at: np.ndarray,
    arrive_at: np.ndarray,
    agents: int,
    priority: np.ndarray | None = None,
    in_turn: bool = False,
) -> np.ndarray:
    """The plain-numpy twin of :func:`node_features`."""
    s = view.scale(agents)
    idle = np.minimum((t - known.astype(np.float64)) / s, CAP)
    x = np.empty((view.n, NODE_FEATURES), np.float64)
    x[:, 0] = idle
    x[:, 1] = np.log1p(idle)
    x[:, 2] = _priority(view, priority)
    live = arrive_at < PARKED
    # Deciding together, an agent that decided in this cycle is seen where it stood: at
    # origin, heading nowhere; in turn, it is seen on its way.
    moving = live & (arrive_at > t) & (depart_at < t + int(in_turn))
    standing = live & ~moving
    here = np.where(standing & (depart_at == t), origin, position)[standing]
    heading = np.bincount(position[moving], minlength=view.n)
    eta = np.full(view.n, np.inf)
    np.minimum.at(eta, position[moving], (arrive_at[moving] - t).astype(np.float64))
    x[:, 3] = np.minimum(heading, 3)
    x[:, 4] = np.exp(-eta / s)
    x[:, 5] = np.minimum(np.bincount(here, minlength=view.n), 3)
    x[:, 6] = view.out_degree / 4.0
    d = idle
    done = 0
    for i, rounds in enumerate(_DIFFUSION):
        for _ in range(rounds - done):
            d = 0.5 * (d + _neighbour_mean(view, d))
        done = rounds
        x[:, 7 + i] = d
    m = idle.copy()
    for _ in range(_MAX_HOPS):
        m = np.maximum(m, _MAX_DECAY * np.append(m, 0.0)[view.nbr].max(axis=1))
    x[:, 11] = m
    return x.astype(np.float32)


def _priority(view: MapView, priority: np.ndarray | None) -> np.ndarray:
    return view.priority if priority is None else priority / np.mean(priority)


@njit(cache=True)
def _features(nbr, nbr_count, out_degree, prio, known, t, s, position, origin, depart_at,
              arrive_at, seen_from, x):  # fmt: skip
    n, width = nbr.shape
    for v in range(n):
        idle = min((t - float(known[v])) / s, CAP)
        x[v, 0] = idle
        x[v, 1] = np.log1p(idle)
        x[v, 2] = prio[v]
        x[v, 3] = 0.0
        x[v, 4] = np.inf  # eta, until it is turned into exp(-eta / s)
        x[v, 5] = 0.0
        x[v, 6] = out_degree[v] / 4.0
    for a in range(position.size):
        if arrive_at[a] >= PARKED:
            continue
        if arrive_at[a] > t and depart_at[a] < seen_from:
            u = position[a]
            x[u, 3] += 1.0
            x[u, 4] = min(x[u, 4], float(arrive_at[a] - t))
        else:
            u = origin[a] if depart_at[a] == t else position[a]
            x[u, 5] += 1.0
    for v in range(n):
        x[v, 3] = min(x[v, 3], 3.0)
        x[v, 4] = np.exp(-x[v, 4] / s)
        x[v, 5] = min(x[v, 5], 3.0)
    d = x[:, 0].copy()
    nxt = np.empty(n)
    done = 0
    for i in range(len(_DIFFUSION)):
        for _ in range(_DIFFUSION[i] - done):
            for v in range(n):
                total = 0.0
                for j in range(width):
                    u = nbr[v, j]
                    total += d[u] if u < n else 0.0
                nxt[v] = 0.5 * (d[v] + total / max(1, nbr_count[v]))
            d[:] = nxt
        done = _DIFFUSION[i]
        x[:, 7 + i] = d
    m = x[:, 0].copy()
    for _ in range(_MAX_HOPS):
        for v in range(n):
            best = 0.0
            for j in range(width):
                u = nbr[v, j]
                best = max(best, m[u] if u < n else 0.0)
            nxt[v] = max(m[v], _MAX_DECAY * best)
        m[:] = nxt
    x[:, 11] = m


def node_features(
    view: MapView,
    known: np.ndarray,
    t: int,
    position: np.ndarray,
    origin: np.ndarray,
    depart_at: np.ndarray,
    arrive_at: np.ndarray,
    agents: int,
    priority: np.ndarray | None = None,
    in_turn: bool = False,
) -> np.ndarray:
    """``float32[n, NODE_FEATURES]``: the features of one view (``known``: its last visits).

    ``priority`` overrides the map's (after a ``priority`` event), as given; ``in_turn``:
    agents that departed in this cycle are seen heading to their targets. Compiled;
    :func:`node_features_py` is its twin (equal, tested).
    """
    x = np.empty((view.n, NODE_FEATURES), np.float64)
    _features(view.nbr, view.nbr_count, view.out_degree, _priority(view, priority),
              np.asarray(known, np.int64), np.int64(t), float(view.scale(agents)), position,
              origin, depart_at, arrive_at, np.int64(t + int(in_turn)), x)  # fmt: skip
    return x.astype(np.float32)


def global_features(view: MapView, x: np.ndarray, agents: int) -> np.ndarray:
    """``float32[GLOBAL_FEATURES]`` of one view, from its node features ``x``."""
    return np.array(
        [agents / view.n, np.log(view.n) / 5.0, x[:, 0].mean(), x[:, 0].max()], np.float32
    )


__all__ = [
    "CAP",
    "GLOBAL_FEATURES",
    "LAYOUT",
    "NODE_FEATURES",
    "MapView",
    "global_features",
    "map_view",
    "node_features",
    "node_features_py",
]
