"""The training phase of the learning patrollers: learning curve, checkpoints, resume, policies.

All agents learn at once, with exploration, for ``train.cycles`` cycles (the paper:
6 million, §5.2), in windows of ``train.log_every`` cycles; each window's average
idleness (and its eq. (1) normalization) is one point of ``curve.csv``.

A checkpoint (``checkpoint.npz``) holds everything that evolves in the run — the
simulator state, the strategy state (Q-tables, visit counts, actions in progress,
intentions), the generator's ``bit_generator.state``, the cycle and the curve so
far. It is written at the first window end at least ``train.checkpoint_every``
cycles after the previous one, and at the end; always atomically. Resuming
restores all of it, so training N cycles straight and training N/2 (a multiple of
``log_every``), stopping and resuming to N give identical tables, curves and
metrics.

The saved policy (``policy.npz``) is, by default (``train.policy: ranks``), each
action's rank among its state's actions and the visit counts — what a greedy
evaluation reads, exactly — or (``train.policy: tables``) the Q-tables and visit
counts; :func:`load_policy` puts either into a fresh simulation for evaluation.

Footprint: both files are compressed npz, large tables stored sparse; once a run
has completed (policy and metrics written), :func:`discard_checkpoint` removes its
checkpoint unless ``train.keep_checkpoints`` is true.
"""

from __future__ import annotations

import json
import time
import warnings
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from patrol_cli import atomic, sparse_npz
from patrol_cli.errors import DamagedFileError, PatrolError
from patrol_cli.sim import Simulation
from patrol_cli.sim.metrics import window_metrics
from patrol_cli.strategies import learners

CHECKPOINT = "checkpoint.npz"
POLICY = "policy.npz"
CURVE = "curve.csv"
CURVE_COLUMNS = ("cycle", "average_idleness", "normalized_average_idleness")


def _learner_state(sim: Simulation) -> learners.LearnerState:
    if not sim.strategy.learner or not isinstance(sim.ss, learners.LearnerState):
        raise PatrolError(f"strategy {sim.strategy.name!r} does not learn")
    return sim.ss


def _identity(sim: Simulation) -> dict:
    ss = _learner_state(sim)
    return {
        "strategy": sim.strategy.name,
        "map": sim.graph.name,
        "nodes": sim.graph.n_nodes,
        "agents": sim.n_agents,
        # (r, 2·n_q): Q and n of every entry, as recorded since the first checkpoints
        # (whatever the storage), so an earlier version's checkpoint is the same run.
        "table": [ss.n_agents, 2 * ss.layout[1]],
    }


