"""``python -m patrol_cli.cli``: the ``patrol`` command."""

from patrol_cli.cli import main

if __name__ == "__main__":  # importing the module (e.g. walking the package) runs nothing
    main()
