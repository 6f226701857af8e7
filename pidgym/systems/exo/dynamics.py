"""Exoskeleton arm dynamics: mass matrix, Coriolis, gravity, joint accelerations.

Holds the scalar cores and row helpers ``_mass_s``/``_mass_row`` (eqs. 11'-13),
``_coriolis_s``/``_coriolis_row`` (sin form 15'-16'), ``_gravity_s``/``_gravity_row``
(17-18) and ``_accel_s``/``_accel_row`` (``(M + diag(J_m)) qdd = tau - B_m qd - C - G``,
Cramer), and the batched kernels :func:`mass_matrix_kernel`, :func:`coriolis_kernel`,
:func:`gravity_kernel` and :func:`arm_acceleration_kernel`.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.systems.exo.kinematics import _trig_row
from pidgym.systems.exo.params import (
    PV_BM,
    PV_G,
    PV_I1,
    PV_I2,
    PV_JM,
    PV_L1,
    PV_LG1,
    PV_LG2,
    PV_M1,
    PV_M2,
)

__all__ = [
    "arm_acceleration_kernel",
    "coriolis_kernel",
    "gravity_kernel",
    "mass_matrix_kernel",
]


@inline_kernel
def _mass_s(
    c2: float, m1: float, m2: float, l1: float, lg1: float, lg2: float, i1: float, i2: float
) -> tuple[float, float, float]:
    """Link mass matrix entries ``(M11, M12, M22)`` (kg m^2) from ``cos q2``."""
    m11 = m1 * lg1 * lg1 + m2 * (l1 * l1 + lg2 * lg2) + 2.0 * m2 * lg2 * l1 * c2 + i1 + i2
    m12 = m2 * lg2 * lg2 + m2 * lg2 * l1 * c2 + i2
    m22 = m2 * lg2 * lg2 + i2
    return m11, m12, m22


@inline_kernel
def _mass_row(c2: float, pv: np.ndarray, b: int) -> tuple[float, float, float]:
    return _mass_s(
        c2, pv[b, PV_M1], pv[b, PV_M2], pv[b, PV_L1], pv[b, PV_LG1], pv[b, PV_LG2],
        pv[b, PV_I1], pv[b, PV_I2],
    )  # fmt: skip


@inline_kernel
def _coriolis_s(
    s2: float, w1: float, w2: float, m2: float, l1: float, lg2: float
) -> tuple[float, float]:
    """Coriolis/centrifugal torques ``(C1, C2)`` (N·m)."""
    h = m2 * l1 * lg2 * s2
    return -h * (w2 * w2 + 2.0 * w1 * w2), h * w1 * w1


@inline_kernel
def _coriolis_row(s2: float, w1: float, w2: float, pv: np.ndarray, b: int) -> tuple[float, float]:
    return _coriolis_s(s2, w1, w2, pv[b, PV_M2], pv[b, PV_L1], pv[b, PV_LG2])


@inline_kernel
def _gravity_s(
    s1: float, s12: float, g: float, m1: float, m2: float, l1: float, lg1: float, lg2: float
) -> tuple[float, float]:
    """Gravity torques ``(G1, G2)`` (N·m) from ``sin q1``, ``sin(q1 + q2)``."""
    g2 = m2 * g * lg2 * s12
    g1 = g2 + m1 * g * lg1 * s1 + m2 * g * l1 * s1
    return g1, g2


@inline_kernel
def _gravity_row(s1: float, s12: float, pv: np.ndarray, b: int) -> tuple[float, float]:
    return _gravity_s(
        s1, s12, pv[b, PV_G], pv[b, PV_M1], pv[b, PV_M2], pv[b, PV_L1], pv[b, PV_LG1],
        pv[b, PV_LG2],
    )  # fmt: skip


@inline_kernel
def _accel_s(
    s1: float, s2: float, c2: float, s12: float, w1: float, w2: float, tau1: float, tau2: float,
    g: float, m1: float, m2: float, l1: float, lg1: float, lg2: float, i1: float, i2: float,
    jm: float, bm: float,
) -> tuple[float, float]:  # fmt: skip
    """Joint accelerations (rad/s^2) of the arm with the reflected rotor inertia ``jm`` and
    damping ``bm`` under joint torques ``tau`` (N·m), from the trig of ``q1, q2, q1 + q2``."""
    m11, m12, m22 = _mass_s(c2, m1, m2, l1, lg1, lg2, i1, i2)
    c1, c2 = _coriolis_s(s2, w1, w2, m2, l1, lg2)
    g1, g2 = _gravity_s(s1, s12, g, m1, m2, l1, lg1, lg2)
    a11 = m11 + jm
    a22 = m22 + jm
    r1 = tau1 - bm * w1 - c1 - g1
    r2 = tau2 - bm * w2 - c2 - g2
    det = a11 * a22 - m12 * m12
    return (a22 * r1 - m12 * r2) / det, (a11 * r2 - m12 * r1) / det


@inline_kernel
def _accel_row(
    s1: float,
    s2: float,
    c2: float,
    s12: float,
    w1: float,
    w2: float,
    tau1: float,
    tau2: float,
    pv: np.ndarray,
    b: int,
) -> tuple[float, float]:
    """Row form of :func:`arm_acceleration_kernel`, from the trig of ``q1, q2, q1 + q2``."""
    return _accel_s(
        s1, s2, c2, s12, w1, w2, tau1, tau2, pv[b, PV_G], pv[b, PV_M1], pv[b, PV_M2],
        pv[b, PV_L1], pv[b, PV_LG1], pv[b, PV_LG2], pv[b, PV_I1], pv[b, PV_I2],
        pv[b, PV_JM], pv[b, PV_BM],
    )  # fmt: skip


@kernel
def mass_matrix_kernel(q: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Arm inertia matrix (11')-(13) without the motors; ``(B, 3)`` = ``M11, M12, M22`` kg·m²."""
    n = q.shape[0]
    out = np.empty((n, 3))
    for b in range(n):
        out[b, 0], out[b, 1], out[b, 2] = _mass_row(np.cos(q[b, 1]), pv, b)
    return out


