"""Deprecated alias of :mod:`patrol_cli.sim.strategy`, where the strategy contract lives.

Plugins may import ``Setup``, ``Strategy``, ``NoParams``, ``Change`` and ``keep_state``
from :mod:`patrol_cli.strategies` (or from :mod:`patrol_cli.sim.strategy`).
"""

from __future__ import annotations

import warnings

from patrol_cli.sim.strategy import Change, NoParams, Setup, Strategy, keep_state

warnings.warn(
    "patrol_cli.strategies.base is deprecated: import from patrol_cli.strategies "
    "(or patrol_cli.sim.strategy)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = ["Change", "NoParams", "Setup", "Strategy", "keep_state"]
