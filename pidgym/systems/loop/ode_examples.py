"""Example user plants, written the way a user writes
:class:`pidgym.systems.loop.ode_plant.ODEPlant`.

:func:`two_tank` — two cascaded tanks with free (Torricelli) outflow; the pump fills the upper
tank, which drains into the lower one; the output is the lower level. State
``x = [h1, h2]`` (m), input pump voltage ``u`` (V)::

    A1 dh1/dt = kp max(u, 0) − a1 sqrt(2 g max(h1, 0))
    A2 dh2/dt = a1 sqrt(2 g max(h1, 0)) − a2 sqrt(2 g max(h2, 0))
    y = h2

Nominal parameters: the Quanser Coupled Tanks apparatus designed with K. J. Åström
(Apkarian, Lacheray & Abdossalami, *Coupled Tanks Experiment*, Quanser, 2013): tank inside
diameter 4.445 cm (``A1 = A2 = 15.52 cm²``), medium outflow orifice diameter 0.47625 cm
(``a1 = a2 = 0.1781 cm²``), pump flow constant 3.3 cm³/(s·V), ``g = 9.81 m/s²``; SI units here.
At ``u0 = 10 V`` both levels settle at ``(kp u0/a)²/(2 g) = 0.175 m`` and the linearised tanks
have the time constant ``2 A h/q = 16.4 s`` each.
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.systems.loop.ode_plant import ODEPlant

TANK_AREA = math.pi * (0.04445 / 2) ** 2
"""Tank cross-section, m² (4.445 cm inside diameter)."""
ORIFICE_AREA = math.pi * (0.0047625 / 2) ** 2
"""Outflow orifice area, m² (0.47625 cm diameter)."""
PUMP_GAIN = 3.3e-6
"""Pump flow constant, m³/(s·V)."""
G = 9.81
"""Gravity, m/s²."""


def two_tank_f(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Level rates ``(n, 2)`` m/s of the two-tank plant (module docstring); ``p`` = A1, A2, a1,
    a2, kp, g."""
    out = np.empty_like(x)
    q_in = p[4] * np.maximum(u, 0.0)
    q12 = p[2] * np.sqrt(2.0 * p[5] * np.maximum(x[:, 0], 0.0))
    q2 = p[3] * np.sqrt(2.0 * p[5] * np.maximum(x[:, 1], 0.0))
    out[:, 0] = (q_in - q12) / p[0]
    out[:, 1] = (q12 - q2) / p[1]
    return out


def two_tank_h(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Measured output: lower-tank level ``(n,)`` m."""
    return x[:, 1].copy()


def two_tank(u0: float = 10.0) -> ODEPlant:
    """The two-tank level plant around the pump voltage ``u0`` (V)."""
    p = np.array([TANK_AREA, TANK_AREA, ORIFICE_AREA, ORIFICE_AREA, PUMP_GAIN, G])
    h = (PUMP_GAIN * u0 / ORIFICE_AREA) ** 2 / (2 * G)
    return ODEPlant(two_tank_f, two_tank_h, np.array([h, h]) * 0.9, p, u0=u0, name="two-tank")
