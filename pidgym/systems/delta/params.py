"""Delta robot parameters: :class:`DeltaParams` (paper Table I/V) and the packed layout.

Holds the physical parameters of the Delta robot with their validation, the packed float64
parameter vector every Delta kernel reads (:meth:`DeltaParams.as_array`, :func:`stack_params`)
and its column indices ``I_*``.

Mass lumping (``DeltaParams.gravity_lumping``)
----------------------------------------------
The paper's inertia (eq. 15) puts ``(2/3) m2`` of each lower leg at the elbow and
``m3 + m4 + m2/3`` on the platform; its gravity (eq. 17) puts ``m2/2`` at the elbow and
``m3 + m4 + (3/2) m2`` on the platform. The two are inconsistent.

* ``"paper"`` (default): both equations exactly as printed (docs/notes/delta.md §7 used this for
all its
  verified numbers).
* ``"consistent"``: one mass-conserving lumping for inertia *and* gravity, each lower leg split
  half to its elbow and half to the platform: ``I_bti = Im + L1²(m1/3 + m1j + m2/2)``,
  ``m_p = m3 + m4 + (3/2) m2`` (eq. 17 is unchanged).

The choice is packed into the parameter vector, so it affects the plant *and* any CTC model
built from the same parameters.

Packed parameters
-----------------
``DeltaParams.as_array()`` returns a float64 vector of length :data:`N_PARAMS`, field order::

    0 R  1 r  2 L1  3 L2  4 Im  5 m1  6 m1j  7 m2  8 m3  9 m4  10 g
    11 torque_limit (inf when None)  12 lumping code (0 = "paper", 1 = "consistent")

The column indices are exported as ``I_R, I_RP (r), I_L1, I_L2, I_IM, I_M1, I_M1J, I_M2, I_M3,
I_M4, I_G, I_TAU, I_LUMP``. Kernels take float64 ``pv`` of shape ``(batch, N_PARAMS)`` (one row
per batch element, see :func:`stack_params`) and derive
``d``, ``I_bt``, ``m_p`` on the fly, so editing e.g. column ``I_M4`` of ``pv`` changes the
payload consistently.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pidgym.errors import ParameterError, ShapeError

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
    "GravityLumping",
    "stack_params",
]

# --- packed parameter layout --------------------------------------------------------------
I_R, I_RP, I_L1, I_L2, I_IM, I_M1, I_M1J, I_M2, I_M3, I_M4, I_G, I_TAU, I_LUMP = range(13)
N_PARAMS = 13
_LUMPING_CODES = {"paper": 0.0, "consistent": 1.0}

GravityLumping = Literal["paper", "consistent"]


@dataclass(frozen=True)
class DeltaParams:
    """Physical parameters of the Delta robot (SI units), defaults = paper Table I.

    Parameters
    ----------
    R : float
        Radius of the fixed platform (m).
    r : float
        Radius of the mobile platform (m); ``d = R - r`` must be positive.
    L1 : float
        Upper-arm length (m).
    L2 : float
        Lower-arm (parallelogram) length (m).
    Im : float
        Motor-shaft inertia (kg·m²).
    m1 : float
        Upper-arm mass (kg), a uniform rod (inertia ``m1 L1²/3``, centre of mass at ``L1/2``).
    m1j : float
        Mass of the elbow joint (kg), a point mass at ``L1``.
    m2 : float
        Mass of one lower leg (kg), lumped at its ends (see ``gravity_lumping``).
    m3 : float
        Mobile platform mass (kg).
    m4 : float
        Payload mass (kg).
    g : float
        Gravitational acceleration (m/s²), along ``-z``. ``0`` gives gravity-free motion.
    torque_limit : float or None
        Symmetric joint torque limit (N·m) applied by :func:`forward_dynamics_k`; ``None`` = none.
    gravity_lumping : {"paper", "consistent"}
        Mass lumping of the lower legs, see the module docstring.

    Raises
    ------
    ParameterError
        Non-finite values, negative masses/inertia/gravity, non-positive lengths or torque
        limit, ``R <= r``, or a geometry that cannot close (``d >= L1 + L2``).
    """

    R: float = 0.155  # m, fixed-platform radius
    r: float = 0.045  # m, mobile-platform radius
    L1: float = 0.3  # m, upper arm
    L2: float = 0.65  # m, lower arm
    Im: float = 1.8e-4  # kg·m², motor shaft
    m1: float = 0.457  # kg, upper arm
    m1j: float = 0.05  # kg, elbow joint
    m2: float = 0.313  # kg, lower leg
    m3: float = 0.406  # kg, mobile platform
    m4: float = 0.1  # kg, payload
    g: float = 9.81  # m/s²
    torque_limit: float | None = None  # N·m, symmetric per joint; None = unlimited
    gravity_lumping: GravityLumping = "paper"

    def __post_init__(self) -> None:
        names = ("R", "r", "L1", "L2", "Im", "m1", "m1j", "m2", "m3", "m4", "g")
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(
                value, int | float | np.integer | np.floating
            ):
                raise ParameterError(f"DeltaParams.{name} must be a real number, got {value!r}")
            if not math.isfinite(float(value)):
                raise ParameterError(f"DeltaParams.{name} must be finite, got {value!r}")
        for name in ("R", "L1", "L2"):
            if getattr(self, name) <= 0:
                raise ParameterError(
                    f"DeltaParams.{name} is a length and must be > 0 m, got {getattr(self, name)}"
                )
        for name in ("r", "Im", "m1", "m1j", "m2", "m3", "m4", "g"):
            if getattr(self, name) < 0:
                raise ParameterError(
                    f"DeltaParams.{name} must be >= 0, got {getattr(self, name)} "
                    "(masses, inertia, platform radius and gravity cannot be negative)"
                )
        if self.R <= self.r:
            raise ParameterError(
                f"DeltaParams needs R > r (d = R - r > 0), got R={self.R} m, r={self.r} m"
            )
        if self.d >= self.L1 + self.L2:
            raise ParameterError(
                f"geometry cannot close: d = R - r = {self.d} m >= L1 + L2 = "
                f"{self.L1 + self.L2} m, the lower legs cannot reach the platform axis"
            )
        if self.torque_limit is not None:
            lim = self.torque_limit
            if isinstance(lim, bool) or not isinstance(lim, int | float | np.integer | np.floating):
                raise ParameterError(f"torque_limit must be a number or None, got {lim!r}")
            if not (math.isfinite(float(lim)) and lim > 0):
                raise ParameterError(f"torque_limit must be finite and > 0 N·m, got {lim!r}")
        if self.gravity_lumping not in _LUMPING_CODES:
            raise ParameterError(
                f"gravity_lumping must be one of {sorted(_LUMPING_CODES)}, "
                f"got {self.gravity_lumping!r}"
            )

    @property
    def d(self) -> float:
        """``R - r`` (m): offset of the shoulder axes after moving the legs to the centre."""
        return self.R - self.r

    @classmethod
    def table_i(cls, **overrides: Any) -> DeltaParams:
        """Paper Table I (nominal masses, m4 = 0.1 kg); keyword overrides allowed."""
        return cls(**overrides)

    @classmethod
    def table_v(cls, **overrides: Any) -> DeltaParams:
        """Table I geometry and ``Im`` with the Table V "real" masses (robustness scenario)."""
        values: dict[str, Any] = {"m1": 0.357, "m1j": 0.1, "m2": 0.353, "m3": 0.456, "m4": 0.3}
        values.update(overrides)
        return cls(**values)

    def with_payload(self, m4: float) -> DeltaParams:
        """Copy with payload mass ``m4`` (kg)."""
        return dataclasses.replace(self, m4=m4)

    def replace(self, **changes: Any) -> DeltaParams:
        """Copy with fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_array(self) -> np.ndarray:
        """Packed float64 vector, shape ``(N_PARAMS,)``; field order in the module docstring."""
        lim = math.inf if self.torque_limit is None else float(self.torque_limit)
        return np.array(
            [
                self.R,
                self.r,
                self.L1,
                self.L2,
                self.Im,
                self.m1,
                self.m1j,
                self.m2,
                self.m3,
                self.m4,
                self.g,
                lim,
                _LUMPING_CODES[self.gravity_lumping],
            ],
            dtype=np.float64,
        )

    @property
    def arm_inertia(self) -> float:
        """``I_bti`` of eq. 15 (kg·m²) for this lumping."""
        elbow = 2.0 / 3.0 if self.gravity_lumping == "paper" else 0.5
        return self.Im + self.L1**2 * (self.m1 / 3.0 + self.m1j + elbow * self.m2)

    @property
    def platform_mass_inertial(self) -> float:
        """``m_p`` of eqs. 15-16 (kg) for this lumping."""
        share = 1.0 / 3.0 if self.gravity_lumping == "paper" else 1.5
        return self.m3 + self.m4 + share * self.m2


def stack_params(
    params: DeltaParams | list[DeltaParams] | tuple[DeltaParams, ...], batch: int
) -> np.ndarray:
    """Packed parameters ``(batch, N_PARAMS)``: one params object repeated, or one per row."""
    if isinstance(params, DeltaParams):
        return np.tile(params.as_array(), (batch, 1))
    rows = [p.as_array() for p in params]
    if len(rows) != batch:
        raise ShapeError(f"got {len(rows)} DeltaParams for a batch of {batch}; pass one per row")
    return np.stack(rows)
