"""Delta robot rigid-body dynamics: mass matrix, velocity products, gravity, forward dynamics.

Holds the row coefficients (``_mass_coefficients``, ``_dyn_coefficients``), the scalar row
helpers ``_dynamics_row``/``_dynamics_s`` (``M``, ``Cθ̇``, ``N`` as one 12-tuple),
``_accel_row``/``_accel_s`` (``θ̈``) and ``_clip_row`` (torque saturation), and the batched
kernels

* :func:`dynamics_terms_k` ``(theta, theta_dot, pv) -> (M, Cθ̇, N)`` with one FK
* :func:`mass_matrix_k` ``(theta, pv) -> M (B,3,3)`` (eq. 15)
* :func:`coriolis_k` ``(theta, theta_dot, pv) -> C(θ,θ̇)θ̇ (B,3)`` (eq. 16)
* :func:`gravity_k` ``(theta, pv) -> N (B,3)`` (eq. 17)
* :func:`forward_dynamics_k` ``(theta, theta_dot, tau, pv) -> θ̈ = M⁻¹(sat(τ) - Cθ̇ - N)``
* :func:`forward_dynamics_ext_k` ``(theta, theta_dot, tau, tau_ext, pv)``: ``tau`` saturated at
  the torque limit, ``tau_ext`` (a disturbance) added unsaturated
* :func:`clip_torque_k` ``(tau, pv) -> tau`` clipped to ``±torque_limit``

Fix to the equations as printed (docs/notes/delta.md §7):

* ``C(theta, theta_dot) theta_dot = m_p Jᵀ J̇θ̇`` with ``J̇θ̇ = -S⁻¹(|ṡ_i|² + s_iᵀ ḃ_i θ̇_i)``,
  which is algebraically identical to eq. 16 and cheaper.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.systems.delta.jacobian import _kinematics_trig_s
from pidgym.systems.delta.kinematics import _trig_row
from pidgym.systems.delta.linalg import _solve3_row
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
)

__all__ = [
    "clip_torque_k",
    "coriolis_k",
    "dynamics_terms_k",
    "forward_dynamics_ext_k",
    "forward_dynamics_k",
    "gravity_k",
    "mass_matrix_k",
]


@inline_kernel
def _mass_coefficients(pv, b):
    """Row ``b``: ``(I_bti, m_p, m_pg, k_arm)`` = arm inertia (kg·m²), inertial and
    gravitational platform mass (kg), arm gravity coefficient ``L1 (m1/2 + m1j + m2/2) g``."""
    L1 = pv[b, I_L1]
    m2 = pv[b, I_M2]
    consistent = pv[b, I_LUMP] > 0.5  # else "paper": eq. 15 as printed (selects, no branch)
    elbow = 0.5 if consistent else 2.0 / 3.0
    share = 1.5 if consistent else 1.0 / 3.0
    ibt = pv[b, I_IM] + L1 * L1 * (pv[b, I_M1] / 3.0 + pv[b, I_M1J] + elbow * m2)
    mp = pv[b, I_M3] + pv[b, I_M4] + share * m2
    mpg = pv[b, I_M3] + pv[b, I_M4] + 1.5 * m2
    karm = L1 * (0.5 * pv[b, I_M1] + pv[b, I_M1J] + 0.5 * m2) * pv[b, I_G]
    return ibt, mp, mpg, karm


@inline_kernel
def _dyn_coefficients(pv, b):
    """Row ``b``'s 7 numbers the scalar cores (``*_s``) need: ``(d, L1, L2, I_bti, m_p, m_pg g,
    k_arm)`` with ``d = R - r`` (m); the rest as in :func:`_mass_coefficients` (``m_pg g`` in
    N). Computed once per row, the same floats the row helpers compute on every call."""
    ibt, mp, mpg, karm = _mass_coefficients(pv, b)
    return pv[b, I_R] - pv[b, I_RP], pv[b, I_L1], pv[b, I_L2], ibt, mp, mpg * pv[b, I_G], karm


@inline_kernel
def _dynamics_row(pv, b, q0, q1, q2, w0, w1, w2):
    """Row dynamics terms as a 12-tuple ``(M00, M01, M02, M11, M12, M22, Cθ̇ (3), N (3))``
    (``M`` is symmetric): ``M = I_bt + m_p JᵀJ`` (eq. 15), ``Cθ̇ = m_p Jᵀ J̇θ̇`` (eq. 16),
    ``N = m_pg g Jᵀe_z - k_arm cos θ`` (eq. 17). All NaN when FK fails."""
    d, L1, L2, ibt, mp, mpgg, karm = _dyn_coefficients(pv, b)
    return _dynamics_s(q0, q1, q2, w0, w1, w2, d, L1, L2, ibt, mp, mpgg, karm)


@inline_kernel
def _dynamics_s(q0, q1, q2, w0, w1, w2, d, L1, L2, ibt, mp, mpgg, karm):
    """:func:`_dynamics_row` from the row's coefficients (:func:`_dyn_coefficients`)."""
    s0, c0, s1, c1, s2, c2 = _trig_row(q0, q1, q2)
    k = _kinematics_trig_s(d, L1, L2, s0, c0, s1, c1, s2, c2, w0, w1, w2)
    J00 = k[3]
    J01 = k[4]
    J02 = k[5]
    J10 = k[6]
    J11 = k[7]
    J12 = k[8]
    J20 = k[9]
    J21 = k[10]
    J22 = k[11]
    j0 = k[15]
    j1 = k[16]
    j2 = k[17]
    m00 = mp * (J00 * J00 + J10 * J10 + J20 * J20) + ibt
    m01 = mp * (J00 * J01 + J10 * J11 + J20 * J21)
    m02 = mp * (J00 * J02 + J10 * J12 + J20 * J22)
    m11 = mp * (J01 * J01 + J11 * J11 + J21 * J21) + ibt
    m12 = mp * (J01 * J02 + J11 * J12 + J21 * J22)
    m22 = mp * (J02 * J02 + J12 * J12 + J22 * J22) + ibt
    cq0 = mp * (J00 * j0 + J10 * j1 + J20 * j2)
    cq1 = mp * (J01 * j0 + J11 * j1 + J21 * j2)
    cq2 = mp * (J02 * j0 + J12 * j1 + J22 * j2)
    n0 = mpgg * J20 - karm * c0
    n1 = mpgg * J21 - karm * c1
    n2 = mpgg * J22 - karm * c2
    return m00, m01, m02, m11, m12, m22, cq0, cq1, cq2, n0, n1, n2


