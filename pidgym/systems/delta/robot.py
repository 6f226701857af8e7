"""Delta parallel robot: kinematics and rigid-body dynamics (Pak, Kong & Ri, Robotica 2022, §2).

The public face of the Delta plant: the validating wrappers below, plus every public name of
the modules that hold the physics (all importable from here):

* :mod:`pidgym.systems.delta.params`: :class:`DeltaParams`, mass lumping, the packed parameter
  layout (``I_*``, :data:`N_PARAMS`, :func:`stack_params`)
* :mod:`pidgym.systems.delta.kinematics`: conventions, fixes to the printed equations, IK/FK
* :mod:`pidgym.systems.delta.jacobian`: Jacobian, velocity kinematics, rate IK
* :mod:`pidgym.systems.delta.dynamics`: mass matrix, velocity products, gravity, forward dynamics
* :mod:`pidgym.systems.delta.linalg`: closed-form 3x3 inverse and solve

Kernels (compiled, 2-D float64 inputs, NaN rows instead of exceptions)
----------------------------------------------------------------------
The physics is written once, in scalar row helpers (``_fk_row``, ``_kinematics_row``,
``_dynamics_row``, ``_accel_row``, ...: floats in, tuples out, no arrays, no allocation); each
batched kernel below is a thin loop over the rows calling them, and the closed-loop simulation
(:mod:`pidgym.systems.delta.block`) calls the same helpers lane by lane (compiled: ≈0.11 µs
per row for the forward dynamics, ≈0.04 µs for the FK). Degenerate rows (unreachable pose,
legs that cannot close, singular matrices, non-finite input) come back as NaN; every division
is guarded because compiled numba raises on a scalar division by zero.

* :func:`ik_k` ``(P, pv) -> theta`` inverse kinematics, NaN row when unreachable
* :func:`fk_k` ``(theta, pv) -> P`` forward kinematics, NaN row when the legs cannot close
* :func:`jacobian_k` ``(theta, pv) -> J (B,3,3)``, ``J = dX/dtheta`` (eq. 15)
* :func:`jacobian_from_pose_k` ``(theta, P, pv) -> J`` (skips the FK)
* :func:`kinematics_k` ``(theta, theta_dot, pv) -> (P, J, X_dot, Jdot_theta_dot)``
* :func:`jdot_qdot_k` ``(theta, theta_dot, pv) -> J̇θ̇ (B,3)``
* :func:`ik_rates_k` ``(P, X_dot, X_ddot, pv) -> (theta, theta_dot, theta_ddot)`` exact
  differential IK, ``θ̇ = J⁻¹Ẋ``, ``θ̈ = J⁻¹(Ẍ - J̇θ̇)`` (row-wise closed form)
* :func:`mass_matrix_k` ``(theta, pv) -> M (B,3,3)`` (eq. 15)
* :func:`coriolis_k` ``(theta, theta_dot, pv) -> C(θ,θ̇)θ̇ (B,3)`` (eq. 16)
* :func:`gravity_k` ``(theta, pv) -> N (B,3)`` (eq. 17)
* :func:`dynamics_terms_k` ``(theta, theta_dot, pv) -> (M, Cθ̇, N)`` with one FK
* :func:`forward_dynamics_k` ``(theta, theta_dot, tau, pv) -> θ̈ = M⁻¹(sat(τ) - Cθ̇ - N)``
* :func:`forward_dynamics_ext_k` ``(theta, theta_dot, tau, tau_ext, pv)``: ``tau`` saturated at
  the torque limit, ``tau_ext`` (a disturbance) added unsaturated
* :func:`clip_torque_k` ``(tau, pv) -> tau`` clipped to ``±torque_limit``
* :func:`inv3_k` ``(A) -> A⁻¹`` and :func:`solve3_k` ``(A, b) -> A⁻¹b``, closed-form 3x3
  (aliases :data:`inv3`, :data:`solve3`)

The public wrappers (:func:`inverse_kinematics`, :func:`forward_kinematics`, :func:`jacobian`,
:func:`mass_matrix`, :func:`coriolis_times_velocity`, :func:`gravity`,
:func:`forward_dynamics`) accept ``(3,)`` or ``(..., 3)`` arrays and a :class:`DeltaParams`,
validate input and raise clear errors.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pidgym.errors import ShapeError, UnreachablePoseError
from pidgym.systems.delta.dynamics import (
    clip_torque_k,
    coriolis_k,
    dynamics_terms_k,
    forward_dynamics_ext_k,
    forward_dynamics_k,
    gravity_k,
    mass_matrix_k,
)
from pidgym.systems.delta.jacobian import (
    ik_rates_k,
    jacobian_from_pose_k,
    jacobian_k,
    jdot_qdot_k,
    kinematics_k,
)
from pidgym.systems.delta.kinematics import fk_k, ik_k
from pidgym.systems.delta.linalg import inv3, inv3_k, solve3, solve3_k
from pidgym.systems.delta.params import (
    I_G,
    I_IM,
    I_L1,
    I_L2,
    I_LUMP,
    I_M1,
    I_M1J,
    I_M2,
    I_M3,
    I_M4,
    I_R,
    I_RP,
    I_TAU,
    N_PARAMS,
    DeltaParams,
    stack_params,
)

__all__ = [
    "I_G",
    "I_IM",
    "I_L1",
    "I_L2",
    "I_LUMP",
    "I_M1",
    "I_M1J",
    "I_M2",
    "I_M3",
    "I_M4",
    "I_R",
    "I_RP",
    "I_TAU",
    "N_PARAMS",
    "DeltaParams",
    "clip_torque_k",
    "coriolis_k",
    "coriolis_times_velocity",
    "dynamics_terms_k",
    "fk_k",
    "forward_dynamics",
    "forward_dynamics_ext_k",
    "forward_dynamics_k",
    "forward_kinematics",
    "gravity",
    "gravity_k",
    "ik_k",
    "ik_rates_k",
    "inv3",
    "inv3_k",
    "inverse_kinematics",
    "jacobian",
    "jacobian_from_pose_k",
    "jacobian_k",
    "jdot_qdot_k",
    "kinematics_k",
    "mass_matrix",
    "mass_matrix_k",
    "solve3",
    "solve3_k",
    "stack_params",
]


# =========================================================================================
# Public wrappers
# =========================================================================================


def _as_rows(value: Any, name: str, finite_error: type[Exception] = ValueError):
    """``(3,)``/``(..., 3)`` -> contiguous float64 ``(B, 3)`` plus the leading shape."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a numeric array of shape (3,) or (..., 3)") from exc
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ShapeError(f"{name} has shape {arr.shape}, expected (3,) or (..., 3)")
    lead = arr.shape[:-1]
    rows = np.ascontiguousarray(arr.reshape(-1, 3))
    bad = ~np.all(np.isfinite(rows), axis=1)
    if np.any(bad):
        idx = np.flatnonzero(bad)
        raise finite_error(
            f"{name} must be finite; {idx.size} row(s) are not, first at flat index "
            f"{int(idx[0])}: {rows[idx[0]].tolist()}"
        )
    return rows, lead


