"""BBLA and GBLA: learning, the state, the rewards, §4.2's numbers, kernel == reference, resume."""

from __future__ import annotations

import dataclasses
import io
import math

import numpy as np
import pandas as pd
import pytest
import yaml
from numba import njit
from typer.testing import CliRunner

from patrol_cli import sparse_npz, strategies
from patrol_cli.cli import app
from patrol_cli.errors import PatrolError
from patrol_cli.experiment import training
from patrol_cli.experiment.spec import LearningSpec
from patrol_cli.maps import load_map
from patrol_cli.reporting import results
from patrol_cli.sim import Simulation
from patrol_cli.strategies import learners
from patrol_cli.strategies.learners import LearnerParams, kernel, layout

LEARNERS = ["bbla", "gbla"]
GAMMA = 0.8  # Fig. 1's example


def make(
    graph, name="bbla", agents=1, seed=0, backend="kernel", weights="real", start="random", **params
):
    s = strategies.get(name)
    return Simulation(
        graph,
        s,
        agents,
        np.random.default_rng(seed),
        params=s.make_params(params),
        weights=weights,
        start=start,
        backend=backend,
    )


def entry(sim, node, came, hi, lo, action, mask=None):
    """The Q entry of (state, action) at ``node`` (the module docstring's encoding)."""
    k = int(sim.graph.degree[node])
    local = (came * k + hi) * k + lo
    if mask is not None:
        local = local * 2**k + mask
    q_offset = sim.ss.q_offset
    return int(q_offset[node]) + local * k + action


# --- the model ---------------------------------------------------------------------------


def test_params_accept_the_spec_learning_block():
    p = LearnerParams(**LearningSpec().model_dump(), reward="wonderful_life")
    assert (p.alpha_offset, p.alpha_scale, p.gamma, p.epsilon) == (2.0, 15.0, 0.9, 0.1)
    with pytest.raises(ValueError):
        LearnerParams(reward="greedy")


@pytest.mark.parametrize("name", ["map_a", "map_b"])
def test_state_counts(name):
    g = load_map(name)
    degrees = [int(g.offsets[v + 1] - g.offsets[v]) for v in range(g.n_nodes)]
    bbla = sum((k + 1) * k * k for k in degrees)
    gbla = sum((k + 1) * k * k * 2**k for k in degrees)
    counts = learners.state_counts(g)
    assert (counts["bbla_states"], counts["gbla_states"]) == (bbla, gbla)
    assert counts["gbla_entries"] == sum((k + 1) * k * k * 2**k * k for k in degrees)
    expected = {"map_a": (5682, 290448), "map_b": (1752, 22984)}[name]
    assert (bbla, gbla) == expected
    for s, n in zip(LEARNERS, expected, strict=True):
        assert make(g, s).extra()["states"] == n


def fig1_value(path, gamma, discount):
    """Fold a path of Fig. 1 backwards through the learner's own update, alpha = 1.

    Edges A-B 6, B-C 6, A-C 10; every node starts with idleness 0 and is reached
    once, so the idleness found is the arrival cycle.
    """
    length = {frozenset("AB"): 6, frozenset("BC"): 6, frozenset("AC"): 10}
    legs = [length[frozenset(p)] for p in zip(path, path[1:], strict=False)]
    arrivals = np.cumsum(legs)
    table = learners.discount_table(gamma, discount, max(legs))
    alpha = learners.learning_rate(0, 1.0, 15.0)
    assert alpha == 1.0
    value = 0.0  # max Q of the state after the path's last node: nothing learned yet
    for d, phi in zip(reversed(legs), reversed(arrivals), strict=True):
        reward = table[d] * phi  # SU: the one visit at the action's end
        value = learners.q_update(0.0, reward + table[d] * value, alpha)
    return value


def test_discount_table_is_the_scalar_pow_on_every_cpu(monkeypatch):
    # gamma^d must not depend on which SIMD code numpy picks for np.power (AVX-512
    # machines differ in the last bit, enough to flip a greedy tie): the table is the C
    # library's scalar pow, element by element, and np.power is never asked.
    def no_vector_power(*args, **kwargs):
        raise AssertionError("discount_table called np.power")

    monkeypatch.setattr(learners.params.np, "power", no_vector_power)
    for gamma in (0.9, 0.98685, 0.5):
        table = learners.discount_table(gamma, "smdp", 64)
        assert table.dtype == np.float64 and table.shape == (65,)
        assert [float(x) for x in table] == [math.pow(gamma, float(d)) for d in range(65)]


def test_fig1_smdp_and_mdp_values():
    # §4.2: SMDP discounting prefers the shorter A->B->C; per-decision discounting does not.
    assert round(fig1_value("ABC", GAMMA, "smdp"), 2) == 2.40
    assert round(fig1_value("ACB", GAMMA, "smdp"), 2) == 1.52
    assert round(fig1_value("ABC", GAMMA, "mdp"), 1) == 12.5
    assert round(fig1_value("ACB", GAMMA, "mdp"), 1) == 18.2


