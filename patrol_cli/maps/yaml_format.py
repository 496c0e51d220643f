"""The project's own map format: one YAML file per map.

```yaml
name: map_b
description: Map B of Machado et al. 2002 ...
source: SimPatrol, maps used in published experiments (map_b.xml)
directed: false          # optional; true = each edge is one-way
scale: 0.075             # optional; metres per length unit (a world in metres reads it)
nodes: [v1, v2, v3]      # or a mapping id -> [x, y] when coordinates are known
edges:                   # [source, target, length]
  - [v1, v4, 9.0]
priority: {v3: 2, v7: 4} # optional; node id -> priority > 0, unlisted nodes 1
```

PyYAML is imported inside the functions so that importing the graph core
never pulls in a YAML parser.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path
from typing import Any

from patrol_cli import atomic
from patrol_cli.errors import MapError
from patrol_cli.maps.graph import Graph
from patrol_cli.maps.validate import RawEdge, build_graph

KEYS = ("name", "description", "source", "directed", "scale", "nodes", "edges", "priority")

# Ids that read back as the same string when written as a bare YAML integer.
_CANONICAL_INT = re.compile(r"0|-?[1-9][0-9]*")


def load_yaml_map(path: str | Path) -> Graph:
    """Load a map written in the project's YAML format.

    Args:
        path: The ``.yaml`` / ``.yml`` file.

    Returns:
        The validated graph; its name defaults to the file stem.

    Raises:
        MapError: On unreadable or malformed YAML, unknown or missing keys, wrong types,
            or any validation problem (see :func:`~patrol_cli.maps.validate.build_graph`).
    """
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MapError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise MapError(f"{path}: not UTF-8 text: {exc.reason} at byte {exc.start}") from None

    loader = yaml.SafeLoader(text)
    try:
        # Work on the node tree so that duplicate keys are caught (PyYAML would keep the
        # last one silently) and every field can be reported with its line.
        root = loader.get_single_node()
        if root is None:
            raise MapError(f"{path}: empty file: expected a mapping with keys nodes and edges")
        if not isinstance(root, yaml.MappingNode):
            raise MapError(f"{path}: {_line(root)}: expected a mapping at the top level")
        fields: dict[str, Any] = {}
        for key_node, value_node in root.value:
            key = loader.construct_object(key_node, deep=True)
            if key not in KEYS:
                raise MapError(
                    f"{path}: {_line(key_node)}: unknown key {key!r} "
                    f"(expected one of: {', '.join(KEYS)})"
                )
            if key in fields:
                raise MapError(f"{path}: {_line(key_node)}: duplicate key {key!r}")
            fields[key] = value_node
        for required in ("nodes", "edges"):
            if required not in fields:
                raise MapError(f"{path}: missing key {required!r}")

        def scalar(key: str, kind: type | tuple[type, ...], default: Any) -> Any:
            if key not in fields:
                return default
            value = loader.construct_object(fields[key], deep=True)
            if value is None and kind is str:
                return default
            if not isinstance(value, kind):
                raise MapError(
                    f"{path}: {_line(fields[key])}: {key}: expected "
                    f"{kind.__name__ if isinstance(kind, type) else 'a number'}, got {value!r}"
                )
            return value

        name = scalar("name", str, path.stem)
        description = scalar("description", str, "")
        source = scalar("source", str, "")
        directed = scalar("directed", bool, False)
        scale = scalar("scale", (int, float), None)
        node_ids, node_where, coords = _nodes(path, loader, fields["nodes"])
        edges = _edges(path, loader, fields["edges"])
        priority = _priority(path, loader, fields.get("priority"))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = exc.problem or exc.context or "syntax error"
        raise MapError(f"{path}: {at}malformed YAML: {problem}") from None
    except yaml.YAMLError as exc:
        raise MapError(f"{path}: malformed YAML: {' '.join(str(exc).split())}") from None
    finally:
        loader.dispose()

    if not name:
        raise MapError(f"{path}: name: must not be empty")
    return build_graph(
        str(path),
        name,
        node_ids,
        edges,
        directed=directed,
        coords=coords,
        description=description,
        source=source,
        node_where=node_where,
        priority=priority,
        priority_where=f"priority at {_line(fields['priority'])}" if "priority" in fields else "",
        scale=scale,
    )


def _priority(path: Path, loader: Any, node: Any) -> dict[str, Any] | None:
    import yaml

    if node is None:
        return None
    if not isinstance(node, yaml.MappingNode):
        raise MapError(f"{path}: {_line(node)}: priority: expected a mapping node id -> value")
    out: dict[str, Any] = {}
    for key_node, value_node in node.value:
        node_id = _node_id(
            path, f"priority at {_line(key_node)}", loader.construct_object(key_node, deep=True)
        )
        out[node_id] = loader.construct_object(value_node, deep=True)
    return out


def _line(node: Any) -> str:
    return f"line {node.start_mark.line + 1}"


def _node_id(path: Path, where: str, value: Any) -> str:
    # Integer ids are welcome (patrolling_sim numbers its vertices); floats and bools are typos.
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise MapError(f"{path}: {where}: node id must be a string or an integer, got {value!r}")
    return str(value)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _nodes(
    path: Path, loader: Any, node: Any
) -> tuple[list[str], list[str], list[list[float]] | None]:
    import yaml

    ids: list[str] = []
    where: list[str] = []
    if isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            w = f"nodes[{i}] at {_line(item)}"
            ids.append(_node_id(path, w, loader.construct_object(item, deep=True)))
            where.append(w)
        return ids, where, None
    if isinstance(node, yaml.MappingNode):
        coords: list[list[float]] = []
        for key_node, value_node in node.value:
            w = f"nodes at {_line(key_node)}"
            node_id = _node_id(path, w, loader.construct_object(key_node, deep=True))
            w = f"nodes.{node_id} at {_line(key_node)}"
            xy = loader.construct_object(value_node, deep=True)
            if not (
                isinstance(xy, list)
                and len(xy) == 2
                and all(_is_number(c) and math.isfinite(c) for c in xy)
            ):
                raise MapError(f"{path}: {w}: expected coordinates [x, y], got {xy!r}")
            ids.append(node_id)
            where.append(w)
            coords.append([float(c) for c in xy])
        return ids, where, coords
    raise MapError(
        f"{path}: {_line(node)}: nodes: expected a list of ids or a mapping id -> [x, y]"
    )


def _edges(path: Path, loader: Any, node: Any) -> list[RawEdge]:
    import yaml

    if not isinstance(node, yaml.SequenceNode):
        raise MapError(f"{path}: {_line(node)}: edges: expected a list of [source, target, length]")
    edges = []
    for i, item in enumerate(node.value):
        w = f"edges[{i}] at {_line(item)}"
        value = loader.construct_object(item, deep=True)
        if not (isinstance(value, list) and len(value) == 3):
            raise MapError(f"{path}: {w}: expected [source, target, length], got {value!r}")
        s, t, length = value
        if not _is_number(length):
            raise MapError(f"{path}: {w}: length must be a number, got {length!r}")
        edges.append(RawEdge(_node_id(path, w, s), _node_id(path, w, t), float(length), w))
    return edges


@functools.cache
def _dumper() -> type:
    import yaml

    class FlowDumper(yaml.SafeDumper):
        """Writes ``_Flow`` lists in flow style, everything else in block style."""

        def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
            # Indent "- [u, v, l]" under "edges:" as people write it by hand.
            super().increase_indent(flow, False)

    def flow(dumper: yaml.SafeDumper, data: _Flow) -> Any:
        return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)

    FlowDumper.add_representer(_Flow, flow)
    return FlowDumper


def _number(x: float) -> int | float:
    return int(x) if x.is_integer() else x


class _Flow(list):
    """A list written as ``[a, b, c]``."""


def dump_map(graph: Graph) -> str:
    """The YAML text of a graph in the project's format.

    Edges are written once each (``u < v`` for undirected maps), one ``[source, target,
    length]`` per line, so the file stays compact and diffs stay readable.

    Args:
        graph: The graph to write.

    Returns:
        YAML text that :func:`load_yaml_map` reads back to an identical graph.
    """
    import yaml

    # Write "12" as 12, not '12': the loader turns integer ids back into the same strings.
    ids = [int(v) if _CANONICAL_INT.fullmatch(v) else v for v in graph.node_ids]
    nodes: Any
    if graph.coords is None:
        nodes = _Flow(ids)
    else:
        nodes = {
            v: _Flow([float(x), float(y)]) for v, (x, y) in zip(ids, graph.coords, strict=True)
        }
    doc = {
        "name": graph.name,
        "description": graph.description,
        "source": graph.source,
        "directed": bool(graph.directed),
        **({"scale": _number(graph.scale)} if graph.scale is not None else {}),
        "nodes": nodes,
        "edges": [_Flow([ids[u], ids[v], length]) for u, v, length in graph.edge_list()],
    }
    if graph.has_priorities:
        doc["priority"] = {
            ids[i]: _number(float(p)) for i, p in enumerate(graph.priorities) if p != 1.0
        }
    # PyYAML breaks lines only after passing the width, so aim below 100.
    return yaml.dump(doc, Dumper=_dumper(), sort_keys=False, width=88, allow_unicode=True, indent=2)


def save_map(graph: Graph, path: str | Path) -> None:
    """Write a graph in the project's YAML format, atomically.

    The text goes to a temporary file in the target's directory, then replaces the
    target in one step, so a reader never sees a half-written map.

    Args:
        graph: The graph to write.
        path: Target ``.yaml`` file.

    Raises:
        MapError: When the directory does not exist or the file cannot be written.
    """
    path = Path(path)
    text = dump_map(graph)
    directory = path.parent
    if not directory.is_dir():
        raise MapError(f"{path}: cannot write: directory {directory} does not exist")
    try:
        atomic.write_text(path, text)
    except OSError as exc:
        raise MapError(f"{path}: cannot write: {exc.strerror or exc}") from None
