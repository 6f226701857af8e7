"""Computed-torque control of the Delta robot (paper eq. 18).

``τ = M̂(θ) u + Ĉ(θ, θ̇) θ̇ + N̂(θ)``, with ``M̂, Ĉ, N̂`` computed from the *controller's* model
parameters, which may differ from the plant's (the robustness case uses Table I for the model
and Table V for the plant). With an exact model the joints become double integrators
``θ̈ = u`` (eq. 20), and the outer loop is ``u = θ̈d + C(s) e`` (eq. 21; the feed-forward
``θ̈d`` is optional).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.systems.delta.dynamics import _dynamics_row
from pidgym.systems.delta.params import DeltaParams, stack_params


@kernel
def ctc_row(pv_model, r, th0, th1, th2, v0, v1, v2, u0, u1, u2):
    """Computed torque of one row, scalars in and out (the form the simulation loop inlines).

    ``pv_model[r]`` holds the model parameters, ``th*`` the (measured) joint angles in rad,
    ``v*`` the joint rates in rad/s and ``u*`` the linearised input in rad/s²; returns the
    three joint torques in N·m.
    """
    M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2 = _dynamics_row(
        pv_model, r, th0, th1, th2, v0, v1, v2
    )
    return ctc_from_terms(M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2, u0, u1, u2)


@inline_kernel
def ctc_from_terms(M00, M01, M02, M11, M12, M22, c0, c1, c2, n0, n1, n2, u0, u1, u2):
    """Eq. 18, ``τ = M̂(θ) u + Ĉ(θ, θ̇) + N̂(θ)`` (N·m), from the model's dynamics terms (the
    symmetric ``M̂`` by its upper triangle, kg·m²; ``Ĉ``, ``N̂`` in N·m) and ``u`` (rad/s²).
    The one form of the product that the one-row and the row-block kernels share."""
    t0 = M00 * u0 + M01 * u1 + M02 * u2
    t0 += c0 + n0
    t1 = M01 * u0 + M11 * u1 + M12 * u2
    t1 += c1 + n1
    t2 = M02 * u0 + M12 * u1 + M22 * u2
    t2 += c2 + n2
    return t0, t1, t2


@kernel
def ctc_torque_k(theta, theta_dot, u, pv_model):
    """Computed torque ``(B, 3)`` N·m for joint angles ``theta`` (rad, as measured), rates
    ``theta_dot`` (rad/s), outer-loop input ``u`` (rad/s²) and packed model parameters
    ``pv_model (B, N_PARAMS)``."""
    nb = theta.shape[0]
    tau = np.empty((nb, 3))
    for r in range(nb):
        tau[r, 0], tau[r, 1], tau[r, 2] = ctc_row(
            pv_model,
            r,
            theta[r, 0],
            theta[r, 1],
            theta[r, 2],
            theta_dot[r, 0],
            theta_dot[r, 1],
            theta_dot[r, 2],
            u[r, 0],
            u[r, 1],
            u[r, 2],
        )
    return tau


def computed_torque(theta: Any, theta_dot: Any, u: Any, model: DeltaParams) -> np.ndarray:
    """Friendly wrapper of :func:`ctc_torque_k` for ``(3,)`` or ``(B, 3)`` inputs.

    Parameters
    ----------
    theta, theta_dot, u : array_like, shape (3,) or (B, 3)
        Joint angles (rad), joint rates (rad/s) and the linearised input (rad/s²).
    model : DeltaParams
        The controller's model of the robot.

    Returns
    -------
    ndarray, shape like ``theta``
        Joint torques (N·m).
    """
    arrays = [np.asarray(a, dtype=float) for a in (theta, theta_dot, u)]
    one = arrays[0].ndim == 1
    rows = [np.ascontiguousarray(np.atleast_2d(a)) for a in arrays]
    for name, a in zip(("theta", "theta_dot", "u"), rows, strict=True):
        if a.shape[-1] != 3 or a.ndim != 2:
            raise ValueError(f"{name} must have shape (3,) or (B, 3), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or inf")
    b = max(r.shape[0] for r in rows)
    rows = [np.ascontiguousarray(np.broadcast_to(r, (b, 3))) for r in rows]
    tau = ctc_torque_k(rows[0], rows[1], rows[2], stack_params(model, b))
    return tau[0] if one else tau
