"""Delta robot differential kinematics: Jacobian, platform velocity, ``J̇θ̇`` and rate IK.

Holds the leg vectors of eq. 15 (``_leg_row``/``_leg_s``), the row kinematics
(``_kinematics_row``, ``_kinematics_trig_row``, ``_kinematics_trig_s``: pose, ``J``, ``Ẋ`` and
``J̇θ̇`` as one 18-tuple) and the batched kernels

* :func:`kinematics_k` ``(theta, theta_dot, pv) -> (P, J, X_dot, Jdot_theta_dot)``
* :func:`jacobian_k` ``(theta, pv) -> J (B,3,3)``, ``J = dX/dtheta`` (eq. 15)
* :func:`jacobian_from_pose_k` ``(theta, P, pv) -> J`` (skips the FK)
* :func:`jdot_qdot_k` ``(theta, theta_dot, pv) -> J̇θ̇ (B,3)``
* :func:`ik_rates_k` ``(P, X_dot, X_ddot, pv) -> (theta, theta_dot, theta_ddot)`` exact
  differential IK, ``θ̇ = J⁻¹Ẋ``, ``θ̈ = J⁻¹(Ẍ - J̇θ̇)`` (row-wise closed form)

NaN rows where the FK fails or at a singularity.
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.systems.delta.kinematics import (
    _COS,
    _SIN,
    _elbow_row,
    _elbow_s,
    _fk_elbows_row,
    _ik_row,
    _trig_row,
)
from pidgym.systems.delta.linalg import _inv3_row
from pidgym.systems.delta.params import I_L1, I_L2, I_R, I_RP

__all__ = ["ik_rates_k", "jacobian_from_pose_k", "jacobian_k", "jdot_qdot_k", "kinematics_k"]


@inline_kernel
def _leg_row(pv, b, i, sn, cs, X, Y, Z, ex, ey, ez):
    """Leg vectors of eq. 15 for leg ``i``: ``s_i = X - J_i``, ``b_i = T_i(L1 sin, 0, L1 cos)``
    and ``db_i/dθ_i = T_i(L1 cos, 0, -L1 sin)`` (so ``ḃ_i = (db_i/dθ_i) θ̇_i``), as a 9-tuple
    ``(s, b, db)``; ``(ex, ey, ez)`` is the elbow from :func:`_elbow_row`."""
    return _leg_s(i, pv[b, I_L1], sn, cs, X, Y, Z, ex, ey, ez)


@inline_kernel
def _leg_s(i, L1, sn, cs, X, Y, Z, ex, ey, ez):
    """:func:`_leg_row` from ``L1`` (m)."""
    ls = L1 * sn
    lc = L1 * cs
    return (
        X - ex, Y - ey, Z - ez,
        _COS[i] * ls, _SIN[i] * ls, lc,
        _COS[i] * lc, _SIN[i] * lc, -ls,
    )  # fmt: skip


@inline_kernel
def _kinematics_row(pv, b, q0, q1, q2, w0, w1, w2):
    """Row kinematics as an 18-tuple ``(P (3), J (9, row-major), Ẋ (3), J̇θ̇ (3))``.

    ``J = -S⁻¹ diag(s_iᵀ b_i)`` (eq. 15, rows of ``S`` are the ``s_i``), ``Ẋ = J θ̇`` and
    ``J̇θ̇ = -S⁻¹ r`` with ``r_i = |ṡ_i|² + s_iᵀ ḃ_i θ̇_i``, ``ṡ_i = Ẋ + b_i θ̇_i``
    (differentiate ``s_iᵀ ṡ_i = 0`` once more). All NaN when FK fails.
    """
    s0, c0, s1, c1, s2, c2 = _trig_row(q0, q1, q2)
    return _kinematics_trig_row(pv, b, s0, c0, s1, c1, s2, c2, w0, w1, w2)


@inline_kernel
def _kinematics_trig_row(pv, b, s0, c0, s1, c1, s2, c2, w0, w1, w2):
    """:func:`_kinematics_row` from the sines/cosines of the joint angles."""
    return _kinematics_trig_s(
        pv[b, I_R] - pv[b, I_RP], pv[b, I_L1], pv[b, I_L2], s0, c0, s1, c1, s2, c2, w0, w1, w2
    )


@inline_kernel
def _kinematics_trig_s(d, L1, L2, s0, c0, s1, c1, s2, c2, w0, w1, w2):
    """:func:`_kinematics_trig_row` from ``d = R - r``, ``L1``, ``L2`` (m)."""
    x1, y1, z1 = _elbow_s(0, d, L1, s0, c0)
    x2, y2, z2 = _elbow_s(1, d, L1, s1, c1)
    x3, y3, z3 = _elbow_s(2, d, L1, s2, c2)
    X, Y, Z = _fk_elbows_row(L2, x1, y1, z1, x2, y2, z2, x3, y3, z3)
    sa0, sa1, sa2, ba0, ba1, ba2, pa0, pa1, pa2 = _leg_s(0, L1, s0, c0, X, Y, Z, x1, y1, z1)
    sb0, sb1, sb2, bb0, bb1, bb2, pb0, pb1, pb2 = _leg_s(1, L1, s1, c1, X, Y, Z, x2, y2, z2)
    sc0, sc1, sc2, bc0, bc1, bc2, pc0, pc1, pc2 = _leg_s(2, L1, s2, c2, X, Y, Z, x3, y3, z3)
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = _inv3_row(
        sa0, sa1, sa2, sb0, sb1, sb2, sc0, sc1, sc2
    )
    da = sa0 * ba0 + sa1 * ba1 + sa2 * ba2
    db = sb0 * bb0 + sb1 * bb1 + sb2 * bb2
    dc = sc0 * bc0 + sc1 * bc1 + sc2 * bc2
    J00 = -i00 * da
    J01 = -i01 * db
    J02 = -i02 * dc
    J10 = -i10 * da
    J11 = -i11 * db
    J12 = -i12 * dc
    J20 = -i20 * da
    J21 = -i21 * db
    J22 = -i22 * dc
    xd0 = J00 * w0 + J01 * w1 + J02 * w2
    xd1 = J10 * w0 + J11 * w1 + J12 * w2
    xd2 = J20 * w0 + J21 * w1 + J22 * w2
    u0 = xd0 + ba0 * w0
    u1 = xd1 + ba1 * w0
    u2 = xd2 + ba2 * w0
    r0 = u0 * u0 + u1 * u1 + u2 * u2 + (sa0 * pa0 + sa1 * pa1 + sa2 * pa2) * w0 * w0
    u0 = xd0 + bb0 * w1
    u1 = xd1 + bb1 * w1
    u2 = xd2 + bb2 * w1
    r1 = u0 * u0 + u1 * u1 + u2 * u2 + (sb0 * pb0 + sb1 * pb1 + sb2 * pb2) * w1 * w1
    u0 = xd0 + bc0 * w2
    u1 = xd1 + bc1 * w2
    u2 = xd2 + bc2 * w2
    r2 = u0 * u0 + u1 * u1 + u2 * u2 + (sc0 * pc0 + sc1 * pc1 + sc2 * pc2) * w2 * w2
    jd0 = -(i00 * r0 + i01 * r1 + i02 * r2)
    jd1 = -(i10 * r0 + i11 * r1 + i12 * r2)
    jd2 = -(i20 * r0 + i21 * r1 + i22 * r2)
    return (
        X, Y, Z,
        J00, J01, J02, J10, J11, J12, J20, J21, J22,
        xd0, xd1, xd2,
        jd0, jd1, jd2,
    )  # fmt: skip


@kernel
def kinematics_k(theta, theta_dot, pv):
    """Pose, Jacobian, velocity and ``J̇θ̇``: ``(P (B,3), J (B,3,3), X_dot (B,3), Jdqd (B,3))``.

    ``J̇θ̇ = -S⁻¹ r`` with ``r_i = |ṡ_i|² + s_iᵀ ḃ_i θ̇_i``, ``ṡ_i = Jθ̇ + b_i θ̇_i``
    (differentiate ``s_iᵀ ṡ_i = 0`` once more). NaN rows where FK fails.
    """
    nb = theta.shape[0]
    P = np.empty((nb, 3))
    J = np.empty((nb, 3, 3))
    Xd = np.empty((nb, 3))
    jdqd = np.empty((nb, 3))
    for b in range(nb):
        r = _kinematics_row(
            pv,
            b,
            theta[b, 0],
            theta[b, 1],
            theta[b, 2],
            theta_dot[b, 0],
            theta_dot[b, 1],
            theta_dot[b, 2],
        )
        for i in range(3):
            P[b, i] = r[i]
            Xd[b, i] = r[12 + i]
            jdqd[b, i] = r[15 + i]
            for j in range(3):
                J[b, i, j] = r[3 + 3 * i + j]
    return P, J, Xd, jdqd


@kernel
def jacobian_from_pose_k(theta, P, pv):
    """Jacobian ``J = dX/dtheta (B,3,3)`` at joint angles ``theta`` with known pose ``P``."""
    nb = theta.shape[0]
    J = np.empty((nb, 3, 3))
    S = np.empty((3, 3))
    D = np.empty(3)
    for b in range(nb):
        s0, c0, s1, c1, s2, c2 = _trig_row(theta[b, 0], theta[b, 1], theta[b, 2])
        X = P[b, 0]
        Y = P[b, 1]
        Z = P[b, 2]
        for i in range(3):
            sn = s0 if i == 0 else (s1 if i == 1 else s2)
            cs = c0 if i == 0 else (c1 if i == 1 else c2)
            ex, ey, ez = _elbow_row(pv, b, i, sn, cs)
            l = _leg_row(pv, b, i, sn, cs, X, Y, Z, ex, ey, ez)
            S[i, 0] = l[0]
            S[i, 1] = l[1]
            S[i, 2] = l[2]
            D[i] = l[0] * l[3] + l[1] * l[4] + l[2] * l[5]
        r = _inv3_row(
            S[0, 0], S[0, 1], S[0, 2], S[1, 0], S[1, 1], S[1, 2], S[2, 0], S[2, 1], S[2, 2]
        )
        for i in range(3):
            for j in range(3):
                J[b, i, j] = -r[3 * i + j] * D[j]
    return J


@kernel
def jacobian_k(theta, pv):
    """Jacobian ``J = dX/dtheta (B,3,3)`` in m/rad (eq. 15); NaN rows where FK fails."""
    _, J, _, _ = kinematics_k(theta, np.zeros(theta.shape), pv)
    return J


@kernel
def jdot_qdot_k(theta, theta_dot, pv):
    """``J̇(θ, θ̇) θ̇ (B,3)`` in m/s², the velocity-product part of the platform acceleration."""
    _, _, _, jdqd = kinematics_k(theta, theta_dot, pv)
    return jdqd


@kernel
def ik_rates_k(P, X_dot, X_ddot, pv):
    """Exact differential IK: ``(theta, theta_dot, theta_ddot)``, each ``(B,3)``.

    Row-wise closed form of ``θ̇ = J⁻¹Ẋ`` and ``θ̈ = J⁻¹(Ẍ - J̇θ̇)``: since ``J = -S⁻¹D``,
    ``θ̇_i = -s_iᵀẊ / (s_iᵀb_i)`` and ``θ̈_i = -(s_iᵀẌ + |ṡ_i|² + s_iᵀḃ_iθ̇_i) / (s_iᵀb_i)``.
    NaN where IK fails or at a leg singularity ``s_iᵀ b_i = 0``.
    """
    nb = P.shape[0]
    theta = np.empty((nb, 3))
    qd = np.empty((nb, 3))
    qdd = np.empty((nb, 3))
    for b in range(nb):
        X = P[b, 0]
        Y = P[b, 1]
        Z = P[b, 2]
        t0, t1, t2 = _ik_row(pv, b, X, Y, Z)
        theta[b, 0] = t0
        theta[b, 1] = t1
        theta[b, 2] = t2
        s0, c0, s1, c1, s2, c2 = _trig_row(t0, t1, t2)
        for i in range(3):
            sn = s0 if i == 0 else (s1 if i == 1 else s2)
            cs = c0 if i == 0 else (c1 if i == 1 else c2)
            ex, ey, ez = _elbow_row(pv, b, i, sn, cs)
            l = _leg_row(pv, b, i, sn, cs, X, Y, Z, ex, ey, ez)
            sb = l[0] * l[3] + l[1] * l[4] + l[2] * l[5]
            if not (sb != 0.0 and math.isfinite(sb)):
                qd[b, i] = math.nan
                qdd[b, i] = math.nan
                continue
            sx = l[0] * X_dot[b, 0] + l[1] * X_dot[b, 1] + l[2] * X_dot[b, 2]
            w = -sx / sb
            sd0 = X_dot[b, 0] + l[3] * w
            sd1 = X_dot[b, 1] + l[4] * w
            sd2 = X_dot[b, 2] + l[5] * w
            sbp = l[0] * l[6] + l[1] * l[7] + l[2] * l[8]
            sa = l[0] * X_ddot[b, 0] + l[1] * X_ddot[b, 1] + l[2] * X_ddot[b, 2]
            qd[b, i] = w
            qdd[b, i] = -(sa + sd0 * sd0 + sd1 * sd1 + sd2 * sd2 + sbp * w * w) / sb
    return theta, qd, qdd
