"""Compiled Monje block: every frequency figure of a population in one :func:`pidgym.jit.kernel`.

The same definitions as the vectorised numpy path (:mod:`pidgym.systems.delta.monje_numpy`)
of :mod:`pidgym.systems.delta.monje` (see its module docstring; the loop is ``L = C/s²``
with ``C(s) = Kp (1 + 1/(Ti s) + Td s)/(Tf s + 1)``, ``r = 1/Ti``), evaluated one candidate
at a time in scalars, nothing allocated per candidate. With ``x = r - Td ω²`` and
``g = 1/(ω² (1 + Tf² ω²))``::

    Re L = Kp (x Tf - 1) g,    Im L = Kp (x + Tf ω²) g / ω
    φ(ω) = -3π/2 + atan2(ω (1 - x Tf), x + Tf ω²)        (the unwrapped phase in one atan2)

so the 2,000-point grid scan needs no transcendental function: the gain crossovers are the
sign changes of ``|L|² - 1``, the peaks of ``|S| = 1/|1 + L|`` and ``|T| = |L|/|1 + L|`` are
found on ``|1 + L|²`` and ``|L|²`` (argmax of the squares, first index on ties, as
``numpy.argmax``). The phase crossover is analytic: ``φ > -π`` iff ``x + Tf ω² < 0``, i.e.
``(Td - Tf) ω² > r``, so there is at most one, at ``ω₁₈₀ = √(r/(Td - Tf))``.

Refinements, exactly as the numpy path: a safeguarded Newton on ``u = ln ω`` for every gain
crossover (:func:`refine_crossing_k`), the zoom search (11 points, 6 rounds) for every peak
(:func:`zoom_max_k`), Simpson's rule on ``n_flat`` points for J. Agreement with the numpy
path: 1e-10 relative on every figure (tests/test_monje_kernel.py).

``PIDGYM_PURE_NUMPY=1`` runs this same source as plain Python (slow: scalar loops).
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.jit import kernel

N_OUT = 25
"""Columns of :func:`monje_block_k`'s output: :data:`OUT_NAMES`, ``stable``, 6 violations."""

OUT_NAMES: tuple[str, ...] = (
    "phase_margin_deg",
    "crossover_rad_s",
    "n_crossings",
    "flat_phase_j",
    "max_t_db",
    "max_s_db",
    "t_at_omega_t_db",
    "s_at_omega_s_db",
    "gain_margin_db",
    "phase_crossover_rad_s",
    "gain_margin_upper_db",
    "gain_margin_lower_db",
    "peak_s_db",
    "peak_s_rad_s",
    "peak_t_db",
    "peak_t_rad_s",
    "delay_margin_s",
    "crossover_found",
)

_DB = 20.0 / math.log(10.0)  # dB per neper


@kernel
def logmag_k(kp, r, td, tf, w):
    """ln |L(jω)| (nepers) of one candidate at ``w`` (rad/s)."""
    x = r - td * w * w
    q = x * x + w * w
    return math.log(kp) + 0.5 * math.log(q) - 3.0 * math.log(w) - 0.5 * math.log1p((tf * w) ** 2)


@kernel
def dlogmag_k(r, td, tf, w):
    """d ln|L| / d ln ω of one candidate at ``w`` (rad/s)."""
    x = r - td * w * w
    q = x * x + w * w
    tw2 = (tf * w) ** 2
    return (w * w - 2.0 * td * w * w * x) / q - 3.0 - tw2 / (1.0 + tw2)


@kernel
def phase_k(r, td, tf, w):
    """Unwrapped phase φ(ω) (rad), in (-2π, -π/2), of one candidate at ``w`` (rad/s)."""
    x = r - td * w * w
    return -1.5 * math.pi + math.atan2(w * (1.0 - x * tf), x + tf * w * w)


