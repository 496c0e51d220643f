"""``eval: {start: fresh}``: evaluation from new positions, idleness 0, the trained tables."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from patrol_cli.errors import SpecError
from patrol_cli.experiment import runs, tasks, training
from patrol_cli.experiment.spec import parse_spec


def _spec(start: str, **extra):
    return parse_spec(
        {
            "name": "fresh",
            "maps": ["ring:6"],
            "strategies": ["bbla"],
            "agents": [2],
            "train": {"cycles": 3000, "log_every": 1000},
            "eval": {"cycles": 60, "start": start},
            **extra,
        }
    )


def test_default_is_continue_and_bad_values_are_spec_errors():
    assert (
        parse_spec(
            {"name": "x", "maps": ["ring:6"], "strategies": ["cr"], "agents": [1]}
        ).eval.start
        == "continue"
    )
    with pytest.raises(SpecError, match="eval.start"):
        _spec("restart")


def test_fresh_start_resets_positions_and_idleness_and_keeps_the_tables(monkeypatch):
    """Hand-checked: the fresh simulation is at t = -1 with idleness 0 everywhere, its agents
    on the two distinct nodes the fresh evaluation's own generator draws first (a
    permutation of 6 nodes), and its Q-tables are the trained ones, bit for bit."""
    task = tasks.expand(_spec("fresh"))[0]
    seen = {}
    real = training.fresh_start

    def spy(trained, fresh):
        seen["trained_t"] = trained.t
        seen["trained_table"] = (trained.ss.q.copy(), trained.ss.visits.copy())
        seen["trained_last_visit"] = trained.state.last_visit.copy()
        out = real(trained, fresh)
        seen["t"], seen["last_visit"] = out.t, out.state.last_visit.copy()
        seen["position"] = out.state.position.copy()
        return out

    # The first draw of the evaluation's generator (a child of the run's seed).
    expected = tasks.eval_rng(task).permutation(6)[:2]
    monkeypatch.setattr(training, "fresh_start", spy)
    metrics, sim = runs.simulate(task)
    assert seen["trained_t"] == 3000 and seen["trained_last_visit"].max() > 0
    assert seen["t"] == -1 and not seen["last_visit"].any()
    assert list(seen["position"]) == list(expected)
    assert np.array_equal(sim.ss.q, seen["trained_table"][0])
    assert np.array_equal(sim.ss.visits, seen["trained_table"][1])
    assert sim.t == 60  # evaluation measured cycles 1..60 of the fresh simulation


def test_fresh_metrics_equal_a_hand_built_fresh_evaluation():
    """The same run by hand: train, then a new simulation on the evaluation's own
    generator (a spawned child of the run's seed sequence), the trained table copied in,
    learning off, 60 cycles."""
    from patrol_cli import strategies
    from patrol_cli.sim import Simulation

    task = tasks.expand(_spec("fresh"))[0]
    rsim = _trained(copy.deepcopy(task))
    s = strategies.get("bbla")
    rng = np.random.Generator(np.random.PCG64(task.seed_sequence().spawn(1)[0]))
    by_hand = Simulation(tasks.cached_map("ring:6"), s, 2, rng, params=s.make_params(task.learning))
    by_hand.ss.q[...] = rsim.ss.q
    by_hand.ss.visits[...] = rsim.ss.visits
    training.evaluation_mode(by_hand)
    expected = by_hand.run(60).as_dict()
    metrics, _ = runs.simulate(task)
    assert {k: metrics[k] for k in expected} == expected


def _trained(task):
    from patrol_cli import strategies
    from patrol_cli.sim import Simulation

    s = strategies.get(task.strategy)
    sim = Simulation(
        tasks.cached_map(task.map),
        s,
        task.agents,
        task.rng(),
        params=s.make_params({**task.learning, **dict(task.params)}),
    )
    training.train(sim, task.train)
    return sim


def test_continue_is_unchanged_and_fresh_differs_only_after_training():
    cont = tasks.expand(_spec("continue"))[0]
    fresh = tasks.expand(_spec("fresh"))[0]
    assert cont.run_id == fresh.run_id  # the same run, so the same seed and training
    m_cont, s_cont = runs.simulate(cont)
    m_fresh, s_fresh = runs.simulate(fresh)
    assert np.array_equal(s_cont.ss.q, s_fresh.ss.q)  # identical training
    assert np.array_equal(s_cont.ss.visits, s_fresh.ss.visits)
    assert s_cont.t == 3000 + 60 and s_fresh.t == 60


def test_non_learners_ignore_it():
    spec = {
        "name": "x",
        "maps": ["ring:6"],
        "strategies": ["cr"],
        "agents": [2],
        "eval": {"cycles": 50},
    }
    a, _ = runs.simulate(tasks.expand(parse_spec(spec))[0])
    spec["eval"]["start"] = "fresh"
    b, _ = runs.simulate(tasks.expand(parse_spec(spec))[0])
    assert a == b


def test_fresh_metrics_are_the_same_trained_or_from_the_saved_policy(tmp_path):
    """Regression: ``eval`` of a fresh spec, and ``eval --policy`` of the
    policy its continue twin saved, are the same evaluation: same numbers, bit for bit."""
    fresh = tasks.expand(_spec("fresh"))[0]
    cont = tasks.expand(_spec("continue"))[0]
    trained, _ = runs.simulate(fresh)
    run_dir = tmp_path / cont.run_id
    run_dir.mkdir()
    runs.simulate(cont, run_dir)  # trains the same tables, saves the policy
    from_policy, _ = runs.simulate(fresh, policy=tmp_path)
    assert from_policy == {k: trained[k] for k in from_policy}  # training adds its own keys
