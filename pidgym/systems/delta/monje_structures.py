"""Monje's frequency specifications for any controller structure on the CTC-linearised joint.

:func:`monje_evaluate_structure` gives the Delta's frequency figures of every structure: from
the structure's own ``C(jω)`` (:func:`monje_evaluate_response`, built-in or plug-in), or, for
the three structures with a closed form and an exact stability test (filtered PID, 2-DOF PID,
FOPID), from that closed form (the same definitions; the generic path reproduces them,
tests/test_delta_plugin_structure.py). The FOPID's closed form:

Monje, Vinagre, Feliu & Chen (2008), "Tuning and auto-tuning of fractional order controllers
for industry applications", Control Engineering Practice 16, 798-812, §2: with
``L(s) = C(s) G(s)``, ``G = 1/s²`` here and the FOPID
``C = (Kp + Ki s^-λ + Kd s^μ)/(Tf s + 1)`` of :mod:`pidgym.controllers.fopid`,

* phase margin ``PM = ∠L(jω_cg) + π`` and gain crossover ``|L(jω_cg)| = 1`` (eqs. 2-3);
* robustness to gain variations, the flat phase ``d∠L/dω |_{ω_cg} = 0`` (eq. 4) — reported
  as :attr:`FOPIDMonjeResult.phase_slope` and, as in :mod:`pidgym.systems.delta.monje`, as
  the flat-phase cost ``J`` over the band around ω_cg;
* ``|T(jω)| <= M_t`` for ``ω >= ω_t`` and ``|S(jω)| <= M_s`` for ``ω <= ω_s`` (eqs. 5-6).

:func:`monje_evaluate_fopid` returns the same figures and the same ``(n, 6)`` violation
vector (:data:`~pidgym.systems.delta.monje.VIOLATION_NAMES`) as
:func:`pidgym.systems.delta.monje.monje_evaluate`, with the same definitions (crossing
choice, grid, refinement, Simpson rule for J, zoom search for the sups), computed from the
exact ``(jω)^±λ``; ``λ = μ = 1`` reproduces ``monje_evaluate``. Unwrapped phase::

    φ(ω) = -π + arg N(jω) - atan(Tf ω),   N = Kp + Ki (jω)^-λ + Kd (jω)^μ

with ``arg N`` continued along the grid from ``-λπ/2`` (low frequency).

Stability (column 0). For ``λ = μ = 1`` Routh, exactly as ``monje_evaluate``. Otherwise the
closed loop *as simulated*: the poles of ``1/s²`` in feedback with the Oustaloup realisation
(:meth:`pidgym.controllers.fopid.FOPID.continuous_ss`, default band). If unstable, the
violation is the smallest gain change ``|20 log10 k|`` (dB, floored at 1e-9) for which the
loop ``k L`` is stable, found on a 0.05-decade grid of ``k ∈ [10^-3, 10^3]`` and refined by
bisection; if no such ``k`` exists it is ``60 + 20 log10(1 + max Re p)`` (``p`` the poles,
rad/s), capped at 400.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pidgym.controllers.fopid import FOPID
from pidgym.systems.delta.monje_numpy import _zoom_max
from pidgym.systems.delta.monje_spec import (
    MonjeResult,
    MonjeSpec,
    _stability_violation,
    _violations,
)

__all__ = [
    "FOPIDMonjeResult",
    "closed_loop_poles_fopid",
    "monje_evaluate_fopid",
    "monje_evaluate_structure",
]

_DB = 20.0 / math.log(10.0)


@dataclass(frozen=True, eq=False)
class FOPIDMonjeResult(MonjeResult):
    """:class:`~pidgym.systems.delta.monje.MonjeResult` plus Monje's flat-phase condition.

    Attributes
    ----------
    phase_slope : ndarray (n,)
        ``d∠L/dω`` at ω_cg (rad per rad/s); 0 is Monje's robustness condition (eq. 4).
    """

    phase_slope: np.ndarray = None  # type: ignore[assignment]


def _num(kp, ki, lam, kd, mu, w):
    jw = 1j * w
    return kp + ki * jw ** (-lam) + kd * jw**mu


def _closed_loop(A, B, C, D, k):
    """Closed-loop matrices ``(n, nk, nx+2, nx+2)`` of ``θ̈ = k u``, ``u = C x + D e``,
    ``x' = A x + B e``, ``e = -θ`` for gain factors ``k (nk,)``."""
    n, nx = B.shape
    k = np.asarray(k, dtype=np.float64)
    m = np.zeros((n, k.size, nx + 2, nx + 2))
    m[:, :, 0, 1] = 1.0
    m[:, :, 1, 0] = -k[None, :] * D[:, None]
    m[:, :, 1, 2:] = k[None, :, None] * C[:, None, :]
    m[:, :, 2:, 0] = -B[:, None, :]
    m[:, :, 2:, 2:] = A[:, None, :, :]
    return m