@kernel
def st_db_k(kp, r, td, tf, w):
    """(|S| dB, |T| dB) of one candidate at ``w`` (rad/s)."""
    x = r - td * w * w
    g = 1.0 / (w * w * (1.0 + tf * tf * w * w))
    re = kp * (x * tf - 1.0) * g
    im = kp * (x + tf * w * w) * g / w
    a1 = 0.5 * math.log((1.0 + re) * (1.0 + re) + im * im)
    return -_DB * a1, _DB * (0.5 * math.log(re * re + im * im) - a1)


@kernel
def _sign(f):
    if f > 0.0:
        return 1.0
    if f < 0.0:
        return -1.0
    if f == 0.0:
        return 0.0
    return math.nan


@kernel
def refine_crossing_k(kp, r, td, tf, lo, hi, n_iter):
    """Gain crossover ``u = ln ω`` in the bracket ``[lo, hi]`` (safeguarded Newton on ln|L|).

    The first iterate is the secant point; a Newton step that leaves the bracket (or is not
    finite) is replaced by bisection; stops when the step is below 1e-15 relative (or
    ``f = 0``), at most ``n_iter`` iterations.
    """
    flo = logmag_k(kp, r, td, tf, math.exp(lo))
    fhi = logmag_k(kp, r, td, tf, math.exp(hi))
    denom = fhi - flo if fhi != flo else 1.0
    u = min(max(lo - flo * (hi - lo) / denom, lo), hi)
    slo = _sign(flo)
    for _ in range(n_iter):
        w = math.exp(u)
        f = logmag_k(kp, r, td, tf, w)
        df = dlogmag_k(r, td, tf, w)
        if _sign(f) == slo:
            lo = u
        else:
            hi = u
        un = u - f / df if df != 0.0 else math.nan
        if not math.isfinite(un) or un <= lo or un >= hi:
            un = 0.5 * (lo + hi)
        if f == 0.0 or abs(un - u) <= 1e-15 * max(abs(u), 1.0):
            break
        u = un
    return u


@kernel
def st_sq_k(kp, r, td, tf, w, which):
    """|S|² (``which = 0``) or |T|² (1) of one candidate at ``w`` (rad/s), no logarithm."""
    x = r - td * w * w
    g = 1.0 / (w * w * (1.0 + tf * tf * w * w))
    re = kp * (x * tf - 1.0) * g
    im = kp * (x + tf * w * w) * g / w
    a = (1.0 + re) * (1.0 + re) + im * im
    if which == 0:
        return 1.0 / a
    return (re * re + im * im) / a


@kernel
def zoom_max_k(kp, r, td, tf, which, u0, du, lo, hi, off, rounds):
    """Zoom search for a local maximum of |S| (``which = 0``) or |T| (1) near ``u0``.

    Each round evaluates ``u0 ± du·off`` (``off`` = 11 points on [-1, 1], clipped to
    ``[lo, hi]``), moves to the best (first on ties) if it beats the best so far and shrinks
    ``du`` by ``(m - 1)/2``; the comparisons are on |S|², |T|² (monotone in dB). Returns
    ``(best dB, its u)``; never less than the value at ``u0``.
    """
    m = off.shape[0]
    best = st_sq_k(kp, r, td, tf, math.exp(u0), which)
    ubest = u0
    for _ in range(rounds):
        yk = -math.inf
        uk = ubest
        for i in range(m):
            uu = min(max(ubest + du * off[i], lo), hi)
            y = st_sq_k(kp, r, td, tf, math.exp(uu), which)
            if y > yk:
                yk = y
                uk = uu
        if yk > best:
            best = yk
            ubest = uk
        du = du * 2.0 / (m - 1)
    return 0.5 * _DB * math.log(best), ubest


@kernel
def stability_violation_k(kp, r, td, tf):
    """Routh stability and the ``stability`` violation (dB) of one candidate (see
    :mod:`pidgym.systems.delta.monje`): ``(stable, violation)``."""
    gap = td - tf
    stable = gap > 0.0 and kp * gap > r
    if stable:
        return True, 0.0
    if gap > 0.0:
        v = _DB * math.log(r / (kp * gap)) if r > 0.0 else 0.0
        v = max(v, 0.0)
    else:
        v = min(20.0 + 20.0 * math.log10(tf / max(td, 1e-300)), 400.0)
    return False, max(v, 1e-9)


