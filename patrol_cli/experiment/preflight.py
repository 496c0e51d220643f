"""Everything about a sweep that can be checked before its first run starts.

Bad input is one line naming the file and the field, exit code 2, and nothing
written; so what a run would only find out at run time is checked here, once,
for every task: start nodes against every map, saved policies (``--policy``)
against the runs that would load them, and, under ``--resume``, the runs already
in the output directory against the runs the spec describes now.

Resume compares a run's saved ``spec.yaml`` (its resolved task) with the task the
spec gives it now, field by field (``train.cycles``, ``learning.gamma``,
``eval.cycles`` ...):

* a field absent from the saved file (written before the field existed) has the
  value a spec without it gives: its default. So a field added with a
  default leaves old output directories resumable.
* :data:`NO_EFFECT` lists, once, the fields that cannot change any result and are
  never compared.
* a strategy that does not learn ignores ``train``, ``learning`` and
  :data:`LEARNERS_ONLY` (``eval.start``): they are not compared for it.
* a COMPLETED run is compared whole; a learner run that would continue from its
  checkpoint is compared on everything but its evaluation (``eval.*``), since only
  the training is carried over.
"""

from __future__ import annotations

import contextlib
import json
import shutil
from collections.abc import Iterable, Iterator
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel

from patrol_cli import strategies
from patrol_cli.errors import DamagedFileError, PatrolError
from patrol_cli.experiment import outdirs, training
from patrol_cli.experiment.runs import read_completed
from patrol_cli.experiment.tasks import RunTask, cached_map, check_tasks
from patrol_cli.strategies.learners.policy import ranks_cannot_learn

#: Fields of a run's ``spec.yaml`` that cannot change its results, so a resumed run
#: never counts them as a change. ``train.checkpoint_every`` and
#: ``train.keep_checkpoints`` only decide which intermediate states are kept on disk
#: (resume from any of them is bit-identical to training straight); ``train.policy``
#: only what the saved policy holds (its greedy evaluation is the same either way).
#: Not listed, on purpose: ``train.log_every`` — the curve windows (``curve.csv``) and
#: ``train_final_normalized_average`` are computed per window, so it changes results.
NO_EFFECT = frozenset(
    # map_file: where the spec's map file lies on this machine; the run names it by map.
    {"train.checkpoint_every", "train.keep_checkpoints", "train.policy", "map_file"}
)
#: Fields outside ``train``/``learning`` that only act on learners (never compared for
#: a strategy that does not learn).
LEARNERS_ONLY = frozenset({"eval.start", "eval.learning", "eval.epsilon"})


def check_starts(tasks: Iterable[RunTask]) -> None:
    """Every explicit start list names nodes of every map it is used on, one per agent."""
    seen = set()
    for t in tasks:
        if isinstance(t.start, str) or (t.map, t.start, t.agents) in seen:
            continue
        seen.add((t.map, t.start, t.agents))
        if len(t.start) != t.agents:
            raise PatrolError(f"start: lists {len(t.start)} nodes for {t.agents} agents")
        graph = cached_map(t.map_source)
        for node in t.start:
            try:
                graph.index_of(str(node))
            except KeyError:
                some = ", ".join(graph.node_ids[:8]) + (", ..." if graph.n_nodes > 8 else "")
                raise PatrolError(
                    f"start: node {node!r} is not in map {t.map} (its nodes: {some})"
                ) from None


def read_npz_identity(path: Path) -> dict:
    """The ``identity`` record of a saved policy or checkpoint; PatrolError if damaged."""
    try:
        with np.load(path) as npz:
            identity = json.loads(str(npz["identity"]))
            for key in npz.files:  # read every member: a CRC error shows here, not later
                npz[key]
    except training.DAMAGED as e:
        raise DamagedFileError(
            f"{path}: damaged ({type(e).__name__}: {e}); "
            "train the run again or give another saved file"
        ) from None
    if not isinstance(identity, dict):
        raise DamagedFileError(f"{path}: damaged (no identity record)")
    return identity


