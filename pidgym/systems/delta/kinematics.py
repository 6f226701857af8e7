"""Delta robot position kinematics: inverse and forward kinematics kernels and row helpers.

Holds the scalar row helpers of the position kinematics (``_trig_row``, ``_elbow_row``/
``_elbow_s``, ``_fk_elbows_row``, ``_fk_row``/``_fk_s``, ``_ik_leg_row``, ``_ik_row``: floats
in, tuples out, no arrays, no allocation) and the batched kernels :func:`ik_k` ``(P, pv) ->
theta`` (NaN row when unreachable) and :func:`fk_k` ``(theta, pv) -> P`` (NaN row when the
legs cannot close). The Jacobian and velocity kinematics are in
:mod:`pidgym.systems.delta.jacobian`.

Conventions
-----------
* Base frame ``O-xyz`` at the centre of the fixed platform, ``z`` up (against gravity), ``x``
  towards the upper arm of leg 1. Leg ``i`` sits at azimuth ``phi_i = 0, 2pi/3, 4pi/3``.
* ``theta`` (rad) is the angle of each upper arm below the horizontal: **positive downward**
  (docs/notes/delta.md §7). ``theta = 0`` is a horizontal upper arm.
* The platform centre ``X = (x, y, z)`` is in metres; the workspace is below the base, ``z < 0``.
* Batched arrays lead with the batch axis: ``theta (batch, 3)``, ``P (batch, 3)``, matrices
  ``(batch, 3, 3)``. Never squeeze a batch of one.

Fixes to the equations as printed (docs/notes/delta.md §7), all verified by FK∘IK round trips:

* Inverse kinematics (eqs. 5-6) uses ``A = (d - x)/z``, ``B = (x²+y²+z²+L1²-L2²-d²)/(2z)`` in
  chain coordinates, the **elbow-out root** ``x_J = [(d - AB) + sqrt(...)]/(1 + A²)`` and
  ``theta = atan2(-z_J, x_J - d)`` (the printed signs are mutually inconsistent).
* Forward kinematics maps the elbows back with ``T_i`` (eq. 8 prints ``T_i^-1``) and takes the
  **lower** root of eq. 12, ``z = (-b - sqrt(b² - 4ac))/(2a)`` (platform below the base).
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.sim.sincos import sincos as _sincos
from pidgym.systems.delta.params import I_L1, I_L2, I_R, I_RP

__all__ = ["fk_k", "ik_k"]

_NAN = math.nan

# Leg azimuths phi_i = 0, 2pi/3, 4pi/3 (exact cosines/sines).
_COS = np.array([1.0, -0.5, -0.5])
_SIN = np.array([0.0, math.sqrt(3.0) / 2.0, -math.sqrt(3.0) / 2.0])


@kernel
def _ik_leg_row(pv, b, i, X, Y, Z):
    """Joint angle of leg ``i`` (rad) reaching ``(X, Y, Z)`` with ``Z < 0`` (eqs. 5-6 fixed,
    elbow-out root); NaN outside the workspace (negative discriminant)."""
    d = pv[b, I_R] - pv[b, I_RP]
    L1 = pv[b, I_L1]
    L2 = pv[b, I_L2]
    x = _COS[i] * X + _SIN[i] * Y  # chain coordinates, T_i^-1 P (eq. 1)
    y = -_SIN[i] * X + _COS[i] * Y
    A = (d - x) / Z
    Bc = (x * x + y * y + Z * Z + L1 * L1 - L2 * L2 - d * d) / (2.0 * Z)
    q = A * d + Bc
    disc = (1.0 + A * A) * L1 * L1 - q * q
    if not disc >= 0.0:
        return _NAN
    xj = ((d - A * Bc) + math.sqrt(disc)) / (1.0 + A * A)  # elbow-out root
    zj = A * xj + Bc
    return math.atan2(-zj, xj - d)


@kernel
def _ik_row(pv, b, X, Y, Z):
    """``(θ1, θ2, θ3) = IK(X, Y, Z)``; all NaN when unreachable, non-finite or ``Z >= 0``."""
    if not (math.isfinite(X) and math.isfinite(Y) and math.isfinite(Z) and Z < 0.0):
        return _NAN, _NAN, _NAN
    t0 = _ik_leg_row(pv, b, 0, X, Y, Z)
    t1 = _ik_leg_row(pv, b, 1, X, Y, Z)
    t2 = _ik_leg_row(pv, b, 2, X, Y, Z)
    if math.isnan(t0) or math.isnan(t1) or math.isnan(t2):
        return _NAN, _NAN, _NAN
    return t0, t1, t2


@kernel
def ik_k(P, pv):
    """Inverse kinematics, ``P (B,3)`` m -> ``theta (B,3)`` rad (elbow-out, positive down).

    A row is all-NaN when the pose is non-finite, not strictly below the base (``z >= 0``), or
    outside the workspace for any leg (negative discriminant of eq. 5).
    """
    theta = np.empty(P.shape)
    for b in range(P.shape[0]):
        t0, t1, t2 = _ik_row(pv, b, P[b, 0], P[b, 1], P[b, 2])
        theta[b, 0] = t0
        theta[b, 1] = t1
        theta[b, 2] = t2
    return theta


@inline_kernel
def _elbow_row(pv, b, i, sn, cs):
    """Elbow ``J_i`` of leg ``i`` in the base frame (eqs. 7-8 with ``T_i``), from
    ``sn = sin θ_i``, ``cs = cos θ_i``."""
    return _elbow_s(i, pv[b, I_R] - pv[b, I_RP], pv[b, I_L1], sn, cs)


@inline_kernel
def _elbow_s(i, d, L1, sn, cs):
    """:func:`_elbow_row` from ``d = R - r`` and ``L1`` (m)."""
    rad = d + L1 * cs
    return _COS[i] * rad, _SIN[i] * rad, -L1 * sn


@inline_kernel
def _fk_elbows_row(L2, x1, y1, z1, x2, y2, z2, x3, y3, z3):
    """Platform centre ``(X, Y, Z)`` from the three elbows (eqs. 9-13, lower root); all NaN
    when the spheres of radius ``L2`` do not intersect."""
    a11 = x2 - x1
    a12 = y2 - y1
    c1 = z2 - z1
    a21 = x3 - x1
    a22 = y3 - y1
    c2 = z3 - z1
    rho1 = x1 * x1 + y1 * y1 + z1 * z1
    e1 = 0.5 * (x2 * x2 + y2 * y2 + z2 * z2 - rho1)
    e2 = 0.5 * (x3 * x3 + y3 * y3 + z3 * z3 - rho1)
    det = a11 * a22 - a12 * a21  # the paper's denominator, with the opposite sign
    ok = (det != 0.0) & math.isfinite(det)
    rd = 1.0 / (det if ok else 1.0)
    K1 = (a12 * c2 - a22 * c1) * rd  # x = K1 z + H1 (eq. 11)
    H1 = (e1 * a22 - a12 * e2) * rd
    K2 = (a21 * c1 - a11 * c2) * rd  # y = K2 z + H2
    H2 = (a11 * e2 - a21 * e1) * rd
    qa = 1.0 + K1 * K1 + K2 * K2
    qb = 2.0 * (K1 * (H1 - x1) + K2 * (H2 - y1) - z1)
    hx = H1 - x1
    hy = H2 - y1
    qc = hx * hx + hy * hy + z1 * z1 - L2 * L2
    disc = qb * qb - 4.0 * qa * qc
    ok = ok & (disc >= 0.0)
    # lower root (docs/notes/delta.md §7; eq. 13 prints "+")
    z = (-qb - math.sqrt(disc if ok else 0.0)) / (2.0 * qa)
    z = z if ok else _NAN
    return K1 * z + H1, K2 * z + H2, z


@inline_kernel
def _trig_row(q0, q1, q2):
    """``(sin θ1, cos θ1, sin θ2, cos θ2, sin θ3, cos θ3)`` (:func:`_sincos`); all NaN for
    non-finite input (selects, no branch)."""
    bad = not (math.isfinite(q0) & math.isfinite(q1) & math.isfinite(q2))
    s0, c0 = _sincos(q0)
    s1, c1 = _sincos(q1)
    s2, c2 = _sincos(q2)
    n = _NAN
    return (
        n if bad else s0, n if bad else c0, n if bad else s1,
        n if bad else c1, n if bad else s2, n if bad else c2,
    )  # fmt: skip


@inline_kernel
def _fk_row(pv, b, q0, q1, q2):
    """``(X, Y, Z) = FK(θ)`` (lower root); all NaN when ``θ`` is non-finite or the legs
    cannot close."""
    return _fk_s(q0, q1, q2, pv[b, I_R] - pv[b, I_RP], pv[b, I_L1], pv[b, I_L2])


@inline_kernel
def _fk_s(q0, q1, q2, d, L1, L2):
    """:func:`_fk_row` from ``d = R - r``, ``L1``, ``L2`` (m)."""
    s0, c0, s1, c1, s2, c2 = _trig_row(q0, q1, q2)
    x1, y1, z1 = _elbow_s(0, d, L1, s0, c0)
    x2, y2, z2 = _elbow_s(1, d, L1, s1, c1)
    x3, y3, z3 = _elbow_s(2, d, L1, s2, c2)
    return _fk_elbows_row(L2, x1, y1, z1, x2, y2, z2, x3, y3, z3)


@kernel
def fk_k(theta, pv):
    """Forward kinematics, ``theta (B,3)`` rad -> ``P (B,3)`` m, lower root (below the base).

    A row is all-NaN when ``theta`` is non-finite or the three spheres of radius ``L2`` around
    the elbows do not intersect.
    """
    P = np.empty(theta.shape)
    for b in range(theta.shape[0]):
        x, y, z = _fk_row(pv, b, theta[b, 0], theta[b, 1], theta[b, 2])
        P[b, 0] = x
        P[b, 1] = y
        P[b, 2] = z
    return P