@inline_kernel
def _accel_row(pv, b, q0, q1, q2, w0, w1, w2, f0, f1, f2):
    """Row forward dynamics ``θ̈ = M⁻¹(f - Cθ̇ - N)`` (rad/s², 3-tuple) for the net joint torque
    ``f`` (N·m, already saturated/disturbed by the caller); NaN when FK fails or ``M`` is
    singular."""
    d, L1, L2, ibt, mp, mpgg, karm = _dyn_coefficients(pv, b)
    return _accel_s(q0, q1, q2, w0, w1, w2, f0, f1, f2, d, L1, L2, ibt, mp, mpgg, karm)


@inline_kernel
def _accel_s(q0, q1, q2, w0, w1, w2, f0, f1, f2, d, L1, L2, ibt, mp, mpgg, karm):
    """:func:`_accel_row` from the row's coefficients (:func:`_dyn_coefficients`)."""
    m00, m01, m02, m11, m12, m22, c0, c1, c2, n0, n1, n2 = _dynamics_s(
        q0, q1, q2, w0, w1, w2, d, L1, L2, ibt, mp, mpgg, karm
    )
    return _solve3_row(
        m00, m01, m02, m01, m11, m12, m02, m12, m22, f0 - c0 - n0, f1 - c1 - n1, f2 - c2 - n2
    )


