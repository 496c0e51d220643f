"""The ``timeline`` plot (issue #13): windowed idleness over time, one line per arm.

Takes a DataFrame of ``series.csv`` rows (``arm``, ``seed``, ``cycle`` and a value
column) and returns a Figure: the median over seeds per window, the interquartile
range as a band, every event as a vertical line. Writing the file is the caller's.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd


def timeline(df: pd.DataFrame, value: str = "average_idleness",
             events: Sequence[tuple[int, str]] = (), title: str = "",
             arms: Sequence[str] | None = None):
    """Median over seeds of ``value`` per window, IQR band, events as dashed lines.

    Args:
        df: Rows with ``arm``, ``seed``, ``cycle`` (end of the window) and ``value``.
        value: The column to draw.
        events: ``(cycle, label)`` of each event.
        title: The axes' title.
        arms: The arms in legend order (default: as they appear).

    Returns:
        The matplotlib Figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.8))
    order = list(arms) if arms is not None else list(dict.fromkeys(df["arm"]))
    for arm in order:
        part = df[df["arm"] == arm]
        if part.empty:
            continue
        q = part.groupby("cycle")[value].quantile([0.25, 0.5, 0.75]).unstack()
        (line,) = ax.plot(q.index, q[0.5], label=arm, linewidth=1.2)
        ax.fill_between(q.index, q[0.25], q[0.75], color=line.get_color(), alpha=0.2,
                        linewidth=0)
    for cycle, label in events:
        ax.axvline(cycle, color="0.3", linestyle="--", linewidth=0.9)
        ax.annotate(label, (cycle, 1.0), xycoords=("data", "axes fraction"), rotation=90,
                    va="top", ha="right", fontsize=7, color="0.3")
    ax.set_xlabel("cycle of the evaluation (window end)")
    ax.set_ylabel(value.replace("_", " "))
    ax.set_title(title)
    ax.legend(fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
