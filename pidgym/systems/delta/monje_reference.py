"""The python-control reference path of the Monje figures (one controller at a time).

:func:`loop_transfer_function` (``L = C/s²`` as a ``TransferFunction``),
:func:`closed_loop_poles` and :func:`monje_evaluate_control`: the figures of
:func:`pidgym.systems.delta.monje.monje_evaluate` computed through python-control
(``stability_margins``, ``frequency_response``, ``feedback``/``poles``) and scipy quadrature,
which the test suite checks both population paths against. ``_scalar_gains`` reads one
controller out of a :class:`~pidgym.controllers.pid.PIDGains`.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from pidgym.controllers.pid import PIDGains
from pidgym.errors import ShapeError
from pidgym.systems.delta.monje_spec import (
    MonjeResult,
    MonjeSpec,
    _stability_violation,
    _violations,
)

__all__ = ["closed_loop_poles", "loop_transfer_function", "monje_evaluate_control"]


def _scalar_gains(gains: PIDGains) -> tuple[float, float, float, float]:
    """(kp, ki, kd, tf) as floats; gains must be scalar or identical in every entry."""
    out = []
    for name in ("kp", "ki", "kd", "tf"):
        a = getattr(gains, name)
        if a.size == 0 or not np.all(a == a.flat[0]):
            raise ShapeError(
                f"this function takes one controller; {name} has shape {a.shape} with differing "
                "entries (evaluate one entry at a time, e.g. PIDGains.parallel(g.kp[i, j], ...))"
            )
        out.append(float(a.flat[0]))
    return out[0], out[1], out[2], out[3]


def loop_transfer_function(gains: PIDGains) -> Any:
    """``L(s) = C(s)/s²`` as a python-control ``TransferFunction`` (one controller).

    ``(Kd s² + Kp s + Ki)/(Tf s⁴ + s³)``; without integral action (``ki = 0``) the common
    factor ``s`` is cancelled: ``(Kd s + Kp)/(Tf s³ + s²)``.
    """
    import control

    kp, ki, kd, tf = _scalar_gains(gains)
    if ki == 0.0:
        return control.tf([kd, kp], [tf, 1.0, 0.0, 0.0])
    return control.tf([kd, kp, ki], [tf, 1.0, 0.0, 0.0, 0.0])


def closed_loop_poles(gains: PIDGains) -> np.ndarray:
    """Poles of ``T = L/(1 + L)`` (python-control ``feedback`` + ``poles``), sorted by real part."""
    import control

    p = control.poles(control.feedback(loop_transfer_function(gains), 1))
    return p[np.argsort(p.real)]


def monje_evaluate_control(gains: PIDGains, spec: MonjeSpec | None = None) -> MonjeResult:
    """The Monje figures of one controller through python-control (reference path).

    Gain/phase crossovers and margins from ``control.stability_margins(returnall=True)``
    (polynomial method); |S|, |T| from ``control.frequency_response`` on a 20 000-point grid
    with ``scipy.optimize.minimize_scalar`` refinement of the maxima; J by adaptive
    quadrature (``scipy.integrate.quad``) of the wrapped phase difference; stability from the
    closed-loop poles. Same definitions as
    :func:`~pidgym.systems.delta.monje.monje_evaluate`; returns ``(1,)`` arrays.
    """
    import control
    from scipy import integrate, optimize

    spec = MonjeSpec() if spec is None else spec
    kp, ki, kd, tf = _scalar_gains(gains)
    L = loop_transfer_function(gains)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, w180, wc, _ws = control.stability_margins(L, returnall=True)
    gm, pm, w180, wc = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (gm, pm, w180, wc))
    keep = (wc >= spec.omega_min) & (wc <= spec.omega_max) & (wc > 0)
    pm, wc = pm[keep], wc[keep]
    found = wc.size > 0
    if found:
        k = int(np.argmin(np.abs(pm)))
        pm_c, wc_c = float(pm[k]), float(wc[k])
        dm = 0.0 if np.any(pm <= 0) else float(np.min(np.radians(pm) / wc))
    else:
        mag0 = abs(L(1j * spec.omega_min))
        wc_c = spec.omega_max if mag0 > 1 else spec.omega_min
        pm_c = float(np.remainder(np.angle(L(1j * wc_c), deg=True), 360.0) - 180.0)
        dm = 0.0
    keep = np.isfinite(gm) & (gm > 0) & (w180 > 0)
    gm_db_all, w180 = 20 * np.log10(gm[keep]), w180[keep]
    if gm_db_all.size:
        k = int(np.argmin(np.abs(gm_db_all)))
        gm_db, w180_c = float(gm_db_all[k]), float(w180[k])
        up = gm_db_all[gm_db_all > 0]
        lo = gm_db_all[gm_db_all < 0]
        gm_up = float(up.min()) if up.size else math.inf
        gm_lo = float(lo.max()) if lo.size else -math.inf
    else:
        gm_db, w180_c, gm_up, gm_lo = math.inf, 0.0, math.inf, -math.inf

    S = control.feedback(1, L)
    T = control.feedback(L, 1)

    def db(sys, om):
        return 20 * np.log10(np.abs(sys(1j * np.atleast_1d(om))))

    def sup(sys, lo_w, hi_w):
        om = np.logspace(math.log10(lo_w), math.log10(hi_w), 20000)
        y = 20 * np.log10(np.asarray(control.frequency_response(sys, om).magnitude).reshape(-1))
        i = int(np.argmax(y))
        best = float(y[i])
        if 0 < i < len(om) - 1:
            res = optimize.minimize_scalar(
                lambda lw: -float(db(sys, 10.0**lw)[0]),
                bounds=(math.log10(om[i - 1]), math.log10(om[i + 1])),
                method="bounded",
                options={"xatol": 1e-10},
            )
            if -res.fun > best:
                return float(-res.fun), float(10.0**res.x)
        return best, float(om[i])

    max_t, _ = sup(T, spec.omega_t, spec.omega_max)
    max_s, _ = sup(S, spec.omega_min, spec.omega_s)
    peak_s, wps = sup(S, spec.omega_min, spec.omega_max)
    peak_t, wpt = sup(T, spec.omega_min, spec.omega_max)
    t_wt = float(db(T, spec.omega_t)[0])
    s_ws = float(db(S, spec.omega_s)[0])

    Lc = complex(L(1j * wc_c))
    ref_shift = 0.0 if spec.flat_reference == "own" else math.radians(spec.phase_margin_deg - pm_c)
    lo_b = wc_c * 10 ** (-spec.flat_band_decades / 2)
    hi_b = wc_c * 10 ** (spec.flat_band_decades / 2)

    def dev2(om):
        return (float(np.angle(complex(L(1j * om)) / Lc)) - ref_shift) ** 2

    if spec.measure == "linear":
        J = integrate.quad(dev2, lo_b, hi_b, epsabs=0, epsrel=1e-11, limit=200)[0]
    else:
        J = integrate.quad(
            lambda lw: dev2(10.0**lw), math.log10(lo_b), math.log10(hi_b), epsabs=0, epsrel=1e-11
        )[0]

    poles = control.poles(T)
    stable = bool(np.all(poles.real < 0))
    r = ki / kp
    _, stab_v = _stability_violation(
        np.array([kp]), np.array([r]), np.array([kd / kp]), np.array([tf])
    )
    if stable:  # the pole test decides here; the violation's magnitude comes from Routh
        stab_v = np.zeros(1)
    else:
        stab_v = np.maximum(stab_v, 1e-9)
    a = np.array
    viol = _violations(spec, stab_v, a([pm_c]), a([wc_c]), a([max_t]), a([max_s]))
    return MonjeResult(
        phase_margin_deg=a([pm_c]),
        crossover_rad_s=a([wc_c]),
        n_crossings=a([int(wc.size)]),
        crossover_found=a([found]),
        flat_phase_j=a([J]),
        max_t_db=a([max_t]),
        max_s_db=a([max_s]),
        t_at_omega_t_db=a([t_wt]),
        s_at_omega_s_db=a([s_ws]),
        gain_margin_db=a([gm_db]),
        phase_crossover_rad_s=a([w180_c]),
        gain_margin_upper_db=a([gm_up]),
        gain_margin_lower_db=a([gm_lo]),
        peak_s_db=a([peak_s]),
        peak_s_rad_s=a([wps]),
        peak_t_db=a([peak_t]),
        peak_t_rad_s=a([wpt]),
        delay_margin_s=a([dm]),
        stable=a([stable]),
        violations=viol,
    )