def test_one_bbla_agent_learns_to_go_round_the_ring():
    sim = make(load_map("ring:10"), "bbla", weights="unit")
    training.train(sim, {"cycles": 200_000, "log_every": 50_000}, None, False)
    training.evaluation_mode(sim)
    m = sim.run(23_000, warmup=100)
    assert m.average_idleness <= 5.0  # the optimum is 4.5


def _two_at_the_middle_of_a_line(name):
    # line 0-1-2, both agents on node 1 at cycle 0; node 1's neighbours are [0, 2].
    sim = make(load_map("line:3"), name, agents=2, start=["1", "1"], epsilon=0.0)
    mask = 0 if name == "gbla" else None
    # came = none (2), hi = lo = 0 (both neighbours idle since 0, ties to index 0).
    for a in range(2):
        sim.ss.q[a, entry(sim, 1, 2, 0, 0, 0, mask)] = 1.0  # nobody heading anywhere: go to 0
        if name == "gbla":
            sim.ss.q[a, entry(sim, 1, 2, 0, 0, 1, mask=0b01)] = 1.0  # someone heading to 0: to 2
    training.evaluation_mode(sim)
    sim.advance(0, measure_from=0)
    return sorted(int(x) for x in sim.state.position)


def test_gbla_sees_the_intentions_bbla_cannot():
    # The first decider announces node 0; only GBLA's second decider sees it and goes to 2.
    assert _two_at_the_middle_of_a_line("gbla") == [0, 2]
    assert _two_at_the_middle_of_a_line("bbla") == [0, 0]


def test_gbla_intention_bits_follow_the_agents_in_transit():
    g = load_map("map_b")
    sim = make(g, "gbla", agents=6, seed=4)
    sim.advance(500, measure_from=500)
    intent = sim.ss.intent
    moving = sim.state.arrive_at > sim.t
    expected = np.bincount(sim.state.position[moving], minlength=g.n_nodes)
    np.testing.assert_array_equal(intent, expected)


# --- rewards on hand-built situations ----------------------------------------------------


def _both_reach_the_middle(backend, reward, **params):
    # line 0-1-2, agents on both ends: both reach node 1 (idle for 1 cycle) at cycle 1.
    sim = make(
        load_map("line:3"),
        "bbla",
        agents=2,
        start=["0", "2"],
        reward=reward,
        gamma=0.9,
        backend=backend,
        **params,
    )
    sim.advance(1, measure_from=0)
    q = sim.ss.q
    # Each agent's first action (from its end, came = none, k = 1) was updated once at
    # cycle 1 with alpha = 1/2 and max Q(s') = 0: Q = R / 2.
    return sorted(float(q[a, entry(sim, start, 1, 0, 0, 0)]) for a, start in enumerate([0, 2]))


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_rewards_of_two_agents_reaching_one_node(backend):
    half = 0.5 * 0.9 * 1  # alpha x gamma^1 x Phi
    assert _both_reach_the_middle(backend, "selfish") == [0.0, half]  # the second finds 0
    # WLU: as the first arrives the other still heads there; lambda = 1 takes it all.
    assert _both_reach_the_middle(backend, "wonderful_life") == [0.0, 0.0]
    assert _both_reach_the_middle(backend, "wonderful_life", wlu_penalty=0.25) == [0.0, 0.75 * half]
    assert _both_reach_the_middle(backend, "team") == [half, half]  # both get the sum


@pytest.mark.parametrize("hook", ["kernel", "reference"])
def test_reward_of_one_action_by_hand(hook, write_map):
    # A triangle of 3-cycle edges, so rewards up to 3 cycles after a decision exist.
    g = load_map(write_map("xyz", [("x", "y", 3.0), ("y", "z", 3.0), ("z", "x", 3.0)]))
    gamma = 0.5
    on_visit = learners.on_visit if hook == "kernel" else learners.on_visit_py
    got = {}
    for reward in learners.REWARDS:
        sim = make(g, "bbla", agents=2, start=["x", "y"], reward=reward, gamma=gamma)
        s, ss = sim.state, sim.ss
        depart = ss.depart
        prev = ss.prev
        intent = ss.intent
        # Agent 0 left at cycle 10 towards y (1), agent 1 at cycle 11 towards z (2).
        s.depart_at[:] = depart[:] = [10, 11]
        s.edge[:] = prev[:] = [0, 0]  # both have decided once
        intent[[1, 2]] = 1
        on_visit(sim.g, s, ss, 1, 2, 3, 12)  # agent 1 reaches z at cycle 12, idle for 3
        intent[1] += 1  # another agent announces y
        on_visit(sim.g, s, ss, 0, 1, 7, 12)  # agent 0 reaches y at cycle 12, idle for 7
        got[reward] = ss.returns.tolist()
    assert got["selfish"] == [gamma**2 * 7, gamma * 3]
    assert got["wonderful_life"] == [0.0, gamma * 3]  # node 1 was also announced by another
    assert got["team"] == [gamma**2 * 3 + gamma**2 * 7, gamma * 3 + gamma * 7]


# --- kernel == reference, resume, reruns ---------------------------------------------------


def _graphs():
    graphs = [load_map("map_b")]
    try:
        graphs.append(load_map("move_base_arena"))  # directed: "came from" may be none
    except PatrolError:
        pass
    return graphs


