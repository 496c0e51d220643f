from __future__ import annotations

from pathlib import Path

import pytest

SHARED_MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps"
#: One strategy of each family: the environments' per-strategy checks that stay in the
#: quick suite (each strategy compiles its own loops); the others run in make test-all.
QUICK_STRATEGIES = {"cr", "hpcc", "cc", "sc", "gbs", "dtag"}


#: Structural events (edges blocked and reopened, agents removed and added) the
#: environments are driven through, by map: tests/test_env.py and tests/test_neural.py.
STRUCTURAL = {
    "map_b": [
        {"at": 300, "block_edge": ["v1", "v2"]},
        {"at": 800, "remove_agents": 3},
        {"at": 1200, "add_agents": 2},
        {"at": 1200, "add_agents": {"count": 1, "nodes": ["v9"]}},
        {"at": 2000, "open_edge": ["v1", "v2"]},
    ],
    "grid:3x3": [
        {"at": 0, "block_edge": ["0_0", "0_1"]},
        {"at": 5, "remove_agents": [0, 2]},
        {"at": 9, "add_agents": 1},
        {"at": 50, "open_edge": ["0_0", "0_1"]},
    ],
}


def by_family(names):
    """``names`` as parameters, those outside :data:`QUICK_STRATEGIES` marked slow."""
    return [n if n in QUICK_STRATEGIES else pytest.param(n, marks=pytest.mark.slow) for n in names]


@pytest.fixture(autouse=True, scope="session")
def _walk_cache(tmp_path_factory):
    """Single-Cycle walks cached in the session's temp directory, never the user's."""
    import os

    os.environ["PATROL_CACHE_DIR"] = str(tmp_path_factory.mktemp("patrol-cache"))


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
