"""Figures of the exoskeleton (paper Figs. 8-11 style, plus errors, currents, landscape).

Drawn on the Agg canvas directly (no pyplot state), so they work headless. Every function saves
a PNG and returns its path.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pidgym.viz.common import save_figure

JOINTS = ("shoulder", "elbow")


def plot_angles(
    t: np.ndarray,
    q_h: np.ndarray,
    q_m: Mapping[str, np.ndarray],
    joint: int,
    title: str,
    path: str | os.PathLike[str],
) -> Path:
    """Human vs robot angle of one joint (rad) for several controllers (``q_m[label] (n_t, 2)``)."""
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.add_subplot()
    ax.plot(t, q_h[:, joint], "k-", lw=2.2, label="human angle")
    for label, q in q_m.items():
        ax.plot(t, q[:, joint], lw=1.2, label=f"robot angle ({label})")
    ax.set(xlabel="t (s)", ylabel=f"{JOINTS[joint]} angle (rad)", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path, dpi=120)


def plot_errors(
    t: np.ndarray,
    q_h: np.ndarray,
    q_m: Mapping[str, np.ndarray],
    title: str,
    path: str | os.PathLike[str],
) -> Path:
    """Tracking errors ``q_M - q_H`` (rad) of both joints for several controllers."""
    fig = Figure(figsize=(7.5, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    for j, ax in enumerate(axes):
        for label, q in q_m.items():
            ax.plot(t, q[:, j] - q_h[:, j], lw=1.1, label=label)
        ax.set(ylabel=f"{JOINTS[j]} error (rad)")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    axes[0].legend(fontsize=8)
    return save_figure(fig, path, dpi=120)


def plot_currents(
    t: np.ndarray,
    currents: Mapping[str, np.ndarray],
    title: str,
    path: str | os.PathLike[str],
) -> Path:
    """Motor currents (A) of both joints for several controllers (``currents[label] (n_t, 2)``)."""
    fig = Figure(figsize=(7.5, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    for j, ax in enumerate(axes):
        for label, i in currents.items():
            ax.plot(t, i[:, j], lw=1.1, label=label)
        ax.set(ylabel=f"{JOINTS[j]} current (A)")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    axes[0].legend(fontsize=8)
    return save_figure(fig, path, dpi=120)


def plot_landscape(
    costs: np.ndarray,
    diverged: np.ndarray,
    labels: Mapping[str, float],
    title: str,
    path: str | os.PathLike[str],
    grid_2d: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Path:
    """Sorted-cost profile of a gain grid with reference lines, plus an optional 2-D slice.

    ``costs`` (n,) eq. (33) values, ``diverged`` (n,) bool, ``labels`` name -> cost of
    reference gain sets (drawn as horizontal lines). ``grid_2d = (x, y, z)`` draws
    ``log10 z`` over the ``(x, y)`` grid (e.g. Kp x Kd of both joints).
    """
    fig = Figure(figsize=(12, 4.8) if grid_2d is not None else (7, 4.8))
    ax = fig.add_subplot(1, 2 if grid_2d is not None else 1, 1)
    ok = np.sort(costs[~diverged])
    ax.semilogy(
        np.arange(ok.size),
        ok,
        "b.",
        ms=2,
        label=f"grid ({ok.size} converged, {int(diverged.sum())} diverged)",
    )
    for k, (name, value) in enumerate(labels.items()):
        ax.axhline(value, color=f"C{k + 1}", ls="--", label=f"{name}: {value:.3g}")
    ax.set(xlabel="grid point (sorted by cost)", ylabel="eq. (33) cost (rad²)", title=title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if grid_2d is not None:
        x, y, z = grid_2d
        ax2 = fig.add_subplot(1, 2, 2)
        m = ax2.pcolormesh(np.arange(x.size), np.arange(y.size), np.log10(z), shading="nearest")
        ax2.set_xticks(np.arange(x.size), [f"{v:.3g}" for v in x])
        ax2.set_yticks(np.arange(y.size), [f"{v:.3g}" for v in y])
        ax2.set(
            xlabel="Kp, both joints (A/(N·m))",
            ylabel="Kd, both joints (A·s/(N·m))",
            title="best cost over the other gains (log10 rad²)",
        )
        fig.colorbar(m, ax=ax2)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"]


def plot_best_responses(res, labels: list[str], title: str, path: str | os.PathLike[str]) -> Path:
    """Both joints' angles (rad) of several gain sets (rows of ``res``) against the human's."""
    fig = Figure(figsize=(10, 6))
    axes = fig.subplots(2, 1, sharex=True)
    for j, name in enumerate(("shoulder", "elbow")):
        ax = axes[j]
        ax.plot(res.t, res.q_h[0, :, j], "k--", lw=1.2, label="human q_H")
        for i, lab in enumerate(labels):
            ax.plot(res.t, res.q_m[i, :, j], lw=0.9, color=_COLORS[i % len(_COLORS)], label=lab)
        ax.set_ylabel(f"{name} angle (rad)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(title)
    return save_figure(fig, Path(path))
