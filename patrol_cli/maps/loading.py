"""Find and load a map by name, file or generator string.

``load_map`` is the one entry point the rest of the toolkit uses:

* ``ring:8``, ``line:5``, ``grid:3x4``: generated;
* an existing file, or anything ending in ``.yaml``/``.yml``/``.xml``/``.graph``/``.json``: loaded
  with the loader for its suffix;
* otherwise a bare name such as ``map_b``: ``<maps dir>/map_b.yaml``.

The maps directory is the package's ``shipped/`` (installed with it; in a checkout a
link to the repository's top-level ``maps/``), unless the environment variable
``PATROL_MAPS_DIR`` names another one.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path

from patrol_cli.errors import MapError, did_you_mean
from patrol_cli.maps.generators import generate, is_generator
from patrol_cli.maps.graph import Graph
from patrol_cli.maps.m2bench import load_m2bench_json
from patrol_cli.maps.patrolling_sim import load_patrolling_sim_graph
from patrol_cli.maps.simpatrol import load_simpatrol_xml
from patrol_cli.maps.yaml_format import load_yaml_map, save_map

_HERE = Path(__file__).resolve().parent
# Where links are not checked out (shipped/ is then a file), the checkout's maps/ itself.
MAPS_DIR = _HERE / "shipped" if (_HERE / "shipped").is_dir() else _HERE.parents[1] / "maps"
"""The maps shipped with the project: package data, from the repository's ``maps/``."""

MAPS_DIR_ENV = "PATROL_MAPS_DIR"

LOADERS: dict[str, Callable[[Path], Graph]] = {
    ".yaml": load_yaml_map,
    ".yml": load_yaml_map,
    ".xml": load_simpatrol_xml,
    ".graph": load_patrolling_sim_graph,
    ".json": load_m2bench_json,
}


def resolve_maps_dir(maps_dir: str | Path | None = None) -> Path:
    """The maps directory: the argument, else ``$PATROL_MAPS_DIR``, else :data:`MAPS_DIR`.

    Args:
        maps_dir: An explicit directory, or None.

    Returns:
        The directory bare map names resolve in.
    """
    if maps_dir is not None:
        return Path(maps_dir)
    # Read at call time so that a test or a shell can redirect it after import.
    env = os.environ.get(MAPS_DIR_ENV)
    return Path(env) if env else MAPS_DIR


def list_maps(maps_dir: str | Path | None = None) -> list[str]:
    """Sorted names of the maps in the maps directory (empty if it does not exist).

    Args:
        maps_dir: Directory to list; default :func:`resolve_maps_dir`.

    Returns:
        Map names, usable as ``load_map(name)``.
    """
    directory = resolve_maps_dir(maps_dir)
    if not directory.is_dir():
        return []
    return sorted(p.stem for p in directory.glob("*.yaml") if p.is_file())


def load_file(path: str | Path) -> Graph:
    """Load a map file with the loader for its suffix.

    Args:
        path: A ``.yaml``, ``.yml``, ``.xml``, ``.graph`` or ``.json`` (M2Bench) file.

    Returns:
        The validated graph.

    Raises:
        MapError: When the file is missing, has an unknown suffix, or does not load.
    """
    path = Path(path)
    loader = LOADERS.get(path.suffix.lower())
    if loader is None:
        raise MapError(
            f"{path}: unknown map format {path.suffix or '(no suffix)'!r}; "
            f"expected one of: {', '.join(LOADERS)}"
        )
    if not path.is_file():
        raise MapError(f"{path}: no such map file")
    return loader(path)


def load_map(spec: str | Path, maps_dir: str | Path | None = None) -> Graph:
    """Load a map from a generator string, a file, or a name in the maps directory.

    Args:
        spec: ``ring:N`` / ``line:N`` / ``grid:RxC`` / ``roads:RxC[:S]``, a file path, or a
            bare map name.
        maps_dir: Where bare names resolve; default :func:`resolve_maps_dir`.

    Returns:
        The validated graph.

    Raises:
        MapError: On an invalid generator, a missing or invalid file, or an unknown name
            (the message lists the available names).
    """
    if isinstance(spec, str) and is_generator(spec):
        return generate(spec)
    path = Path(spec)
    if path.is_file() or path.suffix.lower() in LOADERS or isinstance(spec, Path):
        return load_file(path)
    directory = resolve_maps_dir(maps_dir)
    candidate = directory / f"{spec}.yaml"
    if path.name == spec and candidate.is_file():
        return load_file(candidate)
    raise _unknown(spec, directory)


def _unknown(name: str, directory: Path) -> MapError:
    """The one line for a map name not in ``directory``: the closest names, else all."""
    available = list_maps(directory)
    hint = did_you_mean(name, available)
    if hint:
        where = f"{hint}(patrol maps list shows all)"
    else:
        where = "available: " + (", ".join(available) or f"none ({directory} has no maps)")
    return MapError(
        f"{name}: unknown map; {where}; "
        "or give a .yaml/.xml/.graph/.json file, or ring:N, line:N, grid:RxC, roads:RxC"
    )


def is_file_reference(spec: str) -> bool:
    """Whether ``spec`` names a map file, not a generator or a name in the maps directory.

    A file reference has a folder in it or a map file's suffix (``mymaps/x.yaml``,
    ``x.graph``); ``map_b`` and ``ring:8`` are not.
    """
    if is_generator(spec):
        return False
    path = Path(spec)
    return path.name != spec or path.suffix.lower() in LOADERS


def check_map_name(spec: str, maps_dir: str | Path | None = None) -> None:
    """Fail as :func:`load_map` would on a bare name not in the maps directory; load nothing.

    Generators and file references pass unchecked: they are checked when loaded.

    Raises:
        MapError: The name is unknown (the message gives the closest names).
    """
    if is_generator(spec) or is_file_reference(spec):
        return
    directory = resolve_maps_dir(maps_dir)
    if not (directory / f"{spec}.yaml").is_file() and not Path(spec).is_file():
        raise _unknown(spec, directory)


def beside(spec: str, folder: str | Path) -> str:
    """``spec`` with a relative map file path taken from ``folder``; anything else as it is.

    How a spec file's maps are read: ``mymaps/x.yaml`` in ``specs/s.yaml`` is
    ``specs/mymaps/x.yaml``, from any working directory. Absolute paths, shipped
    names and generators are unchanged.
    """
    if not is_file_reference(spec) or Path(spec).is_absolute():
        return spec
    return str(Path(folder) / spec)


def import_map(
    spec: str | Path,
    out: str | Path,
    *,
    name: str | None = None,
    description: str | None = None,
    source: str | None = None,
) -> Graph:
    """Load a map with any loader, validate it and write it in the project's YAML format.

    Args:
        spec: Anything :func:`load_map` accepts.
        out: Target ``.yaml``/``.yml`` file (written atomically).
        name: New map name (default: the loaded name).
        description: New description (default: the loaded one).
        source: New source note (default: the loaded one).

    Returns:
        The graph as written.

    Raises:
        MapError: When the input does not load or the output cannot be written.
    """
    out = Path(out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise MapError(f"{out}: output must be a .yaml or .yml file")
    if name is not None and not name.strip():
        raise MapError(f"{out}: the map name must not be empty")
    graph = load_map(spec)
    graph = dataclasses.replace(
        graph,
        name=graph.name if name is None else name,
        description=graph.description if description is None else description,
        source=graph.source if source is None else source,
    )
    save_map(graph, out)
    return graph
