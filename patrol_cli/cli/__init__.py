"""The ``patrol`` command line: it only parses, loads and calls.

One module per command group, each importing only the library below it; this module
assembles them into one typer app (and is the only one that knows them all):

- :mod:`.run`: ``eval``, ``run`` (a spec's sweep); :mod:`.train`: ``train`` (its learners)
- :mod:`.report`: ``plot``, ``report``; :mod:`.compare`: ``compare``
- :mod:`.maps`: ``maps list/show/import``; :mod:`.spec`: ``spec schema/example``
- :mod:`.strategies`: ``strategies``, ``check-strategy``
- :mod:`.animate`: ``animate``; :mod:`.study`: ``study readings/dynamics/beyond/leaderboard/
  leaderboard-learners/rankings/peer``
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import Annotated, Any

import typer

from patrol_cli.cli.animate import animate_cmd
from patrol_cli.cli.compare import compare_cmd
from patrol_cli.cli.maps import maps_app
from patrol_cli.cli.plan import plan_cmd
from patrol_cli.cli.report import plot_cmd, report_cmd
from patrol_cli.cli.run import eval_cmd, run_cmd
from patrol_cli.cli.spec import spec_app
from patrol_cli.cli.strategies import check_strategy_cmd, strategies_cmd
from patrol_cli.cli.study import (
    beyond_cmd,
    dynamics_cmd,
    leaderboard_cmd,
    leaderboard_learners_cmd,
    neural_cmd,
    peer_cmd,
    rankings_cmd,
    readings_cmd,
    study_app,
)
from patrol_cli.cli.train import train_cmd
from patrol_cli.errors import PatrolError
from patrol_cli.experiment.sweep import SweepInterrupted

app = typer.Typer(
    help="Multi-agent patrolling: reactive, coordinated and learning patrollers "
    "(Santana et al., AAMAS 2004).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version() -> str:
    """The installed distribution's version; the package's own when it is not installed."""
    from importlib import metadata

    import patrol_cli

    try:
        return metadata.version("patrol")
    except metadata.PackageNotFoundError:
        return patrol_cli.__version__


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"patrol {_version()}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_show_version,
            is_eager=True,
            help="Print the version and exit.",
        ),
    ] = False,
) -> None:
    """Multi-agent patrolling (Santana et al., AAMAS 2004)."""


def user_errors(fn: Callable) -> Callable:
    """Turn a PatrolError into one line on stderr and exit code 2; warnings into one line.

    Ctrl-C during a sweep keeps the finished runs and exits 130 with how to continue.
    """

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        def show(message, category, filename, lineno, file=None, line=None) -> None:
            typer.echo(f"warning: {message}", err=True)

        old = warnings.showwarning
        warnings.showwarning = show
        try:
            return fn(*args, **kwargs)
        except PatrolError as e:
            typer.echo(f"error: {e}", err=True)
            raise typer.Exit(2) from None
        except SweepInterrupted as e:
            typer.echo(f"{e}; continue with --resume", err=True)
            raise typer.Exit(130) from None
        finally:
            warnings.showwarning = old

    return wrapper


# The order of --help.
app.command("eval")(user_errors(eval_cmd))
app.command("run")(user_errors(run_cmd))
app.command("plan")(user_errors(plan_cmd))
app.command("plot")(user_errors(plot_cmd))
app.command("report")(user_errors(report_cmd))
app.add_typer(maps_app, name="maps", help="List, show and import maps.")
app.add_typer(spec_app, name="spec", help="The spec's JSON Schema and a starter spec.")
app.command("train")(user_errors(train_cmd))
app.command("animate")(user_errors(animate_cmd))
study_app.command("readings")(user_errors(readings_cmd))
study_app.command("dynamics")(user_errors(dynamics_cmd))
study_app.command("beyond")(user_errors(beyond_cmd))
study_app.command("leaderboard")(user_errors(leaderboard_cmd))
study_app.command("leaderboard-learners")(user_errors(leaderboard_learners_cmd))
study_app.command("rankings")(user_errors(rankings_cmd))
study_app.command("peer")(user_errors(peer_cmd))
study_app.command("neural")(user_errors(neural_cmd))
app.add_typer(
    study_app,
    name="study",
    help="The studies: readings, dynamics, beyond, the "
    "leaderboards; each runs its specs and writes its report.",
)
app.command("strategies")(user_errors(strategies_cmd))
app.command("check-strategy")(user_errors(check_strategy_cmd))
app.command("compare")(user_errors(compare_cmd))


def main() -> None:
    """Console-script entry point."""
    app()
