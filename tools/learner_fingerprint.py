"""Fingerprint of learner (and baseline) runs: proves a kernel change left results bit-identical.

Each case trains (learners) or runs (baselines) a short run in the compiled loop,
then evaluates greedily, and hashes what the run produced: the Q-tables and visit
counts in the state layout (entry ``q_offset[v] + local·k + a``, whatever the
storage), the actions in progress, the simulator state, the strategy's floats, the
metrics of both phases, ``extra()`` and the generator's next draws. Run it on the
code before a change (``--write before.json``) and after (``--check before.json``):
any differing case is printed and the exit status is 1.

    .venv/bin/python tools/learner_fingerprint.py --write /tmp/before.json
    .venv/bin/python tools/learner_fingerprint.py --check /tmp/before.json

``tools/learner_fingerprint.json`` holds the fingerprints of the 122 cases below (90 of
BBLA and GBLA, two of each baseline), every strategy at its default: GBS, SEBS, CBLS and
DTAG as their sources run them (G2 from the source's table in the source's units, SEBS's
state term for announced neighbours only, CBLS's reward rule as compiled, DTAG's
idleness in seconds); ``g2: derived`` and ``units: cycles`` are pinned by
``tests/test_field_strategies.py`` instead. The fingerprints were computed on a 2-core
AMD EPYC; floating-point results may differ on another CPU.

The world's state arrays (``patrol_cli.sim.world``) are left out of the state's hash: they
stay zero in the ideal world, which the check asserts.

The cases: BBLA and GBLA on Maps A, B and 1r5, unit and real weights, 1-25 agents,
every reward model and WLU reading, both broadcasts, discount and gamma readings,
the options beyond the paper and their presets; and every baseline strategy on Maps A and B.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

import numpy as np  # noqa: E402

from patrol_cli import strategies  # noqa: E402
from patrol_cli.experiment import training  # noqa: E402
from patrol_cli.maps import load_map  # noqa: E402
from patrol_cli.sim import Simulation  # noqa: E402
from patrol_cli.sim.simulation import _WORLD_ARRAYS  # noqa: E402
from patrol_cli.strategies import learners  # noqa: E402

LEARNER_OPTIONS: list[dict] = [
    {},
    {"reward": "wonderful_life"},
    {"reward": "wonderful_life", "wlu_penalty": 0.5, "wlu": "same_cycle"},
    {"reward": "team"},
    {"reward": "ex_gbla"},
    {"broadcast": "adjacent"},
    {"discount": "mdp"},
    {"gamma_per": "mean_step", "epsilon": 0.3},
    {"objective": "average"},
    {"objective": "average", "rho_forget": 0.01, "reward": "team"},
    {"state": "levels", "levels": 3},
    {"state": "levels", "levels": 2, "level_scale": 0.5, "reward": "wonderful_life"},
    {"coordination": "avoid_announced"},
    {"preset": "beyond"},
]


def cases() -> list[tuple[str, str, str, int, dict, int]]:
    """(strategy, map, weights, agents, params, training cycles)."""
    out = []
    for name in ("bbla", "gbla"):
        for map_name in ("map_a", "map_b", "1r5"):
            for weights in ("unit", "real"):
                for agents in (1, 5, 10 if map_name == "1r5" else 25):  # 1r5: 12 nodes
                    out.append((name, map_name, weights, agents, {}, 20_000))
        for params in LEARNER_OPTIONS[1:]:
            for map_name, agents in (("map_b", 10), ("map_a", 3)):
                out.append((name, map_name, "real", agents, params, 15_000))
    out.append(("gbla", "map_b", "unit", 5, {"intention_bits": False}, 15_000))
    out.append(
        (
            "gbla",
            "map_b",
            "real",
            25,
            {"coordination": "avoid_announced", "broadcast": "adjacent"},
            15_000,
        )
    )
    # gnn (the neural extra, a policy file) is pinned by tests/test_neural.py instead.
    for name in strategies.REGISTRY:
        if not strategies.REGISTRY[name].learner and name != "gnn":
            for map_name, agents in (("map_a", 3), ("map_b", 10)):
                out.append((name, map_name, "real", agents, {}, 0))
    return out


def _sha(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _tables(ss) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q, n(s, a) and the actions in progress, in the state layout."""
    return learners.dense_tables(ss)


