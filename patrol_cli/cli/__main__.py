"""``python -m patrol_cli.cli``: the ``patrol`` command."""

from patrol_cli.cli import main

main()