CASES = [(s, r, "all") for s in LEARNERS for r in learners.REWARDS] + [
    ("gbla", "selfish", "adjacent")
]
# The options beyond the paper, alone and combined (with identical tables asserted below).
AVERAGE = {"objective": "average", "rho_forget": 0.001}
LEVELS = {"state": "levels", "levels": 3, "level_scale": 1.5}
AVOID = {"coordination": "avoid_announced"}
OPTIONS = {
    "average": AVERAGE,
    "levels": LEVELS,
    "avoid": AVOID,
    "all": {**AVERAGE, **LEVELS, "levels": 2, **AVOID},
    "nocame": {"came": False},
    "nocame-all": {**AVERAGE, **LEVELS, **AVOID, "came": False},
}
CASES += [
    (s, r, "all", o)
    for s in LEARNERS
    for r, o in (
        ("selfish", "average"),
        ("team", "average"),
        ("selfish", "levels"),
        ("wonderful_life", "avoid"),
        ("ex_gbla", "all"),
        ("selfish", "nocame"),
        ("ex_gbla", "nocame-all"),
    )
]
CASES += [("gbla", "selfish", "adjacent", "avoid")]
CASES = [c if len(c) == 4 else (*c, None) for c in CASES]


# Quick: the paper's cases and every option at once; each option alone is slow.
QUICK = {None, "nocame-all"}


@pytest.mark.parametrize(
    ("name", "reward", "broadcast", "options"),
    [
        pytest.param(
            *c,
            id=f"{c[0]}-{c[1]}-{c[2]}" + (f"-{c[3]}" if c[3] else ""),
            marks=[] if c[3] in QUICK else [pytest.mark.slow],
        )
        for c in CASES
    ],
)
def test_kernel_equals_reference(name, reward, broadcast, options):
    extra = OPTIONS.get(options, {})
    for g in _graphs():
        for weights in ("real", "unit"):
            runs = [
                make(
                    g,
                    name,
                    5,
                    3,
                    backend=b,
                    weights=weights,
                    reward=reward,
                    broadcast=broadcast,
                    **extra,
                )
                for b in ("kernel", "reference")
            ]
            ms = [r.run(5000) for r in runs]
            assert ms[0] == ms[1], (g.name, weights)
            for f, x, y in zip(runs[0].ss._fields, runs[0].ss, runs[1].ss, strict=True):
                np.testing.assert_array_equal(x, y, err_msg=f"{g.name} {weights} {f}")
            for x, y in zip(runs[0].state, runs[1].state, strict=True):
                np.testing.assert_array_equal(x, y)
            assert runs[0].rng.bit_generator.state == runs[1].rng.bit_generator.state
            assert np.count_nonzero(runs[0].ss.q) > 0
            # Evaluation: no learning, no exploration, still the same on both loops.
            for r in runs:
                training.evaluation_mode(r)
            before = runs[0].ss.q.copy(), runs[0].ss.visits.copy()
            assert runs[0].run(500) == runs[1].run(500)
            np.testing.assert_array_equal(runs[0].ss.q, before[0])
            np.testing.assert_array_equal(runs[0].ss.visits, before[1])


@pytest.mark.slow  # compiles both loops for a Generator of MT19937 (about a minute)
@pytest.mark.parametrize("name", LEARNERS)
def test_kernel_equals_reference_on_another_bit_generator(name):
    # The compiled loop draws from a PCG64 generator's state as a row (the same draws,
    # inlined); any other bit generator it draws from as it is: both leave the run,
    # and the generator, where the reference's rng.random() draws do.
    g = load_map("map_b")
    for bit_generator in (np.random.PCG64(4), np.random.MT19937(4)):
        runs = []
        for backend in ("kernel", "reference"):
            s = strategies.get(name)
            runs.append(
                Simulation(
                    g,
                    s,
                    5,
                    np.random.Generator(type(bit_generator)(4)),
                    params=s.make_params({}),
                    backend=backend,
                )
            )
        assert runs[0].run(3000) == runs[1].run(3000)
        np.testing.assert_array_equal(runs[0].ss.q, runs[1].ss.q)
        np.testing.assert_array_equal(runs[0].rng.random(8), runs[1].rng.random(8))


@njit
def _guess(last_visit, ints, agent, intentions):
    """``kernel._guess_local`` of an agent, as ``kernel._look_ahead`` calls it."""
    v = ints[ints[layout.NODE] + agent]
    base = ints[ints[layout.OFFSETS] + v]
    k = ints[ints[layout.OFFSETS] + v + 1] - base
    came = ints[ints[layout.CAME] + agent]
    first = ints[layout.NEIGHBORS] + base
    return kernel._guess_local(last_visit, ints, ints[layout.INTENT], first, k, came, intentions)


@pytest.mark.parametrize("name", LEARNERS)
def test_the_look_ahead_asks_for_the_state_the_agent_is_in(name):
    # Before a cycle's first decision, kernel._look_ahead asks for the lines of each
    # decider's state: its guess is the state the reference observes (no decider of
    # the cycle having announced yet), for every agent at every cycle.
    g = load_map("map_a")
    sim = make(g, name, 6, 2, weights="unit")
    for _ in range(40):
        sim.run(1)
        for agent in range(6):
            want = learners.observe_py(sim.g_full, sim.state, sim.ss, agent, sim.t, name == "gbla")[
                0
            ]
            assert _guess(sim.state.last_visit, sim.ss.ints, agent, name == "gbla") == want


