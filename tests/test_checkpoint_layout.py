"""A checkpoint written by another version of patrol (another state layout) is not loaded."""

from __future__ import annotations

import io
import warnings

import numpy as np
import pytest

from patrol_cli import sparse_npz, strategies
from patrol_cli.errors import DamagedFileError, PatrolError
from patrol_cli.experiment import training
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation


def _sim(seed=0):
    s = strategies.get("bbla")
    return Simulation(
        load_map("ring:6"),
        s,
        2,
        np.random.default_rng(seed),
        params=s.make_params({}),
        weights="unit",
    )


def test_an_older_layout_leaves_the_run_untouched_and_resume_starts_fresh(tmp_path):
    train = {"cycles": 400, "log_every": 100, "checkpoint_every": 200}
    training.train(_sim(), train, tmp_path)
    path = tmp_path / training.CHECKPOINT
    with np.load(path) as npz:
        arrays = sparse_npz.read(npz)
    arrays["strategy.ints"] = arrays["strategy.ints"][:-1]  # one slot fewer, as before
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())
    sim = _sim()
    before = {k: v.copy() for k, v in sim.state_arrays().items()}
    with pytest.raises(DamagedFileError, match="not this version's state layout"):
        training.load_checkpoint(sim, path)
    for k, v in sim.state_arrays().items():  # checked before anything was written
        np.testing.assert_array_equal(v, before[k], err_msg=k)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert training.resume_from(sim, path) == (0, [])
    assert any("fresh start" in str(w.message) for w in caught)


def test_intention_bits_refuse_a_node_of_more_than_62_neighbours(write_map):
    leaves = [f"n{i}" for i in range(63)]
    g = load_map(write_map(["hub", *leaves], [("hub", x, 1.0) for x in leaves]))
    s = strategies.get("bbla")
    with pytest.raises(PatrolError, match="63 neighbours"):
        Simulation(
            g,
            s,
            1,
            np.random.default_rng(0),
            params=s.make_params({"coordination": "avoid_announced"}),
        )
    Simulation(g, s, 1, np.random.default_rng(0), params=s.make_params({}))  # no bits: fine
