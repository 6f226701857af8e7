"""The 2-DOF (shoulder, elbow) upper-limb exoskeleton: arm, geared DC motors, interaction model.

Model (docs/notes/exo.md §6.1), batched ``(batch, 2)``
arrays, index 0 = joint 1 = shoulder (proximal link, shoulder -> elbow, length ``l1``),
index 1 = joint 2 = elbow (distal link, elbow -> wrist force sensor, length ``l2``):

* **Angles from the downward vertical** (``q = 0``: the arm hangs straight down). Wrist position
  ``p(q) = [l1 sin q1 + l2 sin(q1+q2), -l1 cos q1 - l2 cos(q1+q2)]`` (m). The paper's eq. (6) is
  written for horizontal-reference angles while its eq. (3) and its gravity terms (17)-(18) use
  the vertical reference; mixing them gives a skew-symmetric, non-restoring spring
  (docs/notes/exo.md §1.2), so the vertical reference is used for both ``L`` and ``J``.
* Interaction: ``L = p(q_H) - p(q_M)``, ``F = k_f L`` (N), ``T = J^T F`` (N·m) with
  ``J = dp/dq`` (eq. 3) evaluated at the human posture ``q_H`` (the paper) or at the robot
  posture ``q_M`` (``jacobian_at="robot"``: what a real controller can compute from its own
  encoders, and the physically exact map of a wrist force onto the robot's joints).
* Arm: ``M`` from the corrected eq. (11') (``m2 (l1^2 + lg2^2)``, not ``lg1``), (12), (13);
  Coriolis/centripetal vector with **sin** (15'-16'): ``C = [-h (qd2^2 + 2 qd1 qd2), h qd1^2]``,
  ``h = m2 l1 lg2 sin q2``; gravity (17)-(18) as printed.
* Motors (eqs. 26-30) with a gear ratio ``N`` folded in (the paper has none): joint-side torque
  constant ``N kt``, reflected rotor inertia ``N^2 J_r`` and damping ``N^2 b`` (efficiency
  ignored). The reflected inertia is moved to the left-hand side (docs/notes/exo.md §1.3), so
  ``(M + diag(J_m)) qdd = K_t i - B_m qd + T - C - G`` has no algebraic loop.
* Electrical side: by default the current ``i`` is commanded directly (the paper's PID outputs a
  current). Options: the armature lag of eq. (28) (``armature_lag=True``: the drive applies the
  voltage ``u = R_A i_cmd + K_e w`` clipped to ``+-voltage_limit``, and
  ``di/dt = (u - R_A i - K_e w) / L_A``, a first-order lag ``L_A/R_A`` when unsaturated); the
  back-EMF ``K_e = N ke`` (``back_emf=True``; eq. 28 has none); a current limit (on the
  commanded current) and a voltage limit. Without the armature lag the voltage limit bounds the
  current quasi-statically: ``|R_A i + K_e w| <= voltage_limit``.

The public face of the exoskeleton plant: the validating wrappers below, plus every public name
of the modules that hold the physics (all importable from here):

* :mod:`pidgym.systems.exo.params`: :class:`ExoParams`, the packed ``PV_*`` layout (parameter
  vector ``ExoParams.as_array()``, shape ``(K,)``; kernels take ``(batch, K)``),
  :func:`with_payload`
* :mod:`pidgym.systems.exo.kinematics`: wrist kinematics, Jacobian, interaction torque
* :mod:`pidgym.systems.exo.dynamics`: mass matrix, Coriolis, gravity, joint accelerations
* :mod:`pidgym.systems.exo.motor`: commanded-current bounds, armature current dynamics

Each physics formula is written once, in a per-row ``_*_row`` kernel returning floats (no
allocation, so the simulation loop stays fast); the batched ``*_kernel`` functions loop over
the rows of ``(batch, n)`` arrays and are what the public wrappers and the tests call. Scalar
cores (``*_s``: floats in, floats out, parameters as floats) are the formulas; the
``*_row(..., pv, b)`` forms read row ``b`` of a packed ``pv`` and call them. The SIMD block
kernel of the simulation calls the cores with parameters already in registers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pidgym.errors import ShapeError
from pidgym.systems.exo.dynamics import (
    arm_acceleration_kernel,
    coriolis_kernel,
    gravity_kernel,
    mass_matrix_kernel,
)
from pidgym.systems.exo.kinematics import (
    forward_kinematics_kernel,
    interaction_kernel,
    jacobian_kernel,
)
from pidgym.systems.exo.motor import (
    current_bounds_kernel,
    motor_kernel,
)
from pidgym.systems.exo.params import (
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
    PV_SIZE,
    PV_UMAX,
    ExoParams,
    JacobianAt,
    with_payload,
)

__all__ = [
    "ExoParams",
    "JacobianAt",
    "PV_BM",
    "PV_G",
    "PV_I1",
    "PV_I2",
    "PV_IMAX",
    "PV_JAC_ROBOT",
    "PV_JM",
    "PV_KE",
    "PV_KF",
    "PV_KT",
    "PV_L1",
    "PV_L2",
    "PV_LA",
    "PV_LAG",
    "PV_LG1",
    "PV_LG2",
    "PV_M1",
    "PV_M2",
    "PV_RA",
    "PV_SIZE",
    "PV_UMAX",
    "arm_acceleration",
    "arm_acceleration_kernel",
    "coriolis",
    "coriolis_kernel",
    "current_bounds_kernel",
    "forward_kinematics",
    "forward_kinematics_kernel",
    "gravity",
    "gravity_kernel",
    "interaction_kernel",
    "interaction_torque",
    "jacobian",
    "jacobian_kernel",
    "kinetic_energy",
    "mass_matrix",
    "mass_matrix_kernel",
    "motor_kernel",
    "paper_inverse_mass_matrix",
    "potential_energy",
    "with_payload",
]


# ================================================================ public wrappers
def _batch2(x: Any, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ShapeError(f"{name} must have shape (..., 2) (shoulder, elbow), got {np.shape(x)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def _pv_for(params: ExoParams | np.ndarray, n: int) -> np.ndarray:
    if isinstance(params, ExoParams):
        return np.tile(params.as_array(), (n, 1))
    pv = np.asarray(params, dtype=float)
    if pv.ndim == 1:
        pv = np.tile(pv, (n, 1))
    if pv.shape != (n, PV_SIZE):
        raise ShapeError(f"packed parameters must have shape ({n}, {PV_SIZE}), got {pv.shape}")
    return pv


def _apply(fn: Any, arrays: list[np.ndarray], params: ExoParams | np.ndarray) -> np.ndarray:
    lead = arrays[0].shape[:-1]
    flat = [np.ascontiguousarray(a.reshape(-1, a.shape[-1])) for a in arrays]
    n = flat[0].shape[0]
    out = fn(*flat, _pv_for(params, n))
    return out.reshape(*lead, out.shape[-1])


def forward_kinematics(q: Any, params: ExoParams) -> np.ndarray:
    """Wrist position (m) for joint angles ``q (..., 2)`` rad (vertical reference)."""
    return _apply(forward_kinematics_kernel, [_batch2(q, "q")], params)


def jacobian(q: Any, params: ExoParams) -> np.ndarray:
    """Jacobian ``dp/dq`` (m), shape ``(..., 2, 2)``."""
    qq = _batch2(q, "q")
    out = _apply(jacobian_kernel, [qq, np.zeros_like(qq)], params)
    return out[..., :4].reshape(*qq.shape[:-1], 2, 2)


def mass_matrix(q: Any, params: ExoParams, *, with_motors: bool = False) -> np.ndarray:
    """Inertia matrix ``(..., 2, 2)`` kg·m² (``with_motors`` adds ``diag(J_m)``)."""
    qq = _batch2(q, "q")
    m = _apply(mass_matrix_kernel, [qq], params)
    out = np.stack([m[..., 0], m[..., 1], m[..., 1], m[..., 2]], axis=-1)
    out = out.reshape(*qq.shape[:-1], 2, 2)
    if with_motors:
        out = out + params.jm * np.eye(2)
    return out


def coriolis(q: Any, qd: Any, params: ExoParams) -> np.ndarray:
    """Coriolis/centripetal torque vector ``(..., 2)`` N·m."""
    qq, ww = np.broadcast_arrays(_batch2(q, "q"), _batch2(qd, "qd"))
    return _apply(coriolis_kernel, [qq, ww], params)


def gravity(q: Any, params: ExoParams) -> np.ndarray:
    """Gravity torque ``(..., 2)`` N·m."""
    return _apply(gravity_kernel, [_batch2(q, "q")], params)


def interaction_torque(
    q_h: Any, q_m: Any, params: ExoParams, qd_h: Any = None, qd_m: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """Interaction torque ``T`` (N·m) and ``dT/dt`` (N·m/s), each ``(..., 2)``.

    Velocities default to zero.
    """
    qh = _batch2(q_h, "q_h")
    qm = _batch2(q_m, "q_m")
    wh = np.zeros_like(qh) if qd_h is None else _batch2(qd_h, "qd_h")
    wm = np.zeros_like(qm) if qd_m is None else _batch2(qd_m, "qd_m")
    qh, qm, wh, wm = np.broadcast_arrays(qh, qm, wh, wm)
    out = _apply(interaction_kernel, [qh, wh, qm, wm], params)
    return out[..., :2], out[..., 2:]


def arm_acceleration(q: Any, qd: Any, tau: Any, params: ExoParams) -> np.ndarray:
    """``qdd`` (rad/s²) of the arm with the motors' reflected inertia and damping."""
    arrs = np.broadcast_arrays(_batch2(q, "q"), _batch2(qd, "qd"), _batch2(tau, "tau"))
    return _apply(arm_acceleration_kernel, list(arrs), params)


