"""Normalised rest-to-rest motion laws ``s(tau)`` on ``tau in [0, 1]``.

Every law maps the normalised time ``tau = (t - t0)/T`` to the normalised displacement ``s``
(0 -> 1) and its derivatives with respect to ``tau``: ``v = ds/dtau``, ``a = d²s/dtau²``,
``j = d³s/dtau³``. For a move of displacement ``h`` over duration ``T``::

    x = x0 + h s,   x' = (h/T) v,   x'' = (h/T²) a,   x''' = (h/T³) j

Inputs outside ``[0, 1]`` are clipped: rest before and after the move (``s`` = 0 or 1 and all
derivatives 0 there). The jerk of both laws jumps at the ends; at exactly ``tau = 0`` or ``1`` it
is the one-sided limit from inside the move, strictly outside it is 0.

Laws
----
* :func:`mta` — modified trapezoidal acceleration (the classical *modified trapezoid* cam law;
  paper refs. [28, 29], docs/notes/delta.md §1.2): eight phases of ``T/8``; quarter-sine, constant,
  half-cosine,
  constant, quarter-cosine acceleration. Peak ``|a| = 8π/(π+2) = 4.888124``, peak ``v = 2`` at
  ``tau = 1/2``, peak ``|j| = 32π²/(π+2) = 61.426``.
* :func:`min_jerk` — the quintic ``10τ³ - 15τ⁴ + 6τ⁵`` (Flash & Hogan 1985): peak ``v = 1.875``,
  peak ``|a| = 10/√3 = 5.7735``, jerk 60 at the ends.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from pidgym.errors import TrajectoryError, UnknownNameError

__all__ = ["MOTION_LAWS", "MTA_PEAK_ACCEL", "MTA_PEAK_JERK", "get_motion_law", "min_jerk", "mta"]

_K = 4.0 * np.pi
MTA_PEAK_ACCEL = 8.0 * np.pi / (np.pi + 2.0)  # C_a = 4.888124
MTA_PEAK_JERK = MTA_PEAK_ACCEL * _K  # C_j = 61.426
_V1 = MTA_PEAK_ACCEL / _K  # v(1/8) = 2/(pi+2)
_S1 = MTA_PEAK_ACCEL / _K * (0.125 - 1.0 / _K)  # s(1/8) = (pi-2)/(4pi(pi+2))
_V2 = _V1 + MTA_PEAK_ACCEL / 4.0  # v(3/8) = (2+2pi)/(pi+2)
_S2 = _S1 + _V1 / 4.0 + MTA_PEAK_ACCEL / 32.0  # s(3/8)


def _as_tau(tau: Any) -> np.ndarray:
    try:
        arr = np.asarray(tau, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError("tau must be a numeric array") from exc
    if not np.all(np.isfinite(arr)):
        raise TrajectoryError("tau must be finite (got NaN or inf)")
    return np.clip(arr, 0.0, 1.0), (arr < 0.0) | (arr > 1.0)


def _mta_half(t: np.ndarray):
    """``(s, v, a, j)`` of the MTA law on ``t in [0, 1/2]``."""
    ph1 = t <= 0.125
    ph2 = (t > 0.125) & (t <= 0.375)
    ph3 = t > 0.375
    s = np.empty_like(t)
    v = np.empty_like(t)
    a = np.empty_like(t)
    j = np.empty_like(t)
    c = MTA_PEAK_ACCEL
    u = t[ph1]
    s[ph1] = c / _K * (u - np.sin(_K * u) / _K)
    v[ph1] = c / _K * (1.0 - np.cos(_K * u))
    a[ph1] = c * np.sin(_K * u)
    j[ph1] = c * _K * np.cos(_K * u)
    u = t[ph2] - 0.125
    s[ph2] = _S1 + _V1 * u + 0.5 * c * u * u
    v[ph2] = _V1 + c * u
    a[ph2] = c
    j[ph2] = 0.0
    u = t[ph3] - 0.375
    s[ph3] = _S2 + _V2 * u + c / _K**2 * (1.0 - np.cos(_K * u))
    v[ph3] = _V2 + c / _K * np.sin(_K * u)
    a[ph3] = c * np.cos(_K * u)
    j[ph3] = -c * _K * np.sin(_K * u)
    return s, v, a, j


def mta(tau: Any, jerk: bool = False):
    """Modified trapezoidal acceleration law.

    Parameters
    ----------
    tau : array_like
        Normalised time, any shape; clipped to ``[0, 1]``.
    jerk : bool
        Also return the jerk ``d³s/dtau³``.

    Returns
    -------
    s, v, a : ndarray, shape of ``tau``
        Displacement, velocity and acceleration (per unit of ``tau``); ``(s, v, a, j)`` when
        ``jerk`` is true. The antisymmetry ``s(τ) = 1 - s(1-τ)``, ``v(τ) = v(1-τ)``,
        ``a(τ) = -a(1-τ)``, ``j(τ) = j(1-τ)`` gives phases 4-5 from phases 1-3.
    """
    t, outside = _as_tau(tau)
    flat = t.reshape(-1)
    upper = flat > 0.5
    half = np.where(upper, 1.0 - flat, flat)
    s, v, a, j = _mta_half(half)
    s = np.where(upper, 1.0 - s, s)
    a = np.where(upper, -a, a)
    j = np.where(outside.reshape(-1), 0.0, j)
    out = tuple(x.reshape(t.shape) for x in (s, v, a, j))
    return out if jerk else out[:3]


def min_jerk(tau: Any, jerk: bool = False):
    """Minimum-jerk (quintic) law ``s = 10τ³ - 15τ⁴ + 6τ⁵``; same signature as :func:`mta`."""
    t, outside = _as_tau(tau)
    t2 = t * t
    s = t2 * t * (10.0 - 15.0 * t + 6.0 * t2)
    v = 30.0 * t2 * (1.0 - 2.0 * t + t2)
    a = 60.0 * t * (1.0 - 3.0 * t + 2.0 * t2)
    j = np.where(outside, 0.0, 60.0 - 360.0 * t + 360.0 * t2)
    return (s, v, a, j) if jerk else (s, v, a)


MOTION_LAWS: dict[str, Callable[..., tuple[np.ndarray, ...]]] = {"mta": mta, "min_jerk": min_jerk}


def get_motion_law(name: str) -> Callable[..., tuple[np.ndarray, ...]]:
    """Look up a motion law by name (``"mta"`` or ``"min_jerk"``)."""
    try:
        return MOTION_LAWS[name]
    except KeyError:
        raise UnknownNameError(
            f"unknown motion law {name!r}; valid names: {sorted(MOTION_LAWS)}"
        ) from None