def _unweighted(metrics: dict) -> dict:
    """The metrics without the priority-weighted columns, which equal their plain ones here.

    The cases have every priority 1, so each ``weighted_X`` column must be exactly its
    column ``X`` (checked, not assumed); the fingerprints of 569d929 predate the columns.
    """
    out = {}
    for k, v in metrics.items():
        if "weighted_" in k:
            plain = metrics[k.replace("weighted_", "")]
            if not (v == plain or (v != v and plain != plain)):  # NaN == NaN here
                raise SystemExit(f"{k} = {v!r} but the plain column is {plain!r}")
            continue
        out[k] = v
    return out


def _floats_before_events(ss) -> np.ndarray:
    """A learner's floats without the events block (priorities, open flags, blocked count).

    Without events or priorities the block is all 1 but the count 0 (checked): the
    fingerprints of 569d929 predate it.
    """
    if not ((ss.priority == 1.0).all() and (ss.edge_open == 1.0).all() and ss.blocked[0] == 0.0):
        raise SystemExit("a case without events has a non-trivial events block")
    return ss.floats[: ss.floats.size - ss.events.size]


def fingerprint(
    name: str, map_name: str, weights: str, agents: int, params: dict, cycles: int, seed: int = 7
) -> dict:
    """Train (learners) and evaluate one case; hashes and figures of what it produced."""
    graph = load_map(map_name)
    s = strategies.get(name)
    sim = Simulation(
        graph, s, agents, np.random.default_rng(seed), weights=weights, params=s.make_params(params)
    )
    out: dict = {}
    if s.learner:
        tr = training.train(
            sim, {"cycles": cycles, "log_every": 5_000, "checkpoint_every": cycles + 1}, None, False
        )
        out["train"] = {k: v for k, v in tr.items() if k != "train_wall_s"}
        q, visits, prev = _tables(sim.ss)
        out["trained"] = _sha(q, visits, prev)
        training.evaluation_mode(sim)
    m = sim.run(5_000, warmup=500)
    out["metrics"] = {
        k: (v if not isinstance(v, float) else repr(v)) for k, v in _unweighted(m.as_dict()).items()
    }
    out["extra"] = json.loads(json.dumps(sim.extra(), default=str))
    arrays = sorted(sim.state_arrays().items())
    # The world's arrays (a world other than the ideal one) stay zero here: left out, so
    # the fingerprint of the ideal world's state is what it was before they existed.
    for k, v in arrays:
        if k in _WORLD_ARRAYS:
            assert not np.asarray(v).any(), f"{k} is not zero in the ideal world"
    sim_arrays = [v for k, v in arrays if k.startswith("sim.") and k not in _WORLD_ARRAYS]
    out["sim"] = _sha(*sim_arrays)
    if s.learner:
        q, visits, prev = _tables(sim.ss)
        out["final"] = _sha(q, visits, prev, _floats_before_events(sim.ss))
    out["next_draws"] = repr(sim.rng.random(3).tolist())
    return out


def main() -> None:
    """Write or check the fingerprints of every case."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, help="Write the fingerprints to this JSON file.")
    group.add_argument("--check", type=Path, help="Compare with fingerprints written before.")
    ap.add_argument("--only", help="Only cases whose key contains this string.")
    args = ap.parse_args()
    found = {}
    for case in cases():
        key = json.dumps(case)
        if args.only and args.only not in key:
            continue
        found[key] = fingerprint(*case)
    if args.write:
        args.write.write_text(json.dumps(found, indent=1, sort_keys=True) + "\n")
        print(f"{len(found)} cases -> {args.write}")
        return
    before = json.loads(args.check.read_text())
    bad = [k for k in found if before.get(k) != found[k]]
    missing = [k for k in found if k not in before]
    for k in bad:
        print(f"DIFFERS {k}\n  before {before.get(k)}\n  now    {found[k]}")
    print(f"{len(found)} cases, {len(bad)} differ ({len(missing)} not in {args.check})")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
