"""A strategy defined outside the package never breaks another run through numba's disk cache.

numba keeps one index per cached function, and the index pickles every
signature compiled so far. A package helper specialised for a strategy state
type from another module (``kernel.noop_visit`` for any strategy with the
default ``on_visit``) would name that module in the shared index; loading the
index later imports it, so every run fails once the module is gone. Each step
runs in its own process over one temporary cache directory, as a user would.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from typing import NamedTuple

import numpy as np
import pytest

PLUGIN = textwrap.dedent("""
    from typing import NamedTuple

    import numpy as np
    from numba import njit

    from patrol_cli.sim.kernel import argmax_random_tie
    from patrol_cli.sim.strategy import NoParams, Strategy


    class FirstState(NamedTuple):
        scores: np.ndarray


    def prepare(setup):
        return FirstState(np.zeros(8, np.float64))


    @njit(cache=True)
    def decide(g, sim, ss, rng, agent, t):
        v = sim.position[agent]
        lo = g.offsets[v]
        n = g.offsets[v + 1] - lo
        return lo + argmax_random_tie(ss.scores, n, rng)


    def decide_py(g, sim, ss, rng, agent, t):
        return int(g.offsets[int(sim.position[agent])])


    STRATEGY = Strategy(name="first", summary="ties", params=NoParams, prepare=prepare,
                        decide=decide, decide_py=decide_py)
""")

RUN = textwrap.dedent("""
    import sys

    import numpy as np

    from patrol_cli.maps import load_map
    from patrol_cli.sim.simulation import Simulation
    from patrol_cli.strategies import get

    names = sys.argv[1:]
    for name in names:
        if name == "plugin":
            import outside_plugin
            strategy = outside_plugin.STRATEGY
        else:
            strategy = get(name)
        sim = Simulation(load_map("ring:5"), strategy, 2, np.random.default_rng(1))
        print(name, sim.run(200).average_idleness)
""")


def _run(tmp_path, args, plugin_on_path):
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    path = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    if plugin_on_path:
        path.insert(0, str(tmp_path / "plugin"))
    env["PYTHONPATH"] = os.pathsep.join(path)
    return subprocess.run(
        [sys.executable, str(tmp_path / "run.py"), *args],
        env=env,
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )


def _package_indexes(tmp_path):
    """The cache index files of the package's own functions."""
    return [p for p in (tmp_path / "cache").rglob("*.nbi") if "outside_plugin" not in p.name]


@pytest.mark.slow
def test_outside_strategy_does_not_poison_the_shared_cache(tmp_path):
    (tmp_path / "plugin").mkdir()
    (tmp_path / "plugin" / "outside_plugin.py").write_text(PLUGIN)
    (tmp_path / "run.py").write_text(RUN)
    builtins = ["cr", "hc", "random"]
    first = _run(tmp_path, builtins, plugin_on_path=False)  # warm the cache
    assert first.returncode == 0, first.stderr
    plug = _run(tmp_path, ["plugin"], plugin_on_path=True)
    assert plug.returncode == 0, plug.stderr
    assert plug.stdout.startswith("plugin ")
    # No index of a package function may name the plugin's module.
    assert _package_indexes(tmp_path)
    named = [p.name for p in _package_indexes(tmp_path) if b"outside_plugin" in p.read_bytes()]
    assert named == []
    # The plugin gone from the path, the built-ins still run, with the same numbers.
    after = _run(tmp_path, builtins, plugin_on_path=False)
    assert after.returncode == 0, after.stderr
    assert after.stdout == first.stdout
    # And the plugin, back on the path, runs again from its own cache.
    again = _run(tmp_path, ["plugin"], plugin_on_path=True)
    assert again.returncode == 0, again.stderr
    assert again.stdout == plug.stdout


POISON = textwrap.dedent("""
    import pickle, sys, types
    from pathlib import Path

    import numba

    mod = types.ModuleType("vanished_plugin")
    exec("class State: pass", mod.__dict__)
    sys.modules["vanished_plugin"] = mod
    for index in Path(sys.argv[1]).rglob("kernel.noop_visit-*.nbi"):
        body = pickle.dumps(("stamp", {(mod.State(),): "kernel.noop_visit-0.py311.1.nbc"}))
        index.write_bytes(pickle.dumps(numba.__version__, protocol=-1) + body)
        print(index)
""")


def test_an_unreadable_index_is_a_cache_miss(tmp_path):
    """An index naming a vanished module (an older patrol's poison) is a miss, then replaced."""
    (tmp_path / "run.py").write_text(RUN)
    (tmp_path / "poison.py").write_text(POISON)
    first = _run(tmp_path, ["random"], plugin_on_path=False)
    assert first.returncode == 0, first.stderr
    poison = [sys.executable, str(tmp_path / "poison.py"), str(tmp_path / "cache")]
    poisoned = subprocess.run(poison, capture_output=True, text=True, check=True).stdout.split()
    assert poisoned
    after = _run(tmp_path, ["random"], plugin_on_path=False)
    assert after.returncode == 0, after.stderr
    assert after.stdout == first.stdout
    assert all(b"vanished_plugin" not in open(p, "rb").read() for p in poisoned)


def test_every_cached_function_of_the_package_has_the_guarded_cache():
    """A new ``cache=True`` function anywhere in the package gets the guard too."""
    import importlib
    import pkgutil

    from numba.core.caching import NullCache
    from numba.core.registry import CPUDispatcher

    import patrol_cli

    for info in pkgutil.walk_packages(patrol_cli.__path__, "patrol_cli."):
        if info.name != "patrol_cli.strategies.base":  # a deprecated alias, warns on import
            importlib.import_module(info.name)
    guarded = CPUDispatcher._patrol_package_cache
    cached = [
        (m.__name__, name, obj)
        for m in list(sys.modules.values())
        if getattr(m, "__name__", "").startswith("patrol_cli")
        for name, obj in vars(m).items()
        if isinstance(obj, CPUDispatcher)
        and obj.__module__ == m.__name__
        and not isinstance(obj._cache, NullCache)
    ]
    assert len(cached) > 20
    assert [(m, n) for m, n, obj in cached if not isinstance(obj._cache, guarded)] == []


class OutsideState(NamedTuple):
    a: np.ndarray


def test_foreign_modules_names_only_what_another_process_may_lack():
    from numba import typeof

    from patrol_cli import _numba_cache
    from patrol_cli.sim.state import new_state

    class Local(NamedTuple):
        a: np.ndarray

    ours = (typeof(new_state(3, np.array([0]))), typeof(np.zeros(2)), typeof(3))
    assert _numba_cache.foreign_modules(ours) == set()
    assert _numba_cache.foreign_modules((typeof(OutsideState(np.zeros(1))),)) == {__name__}
    assert _numba_cache.foreign_modules((typeof(Local(np.zeros(1))),)) == {"<unpicklable>"}
