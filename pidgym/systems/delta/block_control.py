"""One control sample of a Delta row block: measurement, PID, CTC, delay, saturation, metrics.

:func:`_control_block` runs sample ``k`` on every row of a block's work array ``W``
(:mod:`pidgym.systems.delta.block_layout`): the divergence test, the measurement with in-kernel
PCG64 noise (:mod:`pidgym.systems.delta.noise`), the filtered PID (:func:`_pid_lane`), the
computed torque (:func:`_ctc_lane`), the delay, anti-windup and saturation, the logs and the
accumulation of the tracking metrics (:func:`_accumulate`). The loop bodies are branch-free,
so the row loops vectorise (docs/performance.md, "Round 2b").
"""

from __future__ import annotations

import math

from pidgym.controllers.pid import pid_output_s, pid_update_s
from pidgym.jit import inline_kernel, kernel
from pidgym.systems.delta.block_layout import (
    _NAN,
    _RAD2DEG,
    BLK,
    OA,
    OAL,
    OCF,
    ODV,
    OFF,
    OFZ,
    OLIM,
    ON,
    ONA,
    ONF,
    OPM,
    OPP,
    OPT,
    OQ,
    OS,
    OST,
)
from pidgym.systems.delta.computed_torque import ctc_from_terms
from pidgym.systems.delta.dynamics import _clip_row, _dynamics_s
from pidgym.systems.delta.kinematics import _fk_s
from pidgym.systems.delta.noise import pcg64_uniform


@inline_kernel
def _pid_lane(W, r, j, e, fz):
    """Filtered PID of joint ``j`` of row ``r`` (the arithmetic of
    :func:`pidgym.controllers.pid.pid_joint_output_k` then :func:`pid_joint_update_k`): the
    output ``u``; the state advances in place, the integrator held when ``fz != 0``."""
    o = (OCF + 7 * j) * BLK + r
    oe = (OST + 2 * j) * BLK + r
    oi = oe + BLK
    ef = W[oe]
    ii = W[oi]
    u = pid_output_s(W[o + 4 * BLK], W[o + 5 * BLK], W[o + 6 * BLK], ef, ii, e)
    W[oe], W[oi] = pid_update_s(W[o], W[o + 1 * BLK], W[o + 2 * BLK], W[o + 3 * BLK], ef, ii, e, fz)
    return u


@inline_kernel
def _ctc_lane(W, r, th0, th1, th2, v0, v1, v2, u0, u1, u2):
    """Computed torque of row ``r`` with the model coefficients at ``OPM`` (the arithmetic of
    :func:`pidgym.systems.delta.computed_torque.ctc_row`), N·m."""
    M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2 = _dynamics_s(
        th0, th1, th2, v0, v1, v2,
        W[(OPM + 0) * BLK + r], W[(OPM + 1) * BLK + r], W[(OPM + 2) * BLK + r],
        W[(OPM + 3) * BLK + r], W[(OPM + 4) * BLK + r], W[(OPM + 5) * BLK + r],
        W[(OPM + 6) * BLK + r],
    )  # fmt: skip
    return ctc_from_terms(M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2, u0, u1, u2)


