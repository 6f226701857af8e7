"""A plant's scale for a controller structure's default box: intended crossover and gain there.

:func:`plant_scale` reads both from the plant's frequency response ``P(jω)`` (any callable
``omega (m,) -> (m,)`` complex, e.g. :meth:`pidgym.analysis.lti.LTIPlant.frequency_response`,
dead time included):

* **crossover** ``ω_c``: half the ultimate frequency ``ω_u`` (the lowest frequency where the
  unwrapped phase of ``P`` reaches −180°, refined by bisection) — a loop with a gain margin of
  about 2 crosses over there; without a phase crossover (phase lag below 180° at every
  frequency, e.g. a first- or second-order lag) the −3 dB frequency of ``|P|`` relative to
  its low-frequency magnitude (for an integrating plant, phase beyond −81° at the lowest
  frequency: where ``|P|`` falls below 1); if there is none on the grid, 1 rad/s. It is capped at
  a tenth of the Nyquist frequency ``π/h`` when a control period ``h`` is given;
* **gain**: ``|P(jω_c)|``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pidgym.controllers.structure_base import PlantScale
from pidgym.errors import ConfigError

__all__ = ["plant_scale", "ultimate_frequency"]


def _bisect_log(f: Callable[[float], float], lo: float, hi: float, n_iter: int = 60) -> float:
    a, b = np.log(lo), np.log(hi)
    fa = f(lo)
    for _ in range(n_iter):
        m = 0.5 * (a + b)
        fm = f(float(np.exp(m)))
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
    return float(np.exp(0.5 * (a + b)))


def ultimate_frequency(
    response: Callable[[np.ndarray], np.ndarray], omega: np.ndarray
) -> float | None:
    """Lowest ``ω`` (rad/s) on the log grid ``omega (m,)`` (refined between grid points) where
    the unwrapped phase of ``response`` reaches −180°; ``None`` if it never does."""
    w = np.asarray(omega, dtype=float)
    ph = np.unwrap(np.angle(response(w))) + np.pi
    if ph[0] < 0:  # already beyond -180° at the lowest frequency (e.g. a double integrator)
        return None
    idx = np.flatnonzero(ph < 0)
    if idx.size == 0:
        return None
    k = int(idx[0])
    ref = ph[k - 1] - np.angle(response(w[k - 1 : k]))[0]

    def f(x: float) -> float:
        val = np.angle(response(np.array([x])))[0] + ref
        # keep the branch of the unwrapped phase near the bracket
        return float(np.remainder(val + np.pi, 2 * np.pi) - np.pi)

    return _bisect_log(f, float(w[k - 1]), float(w[k]))


def plant_scale(
    response: Callable[[np.ndarray], np.ndarray],
    omega: np.ndarray,
    period: float | None = None,
    crossover: float | None = None,
) -> PlantScale:
    """The :class:`~pidgym.controllers.structure_base.PlantScale` of a plant (module docstring).

    Parameters
    ----------
    response : callable
        ``P(jω)`` for ``omega (m,)`` rad/s, dead time included.
    omega : ndarray, shape (m,)
        Increasing log grid (rad/s) covering the plant's dynamics.
    period : float, optional
        Control period (s): caps the default crossover at ``0.1 π/period``.
    crossover : float, optional
        The crossover to use (rad/s) instead of the default; the gain is read there.
    """
    w = np.asarray(omega, dtype=float)
    if crossover is None:
        wu = ultimate_frequency(response, w)
        if wu is not None:
            wc = 0.5 * wu
        else:
            pw = response(w)
            mag = np.abs(pw)
            # integrating plant (phase near -90° or below at the lowest frequency): |P| = 1
            ref = 1.0 if np.angle(pw[0]) < -0.45 * np.pi else mag[0] / np.sqrt(2.0)
            below = np.flatnonzero(mag < ref)
            wc = float(w[below[0]]) if below.size and below[0] > 0 else 1.0
        if period is not None:
            wc = min(wc, 0.1 * np.pi / period)
    else:
        wc = float(crossover)
        if not (np.isfinite(wc) and wc > 0):
            raise ConfigError(f"controller.omega_c must be a crossover > 0 rad/s, got {crossover}")
    gain = float(np.abs(response(np.array([wc])))[0])
    if not (np.isfinite(gain) and gain > 0):
        raise ConfigError(
            f"|P(j ω_c)| at ω_c = {wc:.6g} rad/s is {gain}; give controller.omega_c where the "
            "plant's gain is finite and nonzero"
        )
    return PlantScale(gain=gain, crossover=wc)
