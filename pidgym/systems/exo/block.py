"""The exoskeleton closed loop on blocks of rows: the one per-sample body of the simulation.

:func:`advance_kernel` advances the rows of a batch over the samples ``k0 <= k < k1``; the
one-shot :func:`pidgym.systems.exo.simulate.simulate_exo` calls it once (``k0 = 0``,
``k1 = n_steps + 1``) and :class:`pidgym.systems.exo.segment.ExoSegments` once per segment, so
both run the same code.

Layout (docs/performance.md, "Round 2: exoskeleton row blocks"): the rows are cut into blocks
of at most ``block`` rows (one numba thread per block, ``prange``). Inside a block every
variable is a structure of arrays, ``X[m, r]`` for state ``m`` of row ``r``, the parameters,
gains and controller configuration as Fortran-ordered ``(rows, n)`` arrays (so the row
helpers' ``pv[b, k]`` is unit-stride across rows), and the time loop is outside: per RK4 stage
one loop over the block's rows evaluates :func:`~pidgym.systems.exo.block_rhs._rhs_lane`, which is
branch-free (selects for the configuration flags, :func:`pidgym.sim.sincos.sincos` for the
trigonometry), so LLVM compiles it into packed SIMD code. The human motion, which does not
depend on the state, is evaluated once per distinct time (``t + dt/2`` serves RK4's stages 2
and 3) and not at all once every row's motion has become constant (from ``t = 0`` for steps,
after the last segment of a minimum-jerk chain: :func:`_static_after`).

Per sample (as :func:`pidgym.systems.exo.simulate.simulate_exo`'s docstring states): the digital
controller's sample where due (a scalar loop), the divergence check, the accumulators
``sum e^2, sum |e|, max |e|, max |i|`` per joint and, when ``rec`` has room, the time series;
a row whose divergence is detected at sample ``k`` stops there (``stop[b] = k``, its state and
accumulators frozen; the block's other rows go on).

This module holds that time loop (:func:`advance_kernel`, :func:`_advance_block`), the
per-sample divergence check and accumulation (:func:`_check_block`) and the digital
controller's sample (:func:`_digital_sample`); the work-array layout and its RK4 data movement
are in :mod:`pidgym.systems.exo.block_layout`, the closed-loop derivative in
:mod:`pidgym.systems.exo.block_rhs`.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel, parallel_kernel, prange
from pidgym.systems.exo.block_layout import (
    AUX_I,
    AUX_QH,
    AUX_T,
    BLK,
    N_ACC,
    N_HUM,
    N_STATE,
    NW,
    OA,
    OBAD,
    OC,
    OG,
    OHA,
    OHB,
    OHC,
    OK1,
    OK2,
    OK3,
    OK4,
    OLIVE,
    OP,
    OX,
    OXT,
    REC_COLS,
    _copy_rows,
    _load_block,
    _stage_block,
    _update_block,
)
from pidgym.systems.exo.block_rhs import _human_block, _rhs_block
from pidgym.systems.exo.human_kernel import KIND_SEGMENTS, KIND_STEP, TP_KIND, TP_TABLE
from pidgym.systems.exo.linear_law import law_sample_row
from pidgym.systems.exo.motor import _bounds_row, _bounds_s
from pidgym.systems.exo.pid import CV_AW, CV_SIGN, CV_SIZE, CV_TS, CV_TT, pid_sample_row
from pidgym.systems.exo.robot import PV_IMAX, PV_KE, PV_LAG, PV_RA, PV_SIZE, PV_UMAX


@inline_kernel
def _check_block(nb: int, W: np.ndarray, err_lim: float, vel_lim: float) -> int:
    """Accumulate the current sample of the live rows (state ``OX``, auxiliaries of ``OK1``)
    into the rows ``OA..`` and flag divergence (row ``OBAD``: 1 = diverges here); returns the
    number of rows that diverge here."""
    nbad = 0
    for r in range(nb):
        live = W[OLIVE * BLK + r] > 0.5
        fin = 0.0
        for m in range(N_STATE):
            fin += W[(OX + m) * BLK + r] - W[(OX + m) * BLK + r]  # NaN if one is not finite
        e1 = W[(OX + 0) * BLK + r] - W[(OK1 + AUX_QH) * BLK + r]
        e2 = W[(OX + 1) * BLK + r] - W[(OK1 + AUX_QH + 1) * BLK + r]
        ae1 = abs(e1)
        ae2 = abs(e2)
        ai1 = abs(W[(OK1 + AUX_I) * BLK + r])
        ai2 = abs(W[(OK1 + AUX_I + 1) * BLK + r])
        a0 = W[(OA + 0) * BLK + r]
        a1 = W[(OA + 1) * BLK + r]
        a2 = W[(OA + 2) * BLK + r]
        a3 = W[(OA + 3) * BLK + r]
        a4 = W[(OA + 4) * BLK + r]
        a5 = W[(OA + 5) * BLK + r]
        a6 = W[(OA + 6) * BLK + r]
        a7 = W[(OA + 7) * BLK + r]
        W[(OA + 0) * BLK + r] = a0 + e1 * e1 if live else a0
        W[(OA + 1) * BLK + r] = a1 + e2 * e2 if live else a1
        W[(OA + 2) * BLK + r] = a2 + ae1 if live else a2
        W[(OA + 3) * BLK + r] = a3 + ae2 if live else a3
        W[(OA + 4) * BLK + r] = ae1 if live and ae1 > a4 else a4
        W[(OA + 5) * BLK + r] = ae2 if live and ae2 > a5 else a5
        W[(OA + 6) * BLK + r] = ai1 if live and ai1 > a6 else a6
        W[(OA + 7) * BLK + r] = ai2 if live and ai2 > a7 else a7
        ok = (
            (fin == 0.0)
            & (ae1 <= err_lim)
            & (ae2 <= err_lim)
            & (abs(W[(OX + 2) * BLK + r]) <= vel_lim)
            & (abs(W[(OX + 3) * BLK + r]) <= vel_lim)
        )
        flag = live and not ok
        W[OBAD * BLK + r] = 1.0 if flag else 0.0
        nbad += 1 if flag else 0
    return nbad


@kernel
def _static_after(tp: np.ndarray, b: int, seg: np.ndarray, seg_n: np.ndarray) -> float:
    """Time (s) from which row ``b``'s human motion is constant: ``-inf`` for a step, the end
    of the last minimum-jerk segment (the same float expression ``t0 + duration`` that
    :func:`pidgym.systems.exo.human_kernel._human_row` compares with), ``inf`` otherwise."""
    kind = tp[b, TP_KIND]
    if kind == KIND_STEP:
        return -np.inf
    if kind == KIND_SEGMENTS:
        k = int(tp[b, TP_TABLE])
        ns = int(seg_n[k])
        if ns == 0:
            return -np.inf
        return seg[k, ns - 1, 0] + seg[k, ns - 1, 1]
    return np.inf


@kernel
def _advance_block(
    r0, nb, k0, k1, xs, gains, pv, cv, coef, bias, xc, tp, seg, seg_n, smp, smp_h, smp_n,
    dt, n_steps, rec_every, err_lim, vel_lim, rec, acc, stop,
):  # fmt: skip
    """Advance the rows ``r0 .. r0 + nb - 1`` (``nb <= BLK``) over the samples
    ``k0 <= k < k1`` in place (arguments as for :func:`advance_kernel`)."""
    W = np.zeros(NW * BLK)
    _load_block(r0, nb, xs, gains, pv, cv, acc, stop, W)
    nctrl = np.zeros(nb, dtype=np.int64)
    scratch = (np.empty((2, 2)), np.empty((1, 2, 4)), np.empty((1, 2)), np.empty((1, 2)))
    n_alive = 0
    t_static = -np.inf  # from then on every row's human motion is constant
    for r in range(nb):
        b = r0 + r
        n_alive += 1 if stop[b] < 0 else 0
        ts = cv[b, CV_TS]
        nctrl[r] = int(round(ts / dt)) if ts > 0.0 else 0
        t_static = max(t_static, _static_after(tp, b, seg, seg_n))
    if n_alive == 0:
        return
    any_digital = nctrl.max() > 0
    n_rec = rec.shape[1]
    full_rec = rec.shape[2] >= REC_COLS
    _human_block(k0 * dt, r0, nb, tp, seg, seg_n, smp, smp_h, smp_n, W, OHC)
    _copy_rows(nb, W, OHC, OHA, N_HUM)
    _copy_rows(nb, W, OHC, OHB, N_HUM)
    frozen = k0 * dt >= t_static  # the three human buffers hold the constant posture
    _rhs_block(nb, W, OX, OHC, OK1)
    for k in range(k0, k1):
        # ---- digital controller samples (zero-order hold until the next one)
        if any_digital:
            sampled = False
            for r in range(nb):
                if W[OLIVE * BLK + r] > 0.5 and nctrl[r] > 0 and k % nctrl[r] == 0:
                    sampled = True
                    _digital_sample(r, r0 + r, W, coef, bias, xc, scratch)
            if sampled:
                _rhs_block(nb, W, OX, OHC, OK1)
        # ---- sample t_k: accumulate, record, check divergence
        nbad = _check_block(nb, W, err_lim, vel_lim)
        if k % rec_every == 0 and k // rec_every < n_rec:
            i = k // rec_every
            for r in range(nb):
                if W[OLIVE * BLK + r] > 0.5:
                    rec[r0 + r, i, 0] = W[(OX + 0) * BLK + r]
                    rec[r0 + r, i, 1] = W[(OX + 1) * BLK + r]
                    if full_rec:
                        rec[r0 + r, i, 2] = W[(OK1 + AUX_QH) * BLK + r]
                        rec[r0 + r, i, 3] = W[(OK1 + AUX_QH + 1) * BLK + r]
                        rec[r0 + r, i, 4] = W[(OK1 + AUX_I) * BLK + r]
                        rec[r0 + r, i, 5] = W[(OK1 + AUX_I + 1) * BLK + r]
        if nbad > 0:
            for r in range(nb):
                if W[OBAD * BLK + r] > 0.5:
                    stop[r0 + r] = k
                    W[OLIVE * BLK + r] = 0.0
                    n_alive -= 1
                    for m in range(N_STATE):
                        xs[r0 + r, m] = W[(OX + m) * BLK + r]
            if n_alive == 0:
                break
        if k == n_steps:
            break
        # ---- RK4 step t_k -> t_{k+1}
        t = k * dt
        tn = (k + 1) * dt
        if not frozen:
            _human_block(t + 0.5 * dt, r0, nb, tp, seg, seg_n, smp, smp_h, smp_n, W, OHA)
            _human_block(t + dt, r0, nb, tp, seg, seg_n, smp, smp_h, smp_n, W, OHB)
            if tn != t + dt:
                _human_block(tn, r0, nb, tp, seg, seg_n, smp, smp_h, smp_n, W, OHC)
            else:
                _copy_rows(nb, W, OHB, OHC, N_HUM)
            frozen = t + 0.5 * dt >= t_static and tn >= t_static and t + dt >= t_static
        _stage_block(nb, W, OK1, 0.5 * dt)
        _rhs_block(nb, W, OXT, OHA, OK2)
        _stage_block(nb, W, OK2, 0.5 * dt)
        _rhs_block(nb, W, OXT, OHA, OK3)
        _stage_block(nb, W, OK3, dt)
        _rhs_block(nb, W, OXT, OHB, OK4)
        _update_block(nb, W, dt / 6.0)
        _rhs_block(nb, W, OX, OHC, OK1)
    for r in range(nb):
        b = r0 + r
        for m in range(N_ACC):
            acc[b, m] = W[(OA + m) * BLK + r]
        if W[OLIVE * BLK + r] > 0.5:
            for m in range(N_STATE):
                xs[b, m] = W[(OX + m) * BLK + r]


@kernel
def _plant_row(r: int, W: np.ndarray) -> np.ndarray:
    """The packed plant row of block row ``r`` as a ``(1, PV_SIZE)`` array."""
    pv_r = np.empty((1, PV_SIZE))
    for m in range(PV_SIZE):
        pv_r[0, m] = W[(OP + m) * BLK + r]
    return pv_r


@kernel
def _digital_sample(
    r: int,
    b: int,
    W: np.ndarray,
    coef: np.ndarray,
    bias: np.ndarray,
    xc: np.ndarray,
    scratch: tuple,
) -> None:
    """One sample of the digital controller for row ``r`` of the block, batch row ``b`` (both
    joints), from the interaction torque of the current derivative rows ``OK1``: with a law
    (``xc`` has states, :mod:`pidgym.systems.exo.linear_law`) its sample updates ``xc[b]``,
    otherwise the digital PID updates the previous error, integrator and derivative states of
    ``W``; either way the held command of ``W`` is set (``scratch``: the law's bounds, input,
    command and freeze arrays)."""
    if xc.shape[2] > 0:
        bnd, v, uc, fz = scratch
        for j in range(2):
            bnd[j, 0], bnd[j, 1] = _bounds_s(
                W[(OX + 2 + j) * BLK + r], W[(OP + PV_IMAX) * BLK + r], W[(OP + PV_LAG) * BLK + r],
                W[(OP + PV_RA) * BLK + r], W[(OP + PV_KE) * BLK + r], W[(OP + PV_UMAX) * BLK + r],
            )  # fmt: skip
        W[(OX + 10) * BLK + r], W[(OX + 11) * BLK + r] = law_sample_row(
            b, W[(OK1 + AUX_T) * BLK + r], W[(OK1 + AUX_T + 1) * BLK + r],
            W[(OC + CV_SIGN) * BLK + r], bnd, W[(OC + CV_AW) * BLK + r],
            W[(OC + CV_TT) * BLK + r], W[(OC + CV_TS) * BLK + r], coef, bias, xc, v, uc, fz,
        )  # fmt: skip
        return
    pv_r = _plant_row(r, W)
    g_r = np.empty((1, 6))
    cv_r = np.empty((1, CV_SIZE))
    for m in range(6):
        g_r[0, m] = W[(OG + m) * BLK + r]
    for m in range(CV_SIZE):
        cv_r[0, m] = W[(OC + m) * BLK + r]
    for j in range(2):
        lo, hi = _bounds_row(W[(OX + 2 + j) * BLK + r], pv_r, 0)
        ic, e, zn, d = pid_sample_row(
            j, W[(OK1 + AUX_T + j) * BLK + r], W[(OX + 12 + j) * BLK + r],
            W[(OX + 4 + j) * BLK + r], W[(OX + 8 + j) * BLK + r], g_r, cv_r, 0, lo, hi,
        )  # fmt: skip
        W[(OX + 10 + j) * BLK + r] = ic
        W[(OX + 12 + j) * BLK + r] = e
        W[(OX + 4 + j) * BLK + r] = zn
        W[(OX + 8 + j) * BLK + r] = d


@parallel_kernel
def advance_kernel(
    k0, k1, xs, gains, pv, cv, coef, bias, xc, tp, seg, seg_n, smp, smp_h, smp_n,
    dt, n_steps, rec_every, err_lim, vel_lim, rec, acc, stop, block,
):  # fmt: skip
    """Advance every row over the samples ``k0 <= k < k1`` in place, blocks of ``block``
    (<= ``BLK``) rows in parallel.

    Parameters
    ----------
    k0, k1 : int
        First sample and one past the last (``0 <= k0 < k1 <= n_steps + 1``).
    xs : (B, 14)
        States (module docstring of :mod:`pidgym.systems.exo.simulate`), read and written.
    gains (B, 6), pv (B, PV_SIZE), cv (B, CV_SIZE)
        Gains, packed plant and controller rows (this segment's).
    coef, bias, xc
        Packed discrete controller laws ``(B, 2, width)``, bias currents ``(B, 2)`` and the
        laws' states ``(B, 2, nx)`` (:mod:`pidgym.systems.exo.linear_law`; ``xc`` read and
        written); with ``nx = 0`` (:func:`~pidgym.systems.exo.linear_law.empty_law`) the rows
        run the exoskeleton's PID.
    tp, seg, seg_n, smp, smp_h, smp_n
        Packed human motions (:func:`pidgym.systems.exo.human_pack.pack_motions`).
    dt : float
        RK4 step, s; ``n_steps`` the episode's last sample.
    rec_every : int
        Recording period in samples; ``rec (B, n_rec, 6)`` is written at samples
        ``i * rec_every`` with ``i < n_rec`` (pass ``n_rec = 0`` to record nothing;
        ``(B, n_rec, 2)`` records ``q_M`` only).
    err_lim, vel_lim : float
        Divergence limits, rad and rad/s.
    acc : (B, 8)
        The episode's accumulators, updated; ``stop (B,)`` the divergence samples (-1: none).
    block : int
        Rows per block, ``1 <= block <= BLK``.
    """
    n = xs.shape[0]
    bs = min(max(block, 1), BLK)
    n_blocks = (n + bs - 1) // bs
    for ib in prange(n_blocks):
        r0 = ib * bs
        nb = min(bs, n - r0)
        _advance_block(
            r0, nb, k0, k1, xs, gains, pv, cv, coef, bias, xc, tp, seg, seg_n, smp, smp_h, smp_n,
            dt, n_steps, rec_every, err_lim, vel_lim, rec, acc, stop,
        )  # fmt: skip
