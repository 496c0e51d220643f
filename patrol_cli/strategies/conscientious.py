"""Conscientious Reactive (Machado et al. 2002).

Each agent goes to the neighbour with the highest *individual* idleness: cycles
since this agent last visited it (never visited: since t = 0). Ties are broken
uniformly at random with the run's generator.

Preset ``machado2002`` (no parameters): the rule is Machado et al. (2002)'s as
published; the preset only names it, so that a spec can spell the published set.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from patrol_cli.sim.kernel import argmax_random_tie
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import NoParams, Setup, Strategy, keep_state


class ConscientiousState(NamedTuple):
    """Per-agent memory of its own visits."""

    my_last_visit: np.ndarray  # int64[r, n]
    scratch: np.ndarray  # float64[max degree]


def prepare(setup: Setup) -> ConscientiousState:
    """Every agent's memory starts at t = 0."""
    return ConscientiousState(
        my_last_visit=np.zeros((setup.n_agents, setup.graph.n_nodes), np.int64),
        scratch=np.zeros(setup.graph.max_degree, np.float64),
    )


@njit(cache=True)
def on_visit(g, sim, ss, agent, node, phi, t):
    """Remember this agent's own visit."""
    ss.my_last_visit[agent, node] = t


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """The out-edge to the neighbour of highest individual idleness."""
    v = sim.position[agent]
    lo = g.offsets[v]
    n = g.offsets[v + 1] - lo
    for i in range(n):
        ss.scratch[i] = t - ss.my_last_visit[agent, g.neighbors[lo + i]]
    return lo + argmax_random_tie(ss.scratch, n, rng)


def on_visit_py(g, sim, ss, agent, node, phi, t) -> None:
    """Reference twin of :func:`on_visit`."""
    ss.my_last_visit[agent, node] = t


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    v = int(sim.position[agent])
    edges = range(int(g.offsets[v]), int(g.offsets[v + 1]))
    idleness = [t - int(ss.my_last_visit[agent, g.neighbors[k]]) for k in edges]
    tied = [k for k, x in zip(edges, idleness, strict=True) if x == max(idleness)]
    return tied[randint_py(rng, len(tied))] if len(tied) > 1 else tied[0]


STRATEGY = Strategy(
    name="cr",
    messages=(),
    summary="Conscientious Reactive: neighbour of highest individual idleness",
    params=NoParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
    on_visit=on_visit,
    on_visit_py=on_visit_py,
    presets={"machado2002": {}},
    on_change=keep_state,
)
