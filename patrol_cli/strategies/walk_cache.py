"""The Single-Cycle walks on disk: computed once per map, shared by every process.

A walk is a property of the map's CSR arrays and travel times, but finding it costs
seconds to minutes (a 900-node grid: 14 s), and every worker process of a sweep
would otherwise find it again. So :func:`patrol_cli.strategies.paths.single_cycle_walk`
keeps each walk in a file named by a SHA-256 of

* the offsets, targets and travel times (int64 bytes),
* how it was found (``dense``, ``lkh`` or ``tree``) and, for LKH-3, the ``elkai``
  version,
* the source of the modules that compute it (``paths.py``, ``tours.py``, the
  generator of ``sim/kernel.py``), so a change of the algorithm never reads an
  old walk.

Where: ``$PATROL_CACHE_DIR/walks``, else ``$XDG_CACHE_HOME/patrol/walks``, else
``~/.cache/patrol/walks`` (beside numba's cache). Files are written atomically (a
temp file, then a rename), under a per-walk lock (``fcntl.flock`` where the system
has it; removed once the walk is written), so concurrent workers compute a walk
once and never read half a file. A
file that cannot be read, or whose walk is not a closed walk of this map through
every node, is ignored and rewritten. A cache directory that cannot be written is
no error: the walk is then computed and kept in memory only.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Callable, Iterator
from functools import cache
from pathlib import Path

import numpy as np

from patrol_cli import atomic

#: The environment variable that moves the cache (the walks go in its ``walks/``).
ENV = "PATROL_CACHE_DIR"
#: Bumped when the file layout changes.
FORMAT = 1

Walk = tuple[np.ndarray, np.ndarray]


def cache_dir() -> Path:
    """Where the walks are kept (see the module docstring)."""
    root = os.environ.get(ENV)
    if root:
        return Path(root) / "walks"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "patrol" / "walks"


@cache
def _code_version() -> bytes:
    here = Path(__file__).resolve().parent
    h = hashlib.sha256(str(FORMAT).encode())
    for path in (here / "paths.py", here / "tours.py", here.parent / "sim" / "kernel.py"):
        h.update(path.read_bytes())
    return h.digest()


def _solver_version() -> str:
    from importlib import metadata

    try:
        return metadata.version("elkai")
    except metadata.PackageNotFoundError:
        return "none"


def key(offsets: np.ndarray, neighbors: np.ndarray, travel: np.ndarray, method: str) -> str:
    """The file name (without suffix) of a walk: a hash of the map, the method and the code."""
    h = hashlib.sha256(_code_version())
    h.update(method.encode())
    if method == "lkh":
        h.update(_solver_version().encode())
    for a in (offsets, neighbors, travel):
        b = np.ascontiguousarray(a, np.int64)
        h.update(str(b.size).encode())
        h.update(b.tobytes())
    return h.hexdigest()[:32]


def is_walk(walk: Walk, offsets: np.ndarray, neighbors: np.ndarray) -> bool:
    """Whether ``(nodes, edges)`` is a closed walk of the CSR graph through every node."""
    nodes, edges = walk
    n, m = offsets.size - 1, neighbors.size
    if nodes.ndim != 1 or nodes.shape != edges.shape or nodes.size == 0:
        return False
    if nodes.dtype != np.int64 or edges.dtype != np.int64:
        return False
    if nodes.min() < 0 or nodes.max() >= n or edges.min() < 0 or edges.max() >= m:
        return False
    if np.any(edges < offsets[nodes]) or np.any(edges >= offsets[nodes + 1]):
        return False  # step i leaves nodes[i]
    if not np.array_equal(neighbors[edges], np.roll(nodes, -1)):
        return False  # and arrives at nodes[i + 1], the last back at nodes[0]
    return bool(np.unique(nodes).size == n)


def _read(path: Path, offsets: np.ndarray, neighbors: np.ndarray) -> Walk | None:
    try:
        with np.load(path, allow_pickle=False) as npz:
            walk = (np.asarray(npz["nodes"]), np.asarray(npz["edges"]))
    except Exception:  # missing, truncated, not an npz, wrong members: recompute
        return None
    return walk if is_walk(walk, offsets, neighbors) else None


def _write(path: Path, walk: Walk) -> None:
    with atomic.writing(path) as f:
        np.savez(f, nodes=walk[0], edges=walk[1])


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive lock on ``path`` (created) while the block runs; none where unsupported."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover (not POSIX)
        yield
        return
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def load_or_compute(
    offsets: np.ndarray,
    neighbors: np.ndarray,
    travel: np.ndarray,
    method: str,
    compute: Callable[[], Walk],
) -> Walk:
    """The cached walk of this map and method, or ``compute()``'s, written for next time."""
    directory = cache_dir()
    name = key(offsets, neighbors, travel, method)
    path = directory / f"{name}.npz"
    walk = _read(path, offsets, neighbors)
    if walk is not None:
        return walk
    try:
        directory.mkdir(parents=True, exist_ok=True)
        writable = os.access(directory, os.W_OK)
    except OSError:
        writable = False
    if not writable:
        return compute()
    lock = directory / f"{name}.lock"
    with _locked(lock):
        walk = _read(path, offsets, neighbors)  # another process may have written it
        if walk is not None:
            return walk
        walk = compute()
        with contextlib.suppress(OSError):
            _write(path, walk)
            # A process still waiting on the removed lock finds the file when it wakes.
            lock.unlink()
    return walk


__all__ = ["ENV", "cache_dir", "is_walk", "key", "load_or_compute"]
