"""Reinforcement-learning environments over the simulator core (needs the ``marl`` extra).

:func:`parallel_env` is a PettingZoo ``ParallelEnv`` (one patrol);
:class:`SequentialDecisions` wraps it so that only the agents deciding now act;
:func:`vector_env` steps many patrols in one compiled call (a Gymnasium
``VectorEnv``); :func:`policy` and :func:`vector_policy` drive either with a
project strategy or a saved learner policy, reproducing ``patrol eval`` exactly.
Both environments play the rules of one :class:`EnvOptions`.

The modules, each importing only those above it:

* :mod:`~patrol_cli.env.options` -- the named choices and :class:`EnvOptions`;
* :mod:`~patrol_cli.env.parallel` -- :class:`PatrolEnv`, one patrol;
* :mod:`~patrol_cli.env.sequential` -- :class:`SequentialDecisions`, its one-at-a-time wrapper;
* :mod:`~patrol_cli.env.vector` -- :class:`VectorPatrolEnv` and :func:`vector_env`, a batch;
* :mod:`~patrol_cli.env.policies` -- strategies and saved learners as policies of either.

:func:`parallel_env` is defined here, above the env and its wrapper, as it returns either.
"""

from __future__ import annotations

from typing import Any

from patrol_cli.env.options import (
    DECISIONS,
    Decisions,
    EnvOptions,
    Observation,
    Reward,
    check_choice,
)
from patrol_cli.env.parallel import PatrolEnv, env_events
from patrol_cli.env.policies import policy, vector_policy
from patrol_cli.env.sequential import SequentialDecisions
from patrol_cli.env.vector import VectorPatrolEnv, vector_env
from patrol_cli.maps import Graph
from patrol_cli.maps.graph import Weights

__all__ = [
    "EnvOptions",
    "PatrolEnv",
    "SequentialDecisions",
    "VectorPatrolEnv",
    "env_events",
    "parallel_env",
    "policy",
    "vector_env",
    "vector_policy",
]


def parallel_env(
    map: str | Graph = "map_b",
    agents: int = 10,
    weights: Weights = "real",
    observation: Observation = "gbla",
    reward: Reward = "selfish",
    max_cycles: int = 23_000,
    start: str | list[str] = "random",
    render_mode: str | None = None,
    decisions: Decisions = "simultaneous",
    **kwargs: Any,
) -> PatrolEnv | SequentialDecisions:
    """A patrol environment; the arguments are those of :class:`PatrolEnv`.

    ``decisions="sequential"`` wraps it in :class:`SequentialDecisions`: the agents
    deciding in one cycle are asked one at a time and see the targets announced
    before them, as in the compiled loop.
    """
    check_choice("decisions", decisions, DECISIONS)
    env = PatrolEnv(
        map=map,
        agents=agents,
        weights=weights,
        observation=observation,
        reward=reward,
        max_cycles=max_cycles,
        start=start,
        render_mode=render_mode,
        **kwargs,
    )
    return SequentialDecisions(env) if decisions == "sequential" else env