def _check_params(params: Any) -> None:
    if not isinstance(params, DeltaParams):
        raise TypeError(f"params must be a DeltaParams, got {type(params).__name__}")


def _format_rows(rows: np.ndarray, idx: np.ndarray, limit: int = 3) -> str:
    shown = ", ".join(
        f"#{int(i)} ({rows[i, 0]:.6g}, {rows[i, 1]:.6g}, {rows[i, 2]:.6g})" for i in idx[:limit]
    )
    more = f" and {idx.size - limit} more" if idx.size > limit else ""
    return shown + more


def inverse_kinematics(P: Any, params: DeltaParams) -> np.ndarray:
    """Joint angles (rad, positive down, elbow-out) reaching platform position(s) ``P`` (m).

    Parameters
    ----------
    P : array_like, shape (3,) or (..., 3)
        Platform centre in the base frame (m), ``z < 0``.
    params : DeltaParams

    Returns
    -------
    ndarray, same shape as ``P``

    Raises
    ------
    UnreachablePoseError
        If any pose is non-finite, not below the base or outside the workspace; the message
        lists the first offending poses (flat index and coordinates).
    """
    _check_params(params)
    rows, lead = _as_rows(P, "P", UnreachablePoseError)
    theta = ik_k(rows, stack_params(params, rows.shape[0]))
    bad = np.flatnonzero(~np.isfinite(theta[:, 0]))
    if bad.size:
        raise UnreachablePoseError(
            f"{bad.size} pose(s) outside the Delta workspace (z must be < 0 and each lower leg "
            f"of length L2={params.L2} m must reach its upper arm): {_format_rows(rows, bad)}"
        )
    return theta.reshape(lead + (3,))


