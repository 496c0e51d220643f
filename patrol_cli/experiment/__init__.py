"""Experiments: a spec, its runs, and executing them.

A spec (:mod:`.spec`) expands into run tasks; preflight checks them before anything
is written; each task trains (learners) and evaluates in its own run directory, in
this process or in a pool of workers. Records come back as plain dicts for
:mod:`patrol_cli.reporting`.
"""
