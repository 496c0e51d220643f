"""One patrol run: a graph, a strategy, a population and a generator, advanced in segments.

This is the validating wrapper around the compiled loop: it builds the arrays,
draws the start positions, lets the strategy prepare its state, and runs the
kernel (or the reference loop) segment by segment. Everything above it (runner,
environment, animation) goes through this class.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel

from patrol_cli.errors import PatrolError
from patrol_cli.maps.graph import Graph, Weights
from patrol_cli.sim import kernel, reference
from patrol_cli.sim.metrics import Metrics, window_metrics
from patrol_cli.sim.state import Acc, kgraph, new_acc, new_state, start_nodes
from patrol_cli.strategies.base import Setup, Strategy

Backend = Literal["kernel", "reference"]


class Simulation:
    """A run in progress.

    Args:
        graph: The map.
        strategy: A registered strategy.
        agents: Population size.
        rng: The run's generator; every random draw of the run comes from it.
        params: The strategy's parameters (validated ``strategy.params``), or None
            for the defaults.
        weights: ``real`` (travel time from lengths) or ``unit`` (every edge 1 cycle).
        speed: Length units per cycle.
        start: ``random`` (distinct nodes), ``same`` (one drawn node) or node ids.
        backend: ``kernel`` (compiled) or ``reference`` (plain Python, per cycle).
    """

    def __init__(
        self,
        graph: Graph,
        strategy: Strategy,
        agents: int,
        rng: np.random.Generator,
        *,
        params: BaseModel | None = None,
        weights: Weights = "real",
        speed: float = 1.0,
        start: str | list[str] = "random",
        backend: Backend = "kernel",
    ) -> None:
        self.graph = graph
        self.strategy = strategy
        self.rng = rng
        self.params = params if params is not None else strategy.make_params()
        self.backend = backend
        self.g = kgraph(graph.offsets, graph.neighbors, graph.travel_time(weights, speed))
        if isinstance(start, str):
            starts = start_nodes(graph.n_nodes, agents, start, rng)
        else:
            starts = start_nodes(graph.n_nodes, agents, _indices(graph, start), rng)
        self.state = new_state(graph.n_nodes, starts)
        self.ss = strategy.prepare(Setup(graph, self.g, self.state, self.params, rng))
        self.last_window: Acc | None = None

    @property
    def n_agents(self) -> int:
        """Population size."""
        return int(self.state.position.size)

    @property
    def t(self) -> int:
        """The last processed cycle (-1 before the start)."""
        return int(self.state.t[0])

    def advance(self, t_end: int, measure_from: int | None = None) -> Acc:
        """Process every event up to cycle ``t_end``, measuring ``(measure_from, t_end]``.

        ``measure_from=None`` measures from the current cycle; ``measure_from=t_end``
        measures nothing (warm-up).
        """
        if t_end < self.t:
            raise ValueError(f"cannot go back from cycle {self.t} to {t_end}")
        mf = max(self.t, 0) if measure_from is None else measure_from
        acc = new_acc(self.graph.n_nodes, self.n_agents)
        s = self.strategy
        if self.backend == "kernel" and s.run_segment is not None:
            s.run_segment(self.g, self.state, self.ss, self.rng, acc, t_end, mf)
        elif self.backend == "kernel":
            kernel.run_segment(
                s.on_visit, s.decide, self.g, self.state, self.ss, self.rng, acc, t_end, mf
            )
        else:
            reference.run_segment(
                s.on_visit_py, s.decide_py, self.g, self.state, self.ss, self.rng, acc, t_end, mf
            )
        return acc

    def run(self, cycles: int, warmup: int = 0) -> Metrics:
        """Run ``warmup`` unmeasured cycles, then measure ``cycles`` cycles."""
        if cycles <= 0:
            raise ValueError("cycles must be positive")
        if warmup < 0:
            raise ValueError("warmup must be >= 0")
        if warmup:
            t_end = max(self.t, 0) + warmup
            self.advance(t_end, measure_from=t_end)
        start = max(self.t, 0)
        acc = self.advance(start + cycles, measure_from=start)
        self.last_window = acc  # kept for per-agent figures (territories)
        return window_metrics(acc, cycles)

    def extra(self) -> dict:
        """Per-run figures the strategy reports (e.g. Single Cycle's tour)."""
        return self.strategy.extra(self.ss) if self.strategy.extra else {}

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Every array that evolves in the run, by name: ``sim.<field>``, ``strategy.<field>``.

        The arrays themselves, not copies (a checkpoint writes them out).
        """
        out = {f"sim.{k}": v for k, v in self.state._asdict().items()}
        for k, v in self.ss._asdict().items():
            if isinstance(v, np.ndarray):
                out[f"strategy.{k}"] = v
        return out

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Overwrite the run's state in place with arrays saved from :meth:`state_arrays`.

        Every array is checked before any is written: on a mismatch the run is untouched.
        """
        pairs = []
        for name, dst in self.state_arrays().items():
            if name not in arrays:
                raise PatrolError(f"saved state has no {name!r}")
            src = np.asarray(arrays[name])
            if src.shape != dst.shape or src.dtype != dst.dtype:
                raise PatrolError(
                    f"saved {name!r} is {src.dtype}{list(src.shape)}, "
                    f"this run has {dst.dtype}{list(dst.shape)}"
                )
            pairs.append((dst, src))
        for dst, src in pairs:
            _copy_touching_less(dst, src)


#: Chunk of :func:`_copy_touching_less`, bytes.
_CHUNK = 1 << 20


def _copy_touching_less(dst: np.ndarray, src: np.ndarray) -> None:
    """``dst[...] = src``, skipping the chunks that are all zero bytes on both sides.

    A learner's compact table is reserved at full size and only its pages in use are
    resident; copying zeros over the rest would make all of it resident. Reading a
    page never written costs no memory. Exact: zero bytes are skipped, nothing else.
    """
    if dst.nbytes <= _CHUNK or not (dst.flags.c_contiguous and src.flags.c_contiguous):
        dst[...] = src
        return
    d, s = dst.reshape(-1).view(np.uint8), np.ascontiguousarray(src).reshape(-1).view(np.uint8)
    for lo in range(0, d.size, _CHUNK):
        hi = lo + _CHUNK
        if s[lo:hi].any() or d[lo:hi].any():
            d[lo:hi] = s[lo:hi]


def _indices(graph: Graph, ids: list[str]) -> list[int]:
    out = []
    for node in ids:
        try:
            out.append(graph.index_of(str(node)))
        except KeyError:
            raise PatrolError(f"start: node {node!r} is not in map {graph.name}") from None
    return out
