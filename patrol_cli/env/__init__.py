"""Reinforcement-learning environments over the simulator core (needs the ``marl`` extra).

:func:`parallel_env` is a PettingZoo ``ParallelEnv`` (one patrol);
:class:`SequentialDecisions` wraps it so that only the agents deciding now act;
:func:`vector_env` steps many patrols in one compiled call (a Gymnasium
``VectorEnv``); :func:`policy` and :func:`vector_policy` drive either with a
project strategy or a saved learner policy, reproducing ``patrol eval`` exactly.
"""

from __future__ import annotations

from patrol_cli.env.options import EnvOptions
from patrol_cli.env.parallel import PatrolEnv, SequentialDecisions, env_events, parallel_env
from patrol_cli.env.policies import policy, vector_policy
from patrol_cli.env.vector import VectorPatrolEnv, vector_env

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
