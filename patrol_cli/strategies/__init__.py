"""The strategy registry: a name in a spec -> a :class:`Strategy`.

A name is one of three things, looked up in this order:

1. a built-in (``cr``, ``hc`` ... in :data:`REGISTRY`): one module defining
   ``STRATEGY`` plus one line below;
2. an import path ``module:ATTRIBUTE`` (``my_patrol.greedy:STRATEGY``), a
   :class:`Strategy` defined anywhere importable (its folder on ``PYTHONPATH``, or
   an installed package);
3. an installed plugin: an entry point of the group ``patrol.strategies`` whose
   name is the spec name and whose value is an import path.

Every lookup goes through :func:`get`, so the spec, the runner, the workers and
the command line resolve a name the same way, with the same one-line errors.
"""

from __future__ import annotations

import importlib
from importlib import metadata

from patrol_cli.errors import PatrolError
from patrol_cli.sim.strategy import Setup, Strategy
from patrol_cli.strategies import (
    bayesian,
    cbls,
    conscientious,
    coordinated,
    cyclic,
    dtag,
    dtap,
    fba,
    gravitational,
    heuristic,
    learners,
    msp,
    random_reactive,
    single_cycle,
)

REGISTRY: dict[str, Strategy] = {
    s.name: s
    for s in (
        random_reactive.STRATEGY,
        conscientious.STRATEGY,
        heuristic.HCR,
        heuristic.HPCC,
        coordinated.CC,
        coordinated.HC,
        single_cycle.STRATEGY,
        cyclic.STRATEGY,
        msp.STRATEGY,
        bayesian.GBS,
        bayesian.SEBS,
        cbls.STRATEGY,
        dtag.STRATEGY,
        dtap.STRATEGY,
        gravitational.STRATEGY,
        fba.STRATEGY,
        learners.BBLA,
        learners.GBLA,
    )
}

ENTRY_POINT_GROUP = "patrol.strategies"

_RESOLVED: dict[str, Strategy] = {}  # outside strategies already imported, by spec name


def plugins() -> dict[str, str]:
    """Installed plugins: entry-point name -> import path, built-in names excluded."""
    found = {}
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
            choices = ", ".join([*REGISTRY, *found])
            raise PatrolError(
                f"unknown strategy {name!r}; choose one of: {choices} "
                "(or an import path module:ATTRIBUTE)"
            )
        try:
            strategy = load_path(found[name])
        except PatrolError as e:
            raise PatrolError(f"plugin {name!r} ({ENTRY_POINT_GROUP}): {e}") from None
    _RESOLVED[name] = strategy
    return strategy


__all__ = ["ENTRY_POINT_GROUP", "REGISTRY", "Setup", "Strategy", "get", "load_path", "plugins"]
