"""One control sample of a Delta row block: measurement, controller, CTC, delay, saturation.

:func:`control_block` runs sample ``k`` on every row of a block's work array ``W``
(:mod:`pidgym.systems.delta.block_layout`):

1. the divergence test, the measurement ``θm = θ + n_k`` with in-kernel PCG64 noise
   (:mod:`pidgym.systems.delta.noise`) and each joint's input vector
   ``v = [e, r, ṙ, y] = [θd − θm, θd, θ̇d, θm]``;
2. each joint's discrete linear law (:mod:`pidgym.sim.linear_law`: the output
   ``u = C x + D v``, at the first sample after ``x = X0 v``);
3. ``u_cmd = ff·θ̈d + u``, the computed torque (eq. 18) with the model's terms at ``θm``, the
   command fed to the laws (``u_cmd``, or for a law with an observer input while a torque
   saturates and ``delay_steps = 0`` the command the clipped torques realise under the model,
   ``M̂⁻¹(sat(τ) − Ĉθ̇ − N̂)``, :func:`achieved_command_s`), the delay, the anti-windup
   flags for the next sample and the saturation;
4. the law's state update (states with the hold mask kept where the joint's torque was
   saturated at ``k − 1`` in the direction of its error: conditional integration);
5. the logs and the accumulation of the tracking metrics (:func:`_accumulate`).

The row loops are branch-free (selects), so they vectorise (docs/performance.md,
"Round 2b"); the law steps are loops whose innermost loop runs over the block's rows.
"""

from __future__ import annotations

import math

from pidgym.jit import inline_kernel
from pidgym.sim.linear_law import (
    N_INPUTS,
    law_init_block,
    law_output_block,
    law_update_block,
)
from pidgym.systems.delta.block_layout import (
    BLK,
    N_SOURCES,
    NAN,
    OA,
    OAL,
    ODV,
    OFF,
    OFZ,
    OFZN,
    OLIM,
    ON,
    ONA,
    ONF,
    OPM,
    OPP,
    OPT,
    OQ,
    OS,
    OU,
    OV,
    OW,
    RAD2DEG,
    law_rows,
)
from pidgym.systems.delta.computed_torque import ctc_from_terms
from pidgym.systems.delta.dynamics import _clip_row, _dynamics_s
from pidgym.systems.delta.kinematics import _fk_s
from pidgym.systems.delta.noise import pcg64_uniform

__all__ = ["achieved_command_s", "control_block"]


@inline_kernel
def achieved_command_s(M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2, s0, s1, s2):
    """The linearised command (rad/s², 3 joints) that the torques ``s`` (N·m) realise under
    the CTC model whose terms are given (the inverse of eq. 18,
    ``a = M̂⁻¹ (s − Ĉθ̇ − N̂)``), by Cramer's rule on the symmetric 3×3 ``M̂``."""
    r0 = s0 - c0 - n0
    r1 = s1 - c1 - n1
    r2 = s2 - c2 - n2
    k00 = M11 * M22 - M12 * M12
    k01 = M02 * M12 - M01 * M22
    k02 = M01 * M12 - M02 * M11
    k11 = M00 * M22 - M02 * M02
    k12 = M01 * M02 - M00 * M12
    k22 = M00 * M11 - M01 * M01
    det = M00 * k00 + M01 * k01 + M02 * k02
    return (
        (k00 * r0 + k01 * r1 + k02 * r2) / det,
        (k01 * r0 + k11 * r1 + k12 * r2) / det,
        (k02 * r0 + k12 * r1 + k22 * r2) / det,
    )


@inline_kernel
def _model_terms(W, r, th0, th1, th2, v0, v1, v2):
    """The CTC model's dynamics terms of row ``r`` (coefficients at ``OPM``)."""
    return _dynamics_s(
        th0, th1, th2, v0, v1, v2,
        W[(OPM + 0) * BLK + r], W[(OPM + 1) * BLK + r], W[(OPM + 2) * BLK + r],
        W[(OPM + 3) * BLK + r], W[(OPM + 4) * BLK + r], W[(OPM + 5) * BLK + r],
        W[(OPM + 6) * BLK + r],
    )  # fmt: skip


