"""Compact learner tables (only visited states stored) are the full tables, exactly."""

from __future__ import annotations

import numpy as np
import pytest

from patrol_cli import strategies
from patrol_cli.errors import PatrolError
from patrol_cli.experiment import training
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation
from patrol_cli.sim.events import events_of
from patrol_cli.strategies import learners
from patrol_cli.strategies.learners import layout

OPTIONS = [
    ("bbla", {}),
    ("gbla", {}),
    ("gbla", {"reward": "team", "broadcast": "adjacent"}),
    ("bbla", {"state": "levels", "levels": 3, "objective": "average"}),
    ("gbla", {"coordination": "avoid_announced", "reward": "wonderful_life"}),
]


def make(
    name,
    params,
    compact,
    monkeypatch,
    agents=4,
    seed=5,
    backend="kernel",
    map_name="map_b",
    weights="real",
):
    monkeypatch.setattr(layout, "COMPACT_ABOVE", -1 if compact else 2**62)
    monkeypatch.setattr(layout, "DIRECT_AGENT_MAX", -1)
    s = strategies.get(name)
    sim = Simulation(
        load_map(map_name),
        s,
        agents,
        np.random.default_rng(seed),
        params=s.make_params(params),
        weights=weights,
        backend=backend,
    )
    assert sim.ss.compact == compact
    return sim


def assert_same_run(a: Simulation, b: Simulation) -> None:
    for x, y in zip(learners.dense_tables(a.ss), learners.dense_tables(b.ss), strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.ss.floats, b.ss.floats)
    for x, y in zip(a.state, b.state, strict=True):
        np.testing.assert_array_equal(x, y)
    assert a.rng.bit_generator.state == b.rng.bit_generator.state


@pytest.mark.parametrize(
    ("map_name", "agents", "compact"),
    [
        ("grid:5x10", 25, False),  # 41 MB, 1.6 MB an agent: direct
        ("grid:5x10", 50, True),  # 81 MB in all: compact
        ("map_a", 1, False),  # 20 MB in all: direct
        ("map_a", 2, True),  # 41 MB, 20 MB an agent: compact
        ("map_a", 25, True),
        ("map_b", 25, False),  # 27 MB
    ],
)
def test_storage_follows_the_table_sizes(map_name, agents, compact):
    # Compact above COMPACT_ABOVE in all, unless each agent's table is small and the
    # whole not too large (GBLA's tables, 12 bytes an entry).
    s = strategies.get("gbla")
    sim = Simulation(
        load_map(map_name), s, agents, np.random.default_rng(0), params=s.make_params({})
    )
    assert sim.ss.compact == compact
    entries = learners.state_counts(load_map(map_name))["gbla_entries"]
    assert layout.stored_compact(layout.ENTRY_BYTES * entries, agents) == compact


@pytest.mark.parametrize(("name", "params"), OPTIONS, ids=[f"{n}-{p}" for n, p in OPTIONS])
def test_compact_tables_give_the_full_tables_runs(name, params, monkeypatch):
    full, compact = (make(name, params, c, monkeypatch) for c in (False, True))
    assert full.run(4000) == compact.run(4000)
    assert_same_run(full, compact)
    used = compact.ss.used
    assert 0 < used[:4].max() < compact.ss.layout[1] // 4  # stored: a small part of the layout
    assert used[4] == used[:4].sum()  # one pool, filled without gaps (no state near a row's end)
    slots = compact.ss.slots
    # States one action of which was tried hold that entry alone; the others a whole row.
    assert (slots < 0).any() and (slots > 0).any()
    degree = np.diff(load_map("map_b").offsets)
    assert used[4] < (slots != 0).sum() * degree.max()
    assert full.extra() == compact.extra()
    for sim in (full, compact):
        training.evaluation_mode(sim)
    assert full.run(1000) == compact.run(1000)  # greedy, unseen states read as zeros
    assert_same_run(full, compact)


@pytest.mark.parametrize("one_action_slots", [True, False], ids=["one-action", "whole-rows"])
@pytest.mark.parametrize("name", ["bbla", "gbla"])
def test_compact_kernel_equals_reference(name, one_action_slots, monkeypatch):
    runs = [
        make(
            name,
            {"reward": "wonderful_life"},
            True,
            monkeypatch,
            agents=3,
            backend=b,
            map_name="map_a",
        )
        for b in ("kernel", "reference")
    ]
    for sim in runs:
        assert sim.ss.one_bits == 3  # map_a: at most 7 actions
        if not one_action_slots:  # what a pool too large for them does: whole rows only
            sim.ss.cfg[layout.ONE_BITS] = 0
    assert runs[0].run(1500) == runs[1].run(1500)
    for f, x, y in zip(runs[0].ss._fields, runs[0].ss, runs[1].ss, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f)  # the same slots, in the same order
    assert_same_run(*runs)
    assert ((runs[0].ss.slots < 0).any()) == one_action_slots
    full = make(name, {"reward": "wonderful_life"}, False, monkeypatch, agents=3, map_name="map_a")
    full.run(1500)
    assert_same_run(runs[0], full)