def train(sim: Simulation, train: dict, run_dir: Path | None = None,
          resume: bool = False, progress: Callable[[int], None] | None = None) -> dict:
    """Train every agent of ``sim`` for ``train["cycles"]`` cycles.

    Args:
        sim: A fresh simulation of a learning strategy (or one restored by resume).
        train: The spec's ``train:`` block (``cycles``, ``log_every``, ``checkpoint_every``).
        run_dir: Where ``curve.csv`` and ``checkpoint.npz`` go; None keeps nothing on disk.
        resume: Continue from ``run_dir/checkpoint.npz`` when there is one.
        progress: Called with the cycles trained after every curve window.

    Returns:
        Extra record columns: ``train_cycles``, ``train_resumed_from``,
        ``train_final_normalized_average``, ``train_messages``, ``train_decisions``
        (made in this call, after cycle 0) and ``train_wall_s``.
    """
    _learner_state(sim)
    cycles = int(train.get("cycles", 6_000_000))
    log_every = int(train.get("log_every", 100_000))
    checkpoint_every = int(train.get("checkpoint_every", 1_000_000))
    if cycles < 0 or log_every <= 0 or checkpoint_every <= 0:
        raise PatrolError("train: cycles must be >= 0, log_every and checkpoint_every > 0")
    curve: list[tuple[int, float, float]] = []
    start = 0
    checkpoint = run_dir / CHECKPOINT if run_dir is not None else None
    if resume and checkpoint is not None and checkpoint.exists():
        start, curve = resume_from(sim, checkpoint)
        if start > cycles:
            raise PatrolError(
                f"{checkpoint}: checkpoint at cycle {start} is past train.cycles = {cycles}"
            )
    t0 = time.perf_counter()
    t = start
    saved = start
    decisions = 0
    while t < cycles:
        # Windows end on multiples of log_every, so a resumed run sees the same windows.
        t_next = min((t // log_every + 1) * log_every, cycles)
        m = window_metrics(sim.advance(t_next, measure_from=t), t_next - t)
        curve.append((t_next, m.average_idleness, m.normalized_average_idleness))
        decisions += m.decisions
        if progress is not None:
            progress(t_next - t)
        t = t_next
        if checkpoint is not None and (t - saved >= checkpoint_every or t == cycles):
            write_curve(run_dir / CURVE, curve)  # type: ignore[operator]
            save_checkpoint(sim, checkpoint, t, curve)
            saved = t
    if checkpoint is not None and cycles == start and not checkpoint.exists():
        write_curve(run_dir / CURVE, curve)  # type: ignore[operator]
        save_checkpoint(sim, checkpoint, t, curve)
    return {
        "train_cycles": cycles,
        "train_resumed_from": start,
        "train_final_normalized_average": curve[-1][2] if curve else float("nan"),
        "train_messages": _learner_state(sim).messages,
        "train_decisions": decisions,
        "train_wall_s": round(time.perf_counter() - t0, 4),
    }


def evaluation_mode(sim: Simulation) -> None:
    """Learning and exploration off: greedy choices, random tie-breaks still seeded."""
    ss = _learner_state(sim)
    ss.set_learning(False)
    ss.set_epsilon(0.0)


def learning_mode(sim: Simulation, epsilon: float | None = None) -> None:
    """Learning kept on during evaluation (``eval: {learning: true}``).

    Q updates continue and exploration is ``epsilon`` (None: the learning block's).
    """
    ss = _learner_state(sim)
    ss.set_learning(True)
    if epsilon is not None:
        ss.set_epsilon(float(epsilon))


def fresh_start(trained: Simulation, fresh: Simulation) -> Simulation:
    """``fresh`` (a new simulation of the same run) with ``trained``'s Q-tables and visit counts.

    The spec's ``eval: {start: fresh}``: evaluation starts at cycle 0 from the start
    positions ``fresh`` drew (with its own generator, see ``tasks.eval_rng``), every node's
    idleness 0 and no action or announcement in progress, instead of continuing from
    the state training ended in.
    """
    src, dst = _learner_state(trained), _learner_state(fresh)
    if src.q.shape != dst.q.shape or src.slots.shape != dst.slots.shape:
        raise PatrolError(f"fresh evaluation: tables {src.q.shape} and {dst.q.shape}")
    learners.copy_tables(src, dst)
    return fresh


def write_curve(path: Path, curve: list[tuple[int, float, float]]) -> None:
    """``curve.csv``: one row per training window (cycle at its end, its idleness)."""
    lines = [",".join(CURVE_COLUMNS)]
    lines += [f"{c},{a!r},{n!r}" for c, a, n in curve]
    atomic.write_text(path, "\n".join(lines) + "\n")


def save_checkpoint(sim: Simulation, path: Path, cycle: int,
                    curve: list[tuple[int, float, float]]) -> None:
    """Write the whole run state at ``cycle`` to ``path`` atomically, a table row at a time."""
    arrays: dict[str, sparse_npz.Member] = dict(sim.state_arrays())
    arrays["cycle"] = np.array(cycle, np.int64)
    arrays["curve"] = np.array(curve, np.float64).reshape(-1, 3)
    arrays["rng"] = np.array(json.dumps(sim.rng.bit_generator.state))
    arrays["identity"] = np.array(json.dumps(_identity(sim)))
    with atomic.writing(path) as f:
        sparse_npz.write(f, arrays)


def load_checkpoint(sim: Simulation, path: Path) -> tuple[int, list[tuple[int, float, float]]]:
    """Restore the run state saved at ``path`` into ``sim``; its cycle and curve so far.

    Raises:
        DamagedFileError: The file is truncated or corrupt, or holds another version's
            state layout (``sim`` is untouched).
    """
    try:
        with np.load(path) as npz:
            data = sparse_npz.read(npz)
        identity = json.loads(str(data["identity"]))
        rng_state = json.loads(str(data["rng"]))
        cycle = int(data["cycle"])
        curve = [(int(c), float(a), float(n)) for c, a, n in data["curve"]]
    except DAMAGED as e:
        raise DamagedFileError(f"{path}: damaged ({type(e).__name__}: {e})") from None
    _check_identity(sim, identity, path)
    try:
        sim.load_state_arrays(data)
    except PatrolError as e:
        # Same run, other state layout: written by another version of patrol.
        raise DamagedFileError(f"{path}: not this version's state layout ({e})") from None
    sim.rng.bit_generator.state = rng_state
    return cycle, curve


#: What numpy, zipfile and json raise for a truncated or corrupt ``.npz``.
DAMAGED = (zipfile.BadZipFile, zlib.error, EOFError, ValueError, KeyError, OSError)


def resume_from(sim: Simulation, checkpoint: Path) -> tuple[int, list[tuple[int, float, float]]]:
    """Restore ``checkpoint``; if it is damaged, the newest other ``checkpoint*.npz`` beside it.

    With no readable checkpoint the run trains from a fresh start (cycle 0); either
    way a warning says so. A checkpoint of another run (identity) is an error.
    """
    others = sorted((p for p in checkpoint.parent.glob("checkpoint*.npz") if p != checkpoint),
                    key=lambda p: p.stat().st_mtime, reverse=True)
    damaged = []
    for path in [checkpoint, *others]:
        try:
            found = load_checkpoint(sim, path)
        except DamagedFileError as e:
            damaged.append(str(e))
            continue
        if damaged:
            warnings.warn(f"{damaged[0]}; resuming from {path} instead", stacklevel=2)
        return found
    warnings.warn(f"{damaged[0]}; no earlier checkpoint, training from a fresh start",
                  stacklevel=2)
    return 0, []


def _check_identity(sim: Simulation, saved: dict, path: Path) -> None:
    mine = _identity(sim)
    for key in ("strategy", "nodes", "agents", "table"):
        if saved.get(key) != mine[key]:
            raise PatrolError(
                f"{path}: saved for {key} = {saved.get(key)!r}, this run has {mine[key]!r}"
            )


#: What ``policy.npz`` holds (``train.policy``): ``ranks`` (the default) each action's
#: rank among its state's actions and the visit counts n(s, a) — everything a greedy
#: evaluation reads, exactly (:func:`learners.rank_tables`), about a fifth of the
#: bytes; ``tables`` the Q-tables themselves too, which learning on from the policy
#: (``eval: {learning: true}`` with ``--policy``) needs.
POLICY_KINDS = ("ranks", "tables")


def ranks_cannot_learn(path: Path) -> str:
    """The one-line error of learning on from a policy of ranks."""
    return (f"{path}: holds the greedy ranks, not the Q-tables that eval.learning: true "
            "learns on (train the run with train: {policy: tables})")


def save_policy(sim: Simulation, run_dir: Path, kind: str = "ranks") -> Path:
    """Write the agents' policy to ``run_dir/policy.npz``: ranks or Q (``kind``) and n(s, a).

    In the state layout whatever the storage (a compact table's file equals a full
    one's), one agent at a time: the file costs memory for one agent's entries.
    """
    ss = _learner_state(sim)
    if kind not in POLICY_KINDS:
        raise PatrolError(f"train.policy: {kind!r} is not one of {', '.join(POLICY_KINDS)}")
    path = Path(run_dir) / POLICY
    shape = ss.layout

    def visits(agent: int) -> tuple[np.ndarray, np.ndarray]:
        entries, counts = learners.sparse_row(ss, agent, "visits")  # uint32
        # A policy of tables holds them as float64, as it always has.
        return entries, counts if kind == "ranks" else counts.astype(np.float64)

    tables: dict[str, sparse_npz.Member] = {"visits": sparse_npz.Rows(shape, visits)}
    if kind == "ranks":
        tables["ranks"] = sparse_npz.Rows(shape, learners.rank_rows(ss))
    else:
        tables["q"] = sparse_npz.Rows(shape, lambda agent: learners.sparse_row(ss, agent, "q"))
    tables["identity"] = np.array(json.dumps({**_identity(sim), "policy": kind}))
    with atomic.writing(path) as f:
        sparse_npz.write(f, tables)
    return path


def load_policy(sim: Simulation, path: str | Path, learn: bool = False) -> None:
    """Put a saved policy (``policy.npz``, or a run directory holding one) into ``sim``.

    A policy of ranks (``train.policy: ranks``) goes in as the Q-tables: the greedy
    choices are the same (:func:`learners.rank_rows`). ``learn``: the evaluation
    learns on (``eval: {learning: true}``), which needs the Q-tables themselves.
    Read one agent at a time; the whole file is checked first, so a damaged file
    leaves ``sim`` untouched.
    """
    ss = _learner_state(sim)
    path = Path(path)
    if path.is_dir():
        path = path / POLICY
    if not path.exists():
        raise PatrolError(f"{path}: no saved policy (train the run first)")
    try:
        with np.load(path) as npz:
            bad = npz.zip.testzip()  # every member's checksum, before anything is loaded
            if bad is not None:
                raise zipfile.BadZipFile(f"member {bad} is corrupt")
            identity = json.loads(str(npz["identity"]))
            stored = sparse_npz.names(npz)
            ranks = "ranks" in stored
            if ranks and learn:
                raise PatrolError(ranks_cannot_learn(path))
            q = sparse_npz.read_rows(npz, "ranks" if ranks else "q")
            visits = sparse_npz.read_rows(npz, "visits")
            _check_identity(sim, identity, path)
            for name, rows in (("q", q), ("visits", visits)):
                if tuple(rows.shape) != ss.layout:
                    raise DamagedFileError(
                        f"{path}: {name} is {list(rows.shape)}, not {list(ss.layout)}")

            def as_float(read: sparse_npz.RowFn) -> sparse_npz.RowFn:
                def row(agent: int) -> tuple[np.ndarray, np.ndarray]:
                    entries, values = read(agent)
                    return entries, values.astype(np.float64)
                return row

            try:
                learners.load_sparse_tables(ss, as_float(q.row), visits.row)
            except PatrolError as e:
                raise DamagedFileError(f"{path}: {e}") from None
    except DAMAGED as e:
        raise DamagedFileError(f"{path}: damaged ({type(e).__name__}: {e})") from None


def discard_checkpoint(run_dir: Path, train: dict) -> None:
    """After a run has completed: remove its checkpoint unless ``train.keep_checkpoints``.

    The checkpoint only serves ``--resume`` of an unfinished run; the policy and the
    metrics are what a completed run keeps.
    """
    if not train.get("keep_checkpoints", False):
        (Path(run_dir) / CHECKPOINT).unlink(missing_ok=True)


def policy_path(path: str | Path, run_id: str) -> Path:
    """The saved policy of run ``run_id``.

    ``path`` is a run directory, a ``policy.npz`` or an output directory holding
    ``<run_id>/``.
    """
    path = Path(path)
    if (path / run_id).is_dir():
        return path / run_id / POLICY
    if path.is_file() or (path / POLICY).exists():
        return path if path.is_file() else path / POLICY
    raise PatrolError(f"{path}: neither a saved policy nor an output directory with {run_id}/")
