"""What the learners train and save: their :class:`~patrol_cli.sim.strategy.Learning`.

The training phase (:mod:`patrol_cli.experiment.training`) runs the windows, the
checkpoints and the files; these hooks switch learning on and off, copy the tables
to a fresh start, and say what ``policy.npz`` holds.

A saved policy is, by default (``train.policy: ranks``), each action's rank among its
state's actions and the visit counts n(s, a) — everything a greedy evaluation reads,
exactly (:func:`~.tables.rank_rows`), about a fifth of the bytes — or (``train.policy:
tables``) the Q-tables themselves, which learning on from the policy (``eval:
{learning: true}`` with ``--policy``) needs. Either is stored in the state layout
whatever the storage, one agent at a time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from patrol_cli import sparse_npz
from patrol_cli.errors import DamagedFileError, PatrolError
from patrol_cli.sim.strategy import Learning
from patrol_cli.strategies.learners.layout import LearnerState
from patrol_cli.strategies.learners.tables import (
    copy_tables,
    load_sparse_tables,
    rank_rows,
    sparse_row,
)

#: The kinds of ``policy.npz`` (``train.policy``), the default first.
POLICY_KINDS = ("ranks", "tables")


def ranks_cannot_learn(path: Path) -> str:
    """The one-line error of learning on from a policy of ranks."""
    return (
        f"{path}: holds the greedy ranks, not the Q-tables that eval.learning: true "
        "learns on (train the run with train: {policy: tables})"
    )


def set_mode(ss: LearnerState, learning: bool, epsilon: float | None) -> None:
    """Q and n(s, a) updates on or off; exploration ``epsilon`` from now on (None: kept)."""
    ss.set_learning(learning)
    if epsilon is not None:
        ss.set_epsilon(float(epsilon))


def table(ss: LearnerState) -> list[int]:
    """``[r, 2·n_q]``: Q and n of every entry, whatever the storage.

    As recorded since the first checkpoints, so an earlier version's checkpoint of
    the same run is recognised.
    """
    return [ss.n_agents, 2 * ss.layout[1]]


def messages(ss: LearnerState) -> int:
    """Announcements heard so far."""
    return ss.messages


def policy_members(ss: LearnerState, kind: str) -> dict[str, sparse_npz.Member]:
    """``policy.npz``'s tables: n(s, a), and the ranks or Q (``kind``), row by row."""
    if kind not in POLICY_KINDS:
        raise PatrolError(f"train.policy: {kind!r} is not one of {', '.join(POLICY_KINDS)}")
    shape = ss.layout

    def visits(agent: int) -> tuple[np.ndarray, np.ndarray]:
        entries, counts = sparse_row(ss, agent, "visits")  # uint32
        # A policy of tables holds them as float64, as it always has.
        return entries, counts if kind == "ranks" else counts.astype(np.float64)

    tables: dict[str, sparse_npz.Member] = {"visits": sparse_npz.Rows(shape, visits)}
    if kind == "ranks":
        tables["ranks"] = sparse_npz.Rows(shape, rank_rows(ss))
    else:
        tables["q"] = sparse_npz.Rows(shape, lambda agent: sparse_row(ss, agent, "q"))
    return tables


def load_policy(ss: LearnerState, npz, path: Path, learn: bool) -> None:
    """Put the policy of the open ``policy.npz`` into ``ss``'s tables.

    A policy of ranks goes in as the Q-tables: the greedy choices are the same
    (:func:`~.tables.rank_rows`). ``learn``: the evaluation learns on, which needs the
    Q-tables themselves.
    """
    stored = sparse_npz.names(npz)
    ranks = "ranks" in stored
    if ranks and learn:
        raise PatrolError(ranks_cannot_learn(path))
    q = sparse_npz.read_rows(npz, "ranks" if ranks else "q")
    visits = sparse_npz.read_rows(npz, "visits")
    for name, rows in (("q", q), ("visits", visits)):
        if tuple(rows.shape) != ss.layout:
            raise DamagedFileError(f"{path}: {name} is {list(rows.shape)}, not {list(ss.layout)}")

    def as_float(read: sparse_npz.RowFn) -> sparse_npz.RowFn:
        def row(agent: int) -> tuple[np.ndarray, np.ndarray]:
            entries, values = read(agent)
            return entries, values.astype(np.float64)

        return row

    try:
        load_sparse_tables(ss, as_float(q.row), visits.row)
    except PatrolError as e:
        raise DamagedFileError(f"{path}: {e}") from None


#: BBLA's and GBLA's training hooks.
LEARNING = Learning(
    set_mode=set_mode,
    table=table,
    messages=messages,
    copy_tables=copy_tables,
    policy_members=policy_members,
    load_policy=load_policy,
)
