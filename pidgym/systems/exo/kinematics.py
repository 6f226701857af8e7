"""Exoskeleton wrist kinematics and the human-robot interaction torque (rows and kernels).

Holds the scalar row helpers ``_trig_row`` (sines/cosines of ``q1, q2, q1 + q2``),
``_kin_s``/``_kin_row`` (wrist position ``p(q)``, ``J = dp/dq``, ``dJ/dt``) and
``_interaction_s``/``_interaction_row`` (``T = J^T k_f (p(q_H) - p(q_M))`` and ``dT/dt``),
and the batched kernels :func:`forward_kinematics_kernel`, :func:`jacobian_kernel` and
:func:`interaction_kernel` looping over the rows of ``(batch, n)`` arrays.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.sim.sincos import sincos
from pidgym.systems.exo.params import PV_JAC_ROBOT, PV_KF, PV_L1, PV_L2

__all__ = ["forward_kinematics_kernel", "interaction_kernel", "jacobian_kernel"]


@inline_kernel
def _trig_row(q1: float, q2: float) -> tuple[float, float, float, float, float, float]:
    """``(sin q1, cos q1, sin q2, cos q2, sin(q1+q2), cos(q1+q2))`` from two branch-free
    :func:`~pidgym.sim.sincos.sincos` calls (vectorisable; within 2.3e-16 of libm)."""
    s1, c1 = sincos(q1)
    s2, c2 = sincos(q2)
    return s1, c1, s2, c2, s1 * c2 + c1 * s2, c1 * c2 - s1 * s2


# Scalar cores (``*_s``: floats in, floats out, parameters as floats) are the formulas; the
# ``*_row(..., pv, b)`` forms read row ``b`` of a packed ``pv`` and call them. The SIMD block
# kernel of the simulation calls the cores with parameters already in registers.
@inline_kernel
def _kin_s(
    s1: float, c1: float, s12: float, c12: float, w1: float, w2: float, l1: float, l2: float
) -> tuple[float, float, float, float, float, float, float, float, float, float]:
    """Wrist position ``p(q)``, ``J = dp/dq`` and ``dJ/dt`` along ``(w1, w2)``.

    Takes the trig of ``q1`` and ``q1 + q2`` and the link lengths (m); returns
    ``(p1, p2, J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22)``.
    """
    w12 = w1 + w2
    return (
        l1 * s1 + l2 * s12,
        -l1 * c1 - l2 * c12,
        l1 * c1 + l2 * c12,
        l2 * c12,
        l1 * s1 + l2 * s12,
        l2 * s12,
        -l1 * s1 * w1 - l2 * s12 * w12,
        -l2 * s12 * w12,
        l1 * c1 * w1 + l2 * c12 * w12,
        l2 * c12 * w12,
    )


@inline_kernel
def _kin_row(
    s1: float, c1: float, s12: float, c12: float, w1: float, w2: float, pv: np.ndarray, b: int
) -> tuple[float, float, float, float, float, float, float, float, float, float]:
    """:func:`_kin_s` with the lengths of row ``b`` of ``pv``."""
    return _kin_s(s1, c1, s12, c12, w1, w2, pv[b, PV_L1], pv[b, PV_L2])


@inline_kernel
def _interaction_row(
    qh1: float,
    qh2: float,
    wh1: float,
    wh2: float,
    ms1: float,
    mc1: float,
    ms12: float,
    mc12: float,
    wm1: float,
    wm2: float,
    pv: np.ndarray,
    b: int,
) -> tuple[float, float, float, float]:
    """Row form of :func:`interaction_kernel`; the robot posture enters through its trig
    ``sin q1, cos q1, sin(q1+q2), cos(q1+q2)`` (shared with the dynamics in the simulation)."""
    hs1, hc1, _, _, hs12, hc12 = _trig_row(qh1, qh2)
    return _interaction_s(
        hs1, hc1, hs12, hc12, wh1, wh2, ms1, mc1, ms12, mc12, wm1, wm2,
        pv[b, PV_KF], pv[b, PV_L1], pv[b, PV_L2], pv[b, PV_JAC_ROBOT],
    )  # fmt: skip


@inline_kernel
def _interaction_s(
    hs1: float, hc1: float, hs12: float, hc12: float, wh1: float, wh2: float,
    ms1: float, mc1: float, ms12: float, mc12: float, wm1: float, wm2: float,
    kf: float, l1: float, l2: float, jac_robot: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """Interaction torques ``(T1, T2, dT1/dt, dT2/dt)`` (N·m, N·m/s) from the trig of both
    postures (the human's ``sin qh1, cos qh1, sin(qh1+qh2), cos(qh1+qh2)`` and the robot's),
    both velocities, ``K_f`` (N/m), the lengths (m) and the Jacobian flag (1: at ``q_M``)."""
    ph1, ph2, h11, h12, h21, h22, hd11, hd12, hd21, hd22 = _kin_s(
        hs1, hc1, hs12, hc12, wh1, wh2, l1, l2
    )
    pm1, pm2, r11, r12, r21, r22, rd11, rd12, rd21, rd22 = _kin_s(
        ms1, mc1, ms12, mc12, wm1, wm2, l1, l2
    )
    f1 = kf * (ph1 - pm1)
    f2 = kf * (ph2 - pm2)
    # rate of the spring force: Cartesian velocity of the human's minus the robot's wrist
    fd1 = kf * (h11 * wh1 + h12 * wh2 - r11 * wm1 - r12 * wm2)
    fd2 = kf * (h21 * wh1 + h22 * wh2 - r21 * wm1 - r22 * wm2)
    rob = jac_robot > 0.5
    j11 = r11 if rob else h11
    j12 = r12 if rob else h12
    j21 = r21 if rob else h21
    j22 = r22 if rob else h22
    d11 = rd11 if rob else hd11
    d12 = rd12 if rob else hd12
    d21 = rd21 if rob else hd21
    d22 = rd22 if rob else hd22
    return (
        j11 * f1 + j21 * f2,
        j12 * f1 + j22 * f2,
        d11 * f1 + d21 * f2 + j11 * fd1 + j21 * fd2,
        d12 * f1 + d22 * f2 + j12 * fd1 + j22 * fd2,
    )


@kernel
def forward_kinematics_kernel(q: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Wrist position ``p(q)`` (m), vertical reference; ``q (B, 2)`` rad -> ``(B, 2)``."""
    n = q.shape[0]
    out = np.empty((n, 2))
    for b in range(n):
        s1, c1, _, _, s12, c12 = _trig_row(q[b, 0], q[b, 1])
        r = _kin_row(s1, c1, s12, c12, 0.0, 0.0, pv, b)
        out[b, 0] = r[0]
        out[b, 1] = r[1]
    return out