def kinetic_energy(q: Any, qd: Any, params: ExoParams, *, with_motors: bool = True) -> np.ndarray:
    """``0.5 qd^T (M + diag J_m) qd`` in J, shape ``(...)``."""
    m = mass_matrix(q, params, with_motors=with_motors)
    w = _batch2(qd, "qd")
    return 0.5 * np.einsum("...i,...ij,...j->...", w, m, w)


def potential_energy(q: Any, params: ExoParams) -> np.ndarray:
    """Gravitational potential ``V`` (J) with ``G = dV/dq``; zero when hanging straight down."""
    qq = _batch2(q, "q")
    lg1, lg2 = float(params.lg1), float(params.lg2)
    c1 = np.cos(qq[..., 0])
    c12 = np.cos(qq[..., 0] + qq[..., 1])
    h1 = params.m1 * lg1 * (1.0 - c1)
    h2 = params.m2 * (params.l1 * (1.0 - c1) + lg2 * (1.0 - c12))
    return params.g * (h1 + h2)


def paper_inverse_mass_matrix(q2: Any, params: ExoParams) -> np.ndarray:
    """The paper's closed form (21)-(25) of ``M^{-1}``, ``(..., 2, 2)``, exact at ``lg = l/2``.

    Kept as a test oracle (docs/notes/exo.md §1.3), not used in the simulation.
    """
    c2 = np.cos(np.asarray(q2, dtype=float))
    m1, m2, l1, l2 = params.m1, params.m2, params.l1, params.l2
    i1, i2 = float(params.i1), float(params.i2)
    hn = (
        4 * i1 * m2 * l2**2
        + 16 * i1 * i2
        + 4 * m2**2 * l1**2 * l2**2
        + 16 * m2 * l1**2 * i2
        + m1 * l1**2 * m2 * l2**2
        + 4 * m1 * l1**2 * i2
        - 4 * m2**2 * l1**2 * l2**2 * c2**2
    )
    h11 = 4 * (m2 * l2**2 + 4 * i2) / hn
    h12 = -4 * (4 * i2 + 2 * m2 * l1 * l2 * c2 + m2 * l2**2) / hn
    h22 = (
        4 * (4 * i1 + 4 * m2 * l1**2 + 4 * m2 * l1 * l2 * c2)
        + 4 * (m2 * l2**2 + m1 * l1**2 + 4 * i2)
    ) / hn
    return np.stack([np.stack([h11, h12], -1), np.stack([h12, h22], -1)], -2)
