r"""Reference columns beside every result: the Single-Cycle prediction and a lower bound.

For a map with n nodes, r agents and travel times in cycles (this project's
convention: a node visited every τ cycles has idleness 0, 1, …, τ−1, mean (τ−1)/2,
worst τ−1; normalized values are × r/n, eq. (1) of Santana et al. 2004):

Single Cycle
    r agents evenly spaced on a closed walk of C cycles visit every node every C/r
    cycles, so each node's mean idleness is (C/r − 1)/2 and the graph's normalized
    average is ``(C/r − 1)/2 · r/n = (C − r)/(2n)`` (``sc_predicted_normalized_average``;
    lower where the walk passes a node more than once); the worst idleness is
    C/r − 1, normalized ``(C − r)/n`` (``sc_predicted_normalized_worst``). Exact when
    r divides C; otherwise the spacings are ⌊C/r⌋ and ⌈C/r⌉ cycles and the measured
    values may exceed the prediction by that rounding (at most (⌈C/r⌉ − 1) · r/(2n)
    and (⌈C/r⌉ − 1) · r/n). C is ``sc_tour_cycles``, the walk of
    :func:`patrol_cli.strategies.paths.single_cycle_walk`, computed once per (map,
    weights, speed) with fixed seeds, so every row of a map gets the same C. Up to
    :data:`~patrol_cli.strategies.paths.DENSE_MAX_NODES` nodes (every shipped map)
    it is a tour over the all-pairs matrix (Christofides and the doubled MST, then an
    iterated 2-opt / Or-opt search); above, LKH-3 (Helsgaun 2017) on a sparse
    candidate set of shortest-path nearest neighbours, or, without the solver, the
    doubled minimum spanning tree (C = 2 · MST, within twice the optimum), with no
    n × n matrix (:mod:`patrol_cli.strategies.tours`). The walk is cached on disk
    per map content (:mod:`patrol_cli.strategies.walk_cache`), so the worker
    processes of a sweep find it once. A heuristic tour: C is an upper bound on the
    shortest closed walk, not the shortest itself.

Lower bound (``lower_bound_normalized_average``)
    Over a long window of T cycles let node i receive k_i visits, at rate
    f_i = k_i/T, with intervals τ summing to T. Its mean idleness is
    Σ τ(τ−1)/2 / T = (Σ τ²/T − 1)/2 ≥ (T/k_i − 1)/2 = (1/f_i − 1)/2, since
    Σ τ² ≥ (Σ τ)²/k_i (Cauchy–Schwarz; equivalently the τ-weighted mean of τ is at
    least the plain mean). Every visit of i ends a walk along an edge into i, which
    takes at least d_i cycles, d_i the travel time of the shortest edge into i; the
    r agents walk without pause (Single Cycle's waits come before the first arrival),
    so Σ_i k_i d_i ≤ rT, i.e. Σ_i f_i d_i ≤ r. By
    Cauchy–Schwarz, (Σ_i √d_i)² = (Σ_i √(f_i d_i) · √(1/f_i))² ≤ (Σ_i f_i d_i)(Σ_i 1/f_i)
    ≤ r Σ_i 1/f_i. Hence the average idleness is
    (1/n) Σ_i (1/f_i − 1)/2 ≥ ((Σ_i √d_i)²/r − n)/(2n), and normalized (× r/n)
    ``≥ (Σ_i √d_i)²/(2n²) − r/(2n)``, clipped at 0. On ``ring:N`` (all d_i = 1)
    Single Cycle attains it: both are (N − r)/(2N). Finite windows carry O(n/T)
    boundary terms (the first and last partial intervals), which tests allow for.
"""

from __future__ import annotations

import numpy as np

from patrol_cli.maps.graph import Graph, Weights
from patrol_cli.strategies.paths import single_cycle_walk


def sc_tour_cycles(
    graph: Graph, weights: Weights = "real", speed: float = 1.0, travel: np.ndarray | None = None
) -> int:
    """Length C in cycles of the Single-Cycle walk (per map, weights and speed, or ``travel``)."""
    travel = graph.travel_time(weights, speed) if travel is None else travel
    _, edges = single_cycle_walk(graph.offsets, graph.neighbors, travel)
    return int(travel[edges].sum())


def lower_bound_normalized_average(
    graph: Graph,
    weights: Weights = "real",
    speed: float = 1.0,
    agents: int = 1,
    travel: np.ndarray | None = None,
) -> float:
    """``max(0, (Σ √d_i)² / (2n²) − r / (2n))``, d_i the shortest travel time into node i."""
    travel = graph.travel_time(weights, speed) if travel is None else travel
    n = graph.n_nodes
    d_in = np.full(n, np.iinfo(np.int64).max, np.int64)
    np.minimum.at(d_in, graph.neighbors, travel)
    root_sum = float(np.sqrt(d_in.astype(np.float64)).sum())
    return max(0.0, root_sum**2 / (2 * n * n) - agents / (2 * n))


def reference_columns(
    graph: Graph,
    weights: Weights,
    speed: float,
    agents: int,
    travel: np.ndarray | None = None,
    resolution: float = 1,
    fastest: np.ndarray | None = None,
) -> dict:
    """The reference columns of one (map, weights, speed, agents) row.

    In a world other than the ideal one, ``travel`` is its nominal travel time in
    cycles, ``fastest`` the fewest cycles an action along each edge can take there
    (the fastest agent, the noise's smallest factor, the dwell) and ``resolution``
    its cycles per time unit: the Single-Cycle columns are the ideal world's at the
    nominal travel time, the bound is taken on ``fastest``, all in time units
    (``sc_tour_cycles`` stays in cycles).

    Returns:
        ``sc_tour_cycles``, ``sc_predicted_normalized_average``,
        ``sc_predicted_normalized_worst`` and ``lower_bound_normalized_average``.
    """
    c = sc_tour_cycles(graph, weights, speed, travel)
    n, r = graph.n_nodes, agents
    quickest = travel if fastest is None else fastest
    bound = lower_bound_normalized_average(graph, weights, speed, r, quickest)
    if resolution == 1:
        return {
            "sc_tour_cycles": c,
            "sc_predicted_normalized_average": (c - r) / (2 * n),
            "sc_predicted_normalized_worst": (c - r) / n,
            "lower_bound_normalized_average": bound,
        }
    return {
        "sc_tour_cycles": c,
        "sc_predicted_normalized_average": (c - r) / (2 * n) / resolution,
        "sc_predicted_normalized_worst": (c - r) / n / resolution,
        "lower_bound_normalized_average": bound / resolution,
    }


__all__ = ["lower_bound_normalized_average", "reference_columns", "sc_tour_cycles"]
