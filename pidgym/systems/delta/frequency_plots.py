"""Frequency-domain figures of the CTC + PID loop (paper Figs. 6-8), several controllers overlaid.

The figures use :class:`matplotlib.figure.Figure` with the Agg canvas directly (no pyplot, no
global backend switch), so they work headless and do not disturb a user's interactive session.

``controllers`` is either one :class:`~pidgym.controllers.pid.PIDGains` (one controller:
scalar gains, or identical per-joint gains), a mapping ``{label: PIDGains}``, or a sequence
of ``(label, PIDGains)`` pairs.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from pidgym.controllers.pid import PIDGains
from pidgym.errors import ConfigError
from pidgym.systems.delta.monje import MonjeSpec, loop_response, monje_evaluate
from pidgym.systems.delta.monje_reference import _scalar_gains
from pidgym.viz.common import save_figure as _save

__all__ = ["plot_frequency_figures", "plot_loop_bode", "plot_sensitivity"]

Controllers = PIDGains | Mapping[str, PIDGains] | Sequence[tuple[str, PIDGains]]


def _normalise(controllers: Controllers) -> list[tuple[str, tuple[float, float, float, float]]]:
    if isinstance(controllers, PIDGains):
        items: list[tuple[str, PIDGains]] = [("controller", controllers)]
    elif isinstance(controllers, Mapping):
        items = list(controllers.items())
    else:
        items = list(controllers)
    if not items:
        raise ConfigError("no controllers to plot")
    out = []
    for label, g in items:
        if not isinstance(g, PIDGains):
            raise ConfigError(f"controller {label!r} must be a PIDGains, got {type(g).__name__}")
        kp, ki, kd, tf = _scalar_gains(g)
        ti = kp / ki if ki > 0 else math.inf
        out.append((str(label), (kp, ti, kd / kp, tf)))
    return out


def _omega(spec: MonjeSpec, omega: np.ndarray | None) -> np.ndarray:
    return np.logspace(-1, 4, 1500) if omega is None else np.asarray(omega, dtype=float)


def plot_loop_bode(
    controllers: Controllers,
    path: str | os.PathLike[str],
    spec: MonjeSpec | None = None,
    omega: np.ndarray | None = None,
    title: str | None = "Open loop L(s) = C(s)/s²",
) -> Path:
    """Bode diagram of ``L(jω)`` with PM and ω_cg annotated (paper Fig. 6); saves a PNG.

    Parameters
    ----------
    controllers
        One or several controllers (see the module docstring).
    path : path-like
        Output PNG.
    spec : MonjeSpec, optional
        Draws the crossover band (b) and the -180° + φ_m line (a).
    omega : array, optional
        Frequencies (rad/s); default 0.1 … 1e4 log-spaced.
    title : str, optional
        Figure title.
    """
    spec = MonjeSpec() if spec is None else spec
    w = _omega(spec, omega)
    fig = Figure(figsize=(8, 6.5))
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    lo, hi = spec.crossover_band
    for ax in (ax_m, ax_p):
        ax.axvspan(lo, hi, color="0.92", zorder=0, label=None)
        ax.grid(True, which="both", alpha=0.3)
    ax_m.axhline(0.0, color="0.4", lw=0.8)
    ax_p.axhline(-180.0, color="0.4", lw=0.8)
    ax_p.axhline(-180.0 + spec.phase_margin_deg, color="tab:red", lw=0.8, ls=":")
    for i, (label, (kp, ti, td, tf)) in enumerate(_normalise(controllers)):
        color = f"C{i}"
        L = loop_response(kp, ti, td, tf, w)[0]
        r = 0.0 if math.isinf(ti) else 1.0 / ti
        phase = np.degrees(-1.5 * np.pi + np.arctan2(w, r - td * w * w) - np.arctan(tf * w))
        res = monje_evaluate([kp], [ti], [td], [tf], spec=spec)
        pm, wc = float(res.phase_margin_deg[0]), float(res.crossover_rad_s[0])
        text = f"{label}: PM = {pm:.1f}° at ω_cg = {wc:.1f} rad/s"
        ax_m.semilogx(w, 20 * np.log10(np.abs(L)), color=color, label=text)
        ax_p.semilogx(w, phase, color=color)
        ax_m.axvline(wc, color=color, lw=0.8, ls="--")
        ax_p.axvline(wc, color=color, lw=0.8, ls="--")
        ax_p.annotate(
            "",
            xy=(wc, -180.0 + pm),
            xytext=(wc, -180.0),
            arrowprops={"arrowstyle": "<->", "color": color},
        )
        ax_p.plot([wc], [-180.0 + pm], "o", color=color, ms=4)
    ax_m.set_ylabel("|L(jω)| (dB)")
    ax_p.set_ylabel("arg L(jω) (deg)")
    ax_p.set_xlabel("ω (rad/s)")
    ax_m.legend(loc="upper right", fontsize=8)
    ax_p.text(
        lo * 1.05,
        0.97,
        "ω_cg band (b)",
        fontsize=7,
        color="0.3",
        va="top",
        transform=ax_p.get_xaxis_transform(),
    )
    if title:
        ax_m.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_sensitivity(
    controllers: Controllers,
    path: str | os.PathLike[str],
    which: str = "T",
    spec: MonjeSpec | None = None,
    omega: np.ndarray | None = None,
    title: str | None = None,
) -> Path:
    """|T(jω)| (``which="T"``, paper Fig. 7) or |S(jω)| (``"S"``, Fig. 8) with the spec line.

    The specification is drawn as a horizontal line at M_t for ω ≥ ω_t (or M_s for ω ≤ ω_s),
    and every controller's value at ω_t (ω_s) is annotated in the legend.
    """
    spec = MonjeSpec() if spec is None else spec
    if which not in ("T", "S"):
        raise ConfigError(f"which must be 'T' or 'S', got {which!r}")
    w = _omega(spec, omega)
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    ax.grid(True, which="both", alpha=0.3)
    if which == "T":
        w_spec, m_spec = spec.omega_t, spec.mt_db
        ax.plot([w_spec, w[-1]], [m_spec, m_spec], color="tab:red", lw=1.5, label="spec (d)")
    else:
        w_spec, m_spec = spec.omega_s, spec.ms_db
        ax.plot([w[0], w_spec], [m_spec, m_spec], color="tab:red", lw=1.5, label="spec (e)")
    ax.axvline(w_spec, color="tab:red", lw=0.8, ls=":")
    for i, (label, (kp, ti, td, tf)) in enumerate(_normalise(controllers)):
        L = loop_response(kp, ti, td, tf, np.append(w, w_spec))[0]
        y = 1.0 / (1.0 + L) if which == "S" else L / (1.0 + L)
        db = 20 * np.log10(np.abs(y))
        ax.semilogx(
            w, db[:-1], color=f"C{i}", label=f"{label}: |{which}(j{w_spec:g})| = {db[-1]:.1f} dB"
        )
        ax.plot([w_spec], [db[-1]], "o", color=f"C{i}", ms=4)
    name = "complementary sensitivity T" if which == "T" else "sensitivity S"
    ax.set_xlabel("ω (rad/s)")
    ax.set_ylabel(f"|{which}(jω)| (dB)")
    ax.set_title(title or f"{name[0].upper()}{name[1:]}")
    ax.legend(fontsize=8, loc="lower left" if which == "T" else "lower right")
    fig.tight_layout()
    return _save(fig, path)


def plot_frequency_figures(
    controllers: Controllers,
    out_dir: str | os.PathLike[str],
    spec: MonjeSpec | None = None,
    prefix: str = "",
    **kwargs: Any,
) -> dict[str, Path]:
    """Save the three figures of paper Figs. 6-8 into ``out_dir``.

    Returns ``{"bode": …/<prefix>fig6_bode.png, "T": …fig7_T.png, "S": …fig8_S.png}``.
    """
    out = Path(out_dir)
    return {
        "bode": plot_loop_bode(controllers, out / f"{prefix}fig6_bode.png", spec, **kwargs),
        "T": plot_sensitivity(controllers, out / f"{prefix}fig7_T.png", "T", spec, **kwargs),
        "S": plot_sensitivity(controllers, out / f"{prefix}fig8_S.png", "S", spec, **kwargs),
    }