def check_policies(tasks: Iterable[RunTask], policy: Path) -> None:
    """Every learner run finds a saved policy made for its strategy, map and population."""
    checked: dict[Path, dict] = {}
    for t in tasks:
        if not strategies.get(t.strategy).learner:
            continue
        path = training.policy_path(policy, t.run_id)
        if not path.exists():
            raise PatrolError(f"{path}: no saved policy for run {t.run_id} (train it first)")
        if path not in checked:
            checked[path] = read_npz_identity(path)
        saved = checked[path]
        graph = cached_map(t.map_source)
        wanted = {
            "strategy": t.strategy,
            "map": graph.name,
            "nodes": graph.n_nodes,
            "agents": t.agents,
        }
        for key, value in wanted.items():
            if key in saved and saved[key] != value:
                raise PatrolError(
                    f"{path}: a policy for {key} = {saved[key]!r}, but run {t.run_id} has "
                    f"{key} = {value!r}; give --policy the output of the same spec"
                )
        if t.eval_learning and saved.get("policy") == "ranks":
            raise PatrolError(ranks_cannot_learn(path))


# --- resume ---------------------------------------------------------------------------


_MISSING = object()


@cache
def _default(key: str) -> Any:
    """What a resolved field (flattened: ``train.cycles``) is when a spec leaves it out.

    The run task's own default if it has one, else the spec model's default for the
    same field (``eval_cycles`` is ``eval.cycles``); ``_MISSING`` when it has none.
    """
    from dataclasses import MISSING, fields

    from pydantic_core import PydanticUndefined

    from patrol_cli.experiment.spec import Spec

    top = {f.name: f for f in fields(RunTask)}.get(key)
    if top is not None and top.default is not MISSING:
        return _plain(top.default)
    model: type[BaseModel] | None = Spec
    value: Any = _MISSING
    for part in _field_name(key).split("."):
        info = model.model_fields.get(part) if model is not None else None
        if info is None:
            return _MISSING
        value = info.get_default(call_default_factory=True)
        ann = info.annotation
        model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    if value is PydanticUndefined or value is _MISSING:
        return _MISSING
    return _plain(value.model_dump() if isinstance(value, BaseModel) else value)


def _plain(value: Any) -> Any:
    """As it reads back from ``spec.yaml`` (tuples are lists, and so on)."""
    return yaml.safe_load(yaml.safe_dump(value))