def test_compact_policy_and_checkpoint_are_the_full_tables(tmp_path, monkeypatch):
    full = make("gbla", {}, False, monkeypatch)
    compact = make("gbla", {}, True, monkeypatch)
    train = {"cycles": 6000, "log_every": 1000, "checkpoint_every": 3000}
    for sim, out in ((full, tmp_path / "full"), (compact, tmp_path / "compact")):
        training.train(sim, train, out)
        training.save_policy(sim, out, "tables")
        (out / "ranks").mkdir()
        training.save_policy(sim, out / "ranks", "ranks")
    for sub in (".", "ranks"):
        with (
            np.load(tmp_path / "full" / sub / training.POLICY) as a,
            np.load(tmp_path / "compact" / sub / training.POLICY) as b,
        ):
            assert sorted(a.files) == sorted(b.files)
            for key in a.files:  # the same file content: the state layout either way
                np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    # Either policy loads into either storage.
    for source in ("full", "compact"):
        for c in (False, True):
            sim = make("gbla", {}, c, monkeypatch)
            training.load_policy(sim, tmp_path / source)
            for x, y in zip(
                learners.dense_tables(sim.ss)[:2], learners.dense_tables(full.ss)[:2], strict=True
            ):
                np.testing.assert_array_equal(x, y)
            # A state of one stored action is loaded as that entry alone.
            assert (sim.ss.slots < 0).any() == c
    # Learning on from the policy: the loaded one-action slots take second actions.
    learned = []
    for c in (False, True):
        sim = make("gbla", {}, c, monkeypatch, seed=8)
        training.load_policy(sim, tmp_path / "compact", learn=True)
        slots_before = sim.ss.slots.copy()
        sim.run(3000)
        learned.append(sim)
    assert ((slots_before < 0) & (sim.ss.slots > 0)).any()
    assert_same_run(*learned)
    # Resume: half-way, then on to the end, is training straight.
    split = make("gbla", {}, True, monkeypatch)
    training.train(split, {**train, "cycles": 3000}, tmp_path / "split")
    resumed = make("gbla", {}, True, monkeypatch)
    assert (
        training.train(resumed, train, tmp_path / "split", resume=True)["train_resumed_from"]
        == 3000
    )
    assert_same_run(compact, resumed)
    for f, x, y in zip(compact.ss._fields, compact.ss, resumed.ss, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f)


def test_fresh_start_copies_compact_tables(monkeypatch):
    trained = make("bbla", {}, True, monkeypatch)
    trained.run(3000)
    fresh = make("bbla", {}, True, monkeypatch, seed=6)
    fresh.run(500)  # its own tables, overwritten below
    fresh.ss.prev[...] = -1  # as a new simulation's
    training.fresh_start(trained, fresh)
    for x, y in zip(
        learners.dense_tables(trained.ss)[:2], learners.dense_tables(fresh.ss)[:2], strict=True
    ):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(trained.ss.slots, fresh.ss.slots)


# --- the policy of ranks (train.policy: ranks) ------------------------------------------------


def test_ranks_of_a_state_by_hand(monkeypatch):
    """rank(s, a) = how many of the state's actions have a smaller Q; ties share a rank."""
    sim = make("bbla", {}, False, monkeypatch)
    ss = sim.ss
    degree = ss.degree
    v3, v4 = (int(np.flatnonzero(degree == k)[0]) for k in (3, 4))
    q_offset = ss.q_offset
    n_q = ss.q.shape[1]
    rows = {
        (1, int(q_offset[v4]) + 4 * 2): ([3.0, 1.0, 3.0, -2.0], [2, 1, 2, 0]),
        (0, int(q_offset[v3]) + 3 * 5): ([0.5, 0.5, 0.5], [0, 0, 0]),
        (3, int(q_offset[v3])): ([-1.0, 0.0, 7.0], [0, 1, 2]),
    }
    for (agent, row), (q, _) in rows.items():
        ss.q[agent, row : row + len(q)] = q
    flat, ranks = learners.rank_tables(ss)
    dense = np.zeros(ss.q.size, np.int64)
    dense[flat] = ranks
    for (agent, row), (q, want) in rows.items():
        assert dense[agent * n_q + row : agent * n_q + row + len(q)].tolist() == want
    assert dense.sum() == 2 + 1 + 2 + 1 + 2  # every other state: all Q 0, all ranks 0
    assert ranks.dtype == np.uint8 and (ranks > 0).all()


RANKS_CASES = [
    *[(n, p, False) for n, p in OPTIONS],
    ("gbla", {}, True),
    ("bbla", {"objective": "average"}, True),
]  # average: Q below 0 beside unseen 0s


