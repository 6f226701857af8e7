"""Exoskeleton parameters: :class:`ExoParams`, the packed ``PV_*`` layout, payload loading.

Holds the physical parameters of the 2-DOF exoskeleton (arm, geared DC motors, interface) with
their validation and derived joint-side motor constants, the packed float64 parameter vector
every exoskeleton kernel reads (:meth:`ExoParams.as_array`, indices ``PV_*``) and
:func:`with_payload` (a point load at the wrist). The model itself is described in
:mod:`pidgym.systems.exo.robot`.

Packed parameter vector (``ExoParams.as_array()``, shape ``(K,)``; kernels take ``(batch, K)``),
see the ``PV_*`` indices below. Default values are the reconstruction's §6.2 table; the sources
are in the field docs of :class:`ExoParams`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from pidgym.errors import ConfigError, ParameterError

__all__ = [
    "PV_BM",
    "PV_G",
    "PV_I1",
    "PV_I2",
    "PV_IMAX",
    "PV_JAC_ROBOT",
    "PV_JM",
    "PV_KE",
    "PV_KF",
    "PV_KT",
    "PV_L1",
    "PV_L2",
    "PV_LA",
    "PV_LAG",
    "PV_LG1",
    "PV_LG2",
    "PV_M1",
    "PV_M2",
    "PV_RA",
    "PV_SIZE",
    "PV_UMAX",
    "ExoParams",
    "JacobianAt",
    "with_payload",
]

# ------------------------------------------------------------------ packed layout
PV_G = 0  # gravitational acceleration, m/s^2
PV_L1 = 1  # shoulder->elbow length, m
PV_L2 = 2  # elbow->wrist length, m
PV_M1 = 3  # link 1 mass, kg
PV_M2 = 4  # link 2 mass, kg
PV_LG1 = 5  # joint 1 -> COM of link 1, m
PV_LG2 = 6  # joint 2 -> COM of link 2, m
PV_I1 = 7  # link 1 inertia about its COM, kg m^2
PV_I2 = 8  # link 2 inertia about its COM, kg m^2
PV_KF = 9  # interaction stiffness, N/m
PV_KT = 10  # joint-side torque constant N*kt, N m / A
PV_JM = 11  # joint-side reflected rotor inertia N^2 J_r, kg m^2
PV_BM = 12  # joint-side reflected viscous damping N^2 b, N m s / rad
PV_RA = 13  # armature resistance, ohm
PV_LA = 14  # armature inductance, H
PV_KE = 15  # joint-side back-EMF constant N*ke (0 when back-EMF is off), V s / rad
PV_IMAX = 16  # current limit, A (inf = none)
PV_UMAX = 17  # voltage limit, V (inf = none)
PV_JAC_ROBOT = 18  # 1.0: J at q_M, 0.0: J at q_H
PV_LAG = 19  # 1.0: armature lag simulated, 0.0: current commanded directly
PV_SIZE = 20

JacobianAt = Literal["human", "robot"]


def _finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class ExoParams:
    """Physical parameters of the exoskeleton, SI units (joint side unless named ``motor``).

    Defaults: the reconstruction's §6.2 (none of them is the paper's, whose Table I is lost).

    Attributes
    ----------
    g : float
        Gravity, 9.81 m/s^2.
    l1, l2 : float
        Link lengths, 0.30 m (upper arm) and 0.25 m (forearm to the wrist sensor): human
        segment fractions 0.186 H and 0.146 H at H = 1.70 m (Winter 2009, Drillis & Contini).
    m1, m2 : float
        Link masses, 2.0 kg and 1.5 kg (exoskeleton link + actuator, same order as the human
        segment masses 0.028 and 0.022 of 75 kg, Winter/Dempster).
    lg1, lg2 : float or None
        Joint -> COM distances; ``None`` = mid-link ``l/2`` (required for the paper's closed-form
        inverse (21)-(25) to be exact, docs/notes/exo.md §1.3).
    i1, i2 : float or None
        Link inertias about their COM; ``None`` = slender rod ``m l^2 / 12``.
    kf : float
        Human-robot interface stiffness, 2000 N/m (Schiebl et al., Sensors 25:4605, 2025:
        medians 2.1-4.5 N/mm).
    gear_ratio : float
        ``N``, 100 (harmonic drives of 50-160:1 are typical in exoskeleton joints).
    kt_motor, rotor_inertia, rotor_damping : float
        maxon EC 45 flat 70 W, 24 V: 0.0404 N·m/A, 1.81e-5 kg·m², 1.86e-5 N·m·s/rad
        (catalogue; damping from the no-load current ``kt I0 / w0``).
    r_a, l_a : float
        Armature resistance 0.573 Ohm and inductance 0.301 mH (same catalogue).
    back_emf : bool
        Include ``K_e = N ke_motor`` (eq. 28 has no back-EMF; default off).
    ke_motor : float or None
        Back-EMF constant, V·s/rad at the rotor; ``None`` = ``kt_motor`` (SI identity).
    current_limit : float
        Limit of the commanded motor current, A (``inf`` = none, the paper).
    voltage_limit : float
        Supply voltage limit, V (``inf`` = none, the paper; 24 V for the EC 45 flat winding).
    armature_lag : bool
        Simulate the electrical lag of eq. (28) (default: current commanded directly).
    jacobian_at : {"human", "robot"}
        Posture at which ``J`` is evaluated (the paper: ``"human"``).
    """

    g: float = 9.81
    l1: float = 0.30
    l2: float = 0.25
    m1: float = 2.0
    m2: float = 1.5
    lg1: float | None = None
    lg2: float | None = None
    i1: float | None = None
    i2: float | None = None
    kf: float = 2000.0
    gear_ratio: float = 100.0
    kt_motor: float = 0.0404
    rotor_inertia: float = 1.81e-5
    rotor_damping: float = 1.86e-5
    r_a: float = 0.573
    l_a: float = 0.301e-3
    back_emf: bool = False
    ke_motor: float | None = None
    current_limit: float = math.inf
    voltage_limit: float = math.inf
    armature_lag: bool = False
    jacobian_at: JacobianAt = "human"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.lg1 is None:
            set_(self, "lg1", _finite("l1", self.l1) / 2.0)
        if self.lg2 is None:
            set_(self, "lg2", _finite("l2", self.l2) / 2.0)
        if self.i1 is None:
            set_(self, "i1", _finite("m1", self.m1) * _finite("l1", self.l1) ** 2 / 12.0)
        if self.i2 is None:
            set_(self, "i2", _finite("m2", self.m2) * _finite("l2", self.l2) ** 2 / 12.0)
        if self.ke_motor is None:
            set_(self, "ke_motor", _finite("kt_motor", self.kt_motor))
        positive = ("l1", "l2", "m1", "m2", "kf", "gear_ratio", "kt_motor", "r_a", "l_a")
        for name in positive:
            v = _finite(name, getattr(self, name))
            if v <= 0.0:
                raise ParameterError(f"{name} must be > 0, got {v}")
        nonneg = ("g", "i1", "i2", "rotor_inertia", "rotor_damping", "ke_motor")
        for name in nonneg:
            v = _finite(name, getattr(self, name))
            if v < 0.0:
                raise ParameterError(f"{name} must be >= 0, got {v}")
        for name, length in (("lg1", "l1"), ("lg2", "l2")):
            v = _finite(name, getattr(self, name))
            if not 0.0 <= v <= getattr(self, length):
                raise ParameterError(
                    f"{name} = {v} must lie on its link, 0 <= {name} <= {length} = "
                    f"{getattr(self, length)}"
                )
        for name in ("current_limit", "voltage_limit"):
            v = float(getattr(self, name))
            if math.isnan(v) or v <= 0.0:
                raise ParameterError(f"{name} must be > 0 (or inf for none), got {v}")
        if self.jacobian_at not in ("human", "robot"):
            raise ConfigError(f"jacobian_at must be 'human' or 'robot', got {self.jacobian_at!r}")
        # the arm plus motors must have a positive-definite inertia at every posture
        if self.joint_inertia_floor() <= 0.0:
            raise ParameterError("the inertia matrix M + diag(J_m) is singular for these values")

    # ------------------------------------------------------------ derived
    @property
    def kt(self) -> float:
        """Joint-side torque constant ``N kt_motor``, N·m/A."""
        return self.gear_ratio * self.kt_motor

    @property
    def jm(self) -> float:
        """Joint-side reflected rotor inertia ``N^2 J_r``, kg·m²."""
        return self.gear_ratio**2 * self.rotor_inertia

    @property
    def bm(self) -> float:
        """Joint-side reflected viscous damping ``N^2 b``, N·m·s/rad."""
        return self.gear_ratio**2 * self.rotor_damping

    @property
    def ke(self) -> float:
        """Joint-side back-EMF constant ``N ke_motor`` (0 when ``back_emf`` is off), V·s/rad."""
        return self.gear_ratio * float(self.ke_motor) if self.back_emf else 0.0

    def joint_inertia_floor(self) -> float:
        """Smallest determinant of ``M + diag(J_m)`` over ``q2`` (kg² m⁴); > 0 when physical."""
        lg1, lg2, i1, i2 = float(self.lg1), float(self.lg2), float(self.i1), float(self.i2)
        a = self.m1 * lg1**2 + self.m2 * (self.l1**2 + lg2**2) + i1 + i2 + self.jm
        b = self.m2 * lg2 * self.l1
        d = self.m2 * lg2**2 + i2
        # det(c) = (a + 2 b c)(d + jm) - (d + b c)^2, minimised over c = cos q2 in [-1, 1]
        cs = np.linspace(-1.0, 1.0, 201)
        dets = (a + 2 * b * cs) * (d + self.jm) - (d + b * cs) ** 2
        return float(dets.min())

    def as_array(self) -> np.ndarray:
        """Packed float64 vector, shape ``(PV_SIZE,)`` in the ``PV_*`` order of this module."""
        pv = np.empty(PV_SIZE)
        pv[PV_G] = self.g
        pv[PV_L1] = self.l1
        pv[PV_L2] = self.l2
        pv[PV_M1] = self.m1
        pv[PV_M2] = self.m2
        pv[PV_LG1] = float(self.lg1)
        pv[PV_LG2] = float(self.lg2)
        pv[PV_I1] = float(self.i1)
        pv[PV_I2] = float(self.i2)
        pv[PV_KF] = self.kf
        pv[PV_KT] = self.kt
        pv[PV_JM] = self.jm
        pv[PV_BM] = self.bm
        pv[PV_RA] = self.r_a
        pv[PV_LA] = self.l_a
        pv[PV_KE] = self.ke
        pv[PV_IMAX] = float(self.current_limit)
        pv[PV_UMAX] = float(self.voltage_limit)
        pv[PV_JAC_ROBOT] = 1.0 if self.jacobian_at == "robot" else 0.0
        pv[PV_LAG] = 1.0 if self.armature_lag else 0.0
        return pv

    def replace(self, **changes: Any) -> ExoParams:
        """A copy with some fields changed (re-validated)."""
        fields = asdict(self)
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise ConfigError(f"unknown ExoParams field(s) {unknown}; valid: {sorted(fields)}")
        fields.update(changes)
        return ExoParams(**fields)


def with_payload(params: ExoParams, mass: float) -> ExoParams:
    """Parameters with a point load ``mass`` (kg) held at the wrist (end of link 2).

    Link 2's mass, COM distance and COM inertia are replaced by those of link + load
    (parallel-axis theorem): ``m2' = m2 + m``, ``lg2' = (m2 lg2 + m l2)/m2'``,
    ``I2' = I2 + m2 (lg2 - lg2')^2 + m (l2 - lg2')^2``. ``mass = 0`` returns ``params``.
    """
    m = float(mass)
    if not math.isfinite(m) or m < 0.0:
        raise ParameterError(f"payload mass must be finite and >= 0 kg, got {mass!r}")
    if m == 0.0:
        return params
    m2, lg2, i2, l2 = params.m2, float(params.lg2), float(params.i2), params.l2
    mt = m2 + m
    lg = (m2 * lg2 + m * l2) / mt
    it = i2 + m2 * (lg2 - lg) ** 2 + m * (l2 - lg) ** 2
    return params.replace(m2=mt, lg2=lg, i2=it)
