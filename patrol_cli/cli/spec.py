"""``patrol spec schema`` and ``patrol spec example``; they only call and write."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

spec_app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)

OutOpt = Annotated[
    Path | None, typer.Option("--out", "-o", dir_okay=False, help="Write here instead of printing.")
]


def _emit(text: str, out: Path | None) -> None:
    if out is None:
        typer.echo(text, nl=False)
        return
    from patrol_cli import atomic

    atomic.write_text(out, text)
    typer.echo(f"-> {out}", err=True)


@spec_app.command("schema")
def schema_cmd(out: OutOpt = None) -> None:
    """The JSON Schema of a spec, for editors that validate YAML as you type.

    With the YAML language server (VS Code's YAML extension, and others), put
    `# yaml-language-server: $schema=spec.schema.json` on a spec's first line.
    Built-in and installed strategies' parameters are checked; strategies named by
    import path accept any parameters until `patrol eval` loads them.
    """
    import json

    from patrol_cli.experiment.schema import json_schema

    _emit(json.dumps(json_schema(), indent=2) + "\n", out)


@spec_app.command("example")
def example_cmd(out: OutOpt = None) -> None:
    """A commented starter spec: `patrol spec example -o spec.yaml && patrol eval spec.yaml`."""
    from patrol_cli.experiment.schema import example

    _emit(example(), out)
