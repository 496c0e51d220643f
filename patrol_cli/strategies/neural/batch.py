"""Decisions of agents, padded into one batch of tensors for the network.

A :class:`Decision` is one agent about to choose an out-edge: the view of its map,
its node features and global features (:mod:`.features`), and those of the true
state for the critic (the same arrays in a world without messages).

The network's ``L`` rounds of message passing make an out-neighbour's embedding a
function of the nodes within ``L`` hops of it, so a decision at ``v`` depends on the
nodes within ``L + 1`` hops of ``v`` and nothing else (:mod:`.model`): its *ego
graph*. :func:`collate` cuts each decision's ego graph out of its map (nodes within
``L + 1`` hops along edges either way, ``v`` first, and the edges among them) and pads
the batch to the largest: node rows to ``N``, edges to ``E``, out-edges to ``K``. The
cost of a decision is then that of its neighbourhood, whatever the map's size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from patrol_cli.strategies.neural.features import MapView


@dataclass(frozen=True)
class Decision:
    """One agent's decision input."""

    view: MapView
    x: np.ndarray  # float32[n, F]: the agent's view
    glob: np.ndarray  # float32[G]
    node: int
    x_true: np.ndarray  # float32[n, F]: the true state (the critic's)
    glob_true: np.ndarray


@dataclass(frozen=True)
class Ego:
    """The ego graph of one node: map rows, edges in local rows, the out-edges."""

    nodes: np.ndarray  # int64[k]: map node of each local row; row 0 is the centre
    src: np.ndarray  # int64[e]
    dst: np.ndarray  # int64[e]
    w: np.ndarray  # float32[e]
    out_nodes: np.ndarray  # int64[d]: local row of each out-neighbour, in CSR order
    out_w: np.ndarray  # float32[d]


def ego(view: MapView, v: int, hops: int) -> Ego:
    """The nodes within ``hops`` of ``v`` (either direction) and the edges among them."""
    key = (v, hops)
    cached = view.egos.get(key)
    if cached is not None:
        return cached
    seen = {v: 0}
    frontier = [v]
    for _ in range(hops):
        nxt = []
        for u in frontier:
            lo, hi = view.offsets[u], view.offsets[u + 1]
            for w in (*view.neighbors[lo:hi], *view.nbr[u][view.nbr_mask[u]]):
                w = int(w)
                if w not in seen:
                    seen[w] = len(seen)
                    nxt.append(w)
        frontier = nxt
    nodes = np.fromiter(seen, np.int64, len(seen))
    local = np.full(view.n, -1, np.int64)
    local[nodes] = np.arange(nodes.size)
    inside = (local[view.edge_src] >= 0) & (local[view.neighbors] >= 0)
    lo, hi = view.offsets[v], view.offsets[v + 1]
    out = Ego(
        nodes=nodes,
        src=local[view.edge_src[inside]],
        dst=local[view.neighbors[inside]],
        w=view.edge_w[inside],
        out_nodes=local[view.neighbors[lo:hi]],
        out_w=view.edge_w[lo:hi],
    )
    view.egos[key] = out
    return out


def collate(
    decisions: list[Decision], hops: int, dtype: torch.dtype = torch.float32, critic: bool = True
) -> dict[str, torch.Tensor]:
    """The padded batch of ``decisions`` (keys of :data:`~.model.ACTOR_KEYS`, the critic's).

    ``hops`` is the network's rounds plus one. With ``critic``, ``x_true`` is the very
    tensor ``x`` when every decision's view is the true state (the network then embeds
    once for both, :meth:`~.model.PatrolNet.embed`).
    """
    egos = [ego(d.view, d.node, hops) for d in decisions]
    b = len(decisions)
    n = max(e.nodes.size for e in egos)
    m = max(e.src.size for e in egos)
    k = max(e.out_nodes.size for e in egos)
    f = decisions[0].x.shape[1]
    npdtype = np.float64 if dtype == torch.float64 else np.float32
    x = np.zeros((b, n, f), npdtype)
    node_mask = np.zeros((b, n), bool)
    edge_src = np.zeros((b, m), np.int64)
    edge_dst = np.zeros((b, m), np.int64)
    edge_w = np.zeros((b, m), npdtype)
    edge_mask = np.zeros((b, m), bool)
    out_nodes = np.zeros((b, k), np.int64)
    out_w = np.zeros((b, k), npdtype)
    action_mask = np.zeros((b, k), bool)
    same = all(d.x is d.x_true for d in decisions)
    x_true = np.zeros((b, n, f), npdtype) if critic and not same else None
    for i, (d, e) in enumerate(zip(decisions, egos, strict=True)):
        size, edges, degree = e.nodes.size, e.src.size, e.out_nodes.size
        x[i, :size] = d.x[e.nodes]
        node_mask[i, :size] = True
        edge_src[i, :edges] = e.src
        edge_dst[i, :edges] = e.dst
        edge_w[i, :edges] = e.w
        edge_mask[i, :edges] = True
        out_nodes[i, :degree] = e.out_nodes
        out_w[i, :degree] = e.out_w
        action_mask[i, :degree] = True
        if x_true is not None:
            x_true[i, :size] = d.x_true[e.nodes]
    xt = torch.from_numpy(x)
    batch = {
        "x": xt,
        "node_mask": torch.from_numpy(node_mask),
        "edge_src": torch.from_numpy(edge_src),
        "edge_dst": torch.from_numpy(edge_dst),
        "edge_w": torch.from_numpy(edge_w),
        "edge_mask": torch.from_numpy(edge_mask),
        "glob": torch.from_numpy(np.stack([d.glob for d in decisions]).astype(npdtype)),
        "node": torch.zeros(b, dtype=torch.int64),  # the centre is every ego graph's row 0
        "out_nodes": torch.from_numpy(out_nodes),
        "out_w": torch.from_numpy(out_w),
        "action_mask": torch.from_numpy(action_mask),
    }
    if critic:
        batch["x_true"] = xt if x_true is None else torch.from_numpy(x_true)
        glob_true = np.stack([d.glob_true for d in decisions]).astype(npdtype)
        batch["glob_true"] = batch["glob"] if same else torch.from_numpy(glob_true)
    return batch