@kernel
def coriolis_kernel(q: np.ndarray, qd: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Centripetal/Coriolis torque vector (9) with the sin-form (15'-16'), ``(B, 2)`` N·m."""
    n = q.shape[0]
    out = np.empty((n, 2))
    for b in range(n):
        out[b, 0], out[b, 1] = _coriolis_row(np.sin(q[b, 1]), qd[b, 0], qd[b, 1], pv, b)
    return out


@kernel
def gravity_kernel(q: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Gravity torque (17)-(18), ``(B, 2)`` N·m (zero when the arm hangs down)."""
    n = q.shape[0]
    out = np.empty((n, 2))
    for b in range(n):
        s1, _, _, _, s12, _ = _trig_row(q[b, 0], q[b, 1])
        out[b, 0], out[b, 1] = _gravity_row(s1, s12, pv, b)
    return out


@kernel
def arm_acceleration_kernel(
    q: np.ndarray, qd: np.ndarray, tau: np.ndarray, pv: np.ndarray
) -> np.ndarray:
    """Joint accelerations from ``(M + diag(J_m)) qdd = tau - B_m qd - C - G``, ``(B, 2)`` rad/s².

    ``tau`` (N·m) is every external joint torque: motor ``K_t i`` plus interaction ``T``.
    The 2x2 system is solved in closed form (Cramer).
    """
    n = q.shape[0]
    out = np.empty((n, 2))
    for b in range(n):
        s1, _, s2, c2, s12, _ = _trig_row(q[b, 0], q[b, 1])
        out[b, 0], out[b, 1] = _accel_row(
            s1, s2, c2, s12, qd[b, 0], qd[b, 1], tau[b, 0], tau[b, 1], pv, b
        )
    return out
