"""Studies: experiments of several specs with a report of their own (``patrol study``).

Each study runs its specs through :func:`patrol_cli.experiment.sweep.sweep` and turns
the records into a Markdown report with :mod:`patrol_cli.reporting`.
"""
