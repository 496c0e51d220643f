"""Loader for SimPatrol XML graphs (UFPE's SimPatrol simulator).

```xml
<graph label="map_a">
  <node id="v2" label="v2" .../>
  <edge id="e1" source="v1" target="v4" directed="false" length="9.0" .../>
</graph>
```

SimPatrol stores no coordinates. A node's optional ``priority`` attribute is its
priority (absent: 1; it must be a positive number). The files list
nodes in an arbitrary order (a Java hash-set artefact), so nodes are indexed in
natural order of their ids (``v1, v2, ..., v10``), which is what a reader of the
paper expects.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from patrol_cli.errors import MapError
from patrol_cli.maps.graph import Graph
from patrol_cli.maps.validate import RawEdge, build_graph


def natural_key(text: str) -> tuple[tuple[int, int | str], ...]:
    """Sort key that orders ``v2`` before ``v10``.

    Args:
        text: A node id.

    Returns:
        A tuple comparing digit runs as numbers and other runs as text.
    """
    return tuple(
        (0, int(part)) if part.isdigit() else (1, part) for part in re.split(r"(\d+)", text) if part
    )


def load_simpatrol_xml(path: str | Path) -> Graph:
    """Load a SimPatrol ``<graph>`` XML file.

    An edge with ``directed="true"`` is one-way; if any edge is, the whole map is
    directed and its undirected edges are stored in both directions.

    Args:
        path: The ``.xml`` file.

    Returns:
        The validated graph, named after the file stem.

    Raises:
        MapError: On unreadable or malformed XML, a missing attribute, a non-numeric length,
            or any validation problem.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise MapError(f"{path}: malformed XML: {exc}") from None
    except OSError as exc:
        raise MapError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if root.tag != "graph":
        raise MapError(f"{path}: malformed XML: root element is <{root.tag}>, expected <graph>")
    label = root.get("label", path.stem)

    nodes: list[tuple[str, str]] = []
    priority: dict[str, object] = {}
    for i, element in enumerate(root.findall("node")):
        node_id = element.get("id")
        if not node_id:
            raise MapError(f"{path}: <node> #{i + 1}: missing attribute 'id'")
        nodes.append((node_id, f"<node> #{i + 1} (id {node_id!r})"))
        text = element.get("priority")
        if text is not None:
            try:
                priority[node_id] = float(text)
            except ValueError:
                raise MapError(
                    f"{path}: <node> #{i + 1} (id {node_id!r}): priority must be a number, "
                    f"got {text!r}"
                ) from None
    # Stable sort: duplicate ids stay in file order, so the message names the second one.
    nodes.sort(key=lambda item: natural_key(item[0]))

    edges: list[RawEdge] = []
    one_way: list[bool] = []
    for i, element in enumerate(root.findall("edge")):
        edge_id = element.get("id")
        where = f"edge {edge_id}" if edge_id else f"<edge> #{i + 1}"
        attrs = {}
        for attr in ("source", "target", "length"):
            value = element.get(attr)
            if value is None:
                raise MapError(f"{path}: {where}: missing attribute {attr!r}")
            attrs[attr] = value
        try:
            length = float(attrs["length"])
        except ValueError:
            raise MapError(
                f"{path}: {where}: length must be a number, got {attrs['length']!r}"
            ) from None
        directed_attr = element.get("directed", "false").strip().lower()
        if directed_attr not in ("true", "false"):
            raise MapError(
                f"{path}: {where}: directed must be 'true' or 'false', got {directed_attr!r}"
            )
        edges.append(RawEdge(attrs["source"], attrs["target"], length, where))
        one_way.append(directed_attr == "true")

    directed = any(one_way)
    if directed:
        # A two-way edge in a directed map is a pair of arcs.
        edges = [
            reverse
            for e, is_one_way in zip(edges, one_way, strict=True)
            for reverse in (
                [e] if is_one_way else [e, RawEdge(e.target, e.source, e.length, e.where)]
            )
        ]
    return build_graph(
        str(path),
        path.stem,
        [node_id for node_id, _ in nodes],
        edges,
        directed=directed,
        description=f"SimPatrol graph {label!r}",
        source=f"SimPatrol XML ({path.name})",
        node_where=[where for _, where in nodes],
        priority=priority or None,
        priority_where="<node> priority",
    )
