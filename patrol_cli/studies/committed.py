"""A study's committed specs, run as ``patrol run`` (or ``patrol eval``) runs them."""

from __future__ import annotations

from pathlib import Path

from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import load_spec
from patrol_cli.experiment.sweep import sweep
from patrol_cli.experiment.tasks import expand


def run_committed(
    path: str | Path, workers: int = 0, resume: bool = False, figures: bool = True
) -> Path:
    """Run the spec at ``path`` into its output directory; that directory.

    With ``figures`` the figures ``patrol run`` draws are drawn too. A failed run is
    an error naming the spec.
    """
    spec = load_spec(path)
    out_dir = spec.output_dir()
    done = sweep(
        expand(spec), out_dir, source=str(path), workers=workers, resume=resume, desc=spec.name
    )
    if done.failed:
        first = done.failed[0]
        raise PatrolError(
            f"{path}: {len(done.failed)} runs failed, e.g. "
            f"{first.get('run_id')}: {first.get('error')}"
        )
    if figures:
        from patrol_cli.reporting import figures as drawing

        drawing.write_all(out_dir)
    return out_dir
