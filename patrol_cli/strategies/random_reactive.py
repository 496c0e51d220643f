"""Random Reactive (Machado et al. 2002): a uniformly random neighbour."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from patrol_cli.sim.kernel import randint
from patrol_cli.sim.state import randint as randint_py
from patrol_cli.sim.strategy import NoParams, Setup, Strategy, keep_state


class RandomState(NamedTuple):
    """Random Reactive keeps no state; a one-element array keeps numba's record non-empty."""

    unused: np.ndarray


def prepare(setup: Setup) -> RandomState:
    """No state to build."""
    return RandomState(np.zeros(1, np.int64))


@njit(cache=True)
def decide(g, sim, ss, rng, agent, t):
    """A uniformly random out-edge of the current node."""
    v = sim.position[agent]
    lo = g.offsets[v]
    return lo + randint(rng, g.offsets[v + 1] - lo)


def decide_py(g, sim, ss, rng, agent, t) -> int:
    """Reference twin of :func:`decide`."""
    v = int(sim.position[agent])
    lo, hi = int(g.offsets[v]), int(g.offsets[v + 1])
    return lo + randint_py(rng, hi - lo)


STRATEGY = Strategy(
    name="random",
    messages=(),
    summary="Random Reactive: a uniformly random neighbour",
    params=NoParams,
    prepare=prepare,
    decide=decide,
    decide_py=decide_py,
    on_change=keep_state,
)