@kernel
def monje_block_k(kp, r, td, tf, u, w, j_t, j_s, off, xflat, eflat, wflat, settings):
    """Frequency figures of ``n`` candidates, ``(n, N_OUT)`` (columns :data:`OUT_NAMES`).

    Parameters
    ----------
    kp, r, td, tf : ndarray, shape (n,)
        Gains: ``Kp``, ``r = 1/Ti`` (1/s, 0 without integral action), ``Td``, ``Tf`` (s).
    u, w : ndarray, shape (g,)
        Log grid ``u = ln ω`` (uniform) and ``ω = exp(u)`` (rad/s).
    j_t, j_s : int
        First grid index with ``ω >= ω_t``; last grid index with ``ω <= ω_s``.
    off : ndarray, shape (m,)
        Zoom offsets on [-1, 1].
    xflat, eflat, wflat : ndarray, shape (n_flat,)
        The flat band's offsets in ``u`` around ln ω_cg, ``exp(xflat)`` and Simpson weights
        (already times ``h/3`` and the measure's scale).
    settings : ndarray, shape (13,)
        ``omega_min, omega_max, ln ω_t, ln ω_s, ω_t, ω_s, φ_ref (rad, NaN = own PM),
        linear (1.0: J over ω, 0.0: over log10 ω), φ_m (deg), ω_cgl, ω_cgh, M_t, M_s (dB)``.

    Returns
    -------
    ndarray, shape (n, 25)
        Columns :data:`OUT_NAMES`, then ``stable`` (1.0/0.0) and the six violations.
    """
    n = kp.shape[0]
    g_n = u.shape[0]
    out = np.empty((n, N_OUT))
    w_min, w_max = settings[0], settings[1]
    lt, ls, wt, ws = settings[2], settings[3], settings[4], settings[5]
    ref_spec, linear = settings[6], settings[7] != 0.0
    pm_spec, band_lo, band_hi, mt_spec, ms_spec = (
        settings[8],
        settings[9],
        settings[10],
        settings[11],
        settings[12],
    )
    du = u[1] - u[0]
    for i in range(n):
        k, ri, d, f = kp[i], r[i], td[i], tf[i]
        # ---- one pass over the grid: crossings, argmax |S|, |T| (whole grid and ranges)
        n_cross = 0
        best_abs_pm = math.inf
        wc = math.nan
        dm = math.inf
        a_min = math.inf  # min |1+L|² (max |S|)
        i_s = 0
        a_min_s = math.inf
        i_s_rng = 0
        a_min_d = 1.0
        a_min_s_d = 1.0
        bt_b, bt_a = -1.0, 1.0  # max |L|²/|1+L|² as a fraction
        i_t = 0
        bt_b_r, bt_a_r = -1.0, 1.0
        i_t_rng = j_t
        prev_pos = False
        pos0 = False
        f2 = f * f
        for j in range(g_n):
            # L = (p + j q)/e with e = ω³ (1 + Tf² ω²) > 0, so no division:
            # |L|² = (p² + q²)/e², |1 + L|² = ((e + p)² + q²)/e², |T|² = (p² + q²)/((e + p)² + q²)
            wj = w[j]
            w2 = wj * wj
            x = ri - d * w2
            e = wj * w2 * (1.0 + f2 * w2)
            p = k * (x * f - 1.0) * wj
            q = k * (x + f * w2)
            b = p * p + q * q  # |L|² e²
            ep = e + p
            a = ep * ep + q * q  # |1 + L|² e²
            e2 = e * e
            pos = b > e2  # |L| > 1
            if j == 0:
                pos0 = pos
            elif pos != prev_pos:
                n_cross += 1
                uc = refine_crossing_k(k, ri, d, f, u[j - 1], u[j], 40)
                wcj = math.exp(uc)
                pm_j = math.degrees(phase_k(ri, d, f, wcj) + math.pi)
                if abs(pm_j) < best_abs_pm:
                    best_abs_pm = abs(pm_j)
                    wc = wcj
                dm_j = math.radians(pm_j) / wcj if pm_j > 0 else 0.0
                dm = min(dm, dm_j)
            prev_pos = pos
            if a * a_min_d < a_min * e2:  # min |1 + L|² = a/e²
                a_min, a_min_d = a, e2
                i_s = j
            if b * bt_a > bt_b * a:
                bt_b, bt_a = b, a
                i_t = j
            if j <= j_s and a * a_min_s_d < a_min_s * e2:
                a_min_s, a_min_s_d = a, e2
                i_s_rng = j
            if j >= j_t and b * bt_a_r > bt_b_r * a:
                bt_b_r, bt_a_r = b, a
                i_t_rng = j
        found = n_cross > 0
        if not found:
            wc = w_max if pos0 else w_min
            dm = 0.0
        pm = math.degrees(phase_k(ri, d, f, wc) + math.pi)

        # ---- phase crossover (analytic) and gain margins
        gm, w180, gm_up, gm_lo = math.inf, 0.0, math.inf, -math.inf
        gap = d - f
        if gap > 0.0 and ri > 0.0:
            wp = math.sqrt(ri / gap)
            if w[0] < wp < w[g_n - 1]:
                gm = -_DB * logmag_k(k, ri, d, f, wp)
                w180 = wp
                if gm > 0.0:
                    gm_up = gm
                elif gm < 0.0:
                    gm_lo = gm

        # ---- peaks and range maxima, zoom-refined
        ulo, uhi = u[0], u[g_n - 1]
        peak_s, upk_s = zoom_max_k(k, ri, d, f, 0, u[i_s], du, ulo, uhi, off, 6)
        peak_t, upk_t = zoom_max_k(k, ri, d, f, 1, u[i_t], du, ulo, uhi, off, 6)
        mt_ref = zoom_max_k(k, ri, d, f, 1, u[i_t_rng], du, lt, uhi, off, 6)[0]
        ms_ref = zoom_max_k(k, ri, d, f, 0, u[i_s_rng], du, ulo, ls, off, 6)[0]
        s_ws = st_db_k(k, ri, d, f, ws)[0]
        t_wt = st_db_k(k, ri, d, f, wt)[1]

        # ---- flat-phase cost J (Simpson on the band around the chosen crossover)
        ref = math.radians(pm) if math.isnan(ref_spec) else ref_spec
        target = ref - math.pi
        acc = 0.0
        for m in range(xflat.shape[0]):
            wb = wc * eflat[m]
            dev = phase_k(ri, d, f, wb) - target
            acc += wflat[m] * (dev * dev * wb if linear else dev * dev)

        stable, stab_v = stability_violation_k(k, ri, d, f)
        max_t = max(mt_ref, t_wt)
        max_s = max(ms_ref, s_ws)
        o = out[i]
        o[18] = 1.0 if stable else 0.0
        o[19] = stab_v
        o[20] = max(0.0, pm_spec - pm)
        o[21] = max(0.0, band_lo - wc)
        o[22] = max(0.0, wc - band_hi)
        o[23] = max(0.0, max_t - mt_spec)
        o[24] = max(0.0, max_s - ms_spec)
        o[0] = pm
        o[1] = wc
        o[2] = n_cross
        o[3] = acc
        o[4] = max_t
        o[5] = max_s
        o[6] = t_wt
        o[7] = s_ws
        o[8] = gm
        o[9] = w180
        o[10] = gm_up
        o[11] = gm_lo
        o[12] = peak_s
        o[13] = math.exp(upk_s)
        o[14] = peak_t
        o[15] = math.exp(upk_t)
        o[16] = dm
        o[17] = 1.0 if found else 0.0
    return out
