"""Compact learner tables (only visited states stored) are the full tables, exactly (#11)."""

from __future__ import annotations

import numpy as np
import pytest

from patrol_cli import strategies, training
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.strategies import learners

OPTIONS = [
    ("bbla", {}),
    ("gbla", {}),
    ("gbla", {"reward": "team", "broadcast": "adjacent"}),
    ("bbla", {"state": "levels", "levels": 3, "objective": "average"}),
    ("gbla", {"coordination": "avoid_announced", "reward": "wonderful_life"}),
]


def make(name, params, compact, monkeypatch, agents=4, seed=5, backend="kernel",
         map_name="map_b", weights="real"):
    monkeypatch.setattr(learners, "COMPACT_ABOVE", -1 if compact else 2**62)
    s = strategies.get(name)
    sim = Simulation(load_map(map_name), s, agents, np.random.default_rng(seed),
                     params=s.make_params(params), weights=weights, backend=backend)
    assert sim.ss.compact == compact
    return sim


def assert_same_run(a: Simulation, b: Simulation) -> None:
    for x, y in zip(learners.dense_tables(a.ss), learners.dense_tables(b.ss), strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.ss.floats, b.ss.floats)
    for x, y in zip(a.state, b.state, strict=True):
        np.testing.assert_array_equal(x, y)
    assert a.rng.bit_generator.state == b.rng.bit_generator.state


@pytest.mark.parametrize(("name", "params"), OPTIONS, ids=[f"{n}-{p}" for n, p in OPTIONS])
def test_compact_tables_give_the_full_tables_runs(name, params, monkeypatch):
    full, compact = (make(name, params, c, monkeypatch) for c in (False, True))
    assert full.run(4000) == compact.run(4000)
    assert_same_run(full, compact)
    used = int(compact.ss.segment(learners.USED, 4).max())
    assert 0 < used < compact.ss.q.shape[1] // 4  # stored: a small part of the layout
    assert full.extra() == compact.extra()
    for sim in (full, compact):
        training.evaluation_mode(sim)
    assert full.run(1000) == compact.run(1000)  # greedy, unseen states read as zeros
    assert_same_run(full, compact)


@pytest.mark.parametrize("name", ["bbla", "gbla"])
def test_compact_kernel_equals_reference(name, monkeypatch):
    runs = [make(name, {"reward": "wonderful_life"}, True, monkeypatch, agents=3,
                 backend=b, map_name="map_a") for b in ("kernel", "reference")]
    assert runs[0].run(1500) == runs[1].run(1500)
    for f, x, y in zip(runs[0].ss._fields, runs[0].ss, runs[1].ss, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f)  # the same slots, in the same order
    assert_same_run(*runs)


def test_compact_policy_and_checkpoint_are_the_full_tables(tmp_path, monkeypatch):
    full = make("gbla", {}, False, monkeypatch)
    compact = make("gbla", {}, True, monkeypatch)
    train = {"cycles": 6000, "log_every": 1000, "checkpoint_every": 3000}
    for sim, out in ((full, tmp_path / "full"), (compact, tmp_path / "compact")):
        training.train(sim, train, out)
        training.save_policy(sim, out)
    with np.load(tmp_path / "full" / training.POLICY) as a, \
            np.load(tmp_path / "compact" / training.POLICY) as b:
        assert sorted(a.files) == sorted(b.files)
        for key in a.files:  # the same file content: the state layout either way
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    # Either policy loads into either storage.
    for source in ("full", "compact"):
        for c in (False, True):
            sim = make("gbla", {}, c, monkeypatch)
            training.load_policy(sim, tmp_path / source)
            for x, y in zip(learners.dense_tables(sim.ss)[:2], learners.dense_tables(full.ss)[:2],
                            strict=True):
                np.testing.assert_array_equal(x, y)
    # Resume: half-way, then on to the end, is training straight.
    split = make("gbla", {}, True, monkeypatch)
    training.train(split, {**train, "cycles": 3000}, tmp_path / "split")
    resumed = make("gbla", {}, True, monkeypatch)
    assert training.train(resumed, train, tmp_path / "split", resume=True)[
        "train_resumed_from"] == 3000
    assert_same_run(compact, resumed)
    for f, x, y in zip(compact.ss._fields, compact.ss, resumed.ss, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f)


def test_fresh_start_copies_compact_tables(monkeypatch):
    trained = make("bbla", {}, True, monkeypatch)
    trained.run(3000)
    fresh = make("bbla", {}, True, monkeypatch, seed=6)
    fresh.run(500)  # its own tables, overwritten below
    training.fresh_start(trained, fresh)
    for x, y in zip(learners.dense_tables(trained.ss)[:2], learners.dense_tables(fresh.ss)[:2],
                    strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(trained.ss.slots, fresh.ss.slots)