def forward_kinematics(theta: Any, params: DeltaParams) -> np.ndarray:
    """Platform position (m) for joint angles ``theta`` (rad), lower assembly mode.

    Raises
    ------
    UnreachablePoseError
        If the legs cannot close for some ``theta`` (the message names them).
    """
    _check_params(params)
    rows, lead = _as_rows(theta, "theta")
    P = fk_k(rows, stack_params(params, rows.shape[0]))
    bad = np.flatnonzero(~np.isfinite(P[:, 0]))
    if bad.size:
        raise UnreachablePoseError(
            f"{bad.size} joint configuration(s) cannot be assembled (lower legs too short): "
            f"{_format_rows(rows, bad)} rad"
        )
    return P.reshape(lead + (3,))


def _fk_checked(rows: np.ndarray, pv: np.ndarray) -> None:
    P = fk_k(rows, pv)
    bad = np.flatnonzero(~np.isfinite(P[:, 0]))
    if bad.size:
        raise UnreachablePoseError(
            f"{bad.size} joint configuration(s) cannot be assembled: {_format_rows(rows, bad)} rad"
        )


def jacobian(theta: Any, params: DeltaParams) -> np.ndarray:
    """``J = dX/dtheta``, shape ``(..., 3, 3)`` (m/rad), eq. 15."""
    _check_params(params)
    rows, lead = _as_rows(theta, "theta")
    pv = stack_params(params, rows.shape[0])
    _fk_checked(rows, pv)
    return jacobian_k(rows, pv).reshape(lead + (3, 3))


def mass_matrix(theta: Any, params: DeltaParams) -> np.ndarray:
    """Mass matrix ``M(theta)``, shape ``(..., 3, 3)`` (kg·m²), eq. 15."""
    _check_params(params)
    rows, lead = _as_rows(theta, "theta")
    pv = stack_params(params, rows.shape[0])
    _fk_checked(rows, pv)
    return mass_matrix_k(rows, pv).reshape(lead + (3, 3))


def coriolis_times_velocity(theta: Any, theta_dot: Any, params: DeltaParams) -> np.ndarray:
    """``C(θ,θ̇)θ̇``, shape ``(..., 3)`` (N·m), eq. 16 in the form ``m_p Jᵀ J̇θ̇``."""
    _check_params(params)
    rows, lead = _as_rows(theta, "theta")
    vel, lead_v = _as_rows(theta_dot, "theta_dot")
    if lead_v != lead:
        raise ShapeError(f"theta {lead + (3,)} and theta_dot {lead_v + (3,)} shapes differ")
    pv = stack_params(params, rows.shape[0])
    _fk_checked(rows, pv)
    return coriolis_k(rows, vel, pv).reshape(lead + (3,))


def gravity(theta: Any, params: DeltaParams) -> np.ndarray:
    """Gravity torque ``N(theta)``, shape ``(..., 3)`` (N·m), eq. 17."""
    _check_params(params)
    rows, lead = _as_rows(theta, "theta")
    pv = stack_params(params, rows.shape[0])
    _fk_checked(rows, pv)
    return gravity_k(rows, pv).reshape(lead + (3,))


def forward_dynamics(theta: Any, theta_dot: Any, tau: Any, params: DeltaParams) -> np.ndarray:
    """Joint accelerations ``θ̈ = M⁻¹(sat(τ) - Cθ̇ - N)``, shape ``(..., 3)`` (rad/s²).

    ``tau`` (N·m) is clipped to ``±params.torque_limit`` when a limit is set.
    """
    _check_params(params)
    rows, lead = _as_rows(theta, "theta")
    vel, lead_v = _as_rows(theta_dot, "theta_dot")
    trq, lead_t = _as_rows(tau, "tau")
    if lead_v != lead or lead_t != lead:
        raise ShapeError(
            f"theta {lead + (3,)}, theta_dot {lead_v + (3,)} and tau {lead_t + (3,)} must "
            "have the same shape"
        )
    pv = stack_params(params, rows.shape[0])
    _fk_checked(rows, pv)
    return forward_dynamics_k(rows, vel, trq, pv).reshape(lead + (3,))
