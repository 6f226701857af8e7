"""The vectorised numpy Monje evaluation (``monje_evaluate(..., engine="numpy")``).

The closed forms of ``ln|L|``, the unwrapped phase and their derivatives (docs/notes/delta.md
§2), :func:`loop_response` (complex ``L(jω)``), the vectorised safeguarded Newton refinement
of crossings and the zoom search for peaks, and ``_evaluate_block``: every figure of a block
of candidates at once. An implementation independent of the compiled block
(:mod:`pidgym.systems.delta.monje_kernel`), kept as a cross-check and for benchmarks; both
agree to 1e-10. Definitions: :mod:`pidgym.systems.delta.monje`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pidgym.systems.delta.monje_spec import (
    _DB,
    MonjeResult,
    MonjeSpec,
    _stability_violation,
    _violations,
)

__all__ = ["loop_response"]


# ----------------------------------------------------------------------------- closed forms
def _logmag(kp, r, td, tf, w):
    """ln |L(jω)| (nepers)."""
    q = (r - td * w * w) ** 2 + w * w
    return np.log(kp) + 0.5 * np.log(q) - 3.0 * np.log(w) - 0.5 * np.log1p((tf * w) ** 2)


def _dlogmag(kp, r, td, tf, w):
    """d ln|L| / d ln ω."""
    x = r - td * w * w
    q = x * x + w * w
    tw2 = (tf * w) ** 2
    return (w * w - 2.0 * td * w * w * x) / q - 3.0 - tw2 / (1.0 + tw2)


def _phase(r, td, tf, w):
    """Unwrapped phase φ(ω) (rad), in (-2π, -π/2)."""
    return -1.5 * np.pi + np.arctan2(w, r - td * w * w) - np.arctan(tf * w)


def _dphase(r, td, tf, w):
    """dφ / d ln ω."""
    x = r - td * w * w
    q = x * x + w * w
    return w * ((r + td * w * w) / q - tf / (1.0 + (tf * w) ** 2))


def loop_response(kp: Any, ti: Any, td: Any, tf: Any, omega: Any) -> np.ndarray:
    """Complex ``L(jω)`` for candidates ``(n,)`` on frequencies ``(m,)`` → ``(n, m)``.

    ``ti = inf`` means no integral action. Computed as ``Kp (r - Td ω² + jω)/((jω)³ (1 + j Tf ω))``
    with ``r = 1/Ti``.
    """
    kp, r, td, tf = _columns(kp, ti, td, tf)
    w = np.asarray(omega, dtype=np.float64)[None, :]
    num = (r - td * w * w) + 1j * w
    den = (-1j * w**3) * (1.0 + 1j * tf * w)
    return kp * num / den


# ----------------------------------------------------------------------------- numpy path
def _columns(kp, ti, td, tf):
    kp = np.asarray(kp, dtype=np.float64).reshape(-1, 1)
    ti = np.asarray(ti, dtype=np.float64).reshape(-1, 1)
    td = np.asarray(td, dtype=np.float64).reshape(-1, 1)
    tf = np.asarray(tf, dtype=np.float64).reshape(-1, 1)
    return kp, 1.0 / ti, td, tf


def _refine(fun, lo, hi, flo, n_iter: int = 40):
    """Vectorised safeguarded Newton on ``u = ln ω`` inside brackets ``[lo, hi]``.

    ``fun(u) -> (f, df)``; ``flo = f(lo)``; ``f(lo)`` and ``f(hi)`` have opposite signs.
    Newton steps that leave the bracket are replaced by bisection; the bracket shrinks every
    iteration, so the loop always converges (to ~1e-15 relative in ω).
    """
    fhi = fun(hi)[0]
    denom = np.where(fhi != flo, fhi - flo, 1.0)
    u = np.clip(lo - flo * (hi - lo) / denom, lo, hi)
    slo = np.sign(flo)
    done = np.zeros(u.shape, dtype=bool)
    for _ in range(n_iter):
        f, df = fun(u)
        same = np.sign(f) == slo
        lo = np.where(same, u, lo)
        hi = np.where(same, hi, u)
        with np.errstate(divide="ignore", invalid="ignore"):
            un = u - f / df
        bad = ~np.isfinite(un) | (un <= lo) | (un >= hi)
        un = np.where(bad, 0.5 * (lo + hi), un)
        done = done | (f == 0.0) | (np.abs(un - u) <= 1e-15 * np.maximum(np.abs(u), 1.0))
        u = np.where(done, u, un)
        if np.all(done):
            break
    return u


def _st_db(kp, r, td, tf, w):
    """(|S| dB, |T| dB) at ``w`` (arrays broadcast together)."""
    L = kp * ((r - td * w * w) + 1j * w) / ((-1j * w**3) * (1.0 + 1j * tf * w))
    a1 = np.log(np.abs(1.0 + L))
    return -_DB * a1, _DB * (np.log(np.abs(L)) - a1)


def _zoom_max(fun, u0, y0, du, lo, hi, rounds: int = 6, m: int = 11):
    """Vectorised zoom search for a local maximum of ``fun(u)`` (u = ln ω) near ``u0``.

    Each round evaluates ``m`` points on ``u0 ± du`` (clipped to ``[lo, hi]``), moves to the
    best and shrinks ``du`` by ``(m - 1)/2``; six rounds resolve the maximiser to ~1e-6 of a
    grid step. Never returns less than the starting value ``y0``.
    """
    off = np.linspace(-1.0, 1.0, m)[None, :]
    rows = np.arange(u0.shape[0])
    best, ubest = y0.copy(), u0.copy()
    for _ in range(rounds):
        uu = np.clip(ubest[:, None] + du * off, lo[:, None], hi[:, None])
        y = fun(uu)
        k = np.argmax(y, axis=1)
        yk = y[rows, k]
        better = yk > best
        best = np.where(better, yk, best)
        ubest = np.where(better, uu[rows, k], ubest)
        du = du * 2.0 / (m - 1)
    return best, ubest


def _evaluate_block(kp1, ti1, td1, tf1, spec: MonjeSpec) -> MonjeResult:
    """The vectorised numpy block (``engine="numpy"``)."""
    n = kp1.shape[0]
    r1 = 1.0 / ti1
    kp, r, td, tf = kp1[:, None], r1[:, None], td1[:, None], tf1[:, None]
    u = np.linspace(math.log(spec.omega_min), math.log(spec.omega_max), spec.n_grid)
    w = np.exp(u)[None, :]

    # ---- gain crossovers: sign changes of ln|L|, refined
    lm = _logmag(kp, r, td, tf, w)
    pos = lm > 0
    change = pos[:, :-1] != pos[:, 1:]
    n_cross = change.sum(axis=1)
    ci, cj = np.nonzero(change)

    def f_mag(uu, ci=ci):
        ww = np.exp(uu)
        return _logmag(kp1[ci], r1[ci], td1[ci], tf1[ci], ww), _dlogmag(
            kp1[ci], r1[ci], td1[ci], tf1[ci], ww
        )

    uc = _refine(f_mag, u[cj], u[cj + 1], lm[ci, cj]) if ci.size else np.empty(0)
    wc_all = np.exp(uc)
    pm_all = np.degrees(_phase(r1[ci], td1[ci], tf1[ci], wc_all) + np.pi)
    # choose, per candidate, the crossing with the smallest |PM| (python-control convention)
    wc = np.where(lm[:, 0] > 0, spec.omega_max, spec.omega_min)  # clamped when none found
    if ci.size:
        order = np.lexsort((np.abs(pm_all), ci))
        first = order[np.unique(ci[order], return_index=True)[1]]
        wc[ci[first]] = wc_all[first]
        # delay margin: min PM_i/ω_i over all crossings, 0 if any PM_i <= 0
        dm_each = np.where(pm_all > 0, np.radians(pm_all) / wc_all, 0.0)
        dm = np.full(n, np.inf)
        np.minimum.at(dm, ci, dm_each)
    else:
        dm = np.full(n, np.inf)
    found = n_cross > 0
    pm = np.degrees(_phase(r1, td1, tf1, wc) + np.pi)
    dm = np.where(found, dm, 0.0)

    # ---- phase crossovers (φ = -π) and gain margins
    ph = _phase(r, td, tf, w) + np.pi
    ppos = ph > 0
    pchange = ppos[:, :-1] != ppos[:, 1:]
    pi_, pj = np.nonzero(pchange)
    gm_db = np.full(n, np.inf)
    w180 = np.full(n, np.nan)
    gm_up = np.full(n, np.inf)
    gm_lo = np.full(n, -np.inf)
    if pi_.size:

        def f_ph(uu, pi_=pi_):
            ww = np.exp(uu)
            return _phase(r1[pi_], td1[pi_], tf1[pi_], ww) + np.pi, _dphase(
                r1[pi_], td1[pi_], tf1[pi_], ww
            )

        up = _refine(f_ph, u[pj], u[pj + 1], ph[pi_, pj])
        wp = np.exp(up)
        g_each = -_DB * _logmag(kp1[pi_], r1[pi_], td1[pi_], tf1[pi_], wp)
        order = np.lexsort((np.abs(g_each), pi_))
        first = order[np.unique(pi_[order], return_index=True)[1]]
        gm_db[pi_[first]] = g_each[first]
        w180[pi_[first]] = wp[first]
        np.minimum.at(gm_up, pi_, np.where(g_each > 0, g_each, np.inf))
        np.maximum.at(gm_lo, pi_, np.where(g_each < 0, g_each, -np.inf))
    w180 = np.where(np.isnan(w180), 0.0, w180)  # 0 rad/s: no phase crossover (GM = inf)

    # ---- sensitivity functions on the grid
    # |1 + L|² = 1 + 2|L| cos φ + |L|², from the closed forms already on the grid
    mag = np.exp(lm)
    ln1l = 0.5 * np.log(1.0 + 2.0 * mag * np.cos(ph - np.pi) + mag * mag)
    s_db = -_DB * ln1l
    t_db = _DB * (lm - ln1l)

    du = u[1] - u[0]
    ulo = np.full(n, u[0])
    uhi = np.full(n, u[-1])

    def s_of(uu):
        return _st_db(kp, r, td, tf, np.exp(uu))[0]

    def t_of(uu):
        return _st_db(kp, r, td, tf, np.exp(uu))[1]

    rows_ = np.arange(n)
    ipk = np.argmax(s_db, axis=1)
    peak_s, upk_s = _zoom_max(s_of, u[ipk], s_db[rows_, ipk], du, ulo, uhi)
    ipk = np.argmax(t_db, axis=1)
    peak_t, upk_t = _zoom_max(t_of, u[ipk], t_db[rows_, ipk], du, ulo, uhi)

    s_ws, _ = _st_db(kp1, r1, td1, tf1, spec.omega_s)
    _, t_wt = _st_db(kp1, r1, td1, tf1, spec.omega_t)
    mask_t = (w >= spec.omega_t)[0]
    mask_s = (w <= spec.omega_s)[0]
    it = np.argmax(np.where(mask_t[None, :], t_db, -np.inf), axis=1)
    is_ = np.argmax(np.where(mask_s[None, :], s_db, -np.inf), axis=1)
    lt = np.full(n, math.log(spec.omega_t))
    ls = np.full(n, math.log(spec.omega_s))
    mt_ref, _ = _zoom_max(t_of, u[it], t_db[rows_, it], du, lt, uhi)
    ms_ref, _ = _zoom_max(s_of, u[is_], s_db[rows_, is_], du, ulo, ls)
    max_t = np.maximum(mt_ref, t_wt)
    max_s = np.maximum(ms_ref, s_ws)

    # ---- flat-phase cost J around the chosen crossover
    half = 0.5 * spec.flat_band_decades * math.log(10.0)
    x = np.linspace(-half, half, spec.n_flat)[None, :]
    ub = np.log(wc)[:, None] + x
    wb = np.exp(ub)
    ref = np.radians(spec.phase_margin_deg) if spec.flat_reference == "spec" else np.radians(pm)
    dev = _phase(r, td, tf, wb) - (np.asarray(ref).reshape(-1, 1) * np.ones((n, 1)) - np.pi)
    if spec.measure == "linear":
        # ∫ dev² dω = ∫ dev² ω du  (u = ln ω), Simpson on the uniform u grid
        integrand = dev**2 * wb
        scale = 1.0
    else:
        integrand = dev**2
        scale = 1.0 / math.log(10.0)  # d log10 ω = du / ln 10
    h = x[0, 1] - x[0, 0]
    wts = np.ones(spec.n_flat)
    wts[1:-1:2] = 4.0
    wts[2:-1:2] = 2.0
    J = scale * (h / 3.0) * (integrand @ wts)

    stable, stab_v = _stability_violation(kp1, r1, td1, tf1)
    viol = _violations(spec, stab_v, pm, wc, max_t, max_s)
    return MonjeResult(
        phase_margin_deg=pm,
        crossover_rad_s=wc,
        n_crossings=n_cross.astype(np.int64),
        crossover_found=found,
        flat_phase_j=J,
        max_t_db=max_t,
        max_s_db=max_s,
        t_at_omega_t_db=t_wt,
        s_at_omega_s_db=s_ws,
        gain_margin_db=gm_db,
        phase_crossover_rad_s=w180,
        gain_margin_upper_db=gm_up,
        gain_margin_lower_db=gm_lo,
        peak_s_db=peak_s,
        peak_s_rad_s=np.exp(upk_s),
        peak_t_db=peak_t,
        peak_t_rad_s=np.exp(upk_t),
        delay_margin_s=dm,
        stable=stable,
        violations=viol,
    )
