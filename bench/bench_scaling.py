"""How the cost of one run grows: cycles, agents, nodes (cr, hc, gbla), and the Dask path.

Three sweeps, each timing one whole run (strategy preparation included, numba cache
warmed first, best of three, process CPU time so that other jobs on a shared
machine count less):

* cycles 1-8 M on Map B, 10 agents, real weights;
* agents 1-100 on a 20x20 grid, 200 000 cycles;
* nodes: grids 10x10 to 100x100, 10 agents, 100 000 cycles (``hc`` only up to the
  grid where its all-pairs tables still fit, ``gbla`` where its reserved table
  does; see ``MAX_NODES``);
* roads: the road-like maps ``roads:RxC`` from 1 000 to 100 000 nodes: ``cr`` and
  ``random`` with 100 agents for 20 000 cycles, and the reference columns (the
  Single-Cycle walk, computed cold: an empty walk cache), split into the candidate
  set, LKH-3 and the legs, beside the doubled-tree fallback (``ROADS``).

First the hc / cr ratio (target: hc <= 3x cr per run on Map B, 10 agents). Then a
200-run sweep on a Dask ``LocalCluster`` of 2 single-thread worker processes
against joblib/loky with 2 workers (wall time of :func:`patrol_cli.experiment.pool.run_tasks`,
cluster start-up reported apart). Prints the machine, one JSON object per case and
a table; writes the figure ``docs/figures/scaling.png`` and ``docs/scaling.json``.

    python bench/bench_scaling.py [--quick] [--no-dask] [--no-plot] [--roads-only]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from patrol_cli import machine as machine_info
from patrol_cli import strategies
from patrol_cli.maps import load_map
from patrol_cli.sim import Simulation

STRATEGIES = ("cr", "hc", "gbla")
CYCLES = (1_000_000, 2_000_000, 4_000_000, 8_000_000)
AGENTS = (1, 2, 5, 10, 20, 50, 100)
GRIDS = (10, 20, 30, 50, 100)
#: Largest map each strategy is run on. hc: all-pairs tables are two n x n int64
#: arrays built by an O(n^3) Floyd-Warshall (a 50x50 grid: 100 MB, minutes); gbla:
#: its Q-table layout reserves every state a node could have (a 50x50 grid with 10
#: agents: 1.9 GB, a 100x100 grid: 7.9 GB).
MAX_NODES = {"cr": 10_000, "hc": 900, "gbla": 900}
ROOT = Path(__file__).resolve().parent.parent
#: The roads sweep: lattice sides (about 1 000 to 100 000 nodes). The first is below
#: paths.DENSE_MAX_NODES, so its walk is the dense one (Floyd–Warshall and the
#: iterated local search over the n x n matrix).
ROADS = (32, 71, 100, 158, 224, 316)
ROADS_STRATEGIES = ("cr", "random")


def machine() -> dict:
    """What the numbers were measured on (the machine is shared: load average too)."""
    return {
        "cpu": machine_info.cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "load_average": os.getloadavg(),
    }


def run_cost(strategy: str, map_name: str, agents: int, cycles: int, repeats: int = 3) -> dict:
    """Best-of-``repeats`` CPU seconds of one whole run (prepare + run)."""
    graph = load_map(map_name)
    s = strategies.get(strategy)
    Simulation(graph, s, min(agents, 2), np.random.default_rng(0)).run(100)  # warm numba
    best = float("inf")
    decisions = 0
    for rep in range(repeats):
        t0 = time.process_time()
        sim = Simulation(graph, s, agents, np.random.default_rng(rep))
        decisions = sim.run(cycles).decisions
        best = min(best, time.process_time() - t0)
    return {
        "strategy": strategy,
        "map": map_name,
        "nodes": graph.n_nodes,
        "agents": agents,
        "cycles": cycles,
        "cpu_s": round(best, 5),
        "decisions": decisions,
        "ns_per_decision": round(best / max(decisions, 1) * 1e9, 1),
    }


def scaling(quick: bool) -> list[dict]:
    """The three sweeps."""
    div = 10 if quick else 1
    rows = []

    def case(sweep: str, *args) -> None:
        row = {"sweep": sweep, **run_cost(*args)}
        rows.append(row)
        print(json.dumps(row), flush=True)

    for s in STRATEGIES:
        for c in CYCLES:
            case("cycles", s, "map_b", 10, c // div)
    for s in STRATEGIES:
        for a in AGENTS:
            case("agents", s, "grid:20x20", a, 200_000 // div)
    for s in STRATEGIES:
        for k in GRIDS:
            if k * k <= MAX_NODES[s]:
                case("nodes", s, f"grid:{k}x{k}", 10, 100_000 // div)
    return rows


def walk_cost(map_name: str) -> dict:
    """The reference columns of a map, cold: walk cache empty, in this process and on disk."""
    import resource

    from patrol_cli.experiment import bounds
    from patrol_cli.strategies import paths, tours

    graph = load_map(map_name)
    travel = graph.travel_time("real")
    args = (graph.offsets, graph.neighbors, travel)
    row: dict = {"map": map_name, "nodes": graph.n_nodes, "edges": int(graph.neighbors.size)}
    row["method"] = paths.walk_method(*args)
    with tempfile.TemporaryDirectory() as tmp:
        old = os.environ.get("PATROL_CACHE_DIR")
        os.environ["PATROL_CACHE_DIR"] = tmp
        try:
            paths._WALKS.clear()
            t0 = time.process_time()
            row["sc_tour_cycles"] = bounds.sc_tour_cycles(graph, "real")
            row["walk_cpu_s"] = round(time.process_time() - t0, 4)
            paths._WALKS.clear()
            t0 = time.process_time()
            bounds.sc_tour_cycles(graph, "real")
            row["cached_cpu_s"] = round(time.process_time() - t0, 4)
        finally:
            if old is None:
                del os.environ["PATROL_CACHE_DIR"]
            else:
                os.environ["PATROL_CACHE_DIR"] = old
    if row["method"] == "lkh":
        t0 = time.process_time()
        cand = tours.candidates(*args)
        t1 = time.process_time()
        order = tours.lkh_tour(graph.n_nodes, *cand)
        t2 = time.process_time()
        tours.expand_legs(*args, order)
        t3 = time.process_time()
        row |= {
            "candidates": int(cand[0].size),
            "lkh_trials": tours.lkh_trials(graph.n_nodes),
            "candidates_cpu_s": round(t1 - t0, 4),
            "lkh_cpu_s": round(t2 - t1, 4),
            "legs_cpu_s": round(t3 - t2, 4),
        }
    t0 = time.process_time()
    _, edges = tours.tree_walk(*args)
    row["tree_cpu_s"] = round(time.process_time() - t0, 4)
    row["tree_cycles"] = int(travel[edges].sum())
    row["max_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return row


def roads(quick: bool) -> list[dict]:
    """The roads sweep: runs of cr and random, and the reference columns, 1k-100k nodes."""
    rows = []
    sides = ROADS[:3] if quick else ROADS
    for k in sides:
        name = f"roads:{k}x{k}"
        for s in ROADS_STRATEGIES:
            row = {"sweep": "roads", **run_cost(s, name, 100, 20_000 // (10 if quick else 1))}
            rows.append(row)
            print(json.dumps(row), flush=True)
        row = {"sweep": "roads", "strategy": "reference columns", **walk_cost(name)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def hc_vs_cr(repeats: int = 7) -> dict:
    """The hc / cr ratio (target <= 3): CPU time of one paper evaluation run of hc over cr's.

    Map B, 10 agents, real weights, 2000 + 21 000 cycles, preparation included; best
    of ``repeats``, the two interleaved so that a change of load hits both.
    """
    graph = load_map("map_b")
    best = {"cr": float("inf"), "hc": float("inf")}
    for name in best:
        Simulation(graph, strategies.get(name), 10, np.random.default_rng(0)).run(100)
    for rep in range(repeats):
        for name in best:
            t0 = time.process_time()
            sim = Simulation(graph, strategies.get(name), 10, np.random.default_rng(rep % 3))
            sim.run(21_000, warmup=2000)
            best[name] = min(best[name], time.process_time() - t0)
    out = {
        "cr_ms": round(best["cr"] * 1e3, 3),
        "hc_ms": round(best["hc"] * 1e3, 3),
        "ratio": round(best["hc"] / best["cr"], 2),
    }
    print(json.dumps({"case": "hc_vs_cr", **out}), flush=True)
    return out


def dask_vs_loky(n_runs: int = 200) -> dict:
    """Wall time of the same sweep on loky (2 workers) and on a 2-worker LocalCluster."""
    from distributed import LocalCluster

    from patrol_cli.experiment import pool
    from patrol_cli.experiment.spec import parse_spec
    from patrol_cli.experiment.tasks import COMPLETED, expand

    seeds = list(range(n_runs // 2))
    spec = parse_spec(
        {
            "name": "bench-dask",
            "maps": ["map_b"],
            "weights": "real",
            "strategies": ["cr", "hc"],
            "agents": [10],
            "seeds": seeds,
            "eval": {"cycles": 200_000, "warmup": 2000},
        }
    )
    tasks = expand(spec)
    assert len(tasks) == n_runs
    out: dict = {"runs": n_runs}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        pool.run_tasks(tasks, Path(tmp) / "loky", workers=2)
        out["loky_s"] = round(time.perf_counter() - t0, 3)
        t0 = time.perf_counter()
        with LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            out["cluster_start_s"] = round(time.perf_counter() - t0, 3)
            t0 = time.perf_counter()
            records = pool.run_tasks(tasks, Path(tmp) / "dask", cluster=cluster.scheduler_address)
            out["dask_s"] = round(time.perf_counter() - t0, 3)
        assert all(r["status"] == COMPLETED for r in records), records[:1]
    out["overhead"] = round(out["dask_s"] / out["loky_s"] - 1, 4)
    print(json.dumps({"case": "dask_vs_loky", **out}), flush=True)
    return out


def plot(rows: list[dict], path: Path) -> None:
    """One figure, three panels: CPU seconds per run against cycles, agents, nodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(17, 4))
    for ax, (sweep, x, label) in zip(
        axes[:3],
        [
            ("cycles", "cycles", "cycles (Map B, 10 agents)"),
            ("agents", "agents", "agents (20x20 grid)"),
            ("nodes", "nodes", "nodes (grids, 10 agents)"),
        ],
        strict=True,
    ):
        for s in STRATEGIES:
            pts = [(r[x], r["cpu_s"]) for r in rows if r["sweep"] == sweep and r["strategy"] == s]
            if pts:
                ax.plot(*zip(*pts, strict=True), marker="o", label=s)
        xs = sorted({r[x] for r in rows if r["sweep"] == sweep})
        if xs:  # a line of slope 1 through the first cr point: linear growth
            y0 = next(r["cpu_s"] for r in rows if r["sweep"] == sweep and r[x] == xs[0])
            ax.plot(xs, [y0 * v / xs[0] for v in xs], "k:", lw=1, label="linear")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("CPU s per run")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend()
    plot_roads(axes[3], [r for r in rows if r["sweep"] == "roads"])
    fig.suptitle("Cost of one run (best of 3)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def plot_roads(ax, rows: list[dict]) -> None:
    """CPU seconds against nodes on the road-like maps, with what is not linear labelled."""
    if not rows:
        ax.set_visible(False)
        return
    for s in ROADS_STRATEGIES:
        pts = [(r["nodes"], r["cpu_s"]) for r in rows if r["strategy"] == s]
        ax.plot(*zip(*pts, strict=True), marker="o", label=f"{s} (100 agents, 20k cycles)")
    walks = [r for r in rows if r["strategy"] == "reference columns"]
    ax.plot([r["nodes"] for r in walks], [r["walk_cpu_s"] for r in walks], marker="s",
            label="reference columns, cold")  # fmt: skip
    lkh = [r for r in walks if r["method"] == "lkh"]
    ax.plot([r["nodes"] for r in lkh], [r["lkh_cpu_s"] for r in lkh], "--", marker=".",
            label="of which LKH-3")  # fmt: skip
    ax.plot([r["nodes"] for r in walks], [r["tree_cpu_s"] for r in walks], ":", marker=".",
            label="doubled tree (fallback)")  # fmt: skip
    ax.plot([r["nodes"] for r in walks], [r["cached_cpu_s"] for r in walks], marker="x",
            label="reference columns, cached")  # fmt: skip
    xs = [r["nodes"] for r in walks]
    y0 = next(r["cpu_s"] for r in rows if r["strategy"] == "cr")
    ax.plot(xs, [y0 * v / xs[0] for v in xs], "k:", lw=1, label="linear")
    dense = [r for r in walks if r["method"] == "dense"]
    for r in dense:
        note = "dense walk: O(n³)\n(Floyd–Warshall, n×n search)"
        ax.annotate(note, (r["nodes"], r["walk_cpu_s"]), fontsize=7, xytext=(8, -4),
                    textcoords="offset points")  # fmt: skip
    if lkh:
        r = lkh[-1]
        ax.annotate("LKH-3: a trial costs\nmore than O(n)", (r["nodes"], r["lkh_cpu_s"]),
                    fontsize=7, xytext=(-110, 0), textcoords="offset points")  # fmt: skip
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("nodes (roads:RxC)")
    ax.set_ylabel("CPU s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, loc="lower right")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a tenth of the cycles")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask/loky comparison")
    ap.add_argument("--no-plot", action="store_true", help="do not write the figure")
    ap.add_argument("--ratio-only", action="store_true", help="only hc / cr per paper run")
    ap.add_argument(
        "--roads-only",
        action="store_true",
        help="only the roads sweep; its rows replace those of docs/scaling.json",
    )
    args = ap.parse_args()
    info = machine()
    print(json.dumps({"machine": info}), flush=True)
    if args.roads_only:
        road_rows = roads(args.quick)
        if not args.quick:
            path = ROOT / "docs" / "scaling.json"
            record = json.loads(path.read_text())
            record["rows"] = [r for r in record["rows"] if r["sweep"] != "roads"] + road_rows
            record["roads_machine"] = info
            path.write_text(json.dumps(record, indent=1) + "\n")
            if not args.no_plot:
                plot(record["rows"], ROOT / "docs" / "figures" / "scaling.png")
        return
    ratio = hc_vs_cr()
    if args.ratio_only:
        return
    rows = scaling(args.quick) + roads(args.quick)
    dask = None if args.no_dask else dask_vs_loky()
    print(
        f"\n{'sweep':7} {'strategy':8} {'nodes':>6} {'agents':>6} {'cycles':>9} "
        f"{'CPU s':>8} {'ns/decision':>11}"
    )
    for r in rows:
        if "cpu_s" not in r:  # the reference columns of the roads sweep
            print(f"{r['sweep']:7} {'walk':8} {r['nodes']:6d} {r['method']:>6} "
                  f"{'':9} {r['walk_cpu_s']:8.4f}")  # fmt: skip
            continue
        print(
            f"{r['sweep']:7} {r['strategy']:8} {r['nodes']:6d} {r['agents']:6d} "
            f"{r['cycles']:9d} {r['cpu_s']:8.4f} {r['ns_per_decision']:11.1f}"
        )
    print(
        f"\nhc / cr per paper evaluation run (Map B, 10 agents): {ratio['hc_ms']:.2f} ms / "
        f"{ratio['cr_ms']:.2f} ms = {ratio['ratio']:.2f}x"
    )
    if dask:
        print(
            f"\nDask LocalCluster(2) {dask['dask_s']:.2f} s vs loky(2) {dask['loky_s']:.2f} s "
            f"for {dask['runs']} runs: overhead {dask['overhead']:+.1%} "
            f"(cluster start {dask['cluster_start_s']:.1f} s, not counted)"
        )
    if not args.quick:
        (ROOT / "docs").mkdir(exist_ok=True)
        (ROOT / "docs" / "scaling.json").write_text(
            json.dumps({"machine": info, "hc_vs_cr": ratio, "rows": rows, "dask": dask}, indent=1)
            + "\n"
        )
        if not args.no_plot:
            plot(rows, ROOT / "docs" / "figures" / "scaling.png")


if __name__ == "__main__":
    main()