def _flat(d: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v and k != "params":  # params are part of the run id
            out.update(_flat(v, key + "."))
        else:
            out[key] = v
    return out


def _field_name(key: str) -> str:
    """The spec's spelling of a resolved field: ``eval_cycles`` is ``eval.cycles``."""
    return "eval." + key.removeprefix("eval_") if key.startswith("eval_") else key


def _counts(key: str, learner: bool, training_only: bool) -> bool:
    name = _field_name(key)
    if name in NO_EFFECT:
        return False
    if not learner and (name.startswith(("train.", "learning.")) or name in LEARNERS_ONLY):
        return False
    return not (training_only and name.startswith("eval."))


def first_difference(
    saved: dict, task: RunTask, training_only: bool = False
) -> tuple[str, Any, Any] | None:
    """The first field where a saved ``spec.yaml`` and ``task`` differ: (field, saved, now)."""
    learner = strategies.get(task.strategy).learner
    now = _flat(_plain(task.resolved()))
    old = _flat(saved)
    for key in [*now, *(k for k in old if k not in now)]:
        if not _counts(key, learner, training_only):
            continue
        a = old[key] if key in old else _default(key)
        b = now[key] if key in now else _default(key)
        if a != b:
            return (
                _field_name(key),
                "(absent)" if a is _MISSING else a,
                "(absent)" if b is _MISSING else b,
            )
    return None


def _saved_spec(run_dir: Path) -> dict:
    path = run_dir / "spec.yaml"
    try:
        data = yaml.safe_load(path.read_text())
    except OSError:
        raise PatrolError(
            f"{path}: missing, so the run cannot be compared with the spec; use a new --out"
        ) from None
    except yaml.YAMLError:
        data = None
    if not isinstance(data, dict):
        raise PatrolError(f"{path}: damaged (not a resolved run spec); use a new --out")
    return data


def changed_runs(tasks: Iterable[RunTask], out_dir: Path) -> list[tuple[RunTask, str]]:
    """Runs in ``out_dir`` that ``--resume`` would reuse but the spec now describes otherwise.

    Returns (task, one-line reason) for every COMPLETED run that differs, and for
    every unfinished learner run whose checkpoint was trained with another spec.
    """
    out: list[tuple[RunTask, str]] = []
    for t in tasks:
        run_dir = out_dir / t.run_id
        if not run_dir.is_dir():
            continue
        if read_completed(run_dir) is not None:
            diff = first_difference(_saved_spec(run_dir), t)
            what = "COMPLETED run"
        elif strategies.get(t.strategy).learner and any(run_dir.glob("checkpoint*.npz")):
            diff = first_difference(_saved_spec(run_dir), t, training_only=True)
            what = "checkpoint of run"
        else:
            continue  # not finished and nothing carried over: it simply runs again
        if diff is not None:
            field, a, b = diff
            out.append(
                (
                    t,
                    f"{run_dir / 'spec.yaml'}: {what} {t.run_id} was made with "
                    f"{field} = {a!r}, the spec now gives {b!r}",
                )
            )
    return out


def check_resume(tasks: list[RunTask], out_dir: Path, rerun_changed: bool) -> list[RunTask]:
    """Stop on a changed run (PatrolError), or with ``rerun_changed`` list the runs to redo."""
    changed = changed_runs(tasks, out_dir)
    if changed and not rerun_changed:
        n = len(changed)
        others = f" (and {n - 1} more)" if n > 1 else ""
        raise PatrolError(
            f"{changed[0][1]}{others}; use a new --out, or --rerun-changed to "
            "redo just the changed runs"
        )
    return [t for t, _ in changed]


def discard(tasks: Iterable[RunTask], out_dir: Path) -> None:
    """Remove the run directories of ``tasks`` (made with another spec) so they run afresh."""
    for t in tasks:
        shutil.rmtree(out_dir / t.run_id, ignore_errors=True)


# --- all of it, in order -------------------------------------------------------------------


def check_all(tasks: list[RunTask], source: str, policy: Path | None = None) -> None:
    """The checks that need nothing from the output directory; errors name ``source``."""
    try:
        check_tasks(tasks)
        check_starts(tasks)
        if policy is not None:
            check_policies(tasks, policy)
    except PatrolError as e:
        raise PatrolError(f"{source}: {e}") from None


@contextlib.contextmanager
def locked(
    tasks: list[RunTask],
    source: str,
    out_dir: Path,
    policy: Path | None = None,
    resume: bool = False,
    rerun_changed: bool = False,
) -> Iterator[list[RunTask]]:
    """Check everything, then hold ``out_dir``'s lock for the ``with`` block.

    The checks without disk come first, then the lock, then, under ``--resume``, the
    comparison with the runs in ``out_dir`` (so no other process changes them between
    the check and the runs); with ``rerun_changed`` the changed runs are removed and
    yielded (else the block gets ``[]``). Bad input leaves ``out_dir`` as it was: the
    lock removes a directory it created.
    """
    check_all(tasks, source, policy)
    with outdirs.lock(out_dir):
        redo: list[RunTask] = []
        if resume or rerun_changed:
            try:
                redo = check_resume(tasks, Path(out_dir), rerun_changed)
            except PatrolError as e:
                raise PatrolError(f"{source}: {e}") from None
            discard(redo, Path(out_dir))
        yield redo


__all__ = [
    "LEARNERS_ONLY",
    "NO_EFFECT",
    "changed_runs",
    "check_all",
    "check_policies",
    "check_resume",
    "check_starts",
    "discard",
    "first_difference",
    "locked",
    "read_npz_identity",
]
