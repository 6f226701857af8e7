"""Small-signal state-space model of the exoskeleton at rest, by finite differences of its RHS.

Operating point (docs/goals.md, "Exoskeleton frequency goals"): the robot and the human hold
the same posture ``q_M = q_H = q0`` (rad) at rest (``qd = 0``), so the interaction torque is
``T = 0`` and the motors carry the gravity current ``i0 = G(q0) / K_t`` (A) — the operating
point the torque PID regulates about (its integrator starts there). The human posture is held
fixed (an exogenous input, not a state).

States ``x`` (rad, rad/s, A): ``q1, q2, qd1, qd2`` and, with the armature lag, the flowing
currents ``i1, i2``. Input ``u`` (A): the commanded currents ``i_cmd1, i_cmd2``. Outputs ``y``:
the interaction torques ``T1, T2`` (N·m) and their exact rates ``dT1/dt, dT2/dt`` (N·m/s),
which the ``"exact"`` derivative of :mod:`pidgym.systems.exo.pid` feeds back.

``A = ∂f/∂x``, ``B = ∂f/∂u``, ``C = ∂y/∂x``, ``D = ∂y/∂u`` (and, for the human posture as a
disturbance input, ``E = ∂f/∂q_H``, ``F = ∂y/∂q_H``) by central differences of the
plant's own kernels (:func:`~pidgym.systems.exo.dynamics.arm_acceleration_kernel`,
:func:`~pidgym.systems.exo.kinematics.interaction_kernel`,
:func:`~pidgym.systems.exo.motor.motor_kernel`) with step ``h_j = 6.06e-6 · max(1, |x_j|)``
(``eps^(1/3)``, the step that balances the O(h²) truncation against rounding), all
``2 (nx + 4)`` perturbed evaluations of every model in one batched kernel call.

**Limits are ignored**: the current and voltage limits are set to infinity in the linearised
model (a small-signal model describes the unsaturated neighbourhood only). With the armature
lag the drive's back-EMF feed-forward cancels ``K_e qd`` exactly (``L_A di/dt = R_A (i_cmd −
i)``), so the back-EMF does not appear in the small-signal model; without the lag it only
bounds the current (a limit), so it does not appear either.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pidgym.errors import ConfigError, ShapeError
from pidgym.systems.exo.dynamics import arm_acceleration_kernel, gravity_kernel
from pidgym.systems.exo.kinematics import interaction_kernel
from pidgym.systems.exo.motor import motor_kernel
from pidgym.systems.exo.params import PV_IMAX, PV_KT, PV_LAG, PV_UMAX, ExoParams

FD_STEP = float(np.finfo(float).eps ** (1.0 / 3.0))
"""Relative central-difference step (``eps^(1/3)`` ≈ 6.06e-6)."""

OUTPUT_NAMES = ("T1", "T2", "dT1", "dT2")


@dataclass(frozen=True, eq=False)
class ExoLinearModel:
    """Linearised exoskeleton models, one per row ``k``.

    Attributes
    ----------
    A : ndarray, shape (k, nx, nx)
    B : ndarray, shape (k, nx, 2)
        Input: commanded currents (A).
    C : ndarray, shape (k, 4, nx)
        Outputs ``T1, T2`` (N·m), ``dT1/dt, dT2/dt`` (N·m/s).
    D : ndarray, shape (k, 4, 2)
        Zero up to rounding (the torque depends on positions only).
    E : ndarray, shape (k, nx, 2)
        State derivative per rad of human posture offset (human at rest).
    F : ndarray, shape (k, 4, 2)
        Outputs per rad of human posture offset.
    x0 : ndarray, shape (k, nx)
        Operating point (rad, rad/s, A).
    u0 : ndarray, shape (k, 2)
        Equilibrium commanded current ``G(q0)/K_t`` (A).
    states : tuple of str
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    F: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    states: tuple[str, ...]

    @property
    def nx(self) -> int:
        """Number of states (4 without, 6 with the armature lag)."""
        return self.A.shape[1]

    def __len__(self) -> int:
        return self.A.shape[0]


def small_signal_pv(params: Sequence[ExoParams]) -> np.ndarray:
    """Packed parameters ``(k, PV_SIZE)`` with the current and voltage limits removed."""
    pv = np.stack([p.as_array() for p in params])
    pv[:, PV_IMAX] = np.inf
    pv[:, PV_UMAX] = np.inf
    return pv


