"""Loader for patrolling_sim ``.graph`` files (the ROS multi-robot patrolling framework).

Whitespace-separated tokens, in practice one per line::

    N  width_px  height_px  resolution_m_per_px  offset_x  offset_y
    then per vertex:  id  x_px  y_px  k  (neighbour_id  direction  cost) * k

Positions in metres are ``px * resolution + offset``. Integer costs become
lengths. patrolling_sim lists every edge at both ends; when every listing has a
reverse with the same cost the map is undirected, otherwise the whole map is
directed (``move_base_arena`` has 3->12 cost 83 but 12->3 cost 49).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from patrol_cli.errors import MapError
from patrol_cli.maps.graph import Graph
from patrol_cli.maps.validate import build_graph, listed_both_ways

COMPASS = frozenset({"N", "S", "E", "W", "NE", "NW", "SE", "SW"})

T = TypeVar("T")


class _Tokens:
    """A cursor over ``(line, token)`` pairs that names the field it expected."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.items = [
            (lineno, token)
            for lineno, line in enumerate(text.splitlines(), start=1)
            for token in line.split()
        ]
        self.pos = 0

    def take(self, what: str, kind: str, parse: Callable[[str], T]) -> T:
        if self.pos >= len(self.items):
            raise MapError(f"{self.path}: unexpected end of file: expected {what} ({kind})")
        lineno, token = self.items[self.pos]
        self.pos += 1
        try:
            return parse(token)
        except ValueError:
            raise MapError(
                f"{self.path}: line {lineno}: {what}: expected {kind}, got {token!r}"
            ) from None

    @property
    def line(self) -> int:
        """Line of the next token (or of the last one at end of file)."""
        return self.items[min(self.pos, len(self.items) - 1)][0] if self.items else 0


def _count(token: str) -> int:
    value = int(token)
    if value < 0:
        raise ValueError(token)
    return value


def _positive(token: str) -> float:
    value = float(token)
    if not value > 0:
        raise ValueError(token)
    return value


def _direction(token: str) -> str:
    if token not in COMPASS:
        raise ValueError(token)
    return token


def load_patrolling_sim_graph(path: str | Path) -> Graph:
    """Load a patrolling_sim ``.graph`` file.

    Args:
        path: The ``.graph`` file.

    Returns:
        The validated graph, named after the file stem, node ids the vertex numbers as
        strings, coordinates in metres.

    Raises:
        MapError: On an unreadable file, a malformed or missing token (naming its line and
            field), trailing tokens, or any validation problem.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MapError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not UTF-8 text: {exc.reason} at byte {exc.start}") from None
    tokens = _Tokens(path, text)

    n = tokens.take("header: vertex count", "a non-negative integer", _count)
    tokens.take("header: width", "an integer (pixels)", int)
    tokens.take("header: height", "an integer (pixels)", int)
    resolution = tokens.take("header: resolution", "a positive number (m/px)", _positive)
    offset_x = tokens.take("header: offset x", "a number (m)", float)
    offset_y = tokens.take("header: offset y", "a number (m)", float)

    node_ids: list[str] = []
    node_where: list[str] = []
    coords: list[tuple[float, float]] = []
    # (source, target, cost, where) in file order
    arcs: list[tuple[str, str, float, str]] = []
    for i in range(n):
        line = tokens.line
        vid = tokens.take(f"vertex #{i + 1}: id", "an integer", int)
        x = tokens.take(f"vertex {vid}: x", "a number (pixels)", float)
        y = tokens.take(f"vertex {vid}: y", "a number (pixels)", float)
        k = tokens.take(f"vertex {vid}: neighbour count", "a non-negative integer", _count)
        node_ids.append(str(vid))
        node_where.append(f"vertex #{i + 1} at line {line}")
        # Round away float noise such as 1.6500000000000001 so the YAML stays readable.
        coords.append((round(x * resolution + offset_x, 9), round(y * resolution + offset_y, 9)))
        for j in range(k):
            line = tokens.line
            what = f"vertex {vid}: neighbour {j + 1}"
            target = tokens.take(f"{what} id", "an integer", int)
            tokens.take(f"{what} direction", "one of " + "/".join(sorted(COMPASS)), _direction)
            cost = tokens.take(f"{what} cost", "an integer", int)
            arcs.append(
                (str(vid), str(target), cost, f"vertex {vid} neighbour {j + 1} at line {line}")
            )
    if tokens.pos < len(tokens.items):
        lineno, token = tokens.items[tokens.pos]
        raise MapError(
            f"{path}: line {lineno}: unexpected token {token!r} after the last of {n} vertices"
        )

    directed, edges = listed_both_ways(arcs)
    return build_graph(
        str(path),
        path.stem,
        node_ids,
        edges,
        directed=directed,
        coords=coords,
        description=f"patrolling_sim graph of {n} vertices",
        source=f"patrolling_sim .graph ({path.name})",
        node_where=node_where,
        scale=resolution,  # a cost is pixels: metres per length unit
    )
