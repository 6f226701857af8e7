"""Compiled kernels of the discrete PID: one control sample's output and state update, per
element ``(i, j)`` and over a batch.

The coefficients come from :func:`pidgym.controllers.pid_discrete.discretize` (packed layout in
that module's docstring).

Anti-windup: conditional integration. When ``freeze_integrator`` is non-zero for a joint, the
integrator state is held (``I[k+1] = I[k]``) while the filter state still evolves. The caller
decides when to freeze (typically: the commanded torque saturates in the direction that the
error would push it further).

Kernels follow :mod:`pidgym.jit`: ``coef`` is ``(batch, n_joints, 7)``, ``state`` is
``(batch, n_joints, 2)`` (``[..., 0] = e_f``, ``[..., 1] = I``), ``e`` and ``freeze`` are
``(batch, n_joints)`` float64 (freeze: 0.0 = integrate, non-zero = hold; a bool array works
too but compiles a second specialisation).
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel

__all__ = [
    "pid_joint_output_k",
    "pid_joint_step_k",
    "pid_joint_update_k",
    "pid_output_k",
    "pid_output_s",
    "pid_step_k",
    "pid_update_k",
    "pid_update_s",
]


@kernel
def pid_joint_output_k(coef: np.ndarray, state: np.ndarray, i: int, j: int, e: float) -> float:
    """Scalar output ``u = Cd x + Dd e`` of element ``(i, j)`` (state unchanged)."""
    return pid_output_s(
        coef[i, j, 4], coef[i, j, 5], coef[i, j, 6], state[i, j, 0], state[i, j, 1], e
    )


@kernel
def pid_joint_update_k(
    coef: np.ndarray, state: np.ndarray, i: int, j: int, e: float, freeze: float
) -> None:
    """Advance element ``(i, j)`` of ``state`` one sample in place; ``freeze != 0`` holds I."""
    state[i, j, 0], state[i, j, 1] = pid_update_s(
        coef[i, j, 0], coef[i, j, 1], coef[i, j, 2], coef[i, j, 3],
        state[i, j, 0], state[i, j, 1], e, freeze,
    )  # fmt: skip


@inline_kernel
def pid_output_s(c4: float, c5: float, c6: float, ef: float, ii: float, e: float) -> float:
    """The discrete PID's output ``u = Cd x + Dd e`` from its coefficients ``c4..c6`` (the
    ``Cd``, ``Dd`` entries of :func:`pid_coefficients`), state ``x = (ef, ii)`` and error ``e``:
    the one scalar form the per-row and the row-block kernels share."""
    u = c4 * ef + c5 * ii
    u += c6 * e
    return u


@inline_kernel
def pid_update_s(
    c0: float, c1: float, c2: float, c3: float, ef: float, ii: float, e: float, freeze: float
) -> tuple[float, float]:
    """The next state ``(ef, ii)`` (``Ad x + Bd e``); ``freeze != 0`` holds the integrator
    (a select, no branch, so row loops that inline it vectorise)."""
    ii_next = ii + c1 * ef + c3 * e
    return c0 * ef + c2 * e, (ii_next if freeze == 0 else ii)


@kernel
def pid_joint_step_k(
    coef: np.ndarray, state: np.ndarray, i: int, j: int, e: float, freeze: float
) -> float:
    """Scalar form of :func:`pid_step_k` for element ``(i, j)``: return ``u[k]``, advance the
    state in place. Allocation-free, for per-row simulation loops."""
    u = pid_joint_output_k(coef, state, i, j, e)
    pid_joint_update_k(coef, state, i, j, e, freeze)
    return u


@kernel
def pid_output_k(coef: np.ndarray, state: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Controller output ``u = Cd x + Dd e`` ``(batch, n)`` (does not change the state)."""
    nb = e.shape[0]
    nj = e.shape[1]
    u = np.empty((nb, nj))
    for i in range(nb):
        for j in range(nj):
            u[i, j] = pid_joint_output_k(coef, state, i, j, e[i, j])
    return u


@kernel
def pid_update_k(coef: np.ndarray, state: np.ndarray, e: np.ndarray, freeze: np.ndarray) -> None:
    """Advance the state one sample in place; ``freeze != 0`` holds the integrator."""
    nb = e.shape[0]
    nj = e.shape[1]
    for i in range(nb):
        for j in range(nj):
            pid_joint_update_k(coef, state, i, j, e[i, j], freeze[i, j])


@kernel
def pid_step_k(
    coef: np.ndarray, state: np.ndarray, e: np.ndarray, freeze: np.ndarray
) -> np.ndarray:
    """One control sample: return ``u[k]`` ``(batch, n)`` and advance ``state`` in place.

    Parameters
    ----------
    coef : (batch, n, 7) float64
        From :meth:`DiscretePIDCoefficients.as_array`.
    state : (batch, n, 2) float64
        ``[e_f, I]``, overwritten with the state of the next sample.
    e : (batch, n) float64
        Error ``θd - θ`` at this sample (rad).
    freeze : (batch, n) float64
        Non-zero holds the integrator this sample (conditional-integration anti-windup).

    Returns
    -------
    (batch, n) float64
        Controller output (rad/s², the ``u`` of eq. 20 without the θ̈d feed-forward).
    """
    nb = e.shape[0]
    nj = e.shape[1]
    u = np.empty((nb, nj))
    for i in range(nb):
        for j in range(nj):
            u[i, j] = pid_joint_step_k(coef, state, i, j, e[i, j], freeze[i, j])
    return u
