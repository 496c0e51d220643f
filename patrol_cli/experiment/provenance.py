"""Provenance of a run: the code, the machine and the process's peak memory.

``run.json`` records the commit (and whether the tree was dirty), the versions of
the main dependencies, the host and CPU, the process, start and end times and the
run's own peak resident set.
"""

from __future__ import annotations

import ctypes
import os
import platform
import socket
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from patrol_cli import machine

if TYPE_CHECKING:
    from patrol_cli.experiment.tasks import RunTask


def now() -> str:
    """The time now, UTC, to the second (ISO 8601)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


@lru_cache(maxsize=1)
def _static() -> dict:
    """What stays the same for every run of this process: code, versions, machine."""
    import importlib.metadata as md
    import subprocess

    here = Path(__file__).resolve().parents[2]
    commit, dirty = None, None
    try:
        commit = (
            subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
            ).stdout.strip()
            or None
        )
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout
        dirty = bool(status.strip()) if commit else None
    except (OSError, subprocess.SubprocessError):
        pass
    versions: dict[str, str | None] = {}
    for pkg in ("patrol", "numpy", "numba", "pandas", "networkx", "pydantic"):
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    return {
        "git_commit": commit,
        "git_dirty": dirty,
        "versions": versions,
        "python": platform.python_version(),
        "host": socket.gethostname(),
        "cpu": machine.cpu_model(),
    }


def reset_peak_rss() -> None:
    """Start the process's resident-set high-water mark afresh (Linux; elsewhere nothing).

    A worker runs many tasks; without the reset, each run's peak would be the largest
    so far in its process (``/proc/self/clear_refs``, value 5, Linux >= 4.0). The
    memory earlier runs freed and the heap kept is first given back to the system
    (glibc's ``malloc_trim``, ~0.04 ms; measured: 22 MB after a GBLA Map A run, and
    later runs of a reproduction peaking ~13 MB lower, ``docs/performance.md``).
    """
    _malloc_trim()
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _malloc_trim() -> None:
    """Free heap pages back to the system: glibc's ``malloc_trim(0)`` (elsewhere nothing)."""
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):  # not glibc (macOS, musl without it)
        pass


def peak_rss_mb() -> float | None:
    """The process's peak resident set since :func:`reset_peak_rss` (MB; None off Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return None


def provenance(task: RunTask) -> dict:
    """The ``run.json`` fields known when a run starts."""
    return {"run_id": task.run_id, **_static(), "pid": os.getpid(), "start": now()}
