"""Exoskeleton motor drives: commanded-current bounds and the armature current dynamics.

Holds the scalar cores and row helpers ``_bounds_s``/``_bounds_row`` (current limit and, without
the armature lag, the supply voltage against the back-EMF) and ``_motor_s``/``_motor_row``
(eq. 28 armature lag or the commanded current flowing directly), and the batched kernels
:func:`motor_kernel` and :func:`current_bounds_kernel`.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.systems.exo.params import PV_IMAX, PV_KE, PV_LA, PV_LAG, PV_RA, PV_UMAX

__all__ = ["current_bounds_kernel", "motor_kernel"]


@inline_kernel
def _bounds_s(
    w: float, imax: float, lag: float, ra: float, ke: float, umax: float
) -> tuple[float, float]:
    """Bounds ``(lo, hi)`` (A) on the commanded current at joint speed ``w`` (rad/s): the
    current limit and, without the armature lag, the supply voltage against the back-EMF."""
    emf = ke * w
    vlo = (-umax - emf) / ra
    vhi = (umax - emf) / ra
    direct = lag < 0.5
    lo = vlo if direct and vlo > -imax else -imax
    hi = vhi if direct and vhi < imax else imax
    mid = 0.5 * (lo + hi)
    crossed = lo > hi  # back-EMF beyond the supply: only the boundary current is possible
    return (mid if crossed else lo), (mid if crossed else hi)


@inline_kernel
def _bounds_row(w: float, pv: np.ndarray, b: int) -> tuple[float, float]:
    return _bounds_s(w, pv[b, PV_IMAX], pv[b, PV_LAG], pv[b, PV_RA], pv[b, PV_KE], pv[b, PV_UMAX])


@inline_kernel
def _motor_s(
    i_cmd: float, i: float, w: float, lag: float, ra: float, ke: float, umax: float, la: float
) -> tuple[float, float]:
    """``(di/dt, i_flowing)``: with the armature lag (``lag`` = 1) the voltage
    ``u = clip(R_A i_cmd + K_e w, +-U_max)`` drives ``L_A di/dt = u - R_A i - K_e w``; without
    it the commanded current flows (``di/dt = 0``)."""
    emf = ke * w
    u = ra * i_cmd + emf
    u = umax if u > umax else u
    u = -umax if u < -umax else u
    lagged = lag > 0.5
    return ((u - ra * i - emf) / la if lagged else 0.0), (i if lagged else i_cmd)


@inline_kernel
def _motor_row(i_cmd: float, i: float, w: float, pv: np.ndarray, b: int) -> tuple[float, float]:
    return _motor_s(
        i_cmd, i, w, pv[b, PV_LAG], pv[b, PV_RA], pv[b, PV_KE], pv[b, PV_UMAX], pv[b, PV_LA]
    )


@kernel
def motor_kernel(i_cmd: np.ndarray, i: np.ndarray, qd: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Current dynamics and the current actually flowing, per joint.

    With the armature lag (``pv[:, PV_LAG] = 1``) the drive applies
    ``u = clip(R_A i_cmd + K_e qd, -U, U)`` and ``di/dt = (u - R_A i - K_e qd) / L_A``; the
    flowing current is the state ``i``. Without it ``di/dt = 0`` and the flowing current is
    ``i_cmd`` (the caller has already clipped it to the current and voltage limits).

    Returns ``(B, 4)``: ``di1/dt, di2/dt`` (A/s) and the flowing currents ``i1, i2`` (A).
    """
    n = i.shape[0]
    out = np.empty((n, 4))
    for b in range(n):
        for j in range(2):
            out[b, j], out[b, 2 + j] = _motor_row(i_cmd[b, j], i[b, j], qd[b, j], pv, b)
    return out


@kernel
def current_bounds_kernel(qd: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Bounds ``(lo1, lo2, hi1, hi2)`` (A) on the commanded current, ``(B, 4)``.

    The current limit always applies. Without the armature lag the voltage limit also bounds
    the current: ``(-U - K_e qd)/R_A <= i <= (U - K_e qd)/R_A``.
    """
    n = qd.shape[0]
    out = np.empty((n, 4))
    for b in range(n):
        for j in range(2):
            out[b, j], out[b, 2 + j] = _bounds_row(qd[b, j], pv, b)
    return out
