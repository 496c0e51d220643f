"""A study's specs, run as ``patrol run`` (or ``patrol eval``) runs them, through ``sweep()``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import Spec, load_spec, parse_spec
from patrol_cli.experiment.sweep import Sweep, sweep
from patrol_cli.experiment.tasks import expand


def run_spec(
    spec: Spec | dict[str, Any],
    source: str,
    out_dir: Path,
    workers: int = 0,
    resume: bool = False,
    policy: Path | None = None,
    batch: int = 1,
) -> Sweep:
    """Run ``spec`` (parsed, or a mapping parsed here) into ``out_dir``; what it ran.

    ``batch``: runs played side by side (:func:`patrol_cli.experiment.pool.run_tasks`).
    A failed run is an error naming ``source``.
    """
    parsed = spec if isinstance(spec, Spec) else parse_spec(spec, source)
    done = sweep(
        expand(parsed),
        out_dir,
        source=source,
        workers=workers,
        resume=resume,
        policy=policy,
        desc=parsed.name,
        batch=batch,
    )
    if done.failed:
        first = done.failed[0]
        raise PatrolError(
            f"{source}: {len(done.failed)} runs failed, e.g. "
            f"{first.get('run_id')}: {first.get('error')}"
        )
    return done


def run_committed(
    path: str | Path, workers: int = 0, resume: bool = False, figures: bool = True
) -> Path:
    """Run the spec at ``path`` into its output directory; that directory.

    With ``figures`` the figures ``patrol run`` draws are drawn too. A failed run is
    an error naming the spec.
    """
    spec = load_spec(path)
    out_dir = spec.output_dir()
    run_spec(spec, str(path), out_dir, workers, resume)
    if figures:
        from patrol_cli.reporting import figures as drawing

        drawing.write_all(out_dir)
    return out_dir
