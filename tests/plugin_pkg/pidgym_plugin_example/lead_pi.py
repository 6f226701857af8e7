"""A third-party controller structure: a PI with a lead filter, as a pidgym plug-in.

``C(s) = (kp + ki/s) · (T s + 1)/(α T s + 1)`` with the fixed lead ratio ``α = 0.1``
(parameters ``kp``, ``ki`` in the plant input's units per unit error and per unit error·s, ``T``
in s). Realised in state space (``x1`` the integral of the error, ``x2`` the lead filter's
state) and discretised by Tustin's rule with :func:`pidgym.controllers.structure_base.c2d_batch`;
``x1`` is held while the actuator saturates. Registered through the entry-point group
``pidgym.controllers``: one module plus one registry entry.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pidgym.controllers.structure_base import (
    INPUTS,
    ControllerStructure,
    DiscreteController,
    Parameter,
    c2d_batch,
    check_ts,
)

ALPHA = 0.1
"""Lead ratio: the filter's pole sits at 1/(α T), a decade above its zero at 1/T."""


class LeadPI(ControllerStructure):
    """PI with a lead filter (module docstring)."""

    name = "example-leadpi"

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return (
            Parameter("kp", "-", 1e-2, 1e2, True, "proportional gain"),
            Parameter("ki", "1/s", 1e-3, 1e1, True, "integral gain"),
            Parameter("T", "s", 1e-2, 1e2, True, "lead time constant"),
        )

    def _columns(self, P: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        P = self.check(P)
        self.positive(P, "kp", "T")
        return self.column(P, "kp"), self.column(P, "ki"), self.column(P, "T")

    def frequency_response(self, P: Any, omega: Any) -> np.ndarray:
        kp, ki, T = self._columns(P)
        s = 1j * np.asarray(omega, dtype=np.float64)[None, :]
        kp, ki, T = kp[:, None], ki[:, None], T[:, None]
        return (kp + ki / s) * (T * s + 1.0) / (ALPHA * T * s + 1.0)

    def discretize(self, P: Any, ts: float) -> DiscreteController:
        kp, ki, T = self._columns(P)
        ts = check_ts(ts)
        n = kp.shape[0]
        tau = ALPHA * T
        a = np.zeros((n, 2, 2))
        a[:, 1, 0] = ki / tau
        a[:, 1, 1] = -1.0 / tau
        b = np.stack([np.ones(n), kp / tau], axis=1)[:, :, None]  # input: e
        c = np.stack([ki / ALPHA, np.full(n, 1.0 - 1.0 / ALPHA)], axis=1)[:, None, :]
        d = (kp / ALPHA)[:, None, None]
        ad, bd, cd, dd = c2d_batch(a, b, c, d, ts, "tustin")
        bfull = np.zeros((n, 2, len(INPUTS)))
        bfull[:, :, INPUTS.index("e")] = bd[:, :, 0]
        dfull = np.zeros((n, len(INPUTS)))
        dfull[:, INPUTS.index("e")] = dd[:, 0, 0]
        integrator = np.zeros((n, 2))
        integrator[:, 0] = 1.0
        return DiscreteController(
            ad, bfull, np.zeros((n, 2)), cd[:, 0, :], dfull, integrator, ts, "tustin"
        )
