"""Runs played side by side in threads, their network decisions made in one batch.

A run of ``gnn`` spends most of its time in the network, on a handful of decisions a
cycle. :func:`batching` lets several runs share it: inside the context each thread
that prepares a ``gnn`` run gets a :class:`BatchedPolicy`, whose decisions wait at a
:class:`Batcher` until every run taking part has a decision pending (or has ended);
then one forward pass serves them all. Each run is otherwise the runner's own run
(its simulation, world, windows, files), so its record is that of a serial run:
its draws come from its own generator, in its own order, and its decisions from the
same network (tested).

The runner uses it with ``patrol eval --batch N`` (:func:`patrol_cli.experiment.pool.run_tasks`).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # torch is imported by the runs that use a policy, not by this module
    from patrol_cli.strategies.neural.batch import Decision
    from patrol_cli.strategies.neural.policy import Policy


class Batcher:
    """Decisions of the runs that joined, gathered into one forward pass."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy
        self.cond = threading.Condition()
        self.active = 0
        self.pending: list[dict[str, Any]] = []
        #: Forward passes made, and the decisions they served.
        self.passes = 0
        self.decisions = 0

    def join(self) -> None:
        """A run takes part: from now on a batch waits for its decisions too."""
        with self.cond:
            self.active += 1

    def leave(self) -> None:
        """A run has ended: batches no longer wait for it."""
        with self.cond:
            self.active -= 1
            self._maybe_run()

    def probabilities(self, decisions: list[Decision]) -> np.ndarray:
        """Those of :meth:`Policy.probabilities`, computed in the next shared batch."""
        with self.cond:
            slot: dict[str, Any] = {"decisions": decisions, "p": None}
            self.pending.append(slot)
            self._maybe_run()
            while slot["p"] is None:
                self.cond.wait()
            return slot["p"]

    def _maybe_run(self) -> None:
        if not self.pending or len(self.pending) < self.active:
            return
        batch, self.pending = self.pending, []
        flat = [d for s in batch for d in s["decisions"]]
        p = self.policy.probabilities(flat)
        self.passes += 1
        self.decisions += len(flat)
        start = 0
        for s in batch:
            k = len(s["decisions"])
            width = max(int(d.view.out_degree[d.node]) for d in s["decisions"])
            s["p"] = p[start : start + k, :width]
            start += k
        self.cond.notify_all()


class BatchedPolicy:
    """One run's policy inside :func:`batching`: :class:`Policy`'s ``act``, batched."""

    def __init__(self, batcher: Batcher) -> None:
        self.batcher = batcher
        self.net = batcher.policy.net

    def probabilities(self, decisions: list[Decision]) -> np.ndarray:
        """As :meth:`Policy.probabilities`, in the next shared batch."""
        return self.batcher.probabilities(decisions)

    def act(self, decisions: list[Decision], greedy: bool, rng: Any) -> np.ndarray:
        """As :meth:`Policy.act`."""
        from patrol_cli.strategies.neural.policy import choose

        return choose(self.batcher.probabilities(decisions), greedy, rng)


class _Context:
    def __init__(self) -> None:
        self.batchers: dict[tuple, Batcher] = {}
        self.lock = threading.Lock()
        self.local = threading.local()


_CONTEXT: _Context | None = None
#: Forward passes and decisions of the batchers of the last :func:`batching` context.
STATS: dict[str, int] = {}


@contextmanager
def batching() -> Iterator[_Context]:
    """Runs prepared in this context by :func:`run_in_batch` threads share their passes."""
    global _CONTEXT
    _CONTEXT = _Context()
    try:
        yield _CONTEXT
    finally:
        STATS["passes"] = sum(b.passes for b in _CONTEXT.batchers.values())
        STATS["decisions"] = sum(b.decisions for b in _CONTEXT.batchers.values())
        _CONTEXT = None


def batched_policy(key: tuple, make: Any) -> BatchedPolicy | None:
    """This thread's run's :class:`BatchedPolicy` for ``key`` (None outside a batch run)."""
    ctx = _CONTEXT
    if ctx is None or not getattr(ctx.local, "in_run", False):
        return None
    joined: dict = ctx.local.joined
    if key not in joined:
        with ctx.lock:
            if key not in ctx.batchers:
                ctx.batchers[key] = Batcher(make())
            batcher = ctx.batchers[key]
        batcher.join()
        joined[key] = BatchedPolicy(batcher)
    return joined[key]


def run_in_batch(fn: Any, *args: Any) -> Any:
    """``fn(*args)`` as one run of the batch: its ``gnn`` decisions join the shared passes."""
    ctx = _CONTEXT
    if ctx is None:
        return fn(*args)
    ctx.local.in_run, ctx.local.joined = True, {}
    try:
        return fn(*args)
    finally:
        for policy in ctx.local.joined.values():
            policy.batcher.leave()
        ctx.local.in_run, ctx.local.joined = False, {}


__all__ = ["BatchedPolicy", "Batcher", "batched_policy", "batching", "run_in_batch"]