@kernel
def _control_block(k, nr, W, rs, noisy, ref_q, ref_qdd, ref_X, delay_steps, threshold, b0,
                   want_log, theta_log, tau_log):  # fmt: skip
    """Sample ``k`` of every row of a block (work array ``W``): divergence test, measurement
    (with in-kernel noise from the PCG64 states ``rs (8, nr)``), PID, CTC, delay, anti-windup,
    saturation, logs and metric accumulation."""
    rq0, rq1, rq2 = ref_q[k, 0], ref_q[k, 1], ref_q[k, 2]
    ra0, ra1, ra2 = ref_qdd[k, 0], ref_qdd[k, 1], ref_qdd[k, 2]
    rx0, rx1, rx2 = ref_X[k, 0], ref_X[k, 1], ref_X[k, 2]
    fk = float(k)
    if noisy:  # a scalar loop: the integer PCG64 steps stay out of the vector loop
        for r in range(nr):
            a = W[ONA * BLK + r]
            W[(ON + 0) * BLK + r] = pcg64_uniform(rs, r, a)
            W[(ON + 1) * BLK + r] = pcg64_uniform(rs, r, a)
            W[(ON + 2) * BLK + r] = pcg64_uniform(rs, r, a)
    delayed = delay_steps > 0
    first = k == 0
    for r in range(nr):
        q0 = W[(OQ + 0) * BLK + r]
        q1 = W[(OQ + 1) * BLK + r]
        q2 = W[(OQ + 2) * BLK + r]
        v0 = W[(OQ + 3) * BLK + r]
        v1 = W[(OQ + 4) * BLK + r]
        v2 = W[(OQ + 5) * BLK + r]
        ok = (
            (abs(rq0 - q0) <= threshold)
            & (abs(rq1 - q1) <= threshold)
            & (abs(rq2 - q2) <= threshold)
            & math.isfinite(v0)
            & math.isfinite(v1)
            & math.isfinite(v2)
        )
        was = W[OAL * BLK + r] > 0.5
        W[ODV * BLK + r] = fk if (was & (not ok)) else W[ODV * BLK + r]
        W[OAL * BLK + r] = 1.0 if (was & ok) else 0.0
        # measurement, PID (eq. 22), CTC input (eq. 21) and computed torque (eq. 18)
        m0 = q0 + W[(ON + 0) * BLK + r]
        m1 = q1 + W[(ON + 1) * BLK + r]
        m2 = q2 + W[(ON + 2) * BLK + r]
        e0 = rq0 - m0
        e1 = rq1 - m1
        e2 = rq2 - m2
        ffr = W[OFF * BLK + r]
        u0 = ffr * ra0 + _pid_lane(W, r, 0, e0, W[(OFZ + 0) * BLK + r])
        u1 = ffr * ra1 + _pid_lane(W, r, 1, e1, W[(OFZ + 1) * BLK + r])
        u2 = ffr * ra2 + _pid_lane(W, r, 2, e2, W[(OFZ + 2) * BLK + r])
        t0, t1, t2 = _ctc_lane(W, r, m0, m1, m2, v0, v1, v2, u0, u1, u2)  # eq. 18
        # delay: the torque computed at k is applied from k + 1
        p0 = t0 if first else W[(OPT + 0) * BLK + r]
        p1 = t1 if first else W[(OPT + 1) * BLK + r]
        p2 = t2 if first else W[(OPT + 2) * BLK + r]
        W[(OPT + 0) * BLK + r] = t0
        W[(OPT + 1) * BLK + r] = t1
        W[(OPT + 2) * BLK + r] = t2
        t0 = p0 if delayed else t0
        t1 = p1 if delayed else t1
        t2 = p2 if delayed else t2
        lim = W[OLIM * BLK + r]
        W[(OFZ + 0) * BLK + r] = 1.0 if ((abs(t0) >= lim) & (t0 * e0 > 0.0)) else 0.0
        W[(OFZ + 1) * BLK + r] = 1.0 if ((abs(t1) >= lim) & (t1 * e1 > 0.0)) else 0.0
        W[(OFZ + 2) * BLK + r] = 1.0 if ((abs(t2) >= lim) & (t2 * e2 > 0.0)) else 0.0
        W[(OS + 0) * BLK + r] = _clip_row(t0, lim)
        W[(OS + 1) * BLK + r] = _clip_row(t1, lim)
        W[(OS + 2) * BLK + r] = _clip_row(t2, lim)
    # metrics (those of tracking_metrics_k) over the samples before divergence
    for r in range(nr):
        q0 = W[(OQ + 0) * BLK + r]
        q1 = W[(OQ + 1) * BLK + r]
        q2 = W[(OQ + 2) * BLK + r]
        w = W[OAL * BLK + r] > 0.5
        x, y, z = _fk_s(
            q0, q1, q2, W[(OPP + 0) * BLK + r], W[(OPP + 1) * BLK + r], W[(OPP + 2) * BLK + r]
        )
        _accumulate(W, r, 0, w, _RAD2DEG * (rq0 - q0), 1e3 * (rx0 - x), W[(OS + 0) * BLK + r])
        _accumulate(W, r, 1, w, _RAD2DEG * (rq1 - q1), 1e3 * (rx1 - y), W[(OS + 1) * BLK + r])
        _accumulate(W, r, 2, w, _RAD2DEG * (rq2 - q2), 1e3 * (rx2 - z), W[(OS + 2) * BLK + r])
    if want_log:
        for r in range(nr):
            w = W[OAL * BLK + r] > 0.5
            b = b0 + r
            for j in range(3):
                theta_log[b, k, j] = W[(OQ + j) * BLK + r] if w else _NAN
                tau_log[b, k, j] = W[(OS + j) * BLK + r] if w else _NAN


@inline_kernel
def _accumulate(W, r, j, w, ej, ec, tj):
    """Add sample errors of joint/axis ``j`` (deg, mm, N·m) to row ``r``'s sums when ``w``.

    Rows ``OA + 3 i + j`` of ``W`` for metric ``i`` of
    :data:`~pidgym.systems.delta.metrics.METRIC_NAMES` (sums of squares and of ``|e|``, running
    maxima); ``ONF + 3 m + j`` flag NaN maxima."""
    aj = abs(ej)
    ac = abs(ec)
    at = abs(tj)
    o = (OA + j) * BLK + r
    n = (ONF + j) * BLK + r
    W[o] += ej * ej if w else 0.0
    W[o + 6 * BLK] += ec * ec if w else 0.0
    W[o + 12 * BLK] += aj if w else 0.0
    W[o + 21 * BLK] += tj * tj if w else 0.0
    W[o + 3 * BLK] = aj if (w & (aj > W[o + 3 * BLK])) else W[o + 3 * BLK]
    W[o + 9 * BLK] = ac if (w & (ac > W[o + 9 * BLK])) else W[o + 9 * BLK]
    W[o + 18 * BLK] = at if (w & (at > W[o + 18 * BLK])) else W[o + 18 * BLK]
    W[n] = 1.0 if (w & (aj != aj)) else W[n]
    W[n + 3 * BLK] = 1.0 if (w & (ac != ac)) else W[n + 3 * BLK]
    W[n + 6 * BLK] = 1.0 if (w & (at != at)) else W[n + 6 * BLK]