@pytest.mark.parametrize(("map_name", "compact"), [("grid:5x10", False), ("map_a", True)])
def test_kernel_equals_reference_when_the_tables_are_read_ahead(map_name, compact):
    # GBLA at 25 agents: tables above LOOK_AHEAD_ABOVE, so every cycle's first decision
    # prefetches the others' lines (direct; compact: slots, then rows). Hints only.
    g = load_map(map_name)
    runs = [make(g, "gbla", 25, 1, backend=b, weights="unit") for b in ("kernel", "reference")]
    ss = runs[0].ss
    assert ss.compact == compact
    assert ss.n_agents * ss.layout[1] * layout.ENTRY_BYTES > layout.LOOK_AHEAD_ABOVE
    assert runs[0].run(300) == runs[1].run(300)
    q = [learners.dense_tables(r.ss)[0] for r in runs]
    np.testing.assert_array_equal(q[0], q[1])
    assert runs[0].rng.bit_generator.state == runs[1].rng.bit_generator.state


def test_adjacent_broadcast_sends_fewer_messages_for_the_same_run():
    g = load_map("map_b")
    full, near = (make(g, "gbla", 8, 1, broadcast=b) for b in ("all", "adjacent"))
    m = full.run(3000)
    assert m == near.run(3000)
    assert 0 < near.extra()["messages"] < full.extra()["messages"]
    # "all": every decision (the 8 of cycle 0 are not in the measured window) to 7 others.
    assert full.extra()["messages"] == 7 * (m.decisions + 8)
    assert make(g, "bbla", 8, 1).extra()["messages"] == 0


def _train(run_dir, cycles, resume=False):
    sim = make(load_map("map_b"), "gbla", agents=4, seed=9)
    extra = training.train(
        sim, {"cycles": cycles, "log_every": 2500, "checkpoint_every": 5000}, run_dir, resume
    )
    return sim, extra


def test_resume_is_identical_to_training_straight(tmp_path):
    straight, _ = _train(tmp_path / "straight", 20_000)
    _train(tmp_path / "split", 10_000)  # stop half-way ...
    resumed, extra = _train(tmp_path / "split", 20_000, resume=True)  # ... and continue
    assert extra["train_resumed_from"] == 10_000
    for f, x, y in zip(straight.ss._fields, straight.ss, resumed.ss, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f)
    for x, y in zip(straight.state, resumed.state, strict=True):
        np.testing.assert_array_equal(x, y)
    assert straight.rng.bit_generator.state == resumed.rng.bit_generator.state
    curve = (tmp_path / "straight" / training.CURVE).read_text()
    assert curve == (tmp_path / "split" / training.CURVE).read_text()
    assert len(curve.splitlines()) == 1 + 20_000 // 2500
    for sim in (straight, resumed):
        training.evaluation_mode(sim)
    assert straight.run(3000) == resumed.run(3000)


def test_policy_round_trip(tmp_path):
    sim, _ = _train(tmp_path, 5000)
    training.save_policy(sim, tmp_path, "tables")
    fresh = make(load_map("map_b"), "gbla", agents=4, seed=9)
    training.load_policy(fresh, tmp_path)
    np.testing.assert_array_equal(fresh.ss.q, sim.ss.q)
    np.testing.assert_array_equal(fresh.ss.visits, sim.ss.visits)
    assert fresh.ss.visits.dtype == np.uint32 and fresh.ss.visits.any()
    with pytest.raises(PatrolError, match="agents"):
        training.load_policy(make(load_map("map_b"), "gbla", agents=3), tmp_path)


SPEC = {
    "name": "tiny-learners",
    "maps": ["grid:3x3"],
    "weights": "unit",
    "strategies": ["bbla", {"name": "gbla", "reward": "wonderful_life"}, "cr"],
    "agents": [2],
    "seeds": [0, 1],
    "train": {"cycles": 4000, "log_every": 1000, "checkpoint_every": 2000},
    "eval": {"cycles": 500, "warmup": 10},
}


def _stable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=[c for c in df.columns if c.endswith("wall_s")])


def test_cli_train_same_seed_same_csv_then_eval_the_policy(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(SPEC))
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        res = CliRunner().invoke(app, ["train", str(path), "--out", str(out)])
        assert res.exit_code == 0, res.output
    a, b = (_stable(results.read_csv(o / "results.csv")) for o in outs)
    assert len(a) == 4 and set(a["strategy"]) == {"bbla", "gbla"}  # train runs learners only
    pd.testing.assert_frame_equal(a, b)
    assert (a["train_cycles"] == 4000).all() and (a["states"] > 0).all()
    for run in a["run_id"]:
        for name in ("policy.npz", "curve.csv", "metrics.json"):
            assert (outs[0] / run / name).exists(), (run, name)
        # A completed run keeps its policy and metrics; its checkpoint is gone.
        assert not (outs[0] / run / training.CHECKPOINT).exists(), run
        curves = [(o / run / "curve.csv").read_text() for o in outs]
        assert curves[0] == curves[1]
    # Evaluate the saved policies (no training): every learner run finds its own policy.
    res = CliRunner().invoke(
        app, ["eval", str(path), "--out", str(tmp_path / "c"), "--policy", str(outs[0])]
    )
    assert res.exit_code == 0, res.output
    c = results.read_csv(tmp_path / "c" / "results.csv")
    assert len(c) == 6 and "train_cycles" not in c.columns  # nothing was trained


