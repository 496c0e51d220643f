"""The graph network: node embeddings, an actor over out-edges, a centralised critic.

Inputs are padded batches, one row per decision (:mod:`.batch`): ``x`` float[B, N, F]
node features, ``node_mask`` bool[B, N], the edges ``edge_src``, ``edge_dst`` long[B, E]
(node rows of the sample), ``edge_w`` float[B, E] their lengths and ``edge_mask``
bool[B, E], ``glob`` float[B, G], the deciding agent's node ``node`` long[B] and its
out-edges ``out_nodes`` long[B, K], ``out_w`` float[B, K] and ``action_mask`` bool[B, K].
The layers run on the batch flattened into one disjoint union of graphs
(:class:`Flat`): a sum over a node's in-edges is an ``index_add`` over the edges, with
no padding in the arithmetic.

Embedding: an encoding of each node's features plus one of the global features, then
``layers`` rounds of GraphSAGE-style message passing (Hamilton et al. 2017, the mean
aggregator) with the edge length in the message::

    m_v = mean_{u -> v} relu(A h_u + a · w_uv)
    h_v <- h_v + relu(LayerNorm(B [h_v, m_v]))

Nothing but messages along edges mixes nodes, so a decision depends on its ego graph
alone (:mod:`.batch`); what lies further is in the diffused features (:mod:`.features`).

Actor: the logit of out-edge v -> u is an MLP of ``[h_u, h_v, g, w_vu, w_vu · r/n]``
(g the global features' encoding), masked to the legal edges: a decentralised
policy, each agent scoring its own moves on what it knows. Critic (training only): an
MLP of ``[mean h, max h, h_v, glob]`` over the ego graph of the true state, which in a
world with messages may differ from the agent's view (MAPPO's centralised value, Yu
et al. 2022).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from patrol_cli.strategies.neural.features import GLOBAL_FEATURES, NODE_FEATURES


@dataclass(frozen=True)
class Architecture:
    """The shape of a network; a saved policy carries it, and it must match to load."""

    hidden: int = 64
    layers: int = 3
    node_features: int = NODE_FEATURES
    global_features: int = GLOBAL_FEATURES

    def as_dict(self) -> dict[str, int]:
        """The fields, as a policy file stores them."""
        return asdict(self)

    @property
    def hops(self) -> int:
        """The radius of the ego graph a decision depends on."""
        return self.layers + 1


class Flat:
    """A padded batch as one disjoint union of graphs (the layers' layout)."""

    def __init__(self, x, node_mask, edge_src, edge_dst, edge_w, edge_mask):
        b = x.shape[0]
        counts = node_mask.sum(1)
        self.offsets = torch.cumsum(counts, 0) - counts  # first row of each sample
        self.x = x[node_mask]
        self.graph = torch.repeat_interleave(torch.arange(b, device=x.device), counts)
        self.sizes = counts.clamp(min=1).to(x.dtype).unsqueeze(-1)
        base = self.offsets.unsqueeze(1)
        self.src = (edge_src + base)[edge_mask]
        self.dst = (edge_dst + base)[edge_mask]
        self.w = edge_w[edge_mask].unsqueeze(-1)
        rows = self.x.shape[0]
        deg = torch.bincount(self.dst, minlength=rows).clamp(min=1)
        self.in_degree = deg.to(x.dtype).unsqueeze(-1)
        self.batch = b

    def mean(self, h):
        """``[B, H]``: each graph's mean row."""
        out = h.new_zeros(self.batch, h.shape[1]).index_add_(0, self.graph, h)
        return out / self.sizes

    def max(self, h):
        out = h.new_full((self.batch, h.shape[1]), torch.finfo(h.dtype).min)
        index = self.graph.unsqueeze(-1).expand_as(h)
        return out.scatter_reduce(0, index, h, reduce="amax", include_self=True)


class Layer(nn.Module):
    """One round of message passing."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.message = nn.Linear(hidden, hidden)
        self.length = nn.Linear(1, hidden, bias=False)
        self.update = nn.Linear(2 * hidden, hidden)
        self.norm = nn.LayerNorm(hidden)

    def forward(self, h, flat: Flat):
        msg = torch.relu(self.message(h).index_select(0, flat.src) + self.length(flat.w))
        m = h.new_zeros(h.shape).index_add_(0, flat.dst, msg) / flat.in_degree
        return h + torch.relu(self.norm(self.update(torch.cat([h, m], dim=-1))))


class PatrolNet(nn.Module):
    """Embedding, actor and critic; see the module docstring."""

    def __init__(self, arch: Architecture) -> None:
        super().__init__()
        self.arch = arch
        h = arch.hidden
        self.encode = nn.Sequential(nn.Linear(arch.node_features, h), nn.ReLU(), nn.Linear(h, h))
        self.glob = nn.Linear(arch.global_features, h)
        self.rounds = nn.ModuleList(Layer(h) for _ in range(arch.layers))
        self.actor = nn.Sequential(nn.Linear(3 * h + 2, h), nn.ReLU(), nn.Linear(h, 1))
        self._last: tuple | None = None  # (x, graph inputs, result) of the last embed
        self.critic = nn.Sequential(
            nn.Linear(3 * h + arch.global_features, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU(),
            nn.Linear(h, 1),
        )  # fmt: skip

    def embed(self, x, node_mask, edge_src, edge_dst, edge_w, edge_mask, glob):
        """Node embeddings ``[rows, H]`` of the flattened batch, and the batch.

        Called again with the very same input tensors (the critic after the actor, on a
        batch whose view is the true state) it returns the same result, autograd graph
        included, instead of embedding twice.
        """
        inputs = (x, node_mask, edge_src, edge_dst, edge_w, edge_mask, glob)
        last = self._last
        if last is not None and all(a is b for a, b in zip(last[0], inputs, strict=True)):
            return last[1]
        flat = Flat(x, node_mask, edge_src, edge_dst, edge_w, edge_mask)
        h = self.encode(flat.x) + self.glob(glob).index_select(0, flat.graph)
        for layer in self.rounds:
            h = layer(h, flat)
        self._last = (inputs, (h, flat))
        return h, flat

    def forget(self) -> None:
        """Drop the last embedding (and the tensors it holds)."""
        self._last = None

    def logits(self, x, node_mask, edge_src, edge_dst, edge_w, edge_mask, glob, node,
               out_nodes, out_w, action_mask, graph_of=None):  # fmt: skip
        """``[B, K]``: each decision's scores of its out-edges, illegal ones at the minimum.

        Decision i is at row ``node[i]`` of graph ``graph_of[i]`` (default: graph i): the
        decisions of one cycle on one view share one graph (:func:`.batch.collate_groups`).
        """
        h, flat = self.embed(x, node_mask, edge_src, edge_dst, edge_w, edge_mask, glob)
        k = out_nodes.shape[1]
        if graph_of is not None:
            first, glob = flat.offsets[graph_of], glob[graph_of]
        else:
            first = flat.offsets
        h_u = h[out_nodes + first.unsqueeze(1)]
        h_v = h[node + first].unsqueeze(1).expand(-1, k, -1)
        c = self.glob(glob).unsqueeze(1).expand(-1, k, -1)
        w = out_w.unsqueeze(-1)
        per_node = glob[:, :1].unsqueeze(1).expand(-1, k, -1)
        z = self.actor(torch.cat([h_u, h_v, c, w, w * per_node], dim=-1)).squeeze(-1)
        return z.masked_fill(~action_mask, torch.finfo(z.dtype).min)

    def value(self, x, node_mask, edge_src, edge_dst, edge_w, edge_mask, glob, node):
        """``[B]``: the critic's value of each decision's state."""
        h, flat = self.embed(x, node_mask, edge_src, edge_dst, edge_w, edge_mask, glob)
        pooled = [flat.mean(h), flat.max(h), h[node + flat.offsets], glob]
        return self.critic(torch.cat(pooled, -1)).squeeze(-1)


class Actor(nn.Module):
    """The actor alone, as a module of named inputs (TorchRL's ``TensorDictModule``)."""

    def __init__(self, net: PatrolNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, *inputs):
        """:meth:`PatrolNet.logits`."""
        return self.net.logits(*inputs)


class Critic(nn.Module):
    """The critic alone, on the true state's features."""

    def __init__(self, net: PatrolNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, *inputs):
        """:meth:`PatrolNet.value`, ``[B, 1]``."""
        return self.net.value(*inputs).unsqueeze(-1)


_GRAPH = ("node_mask", "edge_src", "edge_dst", "edge_w", "edge_mask")
#: The inputs of :meth:`PatrolNet.logits` and of :meth:`PatrolNet.value`, by batch key.
ACTOR_KEYS = ("x", *_GRAPH, "glob", "node", "out_nodes", "out_w", "action_mask")
CRITIC_KEYS = ("x_true", *_GRAPH, "glob_true", "node")

__all__ = ["ACTOR_KEYS", "CRITIC_KEYS", "Actor", "Architecture", "Critic", "PatrolNet"]
