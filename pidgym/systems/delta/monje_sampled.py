"""Margins of the sampled-data loop at the control period (:func:`sampled_margins`).

The double integrator behind a zero-order hold, discretised exactly, closed with the very
discrete controller realisation the simulation runs (``_sampled_loop``), and every gain and
phase crossover bracketed on a log grid up to the Nyquist frequency and bisected
(``_bisect_roots``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pidgym.controllers.pid import DEFAULT_METHOD, PIDGains, discretize
from pidgym.errors import ConfigError
from pidgym.systems.delta.monje_reference import _scalar_gains

__all__ = ["sampled_margins"]


def _sampled_loop(
    gains: PIDGains, ts: float, method: str, delay_samples: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The sampled-data loop ``L(z) = z^-d G(z) C(z)``: controller ``(ad, bd, cd, dd)`` (the
    simulation's realisation), ``G(z) = ts² (z + 1)/(2 (z - 1)²)`` (the exact ZOH of 1/s²)
    and the closed-loop (``e = -y``) state matrix ``(n, n)`` over ``[x_c, x_p, x_delay]``."""
    kp, ki, kd, tf = _scalar_gains(gains)
    g1 = PIDGains.parallel(kp, ki, kd, tf)
    ad, bd, cd, dd = (np.asarray(a, dtype=float) for a in discretize(g1, ts, method).state_space())
    ap = np.array([[1.0, ts], [0.0, 1.0]])  # ZOH of the double integrator
    bp = np.array([[0.5 * ts * ts], [ts]])
    cp = np.array([[1.0, 0.0]])
    nc, d = ad.shape[0], int(delay_samples)
    n = nc + 2 + d
    A = np.zeros((n, n))
    # the error fed back: e = -y (d = 0) or -(output of the delay chain)
    ce = np.zeros((1, n))
    if d:
        ce[0, nc + 2 + d - 1] = -1.0
        A[nc + 2, nc : nc + 2] = cp[0]  # delay chain input: y
        for i in range(1, d):
            A[nc + 2 + i, nc + 2 + i - 1] = 1.0
    else:
        ce[0, nc : nc + 2] = -cp[0]
    A[:nc, :nc] = ad
    A[:nc] += bd @ ce
    A[nc : nc + 2, :nc] = bp @ cd
    A[nc : nc + 2, nc : nc + 2] = ap
    A[nc : nc + 2] += bp @ (dd @ ce)
    return ad, bd, cd, dd, A


def _bisect_roots(fun: Any, om: np.ndarray, f: np.ndarray, skip_jumps: bool = False) -> list[float]:
    """Roots of ``fun`` (vectorised, ``(m,) -> (m,)``) in every grid interval of ``om`` where
    the sampled ``f`` changes sign (with ``skip_jumps``: not across a ±π wrap of an angle),
    all brackets bisected together in ``ln ω`` until they are below 1e-15 relative (at most
    60 halvings of the 1/4000-decade grid step); returns the bracket midpoints, sorted."""
    i = np.nonzero(np.diff(np.sign(f)) != 0)[0]
    if skip_jumps:
        i = i[np.abs(np.diff(f))[i] < np.pi]
    if i.size == 0:
        return []
    lo, hi = np.log(om[i]), np.log(om[i + 1])
    slo = np.sign(f[i])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        same = np.sign(fun(np.exp(mid))) == slo
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
        if np.all(hi - lo <= 1e-15 * np.maximum(np.abs(lo), 1.0)):
            break
    return [float(w) for w in np.exp(0.5 * (lo + hi))]


def sampled_margins(
    gains: PIDGains, ts: float = 1e-3, method: str = DEFAULT_METHOD, delay_samples: int = 0
) -> dict[str, Any]:
    """Margins of the sampled-data loop at the control period (discrete time).

    The plant ``1/s²`` behind a zero-order hold is discretised exactly
    (``G(z) = ts² (z + 1)/(2 (z - 1)²)``, what python-control ``c2d(..., "zoh")`` gives);
    the controller is the very discrete realisation the simulation runs
    (:func:`pidgym.controllers.pid.discretize` with ``method``), so the figures describe the
    loop as simulated: error sampled at ``t_k``, control computed and applied at ``t_k``
    (``delay_samples`` adds whole samples of computational delay ``z^-d``). Crossings are
    bracketed on a 4,000-point log grid up to the Nyquist frequency and bisected to 1e-15
    (all brackets at once, no scipy import); the closed-loop poles are the eigenvalues of the loop's
    state matrix. tests/test_frequency.py checks every figure against python-control
    (``ss``, ``c2d``, ``feedback``, ``poles``).

    Returns
    -------
    dict
        ``phase_margin_deg``, ``crossover_rad_s``, ``gain_margin_db`` (closest to 0 dB, as
        python-control chooses; negative = lower gain margin), ``phase_crossover_rad_s``,
        ``stable`` (closed-loop poles inside the unit circle), ``closed_loop_poles``
        (z-plane), ``ts``, ``method``, ``delay_samples``.
    """
    if delay_samples < 0 or int(delay_samples) != delay_samples:
        raise ConfigError(f"delay_samples must be a non-negative integer, got {delay_samples}")
    ad, bd, cd, dd, A = _sampled_loop(gains, ts, method, int(delay_samples))
    d = int(delay_samples)
    a0, a1, a2 = ad[0, 0], ad[1, 0], ad[1, 1]
    b0, b1, c0, c1, d0 = bd[0, 0], bd[1, 0], cd[0, 0], cd[0, 1], dd[0, 0]
    assert ad[0, 1] == 0.0  # the lower-triangular realisation of discretize()

    def resp(w):
        z = np.exp(1j * np.asarray(w, dtype=float) * ts)
        # C(z) = cd (zI - ad)^-1 bd + dd with ad lower triangular
        x0 = b0 / (z - a0)
        x1 = (b1 + a1 * x0) / (z - a2)
        g = 0.5 * ts * ts * (z + 1.0) / ((z - 1.0) * (z - 1.0))
        return np.atleast_1d(g * (c0 * x0 + c1 * x1 + d0) * z ** (-d))

    w_nyq = math.pi / ts
    om = np.logspace(-3, math.log10(w_nyq * (1 - 1e-9)), 4000)
    Lw = resp(om)

    def lmag(w):
        return np.log(np.abs(resp(w)))

    wcs = _bisect_roots(lmag, om, np.log(np.abs(Lw)))
    pms = [float(np.remainder(np.angle(resp(w)[0], deg=True), 360.0) - 180.0) for w in wcs]
    if wcs:
        k = int(np.argmin(np.abs(pms)))
        pm_c, wc_c = pms[k], float(wcs[k])
    else:
        pm_c, wc_c = math.inf, math.nan

    def arg_neg(w):
        return np.angle(-resp(w))

    a = np.angle(-Lw)
    w180 = _bisect_roots(arg_neg, om, a, skip_jumps=True)
    gdb = [float(-20 * np.log10(np.abs(resp(w)[0]))) for w in w180]
    if gdb:
        k = int(np.argmin(np.abs(gdb)))
        gm_db, w180_c = gdb[k], float(w180[k])
    else:
        gm_db, w180_c = math.inf, 0.0
    poles = np.linalg.eigvals(A)
    return {
        "phase_margin_deg": pm_c,
        "crossover_rad_s": wc_c,
        "gain_margin_db": gm_db,
        "phase_crossover_rad_s": w180_c,
        "stable": bool(np.all(np.abs(poles) < 1.0)),
        "closed_loop_poles": poles,
        "ts": float(ts),
        "method": method,
        "delay_samples": int(delay_samples),
    }
