"""The training phase of the learning patrollers: learning curve, checkpoints, resume, policies.

All agents learn at once, with exploration, for ``train.cycles`` cycles (the paper:
6 million, §5.2), in windows of ``train.log_every`` cycles; each window's average
idleness (and its eq. (1) normalization) is one point of ``curve.csv``.

A checkpoint (``checkpoint.npz``) holds everything that evolves in the run — the
simulator state, the strategy state (Q-tables, visit counts, actions in progress,
intentions), the generator's ``bit_generator.state``, the cycle and the curve so
far, and the training's totals so far (decisions made, seconds spent), so a resumed
run's ``train_*`` columns describe the whole training. It is written at the first
window end at least ``train.checkpoint_every`` cycles after the previous one, and at
the end; always atomically. Resuming
restores all of it, so training N cycles straight and training N/2 (a multiple of
``log_every``), stopping and resuming to N give identical tables, curves and
metrics.

The saved policy (``policy.npz``) holds what the strategy's
:class:`~patrol_cli.sim.strategy.Learning` says (the learners: the greedy ranks or the
Q-tables, and the visit counts; :mod:`patrol_cli.strategies.learners.policy`);
:func:`load_policy` puts it into a fresh simulation for evaluation. The learning
itself — on or off, the tables copied to a fresh start — is the strategy's too.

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
from patrol_cli.sim.strategy import Learning

CHECKPOINT = "checkpoint.npz"
POLICY = "policy.npz"
CURVE = "curve.csv"
CURVE_COLUMNS = ("cycle", "average_idleness", "normalized_average_idleness")


def _learning(sim: Simulation) -> Learning:
    """What the simulation's strategy trains and saves; PatrolError if it does not learn."""
    strategy = sim.strategy
    if strategy.learning is None:
        if strategy.learner:
            raise PatrolError(
                f"strategy {strategy.name!r}: learner=True without learning= (what it trains "
                "and saves, a patrol_cli.sim.strategy.Learning)"
            )
        raise PatrolError(f"strategy {strategy.name!r} does not learn")
    return strategy.learning


def _identity(sim: Simulation) -> dict:
    return {
        "strategy": sim.strategy.name,
        "map": sim.graph.name,
        "nodes": sim.graph.n_nodes,
        "agents": sim.n_agents,
        "table": _learning(sim).table(sim.ss),
    }


