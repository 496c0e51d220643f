"""Idleness metrics of one measured window (Santana et al. 2004 §2, eq. 1)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from patrol_cli.sim.state import Acc, NodeAcc


@dataclass(frozen=True)
class Metrics:
    """The idleness criteria over a window of ``cycles`` cycles.

    Attributes:
        cycles: Number of measured cycles.
        agents: Population size.
        nodes: Number of nodes.
        average_idleness: Mean over the window's cycles of the graph idleness.
        worst_idleness: Max over nodes and cycles of node idleness.
        normalized_average_idleness: eq. (1): average x agents / nodes.
        normalized_worst_idleness: eq. (1): worst x agents / nodes.
        interval_mean: Mean interval between consecutive visits of a node.
        interval_qmean: Quadratic mean of those intervals.
        interval_max: Longest of those intervals.
        node_idleness_std: Std over nodes of each node's mean idleness.
        unvisited_nodes: Nodes no agent visited during the window.
        decisions: Agent decisions made during the window.
        weighted_average_idleness: Mean over cycles and nodes of ``p_v · I_v(t)``
            (M2Bench's node-weighted average graph idleness, divided by the number of
            nodes; see :mod:`patrol_cli.sim.semantics`).
        weighted_worst_idleness: Max over nodes and cycles of ``p_v · I_v(t)`` (M2Bench's
            weighted worst idleness).
        normalized_weighted_average_idleness: eq. (1) applied to the weighted average.
        normalized_weighted_worst_idleness: eq. (1) applied to the weighted worst.
        weighted_interval_mean: Mean of ``p_v · tau`` over the window's visit intervals.
        weighted_interval_qmean: Quadratic mean of ``p_v · tau``.
        weighted_interval_max: Max of ``p_v · tau``.
    """

    cycles: int
    agents: int
    nodes: int
    average_idleness: float
    worst_idleness: int | float
    normalized_average_idleness: float
    normalized_worst_idleness: float
    interval_mean: float
    interval_qmean: float
    interval_max: int | float
    node_idleness_std: float
    unvisited_nodes: int
    decisions: int
    weighted_average_idleness: float
    weighted_worst_idleness: float
    normalized_weighted_average_idleness: float
    normalized_weighted_worst_idleness: float
    weighted_interval_mean: float
    weighted_interval_qmean: float
    weighted_interval_max: float

    def as_dict(self) -> dict:
        """Plain-Python dict (JSON- and CSV-ready)."""
        return asdict(self)


@dataclass
class WeightedSums:
    """The priority-weighted sums of a window, possibly over segments of changing priorities.

    Attributes:
        integral: Sum over cycles and nodes of ``p_v · I_v(t)``.
        worst: Max of ``p_v · I_v(t)``.
        interval_sum: Sum of ``p_v · tau`` over the visit intervals.
        interval_sq: Sum of ``(p_v · tau)^2``.
        interval_max: Max of ``p_v · tau``.
    """

    integral: float = 0.0
    worst: float = 0.0
    interval_sum: float = 0.0
    interval_sq: float = 0.0
    interval_max: float = 0.0

    def add(self, acc: Acc, nacc: NodeAcc, priority: np.ndarray) -> None:
        """Add one segment measured under the node priorities ``priority``."""
        p = np.asarray(priority, np.float64)
        self.integral += float(np.dot(p, acc.node_integral.astype(np.float64)))
        self.worst = max(self.worst, float(np.max(p * nacc.node_worst)))
        self.interval_sum += float(np.dot(p, nacc.node_interval_sum.astype(np.float64)))
        self.interval_sq += float(np.dot(p * p, nacc.node_interval_sq))
        self.interval_max = max(self.interval_max, float(np.max(p * nacc.node_interval_max)))

    def merge(self, other: WeightedSums) -> None:
        """Add the sums of the adjacent window ``other``."""
        self.integral += other.integral
        self.worst = max(self.worst, other.worst)
        self.interval_sum += other.interval_sum
        self.interval_sq += other.interval_sq
        self.interval_max = max(self.interval_max, other.interval_max)


def unweighted_sums(acc: Acc) -> WeightedSums:
    """The weighted sums when every priority is 1: the plain tallies themselves."""
    return WeightedSums(
        integral=float(acc.node_integral.sum()),
        worst=float(acc.worst[0]),
        interval_sum=float(acc.interval_sum[0]),
        interval_sq=float(acc.interval_sq[0]),
        interval_max=float(acc.interval_max[0]),
    )


#: The figures of :class:`Metrics` that are durations (idleness, intervals).
DURATIONS = (
    "average_idleness",
    "worst_idleness",
    "normalized_average_idleness",
    "normalized_worst_idleness",
    "interval_mean",
    "interval_qmean",
    "interval_max",
    "node_idleness_std",
    "weighted_average_idleness",
    "weighted_worst_idleness",
    "normalized_weighted_average_idleness",
    "normalized_weighted_worst_idleness",
    "weighted_interval_mean",
    "weighted_interval_qmean",
    "weighted_interval_max",
)


def in_time_units(m: Metrics, resolution: float) -> Metrics:
    """``m``'s durations in the map's time unit: cycles / ``resolution`` (1: ``m`` itself)."""
    if resolution == 1:
        return m
    return replace(m, **{k: getattr(m, k) / resolution for k in DURATIONS})


def window_metrics(
    acc: Acc,
    cycles: int,
    weighted: WeightedSums | None = None,
    agents: int | None = None,
    resolution: float = 1,
) -> Metrics:
    """Turn one window's accumulators into :class:`Metrics`, durations in time units.

    ``weighted`` carries the priority-weighted sums; None: every priority is 1.
    ``agents`` is the population of eq. (1); None: every agent slot of ``acc`` (a run
    with ``add_agents`` events has more slots than its starting population).
    ``resolution`` is the world's cycles per time unit.
    """
    return in_time_units(_cycle_metrics(acc, cycles, weighted, agents), resolution)


def _cycle_metrics(
    acc: Acc, cycles: int, weighted: WeightedSums | None, agents: int | None
) -> Metrics:
    if cycles <= 0:
        raise ValueError("a measured window needs at least one cycle")
    slots, nodes = acc.agent_node_visits.shape
    agents = slots if agents is None else agents
    node_mean = acc.node_integral / cycles
    average = float(acc.node_integral.sum()) / (nodes * cycles)
    worst = int(acc.worst[0])
    count = int(acc.interval_count[0])
    nan = float("nan")
    w = weighted if weighted is not None else unweighted_sums(acc)
    w_average = w.integral / (nodes * cycles)
    return Metrics(
        cycles=int(cycles),
        agents=int(agents),
        nodes=int(nodes),
        average_idleness=average,
        worst_idleness=worst,
        # eq. (1): normalize by agents / nodes
        normalized_average_idleness=average * agents / nodes,
        normalized_worst_idleness=worst * agents / nodes,
        interval_mean=float(acc.interval_sum[0]) / count if count else nan,
        interval_qmean=math.sqrt(float(acc.interval_sq[0]) / count) if count else nan,
        interval_max=int(acc.interval_max[0]),
        node_idleness_std=float(np.std(node_mean)),
        unvisited_nodes=int(np.count_nonzero(acc.node_visits == 0)),
        decisions=int(acc.decisions[0]),
        weighted_average_idleness=w_average,
        weighted_worst_idleness=w.worst,
        normalized_weighted_average_idleness=w_average * agents / nodes,
        normalized_weighted_worst_idleness=w.worst * agents / nodes,
        weighted_interval_mean=w.interval_sum / count if count else nan,
        weighted_interval_qmean=math.sqrt(w.interval_sq / count) if count else nan,
        weighted_interval_max=w.interval_max,
    )