@pytest.mark.parametrize(
    ("name", "params", "compact"),
    RANKS_CASES,
    ids=[f"{n}-{p}-{'compact' if c else 'full'}" for n, p, c in RANKS_CASES],
)
def test_a_policy_of_ranks_evaluates_as_the_q_tables(name, params, compact, tmp_path, monkeypatch):
    trained = make(name, params, compact, monkeypatch)
    trained.run(6000)
    for kind in learners.POLICY_KINDS:
        (tmp_path / kind).mkdir()
        training.save_policy(trained, tmp_path / kind, kind)
    # A blocked edge from cycle 300 of the evaluation: greedy choices over a subset.
    events = events_of([{"at": 300, "block_edge": ["v1", "v4"]}])
    runs, sims = [], []
    for kind in learners.POLICY_KINDS:  # the storage make() chose still holds
        s = strategies.get(name)
        sim = Simulation(
            load_map("map_b"),
            s,
            4,
            np.random.default_rng(11),
            params=s.make_params(params),
            weights="real",
            events=events,
        )
        assert sim.ss.compact == compact
        training.load_policy(sim, tmp_path / kind)
        training.evaluation_mode(sim)
        runs.append(
            (sim.run(3000, warmup=100, events=events), sim.extra(), sim.rng.bit_generator.state)
        )
        sims.append(sim)
    assert runs[0] == runs[1]  # the same choices, ties and draws; the same visited counts
    for sim in sims:  # n(s, a) kept exactly either way
        np.testing.assert_array_equal(
            learners.dense_tables(sim.ss)[1], learners.dense_tables(trained.ss)[1]
        )
    with (
        np.load(tmp_path / "ranks" / training.POLICY) as a,
        np.load(tmp_path / "tables" / training.POLICY) as b,
    ):
        assert not any(f.split(":")[0] == "q" for f in a.files)  # no Q values kept
        assert any(f.split(":")[0] == "q" for f in b.files)
    with pytest.raises(PatrolError, match="eval.learning: true"):
        training.load_policy(sim, tmp_path / "ranks", learn=True)
    training.load_policy(sim, tmp_path / "tables", learn=True)


def test_a_policy_of_ranks_is_smaller(tmp_path, monkeypatch):
    trained = make("gbla", {}, True, monkeypatch, map_name="map_a", agents=5)
    trained.run(60_000)
    size = {}
    for kind in learners.POLICY_KINDS:
        (tmp_path / kind).mkdir()
        size[kind] = training.save_policy(trained, tmp_path / kind, kind).stat().st_size
    assert size["ranks"] < size["tables"] / 2, size


# --- files written a row at a time -------------------------------------------------------------


def _trained_policy(tmp_path, monkeypatch, compact=True):
    trained = make("gbla", {}, compact, monkeypatch)
    trained.run(6000)
    training.save_policy(trained, tmp_path, "ranks")
    return trained


def _loaded(monkeypatch, path, compact=True):
    sim = make("gbla", {}, compact, monkeypatch)
    training.load_policy(sim, path)
    return sim


def test_a_policy_written_whole_before_still_loads(tmp_path, monkeypatch):
    """The earlier form: every agent's non-zeros in one member (``::nonzero``)."""
    import io

    from patrol_cli import sparse_npz

    _trained_policy(tmp_path, monkeypatch)
    with np.load(tmp_path / training.POLICY) as npz:
        arrays = {}
        for name in ("ranks", "visits"):
            rows = sparse_npz.read_rows(npz, name)
            size = rows.row_size
            parts = [rows.row(a) for a in range(rows.n_rows)]
            flat = np.concatenate([e + a * size for a, (e, _) in enumerate(parts)])
            arrays[f"{name}::nonzero.shape"] = np.array(rows.shape)
            arrays[f"{name}::nonzero.gaps"] = sparse_npz.shuffled_gaps(flat.astype(np.int32))
            arrays[f"{name}::nonzero.value"] = np.concatenate([v for _, v in parts])
        arrays["identity"] = npz["identity"]
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / training.POLICY).write_bytes(buf.getvalue())
    for c in (False, True):
        new, old = (_loaded(monkeypatch, p, c) for p in (tmp_path, tmp_path / "old"))
        for x, y in zip(learners.dense_tables(new.ss), learners.dense_tables(old.ss), strict=True):
            np.testing.assert_array_equal(x, y)
        assert np.count_nonzero(learners.dense_tables(new.ss)[1]) > 0


def test_a_damaged_policy_is_refused_before_anything_is_loaded(tmp_path, monkeypatch):
    import zipfile

    from patrol_cli.errors import DamagedFileError

    _trained_policy(tmp_path, monkeypatch)
    path = tmp_path / training.POLICY
    with zipfile.ZipFile(path) as z:  # the last agent's visit counts: read last
        info = z.getinfo("visits::rows.3.value.npy")
    raw = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for i in range(start + 8, start + info.compress_size - 8):
        raw[i] ^= 0x55  # the compressed bytes of that member
    path.write_bytes(bytes(raw))
    sim = make("gbla", {}, True, monkeypatch)
    sim.run(500)
    before = [x.copy() for x in sim.ss]
    with pytest.raises(DamagedFileError, match="damaged"):
        training.load_policy(sim, path)
    for f, x, y in zip(sim.ss._fields, sim.ss, before, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f)  # untouched, every agent