def exo_rhs(
    x: np.ndarray, u: np.ndarray, q_h: np.ndarray, pv: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Plant right-hand side and outputs of rows ``(B, ·)`` (human at rest at ``q_h``).

    Parameters
    ----------
    x : ndarray, shape (B, nx)
        ``q (rad), qd (rad/s)[, i (A)]``; ``nx = 6`` iff ``pv[:, PV_LAG] = 1``.
    u : ndarray, shape (B, 2)
        Commanded current (A), used as given (no limits are applied here).
    q_h : ndarray, shape (B, 2)
        Human posture (rad), velocity zero.
    pv : ndarray, shape (B, PV_SIZE)

    Returns
    -------
    xdot : ndarray, shape (B, nx)
    y : ndarray, shape (B, 4)
        ``T1, T2`` (N·m), ``dT1/dt, dT2/dt`` (N·m/s).
    """
    x = np.ascontiguousarray(x, dtype=float)
    q, w = np.ascontiguousarray(x[:, :2]), np.ascontiguousarray(x[:, 2:4])
    lag = x.shape[1] == 6
    i_state = np.ascontiguousarray(x[:, 4:6]) if lag else np.zeros_like(q)
    tq = interaction_kernel(np.ascontiguousarray(q_h), np.zeros_like(q), q, w, pv)
    mot = motor_kernel(np.ascontiguousarray(u, dtype=float), i_state, w, pv)
    tau = pv[:, PV_KT, None] * mot[:, 2:4] + tq[:, :2]
    qdd = arm_acceleration_kernel(q, w, np.ascontiguousarray(tau), pv)
    parts = [w, qdd, mot[:, :2]] if lag else [w, qdd]
    return np.concatenate(parts, axis=1), tq


def linearize_exo(params: ExoParams | Sequence[ExoParams], q0: np.ndarray) -> ExoLinearModel:
    """Linearise ``k`` exoskeleton models at rest at postures ``q0`` (module docstring).

    Parameters
    ----------
    params : ExoParams or sequence of k ExoParams
        All with the same ``armature_lag`` (the state dimension).
    q0 : array_like, shape (2,) or (k, 2)
        Posture of robot and human, rad (angles from the downward vertical).

    Returns
    -------
    ExoLinearModel
    """
    plist = [params] if isinstance(params, ExoParams) else list(params)
    q0 = np.asarray(q0, dtype=float)
    if q0.ndim == 1:
        q0 = np.tile(q0, (len(plist), 1))
    if q0.shape != (len(plist), 2) or not np.all(np.isfinite(q0)):
        raise ShapeError(f"q0 must be finite with shape (2,) or ({len(plist)}, 2), got {q0.shape}")
    lags = {bool(p.armature_lag) for p in plist}
    if len(lags) != 1:
        raise ConfigError("linearize_exo: params must all have the same armature_lag")
    lag = lags.pop()
    k = len(plist)
    nx, nu = (6 if lag else 4), 2
    pv = small_signal_pv(plist)
    assert np.all(pv[:, PV_LAG] == (1.0 if lag else 0.0))
    u0 = gravity_kernel(np.ascontiguousarray(q0), pv) / pv[:, PV_KT, None]
    x0 = np.zeros((k, nx))
    x0[:, :2] = q0
    if lag:
        x0[:, 4:6] = u0
    z0 = np.concatenate([x0, u0, q0], axis=1)  # (k, nx + nu + 2): x, u, q_H
    nz = nx + nu + 2
    h = FD_STEP * np.maximum(1.0, np.abs(z0))  # (k, nz)
    # rows: model-major, then perturbation (+h_j for j < nz, then -h_j)
    pert = np.concatenate([np.eye(nz), -np.eye(nz)])  # (2 nz, nz)
    Z = z0[:, None, :] + pert[None, :, :] * h[:, None, :]
    Z = Z.reshape(-1, nz)
    rep = np.repeat(np.arange(k), 2 * nz)
    nxu = nx + nu
    f, y = exo_rhs(Z[:, :nx], Z[:, nx:nxu], Z[:, nxu:], np.ascontiguousarray(pv[rep]))
    out = np.concatenate([f, y], axis=1).reshape(k, 2 * nz, nx + 4)
    jac = (out[:, :nz] - out[:, nz:]) / (2.0 * h[:, :, None])  # (k, nz, nx + 4): d/dz_j
    jac = np.swapaxes(jac, 1, 2)  # (k, nx + 4, nz)
    states = ("q1", "q2", "qd1", "qd2") + (("i1", "i2") if lag else ())
    return ExoLinearModel(
        A=np.ascontiguousarray(jac[:, :nx, :nx]),
        B=np.ascontiguousarray(jac[:, :nx, nx:nxu]),
        C=np.ascontiguousarray(jac[:, nx:, :nx]),
        D=np.ascontiguousarray(jac[:, nx:, nx:nxu]),
        E=np.ascontiguousarray(jac[:, :nx, nxu:]),
        F=np.ascontiguousarray(jac[:, nx:, nxu:]),
        x0=x0,
        u0=u0,
        states=states,
    )


__all__ = [
    "FD_STEP",
    "OUTPUT_NAMES",
    "ExoLinearModel",
    "exo_rhs",
    "linearize_exo",
    "small_signal_pv",
]