def train(
    sim: Simulation,
    train: dict,
    run_dir: Path | None = None,
    resume: bool = False,
    progress: Callable[[int], None] | None = None,
) -> dict:
    """Train every agent of ``sim`` for ``train["cycles"]`` cycles.

    Args:
        sim: A fresh simulation of a learning strategy (or one restored by resume).
        train: The spec's ``train:`` block (``cycles``, ``log_every``, ``checkpoint_every``).
        run_dir: Where ``curve.csv`` and ``checkpoint.npz`` go; None keeps nothing on disk.
        resume: Continue from ``run_dir/checkpoint.npz`` when there is one.
        progress: Called with the cycles trained after every curve window.

    Returns:
        Extra record columns, of the whole training whatever the resume point:
        ``train_cycles``, ``train_final_normalized_average``, ``train_messages``,
        ``train_decisions`` (after cycle 0; NaN when resumed from a checkpoint that
        does not record them) and ``train_wall_s`` (every session's seconds added up);
        and ``train_resumed_from``, the cycle this call started from.
    """
    learning = _learning(sim)
    cycles = int(train.get("cycles", 6_000_000))
    log_every = int(train.get("log_every", 100_000))
    checkpoint_every = int(train.get("checkpoint_every", 1_000_000))
    if cycles < 0 or log_every <= 0 or checkpoint_every <= 0:
        raise PatrolError("train: cycles must be >= 0, log_every and checkpoint_every > 0")
    curve: list[tuple[int, float, float]] = []
    start = 0
    before = {"decisions": 0, "wall_s": 0.0}  # the sessions before this one
    checkpoint = run_dir / CHECKPOINT if run_dir is not None else None
    if resume and checkpoint is not None and checkpoint.exists():
        start, curve = resume_from(sim, checkpoint, before)
        if start > cycles:
            raise PatrolError(
                f"{checkpoint}: checkpoint at cycle {start} is past train.cycles = {cycles}"
            )
    t0 = time.perf_counter()
    t = start
    saved = start
    decisions = 0

    def totals() -> dict:
        return {
            "decisions": before["decisions"] + decisions,
            "wall_s": before["wall_s"] + time.perf_counter() - t0,
        }

    while t < cycles:
        # Windows end on multiples of log_every, so a resumed run sees the same windows.
        t_next = min((t // log_every + 1) * log_every, cycles)
        m = window_metrics(
            sim.advance(t_next, measure_from=t), t_next - t, resolution=sim.resolution
        )
        curve.append((t_next, m.average_idleness, m.normalized_average_idleness))
        decisions += m.decisions
        if progress is not None:
            progress(t_next - t)
        t = t_next
        if checkpoint is not None and (t - saved >= checkpoint_every or t == cycles):
            write_curve(run_dir / CURVE, curve)  # type: ignore[operator]
            save_checkpoint(sim, checkpoint, t, curve, totals())
            saved = t
    if checkpoint is not None and cycles == start and not checkpoint.exists():
        write_curve(run_dir / CURVE, curve)  # type: ignore[operator]
        save_checkpoint(sim, checkpoint, t, curve, totals())
    whole = totals()
    return {
        "train_cycles": cycles,
        "train_resumed_from": start,
        "train_final_normalized_average": curve[-1][2] if curve else float("nan"),
        "train_messages": learning.messages(sim.ss),
        "train_decisions": whole["decisions"],
        "train_wall_s": round(whole["wall_s"], 4),
    }


def evaluation_mode(sim: Simulation) -> None:
    """Learning and exploration off: greedy choices, random tie-breaks still seeded."""
    _learning(sim).set_mode(sim.ss, False, 0.0)


def learning_mode(sim: Simulation, epsilon: float | None = None) -> None:
    """Learning kept on during evaluation (``eval: {learning: true}``).

    Q updates continue and exploration is ``epsilon`` (None: the learning block's).
    """
    _learning(sim).set_mode(sim.ss, True, epsilon)


def fresh_start(trained: Simulation, fresh: Simulation) -> Simulation:
    """``fresh`` (a new simulation of the same run) knowing what ``trained`` has learnt.

    The spec's ``eval: {start: fresh}``: evaluation starts at cycle 0 from the start
    positions ``fresh`` drew (with its own generator, see ``tasks.eval_rng``), every node's
    idleness 0 and no action or announcement in progress, instead of continuing from
    the state training ended in.
    """
    try:
        _learning(trained).copy_tables(trained.ss, fresh.ss)
    except PatrolError as e:
        raise PatrolError(f"fresh evaluation: {e}") from None
    return fresh


def write_curve(path: Path, curve: list[tuple[int, float, float]]) -> None:
    """``curve.csv``: one row per training window (cycle at its end, its idleness)."""
    lines = [",".join(CURVE_COLUMNS)]
    lines += [f"{c},{a!r},{n!r}" for c, a, n in curve]
    atomic.write_text(path, "\n".join(lines) + "\n")


def save_checkpoint(
    sim: Simulation,
    path: Path,
    cycle: int,
    curve: list[tuple[int, float, float]],
    totals: dict | None = None,
) -> None:
    """Write the whole run state at ``cycle`` to ``path`` atomically, a table row at a time.

    ``totals``: the training's totals up to ``cycle`` (``decisions``, ``wall_s``).
    """
    arrays: dict[str, sparse_npz.Member] = dict(sim.state_arrays())
    arrays["cycle"] = np.array(cycle, np.int64)
    arrays["curve"] = np.array(curve, np.float64).reshape(-1, 3)
    if totals is not None:
        arrays["totals"] = np.array(json.dumps(totals))
    arrays["rng"] = np.array(json.dumps(sim.rng.bit_generator.state))
    arrays["identity"] = np.array(json.dumps(_identity(sim)))
    with atomic.writing(path) as f:
        sparse_npz.write(f, arrays)


def load_checkpoint(
    sim: Simulation, path: Path, totals: dict | None = None
) -> tuple[int, list[tuple[int, float, float]]]:
    """Restore the run state saved at ``path`` into ``sim``; its cycle and curve so far.

    ``totals``, if given, is updated with the training's totals saved with it
    (``decisions``, ``wall_s``; ``decisions`` NaN if the file does not hold them).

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
        saved = json.loads(str(data["totals"])) if "totals" in data else {}
    except DAMAGED as e:
        raise DamagedFileError(f"{path}: damaged ({type(e).__name__}: {e})") from None
    _check_identity(sim, identity, path)
    try:
        sim.load_state_arrays(data)
    except PatrolError as e:
        # Same run, other state layout: written by another version of patrol.
        raise DamagedFileError(f"{path}: not this version's state layout ({e})") from None
    sim.rng.bit_generator.state = rng_state
    if totals is not None:
        totals["decisions"] = saved.get("decisions", float("nan") if cycle else 0)
        totals["wall_s"] = float(saved.get("wall_s", 0.0))
    return cycle, curve


#: What numpy, zipfile and json raise for a truncated or corrupt ``.npz``.
DAMAGED = (zipfile.BadZipFile, zlib.error, EOFError, ValueError, KeyError, OSError)


def resume_from(
    sim: Simulation, checkpoint: Path, totals: dict | None = None
) -> tuple[int, list[tuple[int, float, float]]]:
    """Restore ``checkpoint``; if it is damaged, the newest other ``checkpoint*.npz`` beside it.

    With no readable checkpoint the run trains from a fresh start (cycle 0); either
    way a warning says so. A checkpoint of another run (identity) is an error.
    ``totals`` is filled as by :func:`load_checkpoint` (left as given on a fresh start).
    """
    others = sorted(
        (p for p in checkpoint.parent.glob("checkpoint*.npz") if p != checkpoint),
        key=lambda p: p.stat().st_mtime,
        reverse=True,
    )
    damaged = []
    for path in [checkpoint, *others]:
        try:
            found = load_checkpoint(sim, path, totals)
        except DamagedFileError as e:
            damaged.append(str(e))
            continue
        if damaged:
            warnings.warn(f"{damaged[0]}; resuming from {path} instead", stacklevel=2)
        return found
    warnings.warn(f"{damaged[0]}; no earlier checkpoint, training from a fresh start", stacklevel=2)
    return 0, []


def _check_identity(sim: Simulation, saved: dict, path: Path) -> None:
    mine = _identity(sim)
    for key in ("strategy", "nodes", "agents", "table"):
        if saved.get(key) != mine[key]:
            raise PatrolError(
                f"{path}: saved for {key} = {saved.get(key)!r}, this run has {mine[key]!r}"
            )


def save_policy(sim: Simulation, run_dir: Path, kind: str = "ranks") -> Path:
    """Write the agents' policy to ``run_dir/policy.npz`` (``kind``: ``train.policy``).

    What it holds is the strategy's (:attr:`Learning.policy_members`); the learners'
    file is in the state layout whatever the storage (a compact table's file equals a
    full one's), one agent at a time: it costs memory for one agent's entries.
    """
    members = _learning(sim).policy_members(sim.ss, kind)
    members["identity"] = np.array(json.dumps({**_identity(sim), "policy": kind}))
    path = Path(run_dir) / POLICY
    with atomic.writing(path) as f:
        sparse_npz.write(f, members)
    return path


def load_policy(sim: Simulation, path: str | Path, learn: bool = False) -> None:
    """Put a saved policy (``policy.npz``, or a run directory holding one) into ``sim``.

    ``learn``: the evaluation learns on (``eval: {learning: true}``). The whole file
    is checked first, so a damaged file leaves ``sim`` untouched; the strategy reads
    it (:attr:`Learning.load_policy`; the learners: one agent at a time).
    """
    learning = _learning(sim)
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
            _check_identity(sim, json.loads(str(npz["identity"])), path)
            learning.load_policy(sim.ss, npz, path, learn)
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
