"""Learning patrollers: BBLA and GBLA, tabular SMDP Q-learning (Santana et al. 2004, §3–§5).

The model, its equations and the readings the project chose are in ``docs/learners.md``.
The package, one concern a module:

* :mod:`.params` — the parameter models and the numbers they define (Table 1);
* :mod:`.layout` — the state layout (:class:`LearnerState`), the only module that
  knows its slots; building the state and updating it after events;
* :mod:`.kernel` — the compiled hooks and event loops;
* :mod:`.reference` — their plain-Python twins;
* :mod:`.tables` — Q and n(s, a) in the state layout, whatever the storage;
* :mod:`.presets` — the named presets;
* :mod:`.policy` — what they train and save (their ``Learning``: modes, ``policy.npz``).

The names below are the package's public surface; the slot constants stay in
:mod:`.layout`.
"""

from __future__ import annotations

from patrol_cli.sim.strategy import Strategy
from patrol_cli.strategies.learners import (
    kernel,
    layout,
    params,
    policy,
    presets,
    reference,
    tables,
)
from patrol_cli.strategies.learners.kernel import (
    decide_bbla,
    decide_gbla,
    on_visit,
    run_bbla,
    run_gbla,
)
from patrol_cli.strategies.learners.layout import (
    LearnerState,
    on_change,
    prepare_bbla,
    prepare_gbla,
    state_counts,
    states_per_node,
)
from patrol_cli.strategies.learners.params import (
    REWARDS,
    GBLAParams,
    LearnerParams,
    LearningSchedule,
    cycle_gamma,
    discount_table,
    learning_rate,
    level_scale_cycles,
)
from patrol_cli.strategies.learners.policy import LEARNING, POLICY_KINDS
from patrol_cli.strategies.learners.presets import BEYOND, BEYOND2
from patrol_cli.strategies.learners.reference import (
    decide_bbla_py,
    decide_gbla_py,
    idleness_level,
    observe_py,
    on_visit_py,
    q_update,
)
from patrol_cli.strategies.learners.tables import (
    copy_tables,
    dense_tables,
    extra,
    load_sparse_tables,
    rank_rows,
    rank_tables,
    sparse_row,
    state_q,
)

_PRIORITIES = (
    "reward = priority x idleness found (the paper has no priorities; "
    "M2Bench's BBLA/GBLA ignore node weights)"
)

BBLA = Strategy(
    name="bbla",
    messages=("idleness",),
    summary="Black-Box Learner Agent: SMDP Q-learning on (node, came-from, max/min idleness)",
    params=LearnerParams,
    prepare=prepare_bbla,
    decide=decide_bbla,
    decide_py=decide_bbla_py,
    on_visit=on_visit,
    on_visit_py=on_visit_py,
    learning=LEARNING,
    extra=extra,
    presets=presets.BBLA_PRESETS,
    run_segment=run_bbla,
    on_change=on_change,
    masks_edges=True,
    priorities=_PRIORITIES,
)

GBLA = Strategy(
    name="gbla",
    messages=("idleness", "intentions"),
    summary="Gray-Box Learner Agent: BBLA's state plus the neighbours others intend to visit",
    params=GBLAParams,
    prepare=prepare_gbla,
    decide=decide_gbla,
    decide_py=decide_gbla_py,
    on_visit=on_visit,
    on_visit_py=on_visit_py,
    learning=LEARNING,
    extra=extra,
    presets=presets.GBLA_PRESETS,
    run_segment=run_gbla,
    on_change=on_change,
    masks_edges=True,
    priorities=_PRIORITIES,
)

__all__ = [
    "BBLA",
    "BEYOND",
    "BEYOND2",
    "GBLA",
    "REWARDS",
    "GBLAParams",
    "LearnerParams",
    "LearnerState",
    "LEARNING",
    "POLICY_KINDS",
    "LearningSchedule",
    "copy_tables",
    "cycle_gamma",
    "decide_bbla",
    "decide_bbla_py",
    "decide_gbla",
    "decide_gbla_py",
    "dense_tables",
    "discount_table",
    "extra",
    "idleness_level",
    "kernel",
    "layout",
    "learning_rate",
    "level_scale_cycles",
    "load_sparse_tables",
    "observe_py",
    "on_change",
    "on_visit",
    "on_visit_py",
    "params",
    "policy",
    "prepare_bbla",
    "prepare_gbla",
    "presets",
    "q_update",
    "rank_rows",
    "rank_tables",
    "reference",
    "run_bbla",
    "run_gbla",
    "sparse_row",
    "state_counts",
    "state_q",
    "states_per_node",
    "tables",
]