def closed_loop_poles_fopid(P: Any, structure: FOPID | None = None, ts: float = 1e-3) -> np.ndarray:
    """Poles ``(n, nx + 2)`` (rad/s) of ``1/s²`` with the rational (Oustaloup) FOPID."""
    st = FOPID() if structure is None else structure
    A, B, C, D = st.continuous_ss(P, ts)
    return np.linalg.eigvals(_closed_loop(A, B, C, D, [1.0])[:, 0])


def _max_re(A, B, C, D, k):
    return np.linalg.eigvals(_closed_loop(A, B, C, D, k)).real.max(axis=-1)


def _max_re_rows(A, B, C, D, k):
    """Largest pole real part ``(n,)`` with one gain factor ``k (n,)`` per row."""
    m = _closed_loop(A, B, C, D, [1.0])[:, 0]
    m[:, 1, :] *= k[:, None]
    return np.linalg.eigvals(m).real.max(axis=-1)


def _fractional_stability(st: FOPID, P: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    A, B, C, D = st.continuous_ss(P, ts)
    re1 = _max_re(A, B, C, D, [1.0])[:, 0]
    stable = re1 < 0
    viol = np.zeros(P.shape[0])
    bad = np.nonzero(~stable)[0]
    if bad.size:
        ab, bb, cb, db = A[bad], B[bad], C[bad], D[bad]
        lk = np.linspace(-3.0, 3.0, 121)
        ok = _max_re(ab, bb, cb, db, 10.0**lk) < 0  # (nb, 121)
        dist = np.where(ok, np.abs(lk)[None, :], np.inf)
        j = np.argmin(dist, axis=1)
        has = np.isfinite(dist[np.arange(bad.size), j])
        lo = np.zeros(bad.size)  # unstable end (log10 k = 0)
        hi = np.where(has, lk[j], 0.0)  # stable end
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            st_mid = _max_re_rows(ab, bb, cb, db, 10.0**mid) < 0
            hi = np.where(st_mid, mid, hi)
            lo = np.where(st_mid, lo, mid)
        v_gain = np.maximum(20.0 * np.abs(hi), 1e-9)
        v_none = np.minimum(60.0 + 20.0 * np.log10(1.0 + re1[bad]), 400.0)
        viol[bad] = np.where(has, v_gain, v_none)
    return stable, viol


def _figures(num_all, num_rows, tf1: np.ndarray, spec: MonjeSpec) -> tuple[dict, tuple]:
    """Monje's figures of ``n`` loops ``L = N(jω) / ((jω)² (1 + j Tf ω))`` (module docstring).

    ``num_all(ww)`` gives ``N`` of every row at per-row frequencies ``ww (n, q)`` (or a shared
    grid ``(1, m)``), ``num_rows(ri, ww)`` of rows ``ri (k,)`` at ``ww (k,)``; ``tf1 (n,)``.
    Returns the figures (every field of :class:`MonjeResult` but ``stable`` and
    ``violations``) and ``(pm, wc, max_t, max_s)`` for the violation vector."""
    n = tf1.shape[0]
    tf = tf1[:, None]
    u = np.linspace(math.log(spec.omega_min), math.log(spec.omega_max), spec.n_grid)
    w = np.exp(u)[None, :]
    N = num_all(w)
    argn = np.unwrap(np.angle(N), axis=1)
    lm = np.log(np.abs(N)) - 2.0 * np.log(w) - 0.5 * np.log1p((tf * w) ** 2)
    ph = -np.pi + argn - np.arctan(tf * w)
    rows_ = np.arange(n)

    def lm_at(ri, ww):
        nn = num_rows(ri, ww)
        return np.log(np.abs(nn)) - 2.0 * np.log(ww) - 0.5 * np.log1p((tf1[ri] * ww) ** 2)

    def ph_at(ri, ww, ref_arg, ref_w):
        nn = num_rows(ri, ww)
        n0 = num_rows(ri, np.broadcast_to(ref_w, np.shape(ww)))
        return -np.pi + ref_arg + np.angle(nn / n0) - np.arctan(tf1[ri] * ww)

    def bisect(f, lo, hi, flo):
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            fm = f(mid)
            same = np.sign(fm) == np.sign(flo)
            lo = np.where(same, mid, lo)
            hi = np.where(same, hi, mid)
            flo = np.where(same, fm, flo)
        return 0.5 * (lo + hi)

    # ---- gain crossovers
    pos = lm > 0
    change = pos[:, :-1] != pos[:, 1:]
    n_cross = change.sum(axis=1)
    ci, cj = np.nonzero(change)
    uc = bisect(lambda uu: lm_at(ci, np.exp(uu)), u[cj], u[cj + 1], lm[ci, cj])
    wc_all = np.exp(uc)
    pm_all = np.degrees(ph_at(ci, wc_all, argn[ci, cj], w[0, cj]) + np.pi)
    wc = np.where(lm[:, 0] > 0, spec.omega_max, spec.omega_min)
    jc = np.where(lm[:, 0] > 0, spec.n_grid - 1, 0)
    dm = np.full(n, np.inf)
    if ci.size:
        order = np.lexsort((np.abs(pm_all), ci))
        first = order[np.unique(ci[order], return_index=True)[1]]
        wc[ci[first]] = wc_all[first]
        jc[ci[first]] = cj[first]
        dm_each = np.where(pm_all > 0, np.radians(pm_all) / wc_all, 0.0)
        np.minimum.at(dm, ci, dm_each)
    found = n_cross > 0
    dm = np.where(found, dm, 0.0)
    phc = ph_at(rows_, wc, argn[rows_, jc], w[0, jc])
    pm = np.degrees(phc + np.pi)
    # Monje's flat phase: dφ/dω at ω_cg (central difference in ln ω, exact response)
    hstep = 1e-5
    dphi = ph_at(rows_, wc * math.exp(hstep), argn[rows_, jc], w[0, jc]) - ph_at(
        rows_, wc * math.exp(-hstep), argn[rows_, jc], w[0, jc]
    )
    slope = dphi / (2.0 * hstep) / wc

    # ---- phase crossovers and gain margins
    php = ph + np.pi
    ppos = php > 0
    pi_, pj = np.nonzero(ppos[:, :-1] != ppos[:, 1:])
    gm_db = np.full(n, np.inf)
    w180 = np.zeros(n)
    gm_up = np.full(n, np.inf)
    gm_lo = np.full(n, -np.inf)
    if pi_.size:
        up = bisect(
            lambda uu: ph_at(pi_, np.exp(uu), argn[pi_, pj], w[0, pj]) + np.pi,
            u[pj],
            u[pj + 1],
            php[pi_, pj],
        )
        wp = np.exp(up)
        g_each = -_DB * lm_at(pi_, wp)
        order = np.lexsort((np.abs(g_each), pi_))
        first = order[np.unique(pi_[order], return_index=True)[1]]
        gm_db[pi_[first]] = g_each[first]
        w180[pi_[first]] = wp[first]
        np.maximum.at(gm_lo, pi_, np.where(g_each < 0, g_each, -np.inf))
        np.minimum.at(gm_up, pi_, np.where(g_each > 0, g_each, np.inf))

    # ---- sensitivities
    def st_db(uu):
        ww = np.exp(uu)
        L = num_all(ww) / ((1j * ww) ** 2 * (1.0 + 1j * tf * ww))
        a1 = np.log(np.abs(1.0 + L))
        return -_DB * a1, _DB * (np.log(np.abs(L)) - a1)

    s_db, t_db = st_db(u[None, :])
    du = u[1] - u[0]
    ulo = np.full(n, u[0])
    uhi = np.full(n, u[-1])
    ipk = np.argmax(s_db, axis=1)
    peak_s, upk_s = _zoom_max(lambda q: st_db(q)[0], u[ipk], s_db[rows_, ipk], du, ulo, uhi)
    ipk = np.argmax(t_db, axis=1)
    peak_t, upk_t = _zoom_max(lambda q: st_db(q)[1], u[ipk], t_db[rows_, ipk], du, ulo, uhi)
    s_ws = st_db(np.full((n, 1), math.log(spec.omega_s)))[0][:, 0]
    t_wt = st_db(np.full((n, 1), math.log(spec.omega_t)))[1][:, 0]
    mask_t = u >= math.log(spec.omega_t)
    mask_s = u <= math.log(spec.omega_s)
    it = np.argmax(np.where(mask_t[None, :], t_db, -np.inf), axis=1)
    is_ = np.argmax(np.where(mask_s[None, :], s_db, -np.inf), axis=1)
    lt = np.full(n, math.log(spec.omega_t))
    ls = np.full(n, math.log(spec.omega_s))
    mt_ref, _ = _zoom_max(lambda q: st_db(q)[1], u[it], t_db[rows_, it], du, lt, uhi)
    ms_ref, _ = _zoom_max(lambda q: st_db(q)[0], u[is_], s_db[rows_, is_], du, ulo, ls)
    max_t = np.maximum(mt_ref, t_wt)
    max_s = np.maximum(ms_ref, s_ws)

    # ---- flat-phase cost J (same definition as monje_evaluate)
    half = 0.5 * spec.flat_band_decades * math.log(10.0)
    x = np.linspace(-half, half, spec.n_flat)[None, :]
    wb = np.exp(np.log(wc)[:, None] + x)
    ref = np.radians(spec.phase_margin_deg) if spec.flat_reference == "spec" else np.radians(pm)
    phb = (
        -np.pi
        + argn[rows_, jc][:, None]
        + np.angle(num_all(wb) / num_all(w[0, jc][:, None]))
        - np.arctan(tf * wb)
    )
    dev = phb - (np.asarray(ref).reshape(-1, 1) * np.ones((n, 1)) - np.pi)
    if spec.measure == "linear":
        integrand, scale = dev**2 * wb, 1.0
    else:
        integrand, scale = dev**2, 1.0 / math.log(10.0)
    h = x[0, 1] - x[0, 0]
    wts = np.ones(spec.n_flat)
    wts[1:-1:2] = 4.0
    wts[2:-1:2] = 2.0
    J = scale * (h / 3.0) * (integrand @ wts)

    figures = dict(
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
        phase_slope=slope,
    )
    return figures, (pm, wc, max_t, max_s)


def monje_evaluate_fopid(
    P: Any, spec: MonjeSpec | None = None, structure: FOPID | None = None, ts: float = 1e-3
) -> FOPIDMonjeResult:
    """Evaluate Monje's specifications for FOPID rows ``P (n, 5|6)`` (vectorised).

    Parameters
    ----------
    P : array_like, shape (n, k)
        Columns of ``structure`` (``kp, ki, lam, kd, mu`` [, ``tf``]).
    spec : MonjeSpec, optional
        Specifications and grid (default ``MonjeSpec()``), as for ``monje_evaluate``.
    structure : FOPID, optional
        Parameter layout and Oustaloup settings (default ``FOPID()``, ``tf = 0.0041`` s).
    ts : float
        Control period (s) that places the Oustaloup band for the stability test.

    Returns
    -------
    FOPIDMonjeResult
        ``(n,)`` figures and ``(n, 6)`` violations (module docstring).
    """
    spec = MonjeSpec() if spec is None else spec
    st = FOPID() if structure is None else structure
    P = st.check(P)
    kp1, ki1, lam1, kd1, mu1, tf1 = st.unpack(P)
    n = P.shape[0]
    cols1 = (kp1, ki1, lam1, kd1, mu1)
    cols = tuple(c[:, None] for c in cols1)

    def num_all(ww):
        return _num(*cols, ww)

    def num_rows(ri, ww):
        return _num(*(c[ri] for c in cols1), ww)

    figures, (pm, wc, max_t, max_s) = _figures(num_all, num_rows, tf1, spec)

    # ---- stability
    integer = (lam1 == 1.0) & (mu1 == 1.0)
    stable = np.zeros(n, dtype=bool)
    stab_v = np.zeros(n)
    if integer.any():
        i = integer
        s_i, v_i = _stability_violation(kp1[i], ki1[i] / kp1[i], kd1[i] / kp1[i], tf1[i])
        stable[i], stab_v[i] = s_i, v_i
    if (~integer).any():
        i = ~integer
        stable[i], stab_v[i] = _fractional_stability(st, P[i], ts)

    viol = _violations(spec, stab_v, pm, wc, max_t, max_s)
    return FOPIDMonjeResult(**figures, stable=stable, violations=viol)


RESPONSE_CHUNK = 8
"""Rows per call of ``frequency_response`` when each row needs its own frequencies: the
structure's API evaluates ``(n, m)`` on shared frequencies, so a chunk of ``c`` rows is
evaluated on the union of their frequencies and the block diagonal kept (``c``-fold work)."""


def response_rows(structure: Any, P: np.ndarray, ww: np.ndarray) -> np.ndarray:
    """``C(jω)`` of rows ``P (k, dim)`` at per-row frequencies ``ww (k, q)`` rad/s, or on a
    shared grid ``ww (1, m)`` → ``(k, q)`` / ``(k, m)`` complex."""
    ww = np.asarray(ww, dtype=np.float64)
    if ww.shape[0] == 1:
        return np.asarray(structure.frequency_response(P, ww[0]), dtype=complex)
    k, q = ww.shape
    out = np.empty((k, q), dtype=complex)
    for s0 in range(0, k, RESPONSE_CHUNK):
        s1 = min(k, s0 + RESPONSE_CHUNK)
        m = s1 - s0
        resp = np.asarray(structure.frequency_response(P[s0:s1], ww[s0:s1].ravel()))
        out[s0:s1] = resp.reshape(m, m, q)[np.arange(m), np.arange(m)]
    return out


def nyquist_unstable_poles(L: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Closed-loop poles in the right half-plane of ``1 + L`` from ``L (n, m)`` on the log grid
    ``u = ln ω (m,)``, by the argument principle (module docstring): with ``p0`` open-loop
    poles at ``s = 0`` (the low-frequency slope of ``|L|``) and none in the open right
    half-plane, ``Z = (p0 π/2 − Δ arg(1 + L)) / π`` over the grid. Returns ``Z (n,)`` (float,
    rounded to the nearest integer)."""
    lm = np.log(np.abs(L))
    p0 = np.rint(-(lm[:, 1] - lm[:, 0]) / (u[1] - u[0]))
    arg = np.unwrap(np.angle(1.0 + L), axis=1)
    return np.rint((0.5 * np.pi * p0 - (arg[:, -1] - arg[:, 0])) / np.pi)


def _response_stability(L: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``stable (n,)`` and the stability violation (dB) of loops ``L (n, m)`` on the grid: the
    smallest ``|20 log10 k|`` for which ``k L`` is stable (0.05-decade scan of
    ``k ∈ [10^-3, 10^3]``, bisection), else ``60 + 20 Z`` (``Z`` unstable poles), capped."""
    z1 = nyquist_unstable_poles(L, u)
    stable = z1 == 0
    viol = np.zeros(L.shape[0])
    bad = np.nonzero(~stable)[0]
    if bad.size:
        lk = np.linspace(-3.0, 3.0, 121)
        ok = np.stack([nyquist_unstable_poles(10.0**g * L[bad], u) == 0 for g in lk], axis=1)
        dist = np.where(ok, np.abs(lk)[None, :], np.inf)
        j = np.argmin(dist, axis=1)
        has = np.isfinite(dist[np.arange(bad.size), j])
        lo = np.zeros(bad.size)
        hi = np.where(has, lk[j], 0.0)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            st_mid = nyquist_unstable_poles(10.0 ** mid[:, None] * L[bad], u) == 0
            hi = np.where(st_mid, mid, hi)
            lo = np.where(st_mid, lo, mid)
        v_gain = np.maximum(20.0 * np.abs(hi), 1e-9)
        viol[bad] = np.where(has, v_gain, np.minimum(60.0 + 20.0 * np.abs(z1[bad]), 400.0))
    return stable, viol


def monje_evaluate_response(
    structure: Any, P: Any, spec: MonjeSpec | None = None
) -> FOPIDMonjeResult:
    """Monje's figures of any structure from its own ``C(jω)`` (``structure.frequency_response``)
    on the CTC-linearised joint, ``L = C(jω) / (jω)²``.

    The definitions, grid and refinement of :func:`monje_evaluate_fopid` (its numerator ``N``
    is ``C`` here, with ``Tf = 0``: the structure's ``C`` carries its own filter). Stability
    (column 0) by the argument principle on the grid (:func:`nyquist_unstable_poles`: valid
    when ``C`` has no pole in the open right half-plane and its poles and zeros lie well
    inside ``[omega_min, omega_max]``); the violation as in :func:`_response_stability`.

    Parameters
    ----------
    structure : ControllerStructure
        Any structure (built-in or plug-in).
    P : array_like, shape (n, k)
        Parameter rows (columns ``structure.names``).
    spec : MonjeSpec, optional
        Specifications and grid (default ``MonjeSpec()``).

    Returns
    -------
    FOPIDMonjeResult
        ``(n,)`` figures (with the phase slope at ω_cg) and ``(n, 6)`` violations.
    """
    spec = MonjeSpec() if spec is None else spec
    P = structure.check(P)
    n = P.shape[0]

    def num_all(ww):
        return response_rows(structure, P, ww)

    def num_rows(ri, ww):
        return response_rows(structure, P[ri], np.asarray(ww)[:, None])[:, 0]

    figures, (pm, wc, max_t, max_s) = _figures(num_all, num_rows, np.zeros(n), spec)
    u = np.linspace(math.log(spec.omega_min), math.log(spec.omega_max), spec.n_grid)
    w = np.exp(u)
    L = response_rows(structure, P, w[None, :]) / (1j * w[None, :]) ** 2
    stable, stab_v = _response_stability(L, u)
    viol = _violations(spec, stab_v, pm, wc, max_t, max_s)
    return FOPIDMonjeResult(**figures, stable=stable, violations=viol)


def monje_evaluate_structure(
    structure: Any, P: Any, spec: MonjeSpec | None = None, ts: float = 1e-3
) -> MonjeResult:
    """Monje figures for a structure's parameter rows ``P (n, k)`` (what ``delta-monje`` calls).

    ``structure`` is a :class:`~pidgym.controllers.structure_base.ControllerStructure`
    instance or a registered name (default options). Every structure is evaluated from its
    own ``C(jω)`` (:func:`monje_evaluate_response`), except the three whose ``C`` has a closed
    form with an exact stability test, evaluated by their closed forms (same definitions, the
    published figures): the filtered PID (:func:`pidgym.systems.delta.monje.monje_evaluate`,
    Routh), the 2-DOF PID through its feedback PID, and the FOPID
    (:func:`monje_evaluate_fopid`). The choice is by the instance's exact class (a subclass,
    whose ``C`` may differ, takes the generic path), never by name.
    """
    from pidgym.controllers.structures import get_structure

    st = get_structure(structure) if isinstance(structure, str) else structure
    exact = _CLOSED_FORMS.get(type(st))
    if exact is None:
        return monje_evaluate_response(st, P, spec)
    return exact(st, P, spec, ts)


def _pid_closed_form(st: Any, P: Any, spec: MonjeSpec | None, ts: float) -> MonjeResult:
    from pidgym.systems.delta.monje import monje_evaluate

    g = st.gains(P)
    return monje_evaluate(g.kp.ravel(), g.ti.ravel(), g.td.ravel(), g.tf.ravel(), spec)


def _pid2dof_closed_form(st: Any, P: Any, spec: MonjeSpec | None, ts: float) -> MonjeResult:
    from pidgym.systems.delta.monje import monje_evaluate

    P = st.check(P)
    kp, ki, kd = (st.column(P, c) for c in ("kp", "ki", "kd"))
    tf = st.column(P, "tf") if st.tf == "free" else np.full(P.shape[0], st.tf)
    with np.errstate(divide="ignore"):
        ti = np.where(ki > 0, kp / np.where(ki > 0, ki, 1.0), np.inf)
    return monje_evaluate(kp, ti, kd / kp, tf, spec)


def _fopid_closed_form(st: Any, P: Any, spec: MonjeSpec | None, ts: float) -> MonjeResult:
    return monje_evaluate_fopid(P, spec, st, ts)


def _closed_forms() -> dict[type, Any]:
    from pidgym.controllers.structures import PID, PID2DOF

    return {PID: _pid_closed_form, PID2DOF: _pid2dof_closed_form, FOPID: _fopid_closed_form}


_CLOSED_FORMS = _closed_forms()
