"""Time responses of user loops (output and control signal of several gain sets)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from pidgym.viz.common import save_figure


def plot_loop_responses(
    series: dict[str, Any], labels: list[str], title: str, path: str | os.PathLike[str]
) -> Path:
    """``series = {"t" (N+1,), "y" (n, N+1), "u" (n, N+1)}`` of one test, one line per gain set."""
    fig = Figure(figsize=(9, 5.5))
    ax_y, ax_u = fig.subplots(2, 1, sharex=True)
    for i, lab in enumerate(labels):
        ax_y.plot(series["t"], series["y"][i], lw=1.0, label=lab)
        ax_u.plot(series["t"], series["u"][i], lw=1.0, label=lab)
    ax_y.set_ylabel("output y")
    ax_u.set_ylabel("control u")
    ax_u.set_xlabel("t (s)")
    for ax in (ax_y, ax_u):
        ax.grid(True, alpha=0.3)
    ax_y.legend(fontsize=7)
    ax_y.set_title(title)
    return save_figure(fig, Path(path))