@inline_kernel
def _torque_lane(W, r, ra0, ra1, ra2, first, delayed, realised):
    """Step 3 of :func:`control_block` for row ``r``: ``u_cmd = ff·θ̈d + u``, the computed
    torque, the command fed to the laws (the realised one while a torque saturates when
    ``realised``), the delay, the next sample's freeze flags and the saturation."""
    v0 = W[(OQ + 3) * BLK + r]
    v1 = W[(OQ + 4) * BLK + r]
    v2 = W[(OQ + 5) * BLK + r]
    m0 = W[(OV + 3) * BLK + r]
    m1 = W[(OV + N_SOURCES + 3) * BLK + r]
    m2 = W[(OV + 2 * N_SOURCES + 3) * BLK + r]
    e0 = W[(OV + 0) * BLK + r]
    e1 = W[(OV + N_SOURCES) * BLK + r]
    e2 = W[(OV + 2 * N_SOURCES) * BLK + r]
    ffr = W[OFF * BLK + r]
    u0 = ffr * ra0 + W[(OU + 0) * BLK + r]
    u1 = ffr * ra1 + W[(OU + 1) * BLK + r]
    u2 = ffr * ra2 + W[(OU + 2) * BLK + r]
    M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2 = _model_terms(
        W, r, m0, m1, m2, v0, v1, v2
    )
    t0, t1, t2 = ctc_from_terms(M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2, u0, u1, u2)
    lim = W[OLIM * BLK + r]
    if realised:
        a0, a1, a2 = achieved_command_s(
            M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2,
            _clip_row(t0, lim), _clip_row(t1, lim), _clip_row(t2, lim),
        )  # fmt: skip
        sat = (abs(t0) > lim) | (abs(t1) > lim) | (abs(t2) > lim)
        W[(OW + 0) * BLK + r] = a0 if sat else u0
        W[(OW + N_SOURCES) * BLK + r] = a1 if sat else u1
        W[(OW + 2 * N_SOURCES) * BLK + r] = a2 if sat else u2
    else:
        W[(OW + 0) * BLK + r] = u0
        W[(OW + N_SOURCES) * BLK + r] = u1
        W[(OW + 2 * N_SOURCES) * BLK + r] = u2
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
    W[(OFZN + 0) * BLK + r] = 1.0 if ((abs(t0) >= lim) & (t0 * e0 > 0.0)) else 0.0
    W[(OFZN + 1) * BLK + r] = 1.0 if ((abs(t1) >= lim) & (t1 * e1 > 0.0)) else 0.0
    W[(OFZN + 2) * BLK + r] = 1.0 if ((abs(t2) >= lim) & (t2 * e2 > 0.0)) else 0.0
    W[(OS + 0) * BLK + r] = _clip_row(t0, lim)
    W[(OS + 1) * BLK + r] = _clip_row(t1, lim)
    W[(OS + 2) * BLK + r] = _clip_row(t2, lim)


