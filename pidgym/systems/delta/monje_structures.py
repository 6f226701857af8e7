"""Monje's frequency specifications for a FOPID (or PID) on the CTC-linearised Delta joint.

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
    tf = tf1[:, None]
    u = np.linspace(math.log(spec.omega_min), math.log(spec.omega_max), spec.n_grid)
    w = np.exp(u)[None, :]
    N = _num(*cols, w)
    argn = np.unwrap(np.angle(N), axis=1)
    lm = np.log(np.abs(N)) - 2.0 * np.log(w) - 0.5 * np.log1p((tf * w) ** 2)
    ph = -np.pi + argn - np.arctan(tf * w)
    rows_ = np.arange(n)

    def lm_at(ri, ww):
        nn = _num(*(c[ri] for c in cols1), ww)
        return np.log(np.abs(nn)) - 2.0 * np.log(ww) - 0.5 * np.log1p((tf1[ri] * ww) ** 2)

    def ph_at(ri, ww, ref_arg, ref_w):
        nn = _num(*(c[ri] for c in cols1), ww)
        n0 = _num(*(c[ri] for c in cols1), ref_w)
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
        L = _num(*cols, ww) / ((1j * ww) ** 2 * (1.0 + 1j * tf * ww))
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
        + np.angle(_num(*cols, wb) / _num(*cols, w[0, jc][:, None]))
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
    base = dict(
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
    return FOPIDMonjeResult(**base, phase_slope=slope)


def monje_evaluate_structure(
    structure: Any, P: Any, spec: MonjeSpec | None = None, ts: float = 1e-3
) -> MonjeResult:
    """Monje figures for a structure's parameter rows ``P (n, k)`` (what ``delta-monje`` calls).

    ``structure`` is a :class:`~pidgym.controllers.structure_base.ControllerStructure`
    instance or a registered name (default options). ``pid`` and ``pid2dof`` (whose feedback
    part is the PID) go through :func:`pidgym.systems.delta.monje.monje_evaluate`,
    ``fopid`` through :func:`monje_evaluate_fopid`; other structures raise ConfigError.
    """
    from pidgym.controllers.structures import PID, PID2DOF, get_structure
    from pidgym.errors import ConfigError
    from pidgym.systems.delta.monje import monje_evaluate

    st = get_structure(structure) if isinstance(structure, str) else structure
    if isinstance(st, FOPID):
        return monje_evaluate_fopid(P, spec, st, ts)
    if isinstance(st, PID):
        g = st.gains(P)
        return monje_evaluate(g.kp.ravel(), g.ti.ravel(), g.td.ravel(), g.tf.ravel(), spec)
    if isinstance(st, PID2DOF):
        kp, ki, kd, _, _, tf = st._cols(P)
        with np.errstate(divide="ignore"):
            ti = np.where(ki > 0, kp / np.where(ki > 0, ki, 1.0), np.inf)
        return monje_evaluate(kp, ti, kd / kp, tf, spec)
    raise ConfigError(
        f"Monje's specifications are implemented for pid, pid2dof and fopid, not {st.name!r}"
    )
