"""What a number was measured on: the CPU model, the cores, the Python.

Speeds differ by machine (the learners ran ~1.8x slower per decision on one 2-core
VM than on another while the reactive loop ran at the same rate), so every report
and benchmark names the CPU, not only the core count.
"""

from __future__ import annotations

import os
import platform
from functools import cache
from pathlib import Path


@cache
def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; elsewhere ``platform.processor()``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def describe() -> str:
    """One line for a report: ``2 cores, AMD EPYC (x86_64), Python 3.11.7``."""
    return (
        f"{os.cpu_count()} cores, {cpu_model()} ({platform.machine()}), "
        f"Python {platform.python_version()}"
    )


def memory_bytes() -> int | None:
    """The machine's physical memory in bytes (``sysconf``); None where it cannot be read."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover (not POSIX)
        return None