@inline_kernel
def control_block(k, nr, W, rs, noisy, nx, width, terms, observer, inp, cfg, b0, out):
    """Sample ``k`` of every row of a block (module docstring).

    Parameters
    ----------
    k, nr : int
        Sample index and rows in the block.
    W : (nw * BLK,) float64
        The block's work array (:mod:`pidgym.systems.delta.block_layout`).
    rs : (8, BLK) uint64
        The rows' PCG64 states (advanced when ``noisy``).
    noisy : bool
        Some row of the block has measurement noise.
    nx, width : int
        States and packed numbers of the laws (:func:`~pidgym.systems.delta.block_layout.law_rows`).
    terms : LawTerms
        The laws' non-zero products (:class:`pidgym.sim.linear_law.LawTerms`).
    observer : bool
        Some law has an ``u_cmd`` input (``Bu != 0``): feed it the realised command while a
        torque saturates.
    inp : DeltaBlockInputs
        References (``ref_q``, ``ref_qd``, ``ref_qdd``, ``ref_x`` at row ``k``).
    cfg : DeltaBlockSettings
        ``delay_steps``, ``threshold``, ``want_log``.
    b0 : int
        Batch row of the block's first row.
    out : DeltaBlockOutputs
        ``theta_log``, ``tau_log`` written at ``[b0 + r, k]`` when ``cfg.want_log``.
    """
    oc, ox, _, ot, _ = law_rows(nx, width)
    rq0, rq1, rq2 = inp.ref_q[k, 0], inp.ref_q[k, 1], inp.ref_q[k, 2]
    rd0, rd1, rd2 = inp.ref_qd[k, 0], inp.ref_qd[k, 1], inp.ref_qd[k, 2]
    ra0, ra1, ra2 = inp.ref_qdd[k, 0], inp.ref_qdd[k, 1], inp.ref_qdd[k, 2]
    rx0, rx1, rx2 = inp.ref_x[k, 0], inp.ref_x[k, 1], inp.ref_x[k, 2]
    threshold = cfg.threshold
    fk = float(k)
    if noisy:  # a scalar loop: the integer PCG64 steps stay out of the vector loop
        for r in range(nr):
            a = W[ONA * BLK + r]
            W[(ON + 0) * BLK + r] = pcg64_uniform(rs, r, a)
            W[(ON + 1) * BLK + r] = pcg64_uniform(rs, r, a)
            W[(ON + 2) * BLK + r] = pcg64_uniform(rs, r, a)
    delayed = cfg.delay_steps > 0
    first = k == 0
    # 1. divergence, measurement, the laws' inputs
    for r in range(nr):
        q0 = W[(OQ + 0) * BLK + r]
        q1 = W[(OQ + 1) * BLK + r]
        q2 = W[(OQ + 2) * BLK + r]
        ok = (
            (abs(rq0 - q0) <= threshold)
            & (abs(rq1 - q1) <= threshold)
            & (abs(rq2 - q2) <= threshold)
            & math.isfinite(W[(OQ + 3) * BLK + r])
            & math.isfinite(W[(OQ + 4) * BLK + r])
            & math.isfinite(W[(OQ + 5) * BLK + r])
        )
        was = W[OAL * BLK + r] > 0.5
        W[ODV * BLK + r] = fk if (was & (not ok)) else W[ODV * BLK + r]
        W[OAL * BLK + r] = 1.0 if (was & ok) else 0.0
        m0 = q0 + W[(ON + 0) * BLK + r]
        m1 = q1 + W[(ON + 1) * BLK + r]
        m2 = q2 + W[(ON + 2) * BLK + r]
        W[(OV + 0) * BLK + r] = rq0 - m0
        W[(OV + 1) * BLK + r] = rq0
        W[(OV + 2) * BLK + r] = rd0
        W[(OV + 3) * BLK + r] = m0
        W[(OV + N_SOURCES) * BLK + r] = rq1 - m1
        W[(OV + N_SOURCES + 1) * BLK + r] = rq1
        W[(OV + N_SOURCES + 2) * BLK + r] = rd1
        W[(OV + N_SOURCES + 3) * BLK + r] = m1
        W[(OV + 2 * N_SOURCES) * BLK + r] = rq2 - m2
        W[(OV + 2 * N_SOURCES + 1) * BLK + r] = rq2
        W[(OV + 2 * N_SOURCES + 2) * BLK + r] = rd2
        W[(OV + 2 * N_SOURCES + 3) * BLK + r] = m2
    # 2. the laws' outputs
    for j in range(3):
        if first:
            law_init_block(W, nx, N_INPUTS, oc + j * width, ox + j * nx, OV + j * N_SOURCES)
        law_output_block(W, nx, oc + j * width, ox + j * nx, OV + j * N_SOURCES, OU + j, terms)
    # 3. CTC input (eq. 21), computed torque (eq. 18), the laws' command, delay, saturation;
    # two loops so that each is branch-free (the realised command only for observers)
    if observer & (not delayed):
        for r in range(nr):
            _torque_lane(W, r, ra0, ra1, ra2, first, delayed, True)
    else:
        for r in range(nr):
            _torque_lane(W, r, ra0, ra1, ra2, first, delayed, False)
    # 4. the laws' state update with this sample's freeze flags, then the next sample's
    for j in range(3):
        law_update_block(
            W, nx, N_INPUTS, oc + j * width, ox + j * nx, OV + j * N_SOURCES, OFZ + j, ot, terms
        )
    for j in range(3):
        for r in range(nr):
            W[(OFZ + j) * BLK + r] = W[(OFZN + j) * BLK + r]
    # 5. metrics (those of tracking_metrics_k) over the samples before divergence
    for r in range(nr):
        q0 = W[(OQ + 0) * BLK + r]
        q1 = W[(OQ + 1) * BLK + r]
        q2 = W[(OQ + 2) * BLK + r]
        w = W[OAL * BLK + r] > 0.5
        x, y, z = _fk_s(
            q0, q1, q2, W[(OPP + 0) * BLK + r], W[(OPP + 1) * BLK + r], W[(OPP + 2) * BLK + r]
        )
        _accumulate(W, r, 0, w, RAD2DEG * (rq0 - q0), 1e3 * (rx0 - x), W[(OS + 0) * BLK + r])
        _accumulate(W, r, 1, w, RAD2DEG * (rq1 - q1), 1e3 * (rx1 - y), W[(OS + 1) * BLK + r])
        _accumulate(W, r, 2, w, RAD2DEG * (rq2 - q2), 1e3 * (rx2 - z), W[(OS + 2) * BLK + r])
    if cfg.want_log:
        for r in range(nr):
            w = W[OAL * BLK + r] > 0.5
            b = b0 + r
            for j in range(3):
                out.theta_log[b, k, j] = W[(OQ + j) * BLK + r] if w else NAN
                out.tau_log[b, k, j] = W[(OS + j) * BLK + r] if w else NAN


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