def collate_groups(
    decisions: list[Decision], hops: int, dtype: torch.dtype = torch.float32
) -> dict[str, torch.Tensor]:
    """The actor's inputs with one graph per group of decisions that share a view.

    Decisions on the same map view and the same features (the agents of one cycle of one
    run, in a world without messages) share the union of their ego graphs: a node's
    embedding there equals its embedding in each ego graph that needs it (message passing
    reaches no further than a ball's radius), so one embedding serves the group. Adds
    ``graph_of`` (the graph of each decision) to :func:`collate`'s actor keys.
    """
    groups: dict[tuple[int, int], list[int]] = {}
    for i, d in enumerate(decisions):
        groups.setdefault((id(d.view), id(d.x)), []).append(i)
    graphs = []
    for rows in groups.values():
        view = decisions[rows[0]].view
        balls = [ego(view, decisions[i].node, hops) for i in rows]
        nodes = np.unique(np.concatenate([e.nodes for e in balls]))
        local = np.full(view.n, -1, np.int64)
        local[nodes] = np.arange(nodes.size)
        inside = (local[view.edge_src] >= 0) & (local[view.neighbors] >= 0)
        graphs.append((rows, view, nodes, local, inside))
    g, b = len(graphs), len(decisions)
    n = max(nodes.size for _, _, nodes, _, _ in graphs)
    m = max(int(inside.sum()) for *_, inside in graphs)
    k = max(int(d.view.out_degree[d.node]) for d in decisions)
    f = decisions[0].x.shape[1]
    npdtype = np.float64 if dtype == torch.float64 else np.float32
    x = np.zeros((g, n, f), npdtype)
    node_mask = np.zeros((g, n), bool)
    edge_src = np.zeros((g, m), np.int64)
    edge_dst = np.zeros((g, m), np.int64)
    edge_w = np.zeros((g, m), npdtype)
    edge_mask = np.zeros((g, m), bool)
    glob = np.zeros((g, decisions[0].glob.size), npdtype)
    node = np.zeros(b, np.int64)
    graph_of = np.zeros(b, np.int64)
    out_nodes = np.zeros((b, k), np.int64)
    out_w = np.zeros((b, k), npdtype)
    action_mask = np.zeros((b, k), bool)
    for j, (rows, view, nodes, local, inside) in enumerate(graphs):
        d0 = decisions[rows[0]]
        x[j, : nodes.size] = d0.x[nodes]
        node_mask[j, : nodes.size] = True
        e = int(inside.sum())
        edge_src[j, :e] = local[view.edge_src[inside]]
        edge_dst[j, :e] = local[view.neighbors[inside]]
        edge_w[j, :e] = view.edge_w[inside]
        edge_mask[j, :e] = True
        glob[j] = d0.glob
        for i in rows:
            v = decisions[i].node
            lo, hi = view.offsets[v], view.offsets[v + 1]
            node[i], graph_of[i] = local[v], j
            out_nodes[i, : hi - lo] = local[view.neighbors[lo:hi]]
            out_w[i, : hi - lo] = view.edge_w[lo:hi]
            action_mask[i, : hi - lo] = True
    arrays = {"x": x, "node_mask": node_mask, "edge_src": edge_src, "edge_dst": edge_dst,
              "edge_w": edge_w, "edge_mask": edge_mask, "glob": glob, "node": node,
              "out_nodes": out_nodes, "out_w": out_w, "action_mask": action_mask,
              "graph_of": graph_of}  # fmt: skip
    return {key: torch.from_numpy(a) for key, a in arrays.items()}


__all__ = ["Decision", "Ego", "collate", "collate_groups", "ego"]
