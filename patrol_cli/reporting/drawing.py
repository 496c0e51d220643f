"""Map drawings: node positions and a drawing that later plots build on.

Territories and animations reuse :func:`layout` for positions and
:func:`draw_map` for the base picture. matplotlib is imported inside the
functions and only ``matplotlib.figure.Figure`` is used, so nothing touches
pyplot's global state and any backend (Agg included) works.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from patrol_cli.maps.graph import Graph
from patrol_cli.maps.info import distance_matrix

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

_STRESS_TOL = 1e-7
_STRESS_MAX_ITER = 1000


def layout(graph: Graph) -> np.ndarray:
    """Node positions (``float64[n, 2]``, row = node index).

    The map's coordinates when it has them; otherwise a deterministic layout in
    length units that minimises the Kamada-Kawai energy
    ``sum_ij (|x_i - x_j| - d_ij)^2 / d_ij^2`` over shortest-path lengths ``d_ij``
    (by stress majorization from a classical-MDS start; no random start, no scipy).

    Args:
        graph: The map.

    Returns:
        A fresh array of positions.
    """
    if graph.coords is not None:
        return np.array(graph.coords, dtype=np.float64)
    n = graph.n_nodes
    if n == 1:
        return np.zeros((1, 2))
    d = distance_matrix(graph)
    d = np.minimum(d, d.T)  # a drawing is symmetric: use the shorter way of a one-way pair
    return _stress_majorization(d, _classical_mds(d))


def _classical_mds(d: np.ndarray) -> np.ndarray:
    n = d.shape[0]
    centering = np.eye(n) - 1.0 / n
    b = -0.5 * centering @ (d**2) @ centering
    values, vectors = np.linalg.eigh(b)
    top = np.argsort(values)[::-1][:2]
    x = vectors[:, top] * np.sqrt(np.maximum(values[top], 1e-12))
    # Eigenvectors have an arbitrary sign: fix it so the layout is reproducible.
    signs = np.sign(x[np.argmax(np.abs(x), axis=0), [0, 1]])
    return x * np.where(signs == 0, 1.0, signs)


def _stress_majorization(d: np.ndarray, x: np.ndarray) -> np.ndarray:
    n = d.shape[0]
    off = ~np.eye(n, dtype=bool)
    w = np.zeros_like(d)
    w[off] = d[off] ** -2.0  # Kamada-Kawai spring constants
    v_pinv = np.linalg.pinv(np.diag(w.sum(axis=1)) - w)

    def stress(y: np.ndarray) -> float:
        dist = np.linalg.norm(y[:, None] - y[None, :], axis=-1)
        return float((w[off] * (dist[off] - d[off]) ** 2).sum())

    current = stress(x)
    for _ in range(_STRESS_MAX_ITER):
        dist = np.linalg.norm(x[:, None] - x[None, :], axis=-1)
        ratio = np.zeros_like(d)
        ratio[off] = np.where(dist[off] > 0, w[off] * d[off] / np.maximum(dist[off], 1e-300), 0)
        b = -ratio
        b[np.diag_indices(n)] = ratio.sum(axis=1)
        x = v_pinv @ (b @ x)
        new = stress(x)
        if current - new <= _STRESS_TOL * max(current, 1e-300):
            break
        current = new
    return x - x.mean(axis=0)


def draw_map(
    graph: Graph,
    ax: Axes | None = None,
    node_values: Sequence[float] | np.ndarray | None = None,
    cmap: str = "viridis",
    labels: bool = False,
    title: str | None = None,
) -> Figure:
    """Draw a map: edges as lines (arrows when directed), nodes as dots.

    Args:
        graph: The map.
        ax: Axes to draw into; default a new ``Figure`` with one axes.
        node_values: One number per node (index order) colouring the nodes through
            ``cmap``, with a colour bar; NaN draws grey. Default: one plain colour.
        cmap: A matplotlib colormap name.
        labels: Write each node's id next to it.
        title: Axes title; default the map name.

    Returns:
        The figure drawn into (``ax.figure`` when ``ax`` is given). Saving it is the
        caller's job.

    Raises:
        ValueError: When ``node_values`` does not hold one value per node.
    """
    import matplotlib as mpl
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyArrowPatch

    if ax is None:
        ax = Figure(figsize=(6.0, 6.0), layout="constrained").add_subplot()
    owner = ax.figure  # a Figure, or a SubFigure when ax lives in one
    pos = layout(graph)
    edges = graph.edge_list()
    n = graph.n_nodes
    node_size = float(np.clip(4000.0 / n, 12.0, 120.0))

    if graph.directed:
        for u, v, _ in edges:
            # Curve each arc a little so that u->v and v->u stay apart.
            ax.add_patch(
                FancyArrowPatch(
                    pos[u],
                    pos[v],
                    arrowstyle="-|>",
                    mutation_scale=9,
                    connectionstyle="arc3,rad=0.12",
                    color="0.45",
                    linewidth=0.9,
                    shrinkA=4,
                    shrinkB=4,
                    zorder=1,
                )
            )
    else:
        segments = [(pos[u], pos[v]) for u, v, _ in edges]
        ax.add_collection(LineCollection(segments, colors="0.55", linewidths=1.0, zorder=1))

    if node_values is None:
        ax.scatter(pos[:, 0], pos[:, 1], s=node_size, color="tab:blue", zorder=2)
    else:
        values = np.asarray(node_values, dtype=np.float64)
        if values.shape != (n,):
            raise ValueError(f"node_values must hold {n} values (one per node), got {values.shape}")
        colormap = mpl.colormaps[cmap].with_extremes(bad="0.8")
        dots = ax.scatter(
            pos[:, 0],
            pos[:, 1],
            s=node_size,
            c=values,
            cmap=colormap,
            plotnonfinite=True,
            zorder=2,
        )
        owner.colorbar(dots, ax=ax, shrink=0.8)
    if labels:
        for (x, y), node_id in zip(pos, graph.node_ids, strict=True):
            ax.annotate(
                node_id, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=7, zorder=3
            )

    ax.set_title(graph.name if title is None else title)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.05)
    ax.set_axis_off()
    return owner if isinstance(owner, Figure) else owner.figure
