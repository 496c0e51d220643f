from __future__ import annotations

from pathlib import Path

import pytest

SHARED_MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps"


@pytest.fixture
def write_map(tmp_path):
    """Write an own-format YAML map and return its path."""

    def write(nodes, edges, name="m", directed=False):
        import yaml

        path = tmp_path / f"{name}.yaml"
        path.write_text(
            yaml.safe_dump(
                {
                    "name": name,
                    "directed": directed,
                    "nodes": list(nodes),
                    "edges": [list(e) for e in edges],
                }
            )
        )
        return path

    return write
