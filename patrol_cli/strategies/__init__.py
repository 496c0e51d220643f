"""The strategy registry: a name in a spec -> a :class:`Strategy`, imported when first asked for.

A name is one of three things, looked up in this order:

1. a built-in (``cr``, ``hc`` ... in :data:`REGISTRY`): a name mapped to an entry
   point ``"module:ATTRIBUTE"`` (one line in :data:`BUILTINS`), imported on first use,
   so importing this package imports no strategy;
2. an import path ``module:ATTRIBUTE`` (``my_patrol.greedy:STRATEGY``), a
   :class:`Strategy` defined anywhere importable (its folder on ``PYTHONPATH``, or
   an installed package);
3. an installed plugin: an entry point of the group ``patrol.strategies`` whose
   name is the spec name and whose value is an import path (or one registered in
   this process with :func:`register`).

Every lookup goes through :func:`get`, so the spec, the runs, the workers and
the command line resolve a name the same way, with the same one-line errors.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from importlib import metadata

from patrol_cli.errors import PatrolError, did_you_mean
from patrol_cli.sim.strategy import Change, NoParams, Setup, Strategy, keep_state

#: The built-in strategies: name -> entry point, in the order ``patrol strategies`` lists.
BUILTINS: dict[str, str] = {
    "random": "patrol_cli.strategies.random_reactive:STRATEGY",
    "cr": "patrol_cli.strategies.conscientious:STRATEGY",
    "hcr": "patrol_cli.strategies.heuristic:HCR",
    "hpcc": "patrol_cli.strategies.heuristic:HPCC",
    "cc": "patrol_cli.strategies.coordinated:CC",
    "hc": "patrol_cli.strategies.coordinated:HC",
    "sc": "patrol_cli.strategies.single_cycle:STRATEGY",
    "cgg": "patrol_cli.strategies.cyclic:STRATEGY",
    "msp": "patrol_cli.strategies.msp:STRATEGY",
    "gbs": "patrol_cli.strategies.bayesian:GBS",
    "sebs": "patrol_cli.strategies.bayesian:SEBS",
    "cbls": "patrol_cli.strategies.cbls:STRATEGY",
    "dtag": "patrol_cli.strategies.dtag:STRATEGY",
    "dtap": "patrol_cli.strategies.dtap:STRATEGY",
    "grav": "patrol_cli.strategies.gravitational:STRATEGY",
    "fba": "patrol_cli.strategies.fba:STRATEGY",
    "bbla": "patrol_cli.strategies.learners:BBLA",
    "gbla": "patrol_cli.strategies.learners:GBLA",
    "gnn": "patrol_cli.strategies.neural:GNN",
}


class _Registry(Mapping[str, Strategy]):
    """The built-ins by name; a strategy's module is imported when it is first looked up."""

    def __init__(self, entry_points: dict[str, str]) -> None:
        self._entry_points = entry_points
        self._loaded: dict[str, Strategy] = {}

    def __getitem__(self, name: str) -> Strategy:
        if name not in self._loaded:
            strategy = load_path(self._entry_points[name])
            if strategy.name != name:
                raise PatrolError(
                    f"strategy {name!r}: its entry point {self._entry_points[name]} "
                    f"is named {strategy.name!r}"
                )
            self._loaded[name] = strategy
        return self._loaded[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entry_points)

    def __len__(self) -> int:
        return len(self._entry_points)

    def __contains__(self, name: object) -> bool:
        return name in self._entry_points


#: Built-in name -> :class:`Strategy` (a read-only mapping; lookups import lazily).
REGISTRY: Mapping[str, Strategy] = _Registry(BUILTINS)

ENTRY_POINT_GROUP = "patrol.strategies"

_RESOLVED: dict[str, Strategy] = {}  # outside strategies already imported, by spec name
_REGISTERED: dict[str, str] = {}  # plugins registered in this process: name -> import path


def register(name: str, entry_point: str) -> None:
    """Make ``name`` mean the strategy at ``entry_point`` (``"module:ATTRIBUTE"``) here.

    As an installed plugin's entry point does, without installing a package; a built-in
    name cannot be taken. Worker processes do not inherit it: for parallel sweeps, name
    the strategy by its import path or install it as a plugin.
    """
    if name in REGISTRY:
        raise PatrolError(f"strategy {name!r}: a built-in name; choose another")
    if ":" not in entry_point:
        raise PatrolError(f"strategy {name!r}: an entry point is module:ATTRIBUTE")
    _REGISTERED[name] = entry_point
    _RESOLVED.pop(name, None)


def plugins() -> dict[str, str]:
    """Plugins (installed, or registered here): name -> import path, built-in names excluded."""
    found = dict(_REGISTERED)
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in REGISTRY:  # a built-in name always means the built-in
            found.setdefault(ep.name, ep.value)
    return found


def load_path(path: str) -> Strategy:
    """The :class:`Strategy` at an import path ``module:ATTRIBUTE`` (one-line errors)."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise PatrolError(f"strategy {path!r}: an import path is module:ATTRIBUTE")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        missing = e.name or module_name
        raise PatrolError(
            f"strategy {path!r}: no module named {missing!r} "
            "(put its folder on PYTHONPATH or install its package)"
        ) from None
    except Exception as e:  # the user's module itself raised while importing
        raise PatrolError(
            f"strategy {path!r}: importing {module_name} failed: {type(e).__name__}: {e}"
        ) from None
    obj = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PatrolError(
                f"strategy {path!r}: module {module_name} has no attribute {attr!r}"
            ) from None
    if not isinstance(obj, Strategy):
        raise PatrolError(
            f"strategy {path!r}: {module_name}.{attr} is a {type(obj).__name__}, "
            "not a patrol_cli.strategies.Strategy"
        )
    return obj


def get(name: str) -> Strategy:
    """The strategy a spec calls ``name``: a built-in, an import path or a plugin."""
    if name in REGISTRY:
        return REGISTRY[name]
    if name in _RESOLVED:
        return _RESOLVED[name]
    if ":" in name:
        strategy = load_path(name)
    else:
        found = plugins()
        if name not in found:
            known = [*REGISTRY, *found]
            raise PatrolError(
                f"unknown strategy {name!r}; {did_you_mean(name, known)}"
                f"choose one of: {', '.join(known)} (or an import path module:ATTRIBUTE)"
            )
        try:
            strategy = load_path(found[name])
        except PatrolError as e:
            raise PatrolError(f"plugin {name!r} ({ENTRY_POINT_GROUP}): {e}") from None
    _RESOLVED[name] = strategy
    return strategy


__all__ = [
    "BUILTINS",
    "ENTRY_POINT_GROUP",
    "REGISTRY",
    "Change",
    "NoParams",
    "Setup",
    "Strategy",
    "get",
    "keep_state",
    "load_path",
    "plugins",
    "register",
]