@kernel
def jacobian_kernel(q: np.ndarray, qd: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """``J = dp/dq`` (eq. 3) and its time derivative along ``qd``.

    Returns ``(B, 8)``: ``J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22`` (m and m/s).
    """
    n = q.shape[0]
    out = np.empty((n, 8))
    for b in range(n):
        s1, c1, _, _, s12, c12 = _trig_row(q[b, 0], q[b, 1])
        r = _kin_row(s1, c1, s12, c12, qd[b, 0], qd[b, 1], pv, b)
        for k in range(8):
            out[b, k] = r[2 + k]
    return out


@kernel
def interaction_kernel(
    qh: np.ndarray, qdh: np.ndarray, qm: np.ndarray, qdm: np.ndarray, pv: np.ndarray
) -> np.ndarray:
    """Interaction torque ``T = J^T k_f (p(q_H) - p(q_M))`` and its exact time derivative.

    ``dT/dt = Jd^T F + J^T k_f (J(q_H) qd_H - J(q_M) qd_M)`` includes the human's motion
    (docs/notes/exo.md §6.4: dropping it makes the sinusoid test diverge). ``J`` is taken at
    ``q_H`` or ``q_M`` according to ``pv[:, PV_JAC_ROBOT]``.

    Returns ``(B, 4)``: ``T1, T2`` (N·m) and ``dT1/dt, dT2/dt`` (N·m/s).
    """
    n = qh.shape[0]
    out = np.empty((n, 4))
    for b in range(n):
        ms1, mc1, _, _, ms12, mc12 = _trig_row(qm[b, 0], qm[b, 1])
        r = _interaction_row(
            qh[b, 0],
            qh[b, 1],
            qdh[b, 0],
            qdh[b, 1],
            ms1,
            mc1,
            ms12,
            mc12,
            qdm[b, 0],
            qdm[b, 1],
            pv,
            b,
        )
        for k in range(4):
            out[b, k] = r[k]
    return out