@kernel
def dynamics_terms_k(theta, theta_dot, pv):
    """``(M (B,3,3), C(θ,θ̇)θ̇ (B,3), N (B,3))`` sharing one FK and Jacobian (for CTC)."""
    nb = theta.shape[0]
    M = np.empty((nb, 3, 3))
    cqd = np.empty((nb, 3))
    N = np.empty((nb, 3))
    for b in range(nb):
        r = _dynamics_row(
            pv,
            b,
            theta[b, 0],
            theta[b, 1],
            theta[b, 2],
            theta_dot[b, 0],
            theta_dot[b, 1],
            theta_dot[b, 2],
        )
        M[b, 0, 0] = r[0]
        M[b, 0, 1] = r[1]
        M[b, 0, 2] = r[2]
        M[b, 1, 0] = r[1]
        M[b, 1, 1] = r[3]
        M[b, 1, 2] = r[4]
        M[b, 2, 0] = r[2]
        M[b, 2, 1] = r[4]
        M[b, 2, 2] = r[5]
        for i in range(3):
            cqd[b, i] = r[6 + i]
            N[b, i] = r[9 + i]
    return M, cqd, N


@kernel
def mass_matrix_k(theta, pv):
    """Mass matrix ``M(theta) (B,3,3)`` in kg·m² (eq. 15)."""
    M, _, _ = dynamics_terms_k(theta, np.zeros(theta.shape), pv)
    return M


@kernel
def coriolis_k(theta, theta_dot, pv):
    """Velocity-product torque ``C(θ,θ̇)θ̇ = m_p Jᵀ J̇θ̇ (B,3)`` in N·m (eq. 16)."""
    _, cqd, _ = dynamics_terms_k(theta, theta_dot, pv)
    return cqd


@kernel
def gravity_k(theta, pv):
    """Gravity torque ``N(theta) (B,3)`` in N·m (eq. 17)."""
    _, _, N = dynamics_terms_k(theta, np.zeros(theta.shape), pv)
    return N


@inline_kernel
def _clip_row(tau, lim):
    """``tau`` clipped to ``±lim`` (N·m); NaN stays NaN (selects: ``min``/``max`` keep a loop
    over rows scalar)."""
    t = -lim if tau < -lim else tau
    return lim if t > lim else t


@kernel
def clip_torque_k(tau, pv):
    """``tau (B,3)`` clipped to ``±torque_limit`` of each row (no-op when the limit is inf)."""
    out = np.empty(tau.shape)
    for b in range(tau.shape[0]):
        lim = pv[b, I_TAU]
        for j in range(3):
            out[b, j] = _clip_row(tau[b, j], lim)
    return out


@kernel
def forward_dynamics_ext_k(theta, theta_dot, tau, tau_ext, pv):
    """``θ̈ = M⁻¹(sat(τ) + τ_ext - Cθ̇ - N) (B,3)`` rad/s²: motor torque ``tau`` saturated at
    the torque limit, external torque ``tau_ext`` (a disturbance) added as is. NaN rows where
    FK fails."""
    nb = theta.shape[0]
    acc = np.empty((nb, 3))
    for b in range(nb):
        lim = pv[b, I_TAU]
        a0, a1, a2 = _accel_row(
            pv, b, theta[b, 0], theta[b, 1], theta[b, 2],
            theta_dot[b, 0], theta_dot[b, 1], theta_dot[b, 2],
            _clip_row(tau[b, 0], lim) + tau_ext[b, 0],
            _clip_row(tau[b, 1], lim) + tau_ext[b, 1],
            _clip_row(tau[b, 2], lim) + tau_ext[b, 2],
        )  # fmt: skip
        acc[b, 0] = a0
        acc[b, 1] = a1
        acc[b, 2] = a2
    return acc


@kernel
def forward_dynamics_k(theta, theta_dot, tau, pv):
    """``θ̈ = M⁻¹(sat(τ) - Cθ̇ - N) (B,3)`` rad/s² (eq. 14 solved for θ̈)."""
    return forward_dynamics_ext_k(theta, theta_dot, tau, np.zeros(tau.shape), pv)
