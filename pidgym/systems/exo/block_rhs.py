"""The exoskeleton closed-loop derivative on a row block (the branch-free lane).

:func:`_rhs_lane` evaluates the closed-loop derivative of one row of a block's work array
(layout in :mod:`pidgym.systems.exo.block_layout`); it is branch-free (selects for the
configuration flags, :func:`pidgym.sim.sincos.sincos` for the trigonometry) and call-free
(the inlined scalar cores of :mod:`pidgym.systems.exo.robot` and
:mod:`pidgym.systems.exo.pid`), so :func:`_rhs_block`, its loop over the block's rows,
compiles into packed SIMD code. :func:`_human_block` evaluates the human motion the lane reads.
:func:`rhs_kernel` is the derivative of a whole batch at one time (the linearisation path,
:func:`pidgym.systems.exo.simulate.closed_loop_rhs`); the time loop is in
:mod:`pidgym.systems.exo.block`.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.systems.exo.block_layout import (
    AUX_I,
    AUX_QH,
    AUX_T,
    BLK,
    N_ACC,
    N_K,
    N_ODE,
    N_STATE,
    NW,
    OC,
    OG,
    OHA,
    OK1,
    OP,
    OX,
    _load_block,
)
from pidgym.systems.exo.dynamics import _accel_s
from pidgym.systems.exo.human_kernel import _human_row
from pidgym.systems.exo.kinematics import _interaction_s, _trig_row
from pidgym.systems.exo.motor import _bounds_s, _motor_s
from pidgym.systems.exo.pid import (
    CV_AW,
    CV_FILTERED,
    CV_OMEGA_F,
    CV_SIGN,
    CV_TS,
    CV_TT,
    _pid_joint_s,
)
from pidgym.systems.exo.robot import (
    PV_BM,
    PV_G,
    PV_I1,
    PV_I2,
    PV_IMAX,
    PV_JAC_ROBOT,
    PV_JM,
    PV_KE,
    PV_KF,
    PV_KT,
    PV_L1,
    PV_L2,
    PV_LA,
    PV_LAG,
    PV_LG1,
    PV_LG2,
    PV_M1,
    PV_M2,
    PV_RA,
    PV_UMAX,
)


@inline_kernel
def _rhs_lane(r: int, W: np.ndarray, ox: int, oh: int, ok: int) -> None:
    """Closed-loop derivative of row ``r`` of the block: state rows ``ox..``, human rows
    ``oh..`` of ``W`` -> derivative rows ``ok .. ok + N_ODE`` and the auxiliaries (current,
    torque, ``q_H``) at ``ok + AUX_I ..``; gains, plant and controller at ``OG``, ``OP``,
    ``OC``.

    Branch-free (both controller forms are computed and one selected) and call-free: the
    parameters are read into scalars and passed to the scalar cores (``*_s``) of the plant
    and the controller, which are inlined.
    """
    q1 = W[(ox + 0) * BLK + r]
    q2 = W[(ox + 1) * BLK + r]
    w1 = W[(ox + 2) * BLK + r]
    w2 = W[(ox + 3) * BLK + r]
    l1 = W[(OP + PV_L1) * BLK + r]
    l2 = W[(OP + PV_L2) * BLK + r]
    lag = W[(OP + PV_LAG) * BLK + r]
    ra = W[(OP + PV_RA) * BLK + r]
    ke = W[(OP + PV_KE) * BLK + r]
    umax = W[(OP + PV_UMAX) * BLK + r]
    imax = W[(OP + PV_IMAX) * BLK + r]
    s1, c1, s2, c2, s12, c12 = _trig_row(q1, q2)
    t1, t2, td1, td2 = _interaction_s(
        W[(oh + 4) * BLK + r], W[(oh + 5) * BLK + r], W[(oh + 6) * BLK + r],
        W[(oh + 7) * BLK + r], W[(oh + 2) * BLK + r], W[(oh + 3) * BLK + r],
        s1, c1, s12, c12, w1, w2,
        W[(OP + PV_KF) * BLK + r], l1, l2, W[(OP + PV_JAC_ROBOT) * BLK + r],
    )  # fmt: skip
    lo1, hi1 = _bounds_s(w1, imax, lag, ra, ke, umax)
    lo2, hi2 = _bounds_s(w2, imax, lag, ra, ke, umax)
    sg = W[(OC + CV_SIGN) * BLK + r]
    filt = W[(OC + CV_FILTERED) * BLK + r]
    om = W[(OC + CV_OMEGA_F) * BLK + r]
    aw = W[(OC + CV_AW) * BLK + r]
    tt = W[(OC + CV_TT) * BLK + r]
    ia1, za1, fa1 = _pid_joint_s(
        t1, td1, W[(ox + 4) * BLK + r], W[(ox + 8) * BLK + r],
        W[(OG + 0) * BLK + r], W[(OG + 1) * BLK + r], W[(OG + 2) * BLK + r],
        sg, filt, om, aw, tt, lo1, hi1,
    )  # fmt: skip
    ia2, za2, fa2 = _pid_joint_s(
        t2, td2, W[(ox + 5) * BLK + r], W[(ox + 9) * BLK + r],
        W[(OG + 3) * BLK + r], W[(OG + 4) * BLK + r], W[(OG + 5) * BLK + r],
        sg, filt, om, aw, tt, lo2, hi2,
    )  # fmt: skip
    digital = W[(OC + CV_TS) * BLK + r] > 0.0  # the held command, clipped by the drive
    ih1 = W[(ox + 10) * BLK + r]
    ih2 = W[(ox + 11) * BLK + r]
    ih1 = lo1 if ih1 < lo1 else ih1
    ih2 = lo2 if ih2 < lo2 else ih2
    ih1 = hi1 if ih1 > hi1 else ih1
    ih2 = hi2 if ih2 > hi2 else ih2
    ic1 = ih1 if digital else ia1
    ic2 = ih2 if digital else ia2
    la = W[(OP + PV_LA) * BLK + r]
    di1, i1 = _motor_s(ic1, W[(ox + 6) * BLK + r], w1, lag, ra, ke, umax, la)
    di2, i2 = _motor_s(ic2, W[(ox + 7) * BLK + r], w2, lag, ra, ke, umax, la)
    kt = W[(OP + PV_KT) * BLK + r]
    a1, a2 = _accel_s(
        s1, s2, c2, s12, w1, w2, kt * i1 + t1, kt * i2 + t2,
        W[(OP + PV_G) * BLK + r], W[(OP + PV_M1) * BLK + r], W[(OP + PV_M2) * BLK + r], l1,
        W[(OP + PV_LG1) * BLK + r], W[(OP + PV_LG2) * BLK + r], W[(OP + PV_I1) * BLK + r],
        W[(OP + PV_I2) * BLK + r], W[(OP + PV_JM) * BLK + r], W[(OP + PV_BM) * BLK + r],
    )  # fmt: skip
    W[(ok + 0) * BLK + r] = w1
    W[(ok + 1) * BLK + r] = w2
    W[(ok + 2) * BLK + r] = a1
    W[(ok + 3) * BLK + r] = a2
    W[(ok + 4) * BLK + r] = 0.0 if digital else za1
    W[(ok + 5) * BLK + r] = 0.0 if digital else za2
    W[(ok + 6) * BLK + r] = di1
    W[(ok + 7) * BLK + r] = di2
    W[(ok + 8) * BLK + r] = 0.0 if digital else fa1
    W[(ok + 9) * BLK + r] = 0.0 if digital else fa2
    W[(ok + AUX_I) * BLK + r] = i1
    W[(ok + AUX_I + 1) * BLK + r] = i2
    W[(ok + AUX_T) * BLK + r] = t1
    W[(ok + AUX_T + 1) * BLK + r] = t2
    W[(ok + AUX_QH) * BLK + r] = W[(oh + 0) * BLK + r]
    W[(ok + AUX_QH + 1) * BLK + r] = W[(oh + 1) * BLK + r]


@inline_kernel
def _rhs_block(nb: int, W: np.ndarray, ox: int, oh: int, ok: int) -> None:
    """:func:`_rhs_lane` for the ``nb`` rows of a block (the loop LLVM vectorises)."""
    for r in range(nb):
        _rhs_lane(r, W, ox, oh, ok)


@inline_kernel
def _human_block(
    t: float, r0: int, nb: int, tp, seg, seg_n, smp, smp_h, smp_n, W: np.ndarray, oh: int
) -> None:  # fmt: skip
    """Human posture, velocity and the trig of the posture at time ``t`` (s) for the rows
    ``r0 .. r0 + nb - 1`` into the rows ``oh .. oh + N_HUM`` of ``W`` (a scalar loop over the
    motions, then a vectorised one for the trig)."""
    for r in range(nb):
        qh1, qh2, wh1, wh2, _, _ = _human_row(t, tp, r0 + r, seg, seg_n, smp, smp_h, smp_n)
        W[(oh + 0) * BLK + r] = qh1
        W[(oh + 1) * BLK + r] = qh2
        W[(oh + 2) * BLK + r] = wh1
        W[(oh + 3) * BLK + r] = wh2
    for r in range(nb):
        hs1, hc1, _, _, hs12, hc12 = _trig_row(W[(oh + 0) * BLK + r], W[(oh + 1) * BLK + r])
        W[(oh + 4) * BLK + r] = hs1
        W[(oh + 5) * BLK + r] = hc1
        W[(oh + 6) * BLK + r] = hs12
        W[(oh + 7) * BLK + r] = hc12


@kernel
def rhs_kernel(t, x, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n):  # fmt: skip
    """Closed-loop derivative at time ``t`` (s) of every row of ``x (B, 14)``: ``(B, 20)``,
    ``dx/dt`` (zeros for the digital controller's held states 10..13), then the flowing current
    ``i1, i2`` (A), the interaction torque ``T1, T2`` (N·m) and ``q_H`` (rad)."""
    n = x.shape[0]
    out = np.zeros((n, N_K))
    acc = np.zeros((n, N_ACC))
    stop = np.full(n, -1, dtype=np.int64)
    W = np.zeros(NW * BLK)
    for r0 in range(0, n, BLK):
        nb = min(BLK, n - r0)
        _load_block(r0, nb, x, gains, pv, cv, acc, stop, W)
        _human_block(t, r0, nb, tp, seg, seg_n, smp, smp_h, smp_n, W, OHA)
        _rhs_block(nb, W, OX, OHA, OK1)
        for r in range(nb):
            for m in range(N_ODE):
                out[r0 + r, m] = W[(OK1 + m) * BLK + r]
            for m in range(N_STATE, N_K):
                out[r0 + r, m] = W[(OK1 + m) * BLK + r]
    return out
