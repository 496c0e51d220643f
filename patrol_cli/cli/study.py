"""``patrol study ...``: the studies, each a set of specs and a report; it only parses and calls.

Each study runs its committed specs (skipping runs already COMPLETED with
``--resume``) and then writes its report from the results; ``--report-only`` writes
the report from results already on disk.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from patrol_cli.cli.run import WORKERS, WorkersOpt
from patrol_cli.errors import PatrolError

study_app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)

ResumeOpt = Annotated[
    bool,
    typer.Option("--resume", help="Continue the study's result sets: skip their COMPLETED runs."),
]
ForceOpt = Annotated[
    bool,
    typer.Option(
        "--force",
        help="Run the study afresh: remove its earlier result sets (results.csv, run "
        "directories, figures) first.",
    ),
]
ReportOnlyOpt = Annotated[
    bool,
    typer.Option("--report-only", help="Only write the report from the results already on disk."),
]
WallOpt = Annotated[
    float | None,
    typer.Option(
        help="Only with --report-only: the study's wall time (s) to record (a full run "
        "measures its own)."
    ),
]


def _check_wall(report_only: bool, wall: float | None, workers: int) -> None:
    from patrol_cli.experiment.sweep import check_workers

    check_workers(workers)
    if wall is not None and not report_only:
        raise PatrolError("--wall: only with --report-only (a run measures its own wall time)")


def _check_runs(report_only: bool, runs: Path | None) -> None:
    if runs is not None and not report_only:
        raise PatrolError("--runs: only with --report-only (a run writes to the spec's output)")


def _prepare(dirs: list[Path], workers: int, resume: bool, force: bool) -> None:
    """Before a study runs: the options, and its output directories (one result set each).

    ``dirs`` are exactly the directories the study writes result sets into; nothing
    else is looked at. Without --resume or --force a study whose outputs hold earlier
    results stops before anything runs; --force removes those results first.
    """
    from patrol_cli.experiment import outdirs

    if resume and force:
        raise PatrolError("--resume and --force: give one (continue the study, or run it afresh)")
    sets = [d for d in dirs if outdirs.earlier_results(d)]
    if not sets or resume:
        return
    if not force:
        more = f" (and {len(sets) - 1} more)" if len(sets) > 1 else ""
        raise PatrolError(
            f"{sets[0]}: holds an earlier result set{more}; pass --resume to continue the "
            "study or --force to run it afresh"
        )
    for s in sets:
        outdirs.clear(outdirs.earlier_results(s))


def _wall(report_only: bool, wall: float | None, t0: float) -> float | None:
    """The wall time to report: given (``--report-only``) or measured since ``t0``."""
    return wall if report_only else time.perf_counter() - t0


def readings_cmd(
    out: Annotated[Path, typer.Option("--out", "-o", help="Output directory.")] = Path(
        "results/readings"
    ),
    specs: Annotated[
        Path, typer.Option(help="Directory of the study's committed specs.", file_okay=False)
    ] = Path("configs/readings"),
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    train_cycles: Annotated[
        int | None,
        typer.Option(help="Dry run: override every spec's train.cycles (the report says DRY RUN)."),
    ] = None,
    report_only: Annotated[
        bool,
        typer.Option(
            "--report-only", help="Only write READINGS.md from the results already in OUTPUT."
        ),
    ] = False,
    wall: WallOpt = None,
    notes: Annotated[
        Path | None, typer.Option(help="Markdown appended as 'What the claims depend on'.")
    ] = Path("docs/readings-notes.md"),
) -> None:
    """Run every reading of the paper (configs/readings) and write OUTPUT/READINGS.md.

    Phase 1 runs the committed specs; then the combined reading (chosen after the fact
    by the rule in docs/readings.md) runs whatever arms it still needs.
    """
    from patrol_cli.studies import readings

    t0 = time.perf_counter()
    _check_wall(report_only, wall, workers)
    if not report_only:
        _prepare(readings.output_dirs(out), workers, resume, force)
    if report_only:
        if train_cycles is not None:
            raise PatrolError(
                "--train-cycles: only for a run; --report-only reads the "
                "training cycles from the results"
            )
        data = readings.load_study(out)
        by = f"`patrol study readings --report-only` (results already in {out.as_posix()})"
    else:
        data = readings.run_study(out, specs, workers, resume, train_cycles)
        wall = time.perf_counter() - t0
        by = (
            "`patrol study readings` (what `make reproduce-readings` runs)"
            if train_cycles is None
            else f"`patrol study readings --train-cycles {train_cycles}`"
        )
    path = readings.write(out, data, wall_s=wall, notes=notes, specs=specs, generated_by=by)
    typer.echo(f"readings -> {path}")


def dynamics_cmd(
    config: Annotated[
        Path, typer.Option(help="The study file: base spec, arms, scenarios.", dir_okay=False)
    ] = Path("configs/dynamic.yaml"),
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output directory (default: the study file's output)."),
    ] = None,
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    report_only: ReportOnlyOpt = False,
    wall: WallOpt = None,
    notes: Annotated[
        Path | None, typer.Option(help="Markdown appended as 'What the numbers say'.")
    ] = Path("docs/dynamic-notes.md"),
) -> None:
    """Recovery after scripted events on Map B: run every scenario, write OUTPUT/DYNAMIC.md."""
    from patrol_cli.studies import dynamics

    study = dynamics.load_study(config)
    out_dir = Path(out or study.get("output", "results/dynamic"))
    t0 = time.perf_counter()
    _check_wall(report_only, wall, workers)
    if not report_only:
        _prepare(dynamics.output_dirs(study, out_dir), workers, resume, force)
        dynamics.run(study, str(config), out_dir, workers, resume)
    path = dynamics.write(study, out_dir, _wall(report_only, wall, t0), notes, str(config))
    typer.echo(f"dynamics -> {path}")


def beyond_cmd(
    specs: Annotated[
        list[Path] | None,
        typer.Option(
            "--spec",
            help="The goal, ablation and maps specs, in this order (the goal alone, or the "
            "goal and the ablation, leave the other sections out).",
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Where BEYOND.md goes.")] = Path(
        "results/beyond"
    ),
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    report_only: ReportOnlyOpt = False,
    wall: WallOpt = None,
    notes: Annotated[Path | None, typer.Option(help="Markdown appended to the report.")] = Path(
        "docs/beyond-notes.md"
    ),
) -> None:
    """The learners beyond the paper: the preset, its ablation, other maps -> OUTPUT/BEYOND.md."""
    from patrol_cli.experiment.spec import load_spec
    from patrol_cli.studies import beyond
    from patrol_cli.studies.committed import run_committed

    paths = specs or [Path(f"configs/{s}.yaml") for s in beyond.SPECS]
    if not 1 <= len(paths) <= len(beyond.SPECS):
        raise PatrolError(
            f"--spec: give 1 to {len(beyond.SPECS)} specs ({', '.join(beyond.SPECS)}, in this "
            f"order), got {len(paths)}"
        )
    t0 = time.perf_counter()
    _check_wall(report_only, wall, workers)
    if not report_only:
        _prepare([load_spec(p).output_dir() for p in paths], workers, resume, force)
        for path in paths:
            run_committed(path, workers, resume)
    goal, ablation, maps = [
        *(load_spec(p).output_dir() for p in paths),
        *[None] * (len(beyond.SPECS) - len(paths)),
    ]
    path = beyond.write(goal, ablation, maps, out, _wall(report_only, wall, t0), notes)
    typer.echo(f"beyond -> {path}")


def leaderboard_cmd(
    spec: Annotated[Path, typer.Option(help="The leaderboard's spec.", dir_okay=False)] = Path(
        "configs/leaderboard.yaml"
    ),
    runs: Annotated[
        Path | None,
        typer.Option(
            help="Only with --report-only: the runs to report (default: the spec's output, "
            "where a run writes).",
            file_okay=False,
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Where LEADERBOARD.md goes.")] = Path(
        "results/leaderboard"
    ),
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    report_only: ReportOnlyOpt = False,
    wall: WallOpt = None,
) -> None:
    """Every non-learning strategy x every map x team sizes -> OUTPUT/LEADERBOARD.md."""
    from patrol_cli.experiment.spec import load_spec
    from patrol_cli.studies import leaderboard
    from patrol_cli.studies.committed import run_committed

    t0 = time.perf_counter()
    _check_wall(report_only, wall, workers)
    _check_runs(report_only, runs)
    if not report_only:
        _prepare([load_spec(spec).output_dir()], workers, resume, force)
        runs = run_committed(spec, workers, resume, figures=False)
    runs = runs or load_spec(spec).output_dir()
    path = leaderboard.write_leaderboard(runs, out, _wall(report_only, wall, t0))
    typer.echo(f"leaderboard -> {path}")


def leaderboard_learners_cmd(
    spec: Annotated[Path, typer.Option(help="The learners' spec.", dir_okay=False)] = Path(
        "configs/leaderboard-learners.yaml"
    ),
    runs: Annotated[
        Path | None,
        typer.Option(
            help="Only with --report-only: the runs to report (default: the spec's output, "
            "where a run writes).",
            file_okay=False,
        ),
    ] = None,
    board: Annotated[
        Path,
        typer.Option(
            help="Output directory of the leaderboard's runs (patrol study leaderboard).",
            file_okay=False,
        ),
    ] = Path("results/leaderboard/runs"),
    out: Annotated[Path, typer.Option("--out", "-o", help="Where LEARNERS.md goes.")] = Path(
        "results/leaderboard"
    ),
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    report_only: ReportOnlyOpt = False,
    wall: WallOpt = None,
) -> None:
    """BBLA, GBLA and the beyond presets trained per map, placed on the board -> LEARNERS.md."""
    from patrol_cli.experiment.spec import load_spec
    from patrol_cli.studies import leaderboard_learners
    from patrol_cli.studies.committed import run_committed

    t0 = time.perf_counter()
    _check_wall(report_only, wall, workers)
    _check_runs(report_only, runs)
    if not report_only:
        _prepare([load_spec(spec).output_dir()], workers, resume, force)
        runs = run_committed(spec, workers, resume)
    runs = runs or load_spec(spec).output_dir()
    path = leaderboard_learners.write_learners(runs, board, out, _wall(report_only, wall, t0))
    typer.echo(f"learners -> {path}")


def rankings_cmd(
    spec: Annotated[Path, typer.Option(help="The leaderboard's spec.", dir_okay=False)] = Path(
        "configs/leaderboard.yaml"
    ),
    board: Annotated[
        Path,
        typer.Option(
            help="The ideal world's board: the runs of patrol study leaderboard.", file_okay=False
        ),
    ] = Path("results/leaderboard/runs"),
    runs: Annotated[
        Path,
        typer.Option(
            help="Where each world's board runs (one directory per world).", file_okay=False
        ),
    ] = Path("results/rankings"),
    worlds: Annotated[
        str,
        typer.Option(
            help="Comma-separated worlds of the ablation to run and report (default all)."
        ),
    ] = "",
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Where RANKINGS.md and robots/ go.")
    ] = Path("results/leaderboard"),
    notes: Annotated[
        Path, typer.Option(help="Markdown appended as 'What the numbers say'.")
    ] = Path("docs/rankings-notes.md"),
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    report_only: ReportOnlyOpt = False,
    wall: WallOpt = None,
) -> None:
    """The leaderboard in each world, the published rankings judged -> OUTPUT/RANKINGS.md."""
    from patrol_cli.errors import did_you_mean
    from patrol_cli.experiment.spec import load_spec
    from patrol_cli.studies import leaderboard, rankings
    from patrol_cli.studies.committed import run_spec

    t0 = time.perf_counter()
    _check_wall(report_only, wall, workers)
    known = [n for n, _, _ in rankings.WORLDS]
    chosen = [w.strip() for w in worlds.split(",") if w.strip()] or known
    for w in chosen:
        if w not in known:
            raise PatrolError(f"--worlds: unknown world {w!r}{did_you_mean(w, known)}")
    base = load_spec(spec)
    specs = {
        name: rankings.world_spec(base, name, world, runs)
        for name, world, _ in rankings.WORLDS
        if name in chosen and (world is not None or name == "readings")
    }
    if not report_only:
        _prepare([s.output_dir() for s in specs.values()], workers, resume, force)
        for name, s in specs.items():
            typer.echo(f"world {name}: {s.output_dir()}")
            run_spec(s, f"{spec} (world {name})", s.output_dir(), workers, resume)
        typer.echo(f"platoons: the follow share -> {runs / 'following.csv'}")
        rankings.measure_following(runs / "following.csv")
    boards = {name: board if name == "ideal" else specs[name].output_dir() for name in chosen}
    path = rankings.write_rankings(
        boards, out, _wall(report_only, wall, t0), following=runs / "following.csv", notes=notes
    )
    typer.echo(f"rankings -> {path}")
    if "robots" in specs:
        robots = leaderboard.write_leaderboard(
            specs["robots"].output_dir(), out / "robots", made_by="make rankings"
        )
        typer.echo(f"leaderboard in world robots -> {robots}")


def peer_cmd(
    m2bench: Annotated[
        Path,
        typer.Option(
            help="A checkout of M2Bench (github.com/SpikeW726/M2Bench): its graphs/mapB.json "
            "and evaluators/results/mapB.",
            file_okay=False,
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Where PEER.md goes.")] = Path(
        "results/peer"
    ),
    commit: Annotated[
        str, typer.Option(help="The checkout's commit, to name it (default: its git HEAD).")
    ] = "",
    workers: WorkersOpt = WORKERS,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    report_only: ReportOnlyOpt = False,
    wall: WallOpt = None,
) -> None:
    """M2Bench's heuristics on its Map B, its numbers beside ours -> OUTPUT/PEER.md."""
    import subprocess

    from patrol_cli.studies import peer
    from patrol_cli.studies.committed import run_spec

    t0 = time.perf_counter()
    _check_wall(report_only, wall, workers)
    if not m2bench.is_dir():
        raise PatrolError(f"--m2bench: {m2bench} is not a directory")
    runs = out / "runs"
    peer.read_theirs(m2bench)  # its curves first: a wrong checkout stops before any run
    if not report_only:
        _prepare([runs], workers, resume, force)
        run_spec(peer.spec(m2bench, runs), "M2Bench's Map B world", runs, workers, resume)
    git = subprocess.run(
        ["git", "-C", str(m2bench), "rev-parse", "--short", "HEAD"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    commit = commit or (git.stdout.strip() if git.returncode == 0 else "")
    path = peer.write_peer(runs, m2bench, out, commit, _wall(report_only, wall, t0))
    typer.echo(f"peer -> {path}")


def neural_cmd(
    policy: Annotated[
        Path | None,
        typer.Option(
            help="The gnn policy to evaluate (default: the committed one).", dir_okay=False
        ),
    ] = None,
    train: Annotated[
        Path | None,
        typer.Option(
            help="The training's directory (curve.csv, policy.pt); default: the two stages, "
            "results/neural/train and results/neural/train-in-turn.",
            file_okay=False,
        ),
    ] = None,
    learners: Annotated[
        Path,
        typer.Option(help="The learners' board runs (gbla[preset=beyond2]).", file_okay=False),
    ] = Path("results/leaderboard/learners"),
    boards: Annotated[
        Path,
        typer.Option(
            help="The folder the leaderboards ran in (their runs under results/).", file_okay=False
        ),
    ] = Path("."),
    out: Annotated[Path, typer.Option("--out", "-o", help="Where NEURAL.md goes.")] = Path(
        "results/neural"
    ),
    batch: Annotated[
        int, typer.Option(min=1, help="Runs played side by side, their decisions batched.")
    ] = 25,
    resume: ResumeOpt = False,
    force: ForceOpt = False,
    report_only: ReportOnlyOpt = False,
    wall: WallOpt = None,
) -> None:
    """Gnn (trained on generated maps) on Maps A and B in both worlds -> OUTPUT/NEURAL.md."""
    from patrol_cli.experiment.spec import load_spec
    from patrol_cli.strategies.neural import DEFAULT_POLICY
    from patrol_cli.strategies.neural import batched as shared
    from patrol_cli.studies import neural
    from patrol_cli.studies.committed import run_spec

    t0 = time.perf_counter()
    _check_wall(report_only, wall, 1)
    specs = {w: load_spec(p) for w, p in neural.SPECS.items()}
    runs = {w: s.output_dir() for w, s in specs.items()}
    arms = {label: {w: load_spec(p) for w, p in by_world.items()}
            for label, by_world in neural.ARM_SPECS.items()}  # fmt: skip
    arm_runs = {label: {w: s.output_dir() for w, s in by_world.items()}
                for label, by_world in arms.items()}  # fmt: skip
    attrition = load_spec(neural.ATTRITION_SPEC)
    stats = None
    if not report_only:
        every = [*runs.values(), *(d for by in arm_runs.values() for d in by.values()),
                 attrition.output_dir()]  # fmt: skip
        _prepare(every, 1, resume, force)
        passes = decisions = seconds = 0.0
        jobs = [(neural.SPECS[w], s, runs[w]) for w, s in specs.items()]
        jobs += [(neural.ARM_SPECS[label][w], s, arm_runs[label][w])
                 for label, by in arms.items() for w, s in by.items()]  # fmt: skip
        jobs.append((neural.ATTRITION_SPEC, attrition, attrition.output_dir()))
        for source, spec, into in jobs:
            data = spec.model_dump(exclude_none=True)
            if policy is not None:
                data["strategies"] = [
                    {**s, "policy": str(policy)} if s["name"] == "gnn" else s
                    for s in data["strategies"]
                ]
            t1 = time.perf_counter()
            shared.STATS.clear()
            run_spec(data, source, into, 1, resume, batch=batch)
            seconds += time.perf_counter() - t1
            passes += shared.STATS.get("passes", 0)
            decisions += shared.STATS.get("decisions", 0)
        stats = {"passes": passes, "decisions": decisions, "seconds": seconds}
    board_dirs = {w: boards / p for w, p in neural.BOARDS.items()}
    train_dirs = {label: Path(d) for label, d in neural.TRAIN_DIRS.items()}
    if train is not None:
        train_dirs = {"given": train}
    stages = {label: d / "policy.pt" for label, d in train_dirs.items()}
    if policy is not None:
        stages = {"given": policy}
    ablations = {label: Path(d) for label, d in neural.ABLATIONS.items()}
    path = neural.write_neural(runs, train_dirs, policy or DEFAULT_POLICY, out, learners,
                               board_dirs, stats, _wall(report_only, wall, t0),
                               arm_runs=arm_runs, stages=stages,
                               attrition=attrition.output_dir(), ablations=ablations)  # fmt: skip
    typer.echo(f"neural -> {path}")
