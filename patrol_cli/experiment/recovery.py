r"""Recovery after events: ``series.csv`` and the per-event columns of ``results.csv``.

The evaluation's measured window is cut into blocks of ``w = eval.series_every`` cycles;
block ``j`` covers cycles ``(j·w, (j+1)·w]`` after the window's origin, and ``series.csv``
has one row per block: its average and worst idleness, priority-weighted too, and the
agents that patrolled its last cycle (an event at that cycle counts from the next block).

For the ``i``-th evaluation event (in cycle order) at cycle ``a_i`` of the window, with
the next one at ``a_{i+1}`` (or the window's end), and ``x_j`` a block's average idleness:

* the blocks *after* it are those with ``j·w >= a_i`` and ``(j+1)·w <= a_{i+1}``; the
  blocks *before* it those with ``j·w >= a_{i-1}`` (or 0) and ``(j+1)·w <= a_i``. (Events
  at multiples of ``w`` leave no block straddling an event; others drop that block.)
* ``steady_before`` / ``steady_after``: the mean of ``x_j`` over the last ``K`` blocks
  before / after it (``K = eval.steady_windows``, fewer if there are fewer);
* ``peak``: the largest ``x_j`` after it;
* ``recovery_cycles``: the run's own noise decides what "recovered" means. With
  ``s`` the standard deviation (``n − 1``) of the blocks behind ``steady_before`` (the
  arm's pre-event variability, in this run) and ``m_j`` the moving average of the
  last ``M`` blocks after the event up to block ``j`` (``n_j = min(j + 1, M)`` blocks:
  fewer just after it), block ``j`` is *in control* when ``|m_j − steady_after| <= h_j``,
  with ``h_j = max(Z · s / sqrt(n_j), FLOOR · steady_after)``: Shewhart's three-sigma
  control limits (``Z = 3``) for a mean of ``n_j`` blocks (Montgomery, *Introduction to
  Statistical Quality Control*, 6th ed., 2009, §5.3 and §6.2), with a floor of 1 % of
  the level so that an arm without pre-event noise (a cyclic plan) is not asked for
  equality. ``recovery_cycles`` is ``(j*+1)·w − a_i`` for the first block ``j*`` after
  the event from which every block up to ``a_{i+1}`` is in control; NaN when even the
  last block is not (no recovery by the next event). The resolution is one block.
  Without two pre-event blocks (an event in the first block) ``s`` is unknown and only
  the floor applies.
* ``recovered``: 1 when ``recovery_cycles`` is a number, else 0; ``followed_cycles``:
  ``a_{i+1} − a_i``, the cycles the run was watched after the event. A run that did
  not recover is *censored* at ``followed_cycles``: it took longer than that, and the
  statistics (``reporting.statistics.kaplan_meier``) count it so, never drop it.

The same figures of the weighted average idleness carry a ``weighted_`` prefix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from patrol_cli import atomic
from patrol_cli.sim.events import Event

SERIES = "series.csv"
SERIES_COLUMNS = (
    "cycle",
    "average_idleness",
    "worst_idleness",
    "weighted_average_idleness",
    "weighted_worst_idleness",
    "agents",
)
#: Recovery's control limits: Z standard deviations of the pre-event blocks, for a
#: moving average of M blocks, and never narrower than FLOOR of the level.
Z = 3.0
M = 5
FLOOR = 0.01


def write_series(path: Path, rows: Sequence[dict]) -> None:
    """Write ``series.csv`` atomically."""
    lines = [",".join(SERIES_COLUMNS)]
    lines += [
        ",".join(repr(r[c]) if isinstance(r[c], float) else str(r[c]) for c in SERIES_COLUMNS)
        for r in rows
    ]
    atomic.write_text(path, "\n".join(lines) + "\n")


def figures(
    values: Sequence[float],
    ends: Sequence[int],
    every: int,
    at: int,
    prev: int,
    nxt: int,
    steady: int,
) -> dict[str, float]:
    """``steady_before``, ``peak``, ``recovery_cycles``, ``steady_after``, ``recovered``,
    ``followed_cycles`` of one event (the module docstring defines them).

    ``values[j]`` is block ``j``'s figure and ``ends[j]`` its last cycle (``(j+1)·every``).
    """  # noqa: D205
    nan = float("nan")
    before = [x for x, e in zip(values, ends, strict=True) if e - every >= prev and e <= at]
    after = [x for x, e in zip(values, ends, strict=True) if e - every >= at and e <= nxt]
    after_ends = [e for e in ends if e - every >= at and e <= nxt]
    out = {
        "steady_before": _mean(before[-steady:]) if before else nan,
        "peak": max(after) if after else nan,
        "recovery_cycles": nan,
        "steady_after": _mean(after[-steady:]) if after else nan,
        "recovered": 0.0,
        "followed_cycles": float(nxt - at),
    }
    if after:
        level = out["steady_after"]
        inside = [
            abs(_mean(after[max(0, j - M + 1) : j + 1]) - level)
            <= control_limit(before[-steady:], level, min(j + 1, M))
            for j in range(len(after))
        ]
        j = len(after)
        while j > 0 and inside[j - 1]:
            j -= 1
        if j < len(after):
            out["recovery_cycles"] = float(after_ends[j] - at)
            out["recovered"] = 1.0
    return out


def control_limit(before: Sequence[float], level: float, blocks: int = M) -> float:
    """``h = max(Z · s / sqrt(blocks), FLOOR · level)``: the limit for a mean of ``blocks``.

    ``s`` is the SD of the pre-event ``before``.
    """
    floor = FLOOR * abs(level)
    if len(before) < 2:
        return floor
    mean = _mean(before)
    s = math.sqrt(math.fsum((x - mean) ** 2 for x in before) / (len(before) - 1))
    return max(Z * s / math.sqrt(blocks), floor)


def columns(
    rows: Sequence[dict], events: Sequence[Event], every: int, steady: int
) -> dict[str, object]:
    """The per-event columns ``event<i>_*`` of one run's ``results.csv`` row (i from 1)."""
    order = sorted(range(len(events)), key=lambda i: events[i].at)  # stable
    ends = [int(r["cycle"]) for r in rows]
    end = ends[-1] if ends else 0
    out: dict[str, object] = {}
    for rank, i in enumerate(order):
        e = events[i]
        prev = events[order[rank - 1]].at if rank > 0 else 0
        nxt = events[order[rank + 1]].at if rank + 1 < len(order) else end
        key = f"event{rank + 1}_"
        out[key + "kind"] = e.kind
        out[key + "at"] = e.at
        for prefix, column in (
            ("", "average_idleness"),
            ("weighted_", "weighted_average_idleness"),
        ):
            values = [float(r[column]) for r in rows]
            for name, x in figures(values, ends, every, e.at, prev, nxt, steady).items():
                out[key + prefix + name] = x
    return out


def _mean(xs: Sequence[float]) -> float:
    return math.fsum(xs) / len(xs)
