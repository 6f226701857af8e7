"""Time-domain figures of the Delta robot (paper Figs. 9-14), several controllers overlaid.

Like :mod:`pidgym.systems.delta.frequency_plots`, figures are drawn on the Agg canvas directly (no
pyplot state), so they work headless.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pidgym.systems.delta.path import JointReference
from pidgym.viz.common import save_figure as _save

_AXES = ("x", "y", "z")


def plot_reference(
    ref: JointReference, out_dir: str | os.PathLike[str], prefix: str = ""
) -> dict[str, Path]:
    """Fig. 9 (x, y, z of the platform, m) and Fig. 10 (θd, deg) of the reference."""
    out = Path(out_dir)
    fig = Figure(figsize=(8, 4.5))
    ax = fig.add_subplot()
    for j, name in enumerate(_AXES):
        ax.plot(ref.t, ref.X[:, j], label=name)
    ax.set(xlabel="t (s)", ylabel="position (m)", title="Desired Cartesian trajectory (Fig. 9)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    p9 = _save(fig, out / f"{prefix}fig9_cartesian_reference.png")
    fig = Figure(figsize=(8, 4.5))
    ax = fig.add_subplot()
    for j in range(3):
        ax.plot(ref.t, np.rad2deg(ref.theta[:, j]), label=f"θ{j + 1}")
    ax.set(xlabel="t (s)", ylabel="joint angle (deg)", title="Desired joint trajectory (Fig. 10)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    p10 = _save(fig, out / f"{prefix}fig10_joint_reference.png")
    return {"cartesian_reference": p9, "joint_reference": p10}


def plot_tracking_errors(
    t: np.ndarray,
    errors: Mapping[str, np.ndarray],
    path: str | os.PathLike[str],
    *,
    kind: str,
    title: str,
) -> Path:
    """Per-axis tracking errors of several controllers, one subplot per axis.

    ``errors`` maps a label to a ``(T, 3)`` error array, in mm (``kind="cartesian"``) or deg
    (``kind="joint"``).
    """
    labels = _AXES if kind == "cartesian" else ("θ1", "θ2", "θ3")
    unit = "mm" if kind == "cartesian" else "deg"
    fig = Figure(figsize=(9, 7))
    axes = fig.subplots(3, 1, sharex=True)
    for name, err in errors.items():
        for j, ax in enumerate(axes):
            ax.plot(t, err[:, j], lw=0.8, label=name)
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"e_{labels[j]} ({unit})")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    return _save(fig, path)