def test_keep_checkpoints_keeps_the_final_checkpoint(tmp_path):
    spec = {
        **SPEC,
        "strategies": ["bbla"],
        "seeds": [0],
        "train": {**SPEC["train"], "keep_checkpoints": True},
    }
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    res = CliRunner().invoke(app, ["train", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    (run,) = results.read_csv(tmp_path / "o" / "results.csv")["run_id"]
    with np.load(tmp_path / "o" / run / training.CHECKPOINT) as npz:
        assert int(npz["cycle"]) == 4000  # the final state, for training further


def test_cli_train_without_learners_is_a_user_error(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump({**SPEC, "strategies": ["cr"]}))
    res = CliRunner().invoke(app, ["train", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "no learning strategy" in res.output


def _npz_bytes(arrays) -> bytes:
    buf = io.BytesIO()
    sparse_npz.write(buf, arrays)
    return buf.getvalue()


def test_large_tables_are_saved_sparse_and_exactly():
    table = np.zeros((3, 200_000))
    table[1, 17] = -2.5
    table[2, 199_999] = 7.0
    raw = _npz_bytes({"t": table, "small": np.arange(4)})
    assert len(raw) < 10_000  # the 4.8 MB of zeros are not written
    with np.load(io.BytesIO(raw)) as npz:
        back = sparse_npz.read(npz)
        assert sorted(sparse_npz.names(npz)) == ["small", "t"]
        # Row by row: each row's non-zeros are members of their own.
        assert npz["t::rows.1.value"].tolist() == [-2.5]
        assert npz["t::rows.0.value"].size == 0
    np.testing.assert_array_equal(back["t"], table)
    assert back["t"].dtype == table.dtype and back["small"].tolist() == [0, 1, 2, 3]
    # A strided view packs the same way.
    wide = np.zeros((3, 400_000))
    wide[:, 0::2] = table
    wide[0, 1::2] = 1.0  # the other view's entries must not leak in
    view = _npz_bytes({"t": wide[:, 0::2]})
    with np.load(io.BytesIO(view)) as npz:
        np.testing.assert_array_equal(sparse_npz.read(npz)["t"], table)
        assert npz.zip.getinfo("t::rows.2.gaps.npy").compress_type != 0  # compressed
    # Files written before: the whole array's non-zeros at once, as gaps or as a
    # plain sorted index (not compressed).
    idx = np.flatnonzero(table).astype(np.int32)
    for index in ({"t::nonzero.gaps": sparse_npz.shuffled_gaps(idx)}, {"t::nonzero.index": idx}):
        old = io.BytesIO()
        np.savez(
            old,
            **{
                "t::nonzero.shape": np.array(table.shape),
                **index,
                "t::nonzero.value": table.reshape(-1)[idx],
            },
        )
        with np.load(io.BytesIO(old.getvalue())) as npz:
            np.testing.assert_array_equal(sparse_npz.read(npz)["t"], table)
            rows = sparse_npz.read_rows(npz, "t")
            assert [rows.row(i)[0].tolist() for i in range(3)] == [[], [17], [199_999]]
    # An all-zero table, a table whose first entry is set, a large 1-D array.
    line = np.zeros(300_000, np.int32)
    line[[0, 7, 299_999]] = [5, -1, 2]
    for t in (np.zeros((2, 100_001)), np.eye(400), line):
        with np.load(io.BytesIO(_npz_bytes({"t": t}))) as npz:
            back = sparse_npz.read(npz)["t"]
            np.testing.assert_array_equal(back, t)
            assert back.dtype == t.dtype


def test_rows_given_by_a_function_are_written_as_given():
    calls = []

    def row(i):
        calls.append(i)
        return np.array([i, 10 + i]), np.array([i + 0.5, -1.0])

    raw = _npz_bytes({"t": sparse_npz.Rows((4, 200), row)})
    assert calls == [0, 1, 2, 3]  # each row once, in order
    with np.load(io.BytesIO(raw)) as npz:
        t = sparse_npz.read(npz)["t"]
    assert t.shape == (4, 200) and np.count_nonzero(t) == 8
    assert t[2, 2] == 2.5 and t[3, 13] == -1.0


# --- beyond the paper: average reward, idleness levels, coordination, ex_gbla ------------------


def _walk_line2(backend, **params):
    # line 0-1, one agent on 0, unit weights: every action takes 1 cycle and finds the other
    # node's idleness. Greedy (epsilon = 0), average objective.
    sim = make(
        load_map("line:2"),
        "bbla",
        start=["0"],
        weights="unit",
        epsilon=0.0,
        objective="average",
        backend=backend,
        **params,
    )
    q = sim.ss.q[0]
    values = []
    for t in range(1, 5):
        sim.advance(t, measure_from=t - 1)
        values.append(
            (
                float(q[entry(sim, 0, 1, 0, 0, 0)]),
                float(q[entry(sim, 0, 0, 0, 0, 0)]),
                float(q[entry(sim, 1, 0, 0, 0, 0)]),
                float(sim.ss.rho[0]),
            )
        )
    return values


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_r_learning_by_hand(backend):
    # Rewards found: 1 (node 1 at t=1), 2 (node 0 at t=2), 2, 2; tau = 1 each.
    # Q(s,a) += alpha [R - rho tau + max Q(s') - Q(s,a)], rho = sum R / sum tau (greedy steps),
    # rho updated after Q; alpha = 1/(2 + n/15).
    # t=1: Q(0,none) = 0.5 (1 - 0 + 0);             rho = 1
    # t=2: Q(1,from0) = 0.5 (2 - 1 + Q(0,from1)=0);  rho = 3/2
    # t=3: Q(0,from1) = 0.5 (2 - 3/2 + Q(1,from0)=0.5); rho = 5/3
    # t=4: Q(1,from0) = 0.5 + 15/31 (2 - 5/3 + 0.5 - 0.5); rho = 7/4
    got = _walk_line2(backend)
    expected = [
        (0.5, 0.0, 0.0, 1.0),
        (0.5, 0.0, 0.5, 1.5),
        (0.5, 0.5, 0.5, 5 / 3),
        (0.5, 0.5, 0.5 + 15 / 31 * (1 / 3), 7 / 4),
    ]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_r_learning_rho_forgets_and_ignores_exploration(backend):
    # rho_forget = 0.5: the sums decay by half a greedy step. R = 1, 2, 2, 2; tau = 1.
    sums_r, sums_t, rhos = 0.0, 0.0, []
    for reward in (1, 2, 2, 2):
        sums_r, sums_t = sums_r * 0.5 + reward, sums_t * 0.5 + 1
        rhos.append(sums_r / sums_t)
    got = [x[3] for x in _walk_line2(backend, rho_forget=0.5)]
    np.testing.assert_allclose(got, rhos, rtol=0, atol=1e-12)
    # Exploring (epsilon = 1, the only action is taken anyway) never updates rho: Q learns
    # with rho = 0, like an undiscounted Q-learner.
    sim = make(
        load_map("line:2"),
        "bbla",
        start=["0"],
        weights="unit",
        epsilon=1.0,
        objective="average",
        backend=backend,
    )
    sim.advance(3, measure_from=0)
    assert sim.ss.rho[0] == 0.0
    assert sim.ss.q[0, entry(sim, 1, 0, 0, 0, 0)] == 0.5 * 2  # R = 2, max Q(node 0, from 1) = 0


def test_average_objective_ignores_gamma_and_discount():
    runs = [
        make(load_map("map_b"), "gbla", 4, 2, objective="average", gamma=gm, discount=dc)
        for gm, dc in ((0.9, "smdp"), (0.5, "mdp"))
    ]
    assert runs[0].run(3000) == runs[1].run(3000)
    np.testing.assert_array_equal(runs[0].ss.q, runs[1].ss.q)
    np.testing.assert_array_equal(runs[0].ss.visits, runs[1].ss.visits)


@pytest.mark.parametrize("name", LEARNERS)
@pytest.mark.parametrize("hook", ["kernel", "reference"])
def test_levels_state_by_hand(name, hook):
    # line 0-1-2, one agent on node 1 (neighbours [0, 2]), unit weights: the top threshold
    # is S = n dbar / r = 3 cycles; L = 3 levels: idleness < 1.5 -> 0, < 3 -> 1, else 2.
    sim = make(
        load_map("line:3"), name, start=["1"], weights="unit", epsilon=0.0, state="levels", levels=3
    )
    assert learners.level_scale_cycles(3, sim.g.travel, 1, 1.0) == 3.0
    assert [learners.idleness_level(i, 2 / 3, 3) for i in (0, 1, 2, 3, 100)] == [0, 0, 1, 2, 2]
    s, ss = sim.state, sim.ss
    s.last_visit[:] = [9, 0, 8]  # at t = 10: node 0 idle 1 (level 0), node 2 idle 2 (level 1)
    if name == "gbla":
        ss.intent[2] = 1  # someone heads to node 2: digit L = 3
        local = 2 * 4**2 + 0 + 3 * 4  # came = none (2), radix L + 1 = 4
    else:
        local = 2 * 3**2 + 0 + 1 * 3  # radix L = 3
    q_offset = ss.q_offset
    expected_row = int(q_offset[1]) + local * 2
    decide = getattr(learners, f"decide_{name}" + ("_py" if hook == "reference" else ""))
    if hook == "reference":
        assert learners.observe_py(sim.g, s, ss, 0, 10, name == "gbla")[0] == local
    e = decide(sim.g, s, ss, np.random.default_rng(0), 0, 10)
    a = int(e - sim.g.offsets[1])
    assert int(ss.prev[0]) == expected_row + a
    degrees = np.array([1, 2, 1])
    radix = 4 if name == "gbla" else 3
    assert ss.n_states == int(((degrees + 1) * radix**degrees).sum())


@pytest.mark.parametrize("name", ["map_a", "map_b"])
def test_levels_state_counts(name):
    g = load_map(name)
    k = g.degree.astype(np.int64)
    for levels in (2, 3):
        counts = learners.state_counts(g, levels)
        assert counts["bbla_states"] == int(((k + 1) * levels**k).sum())
        assert counts["gbla_states"] == int(((k + 1) * (levels + 1) ** k).sum())
        for s, key in zip(LEARNERS, ("bbla_states", "gbla_states"), strict=True):
            assert make(g, s, 3, state="levels", levels=levels).extra()["states"] == counts[key]


@pytest.mark.parametrize("name", LEARNERS)
@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_came_false_drops_the_came_from_feature(name, backend):
    # line 0-1-2, unit weights, one agent starting on node 2: at t = 0 it must go to node 1
    # and arrives at t = 1 from node 2, index 1 of node 1's row [0, 2]. Both neighbours are
    # idle 1, so hi = lo = 0 (ties to the lowest index); nobody else announces (mask 0).
    # Node 1's local state is (came·k + hi)·k + lo = 4 with came, 0 without; node 1 owns
    # (k+1)·k·k = 12 states with came and k·k = 4 without (times 2^k for GBLA).
    bits = 2 if name == "gbla" else 0
    for came, local, per_node in ((True, 4, 12), (False, 0, 4)):
        sim = make(
            load_map("line:3"),
            name,
            start=["2"],
            weights="unit",
            epsilon=0.0,
            came=came,
            backend=backend,
        )
        sim.advance(1, measure_from=0)
        ss = sim.ss
        q_offset = ss.q_offset
        row = int(q_offset[1]) + (local << bits) * 2
        assert int(ss.prev[0]) - row in (0, 1), came
        states = learners.states_per_node(np.array([1, 2, 1]), name == "gbla", 0, came)
        assert int(states[1]) == per_node << bits
        assert ss.n_states == int(states.sum())
    # Under state: levels the digits alone: at t = 10 node 0 is idle 1 (level 0), node 2
    # idle 2 (level 1, S = 3 cycles); local = 0 + 1·B, and a node owns B^k states.
    radix = 4 if name == "gbla" else 3
    sim = make(
        load_map("line:3"),
        name,
        start=["1"],
        weights="unit",
        epsilon=0.0,
        state="levels",
        levels=3,
        came=False,
    )
    sim.state.last_visit[:] = [9, 0, 8]
    decide = getattr(learners, f"decide_{name}" + ("_py" if backend == "reference" else ""))
    e = decide(sim.g, sim.state, sim.ss, np.random.default_rng(0), 0, 10)
    q_offset = sim.ss.q_offset
    assert int(sim.ss.prev[0]) == int(q_offset[1]) + 1 * radix * 2 + int(e - sim.g.offsets[1])
    assert sim.ss.n_states == radix + radix**2 + radix


@pytest.mark.parametrize("name", ["map_a", "map_b"])
def test_came_false_state_counts(name):
    g = load_map(name)
    k = g.degree.astype(np.int64)
    for levels in (0, 2, 3):
        with_came, without = (
            learners.state_counts(g, levels),
            learners.state_counts(g, levels, came=False),
        )
        per_node = k * k if levels == 0 else levels**k
        assert without["bbla_states"] == int(per_node.sum())
        assert without["bbla_entries"] == int((per_node * k).sum())
        assert with_came["bbla_states"] == int(((k + 1) * per_node).sum())
        params = {"state": "levels", "levels": levels} if levels else {}
        for s, key in zip(LEARNERS, ("bbla_states", "gbla_states"), strict=True):
            sim = make(g, s, 3, came=False, **params)
            assert sim.extra()["states"] == without[key]
            sim.run(3000)
            assert not sim.ss.came.any()  # came stays 0 on every step
            assert sim.ss.layout[1] == without[key.replace("states", "entries")]


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_avoid_announced_sends_the_second_agent_elsewhere(backend):
    # Both agents on node 1 of line 0-1-2 prefer node 0. With avoid_announced the second
    # decider skips node 0, which the first has announced, even as BBLA.
    def positions(coordination):
        sim = make(
            load_map("line:3"),
            "bbla",
            agents=2,
            start=["1", "1"],
            epsilon=0.0,
            coordination=coordination,
            backend=backend,
        )
        for a in range(2):
            sim.ss.q[a, entry(sim, 1, 2, 0, 0, 0)] = 1.0
        training.evaluation_mode(sim)
        sim.advance(0, measure_from=0)
        return sorted(int(x) for x in sim.state.position), sim.extra()["messages"]

    assert positions("none") == ([0, 0], 0)
    assert positions("avoid_announced") == ([0, 2], 2)  # two announcements, one listener each


@pytest.mark.parametrize("hook", ["kernel", "reference"])
def test_avoid_announced_update_takes_the_max_over_free_actions(hook):
    # One agent arrives on node 1 at t = 5 after an action of return 1 from node 0 (came = 0).
    # Q(s', to 0) = 5 is announced by someone else, Q(s', to 2) = 1 is free: the target is
    # R + gamma max = 1 + 0.5 * 1, not 1 + 0.5 * 5; alpha = 1/2 on a zero entry.
    for coordination, best in (("none", 5.0), ("avoid_announced", 1.0)):
        sim = make(
            load_map("line:3"),
            "bbla",
            start=["1"],
            weights="unit",
            epsilon=0.0,
            gamma=0.5,
            coordination=coordination,
        )
        s, ss = sim.state, sim.ss
        s.last_visit[:] = [4, 5, 4]  # hi = lo = 0
        s.origin[0], s.edge[0], s.depart_at[0] = 0, 0, 4
        ss.came[0] = 0
        ss.depart[0] = 4
        p = entry(sim, 0, 1, 0, 0, 0)
        ss.prev[0] = p
        ss.returns[0] = 1.0
        ss.q[0, entry(sim, 1, 0, 0, 0, 0)] = 5.0
        ss.q[0, entry(sim, 1, 0, 0, 0, 1)] = 1.0
        ss.intent[0] = 1
        decide = learners.decide_bbla if hook == "kernel" else learners.decide_bbla_py
        e = decide(sim.g, s, ss, np.random.default_rng(0), 0, 5)
        assert ss.q[0, p] == 0.5 * (1.0 + 0.5 * best)
        assert int(sim.g.neighbors[e]) == (0 if coordination == "none" else 2)


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_ex_gbla_is_wonderful_life_with_full_penalty(backend):
    assert _both_reach_the_middle(backend, "ex_gbla") == [0.0, 0.0]
    runs = [
        make(load_map("map_b"), "gbla", 5, 1, reward=r, backend=backend)
        for r in ("ex_gbla", "wonderful_life")
    ]
    assert runs[0].run(3000) == runs[1].run(3000)
    np.testing.assert_array_equal(runs[0].ss.q, runs[1].ss.q)
    np.testing.assert_array_equal(runs[0].ss.visits, runs[1].ss.visits)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (
            {"reward": "ex_gbla", "wlu_penalty": 0.5},
            "ex_gbla is wonderful_life with wlu_penalty = 1",
        ),
        ({"reward": "ex_gbla", "wlu": "same_cycle"}, "and wlu: announced"),
        ({"state": "levels"}, "state: levels needs levels"),
        ({"levels": 3}, "only with state: levels"),
        ({"level_scale": 2.0}, "only with state: levels"),
        ({"rho_forget": 0.1}, "only with objective: average"),
        ({"state": "levels", "levels": 1}, "greater than or equal to 2"),
    ],
)
def test_invalid_combinations_are_one_line_spec_errors(tmp_path, params, message):
    from patrol_cli.errors import SpecError
    from patrol_cli.experiment.spec import parse_spec

    with pytest.raises(ValueError, match=message):
        LearnerParams(**params)
    for where in ("strategy", "learning"):
        if where == "learning" and "reward" in params:
            continue
        spec = (
            {**SPEC, "strategies": [{"name": "gbla", **params}]}
            if where == "strategy"
            else {**SPEC, "learning": params}
        )
        with pytest.raises(SpecError, match=message) as err:
            parse_spec(spec, "x.yaml")
        assert "\n" not in str(err.value) and str(err.value).startswith("x.yaml: ")


def test_options_combine_with_each_other_and_every_reward():
    g = load_map("map_b")
    for reward in (*learners.REWARDS, "ex_gbla"):
        for name in LEARNERS:
            sim = make(
                g,
                name,
                3,
                0,
                reward=reward,
                objective="average",
                state="levels",
                levels=2,
                coordination="avoid_announced",
                rho_forget=0.001,
            )
            m = sim.run(2000)
            assert m.decisions > 0 and np.count_nonzero(sim.ss.q) > 0


@pytest.mark.parametrize("backend", ["kernel", "reference"])
def test_gbla_without_intention_bits_is_bbla_plus_its_coordination(backend):
    g = load_map("map_b")
    options = {"coordination": "avoid_announced", "state": "levels", "levels": 2}
    runs = [
        make(g, "bbla", 5, 2, backend=backend, **options),
        make(g, "gbla", 5, 2, backend=backend, intention_bits=False, **options),
    ]
    assert runs[0].run(3000) == runs[1].run(3000)
    np.testing.assert_array_equal(runs[0].ss.q, runs[1].ss.q)
    np.testing.assert_array_equal(runs[0].ss.visits, runs[1].ss.visits)
    assert runs[0].extra() == runs[1].extra()
    with pytest.raises(ValueError, match="intention_bits"):
        strategies.get("bbla").make_params({"intention_bits": False})


def test_a_learner_is_a_strategy_with_training_hooks():
    """What a learner trains and saves is on the strategy; learner=True alone cannot train."""
    bbla, cr = strategies.get("bbla"), strategies.get("cr")
    assert bbla.learning is learners.LEARNING and bbla.learner
    assert cr.learning is None and not cr.learner
    assert dataclasses.replace(cr, learning=learners.LEARNING).learner

    def mode(strategy):
        sim = Simulation(load_map("map_a"), strategy, 2, np.random.default_rng(0))
        training.evaluation_mode(sim)

    with pytest.raises(PatrolError, match="'cr' does not learn"):
        mode(cr)
    with pytest.raises(PatrolError, match="learner=True without learning="):
        mode(dataclasses.replace(cr, learner=True))
