"""Registry of controller structures: ``pid``, ``pid2dof``, ``fopid``, ``adrc`` (+ plug-ins).

Usage::

    st = get_structure("fopid", tf=0.0041)
    st.names                           # ('kp', 'ki', 'lam', 'kd', 'mu')
    space = st.search_space()          # pidgym.optimizers.SearchSpace
    C = st.frequency_response(P, w)    # (n, m) complex, exact, P (n, 5), w (m,) rad/s
    dc = st.discretize(P, ts=1e-3)     # DiscreteController, one realisation per row

Third-party structures register with :func:`register_structure` or through the entry-point
group ``pidgym.controllers`` (``name = "package.module:StructureClass"``); entry points are
looked up when a name is not registered in-process.

Structures defined here:

``pid``
    The filtered PID of eq. 22, wrapping :mod:`pidgym.controllers.pid` (not re-implemented):
    ``form="standard"`` columns ``kp, ti, td`` or ``form="parallel"`` ``kp, ki, kd``;
    ``tf="eq23"`` (default, eq. 23), a fixed float, or ``"free"`` (extra column ``tf``).
    The discrete realisation is exactly :func:`pidgym.controllers.pid.discretize`'s.
``pid2dof``
    Two-degree-of-freedom PID with set-point weights ``b`` (proportional) and ``c``
    (derivative), the same filter on every term (Åström & Hägglund 2006, "Advanced PID
    Control", §3.4)::

        u = [Kp (b r - y) + Ki/s (r - y) + Kd s (c r - y)] / (Tf s + 1)

    columns ``kp, ki, kd, b, c`` (+ ``tf`` with ``tf="free"``). States ``[r_f, y_f, I]``:
    ``r_f' = (r - r_f)/Tf``, ``y_f' = (y - y_f)/Tf``, ``I' = r_f - y_f``,
    ``u = Kp (b r_f - y_f) + Ki I + Kd (c (r - r_f) - (y - y_f))/Tf``; Tustin. ``b = c = 1``
    is the PID on the error. The feedback part (``frequency_response``) is the PID's C(s).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pidgym.controllers.adrc import ADRC
from pidgym.controllers.fopid import FOPID, PAPER_TF, pid_discrete_controller
from pidgym.controllers.structure_base import (
    INPUTS,
    N_IN,
    ControllerStructure,
    DiscreteController,
    Parameter,
    c2d_batch,
    check_ts,
    jomega,
    pid_parameter,
)
from pidgym.errors import ConfigError
from pidgym.registry import Registry

__all__ = [
    "ENTRY_POINT_GROUP",
    "PID",
    "PID2DOF",
    "available_structures",
    "get_structure",
    "register_structure",
]

ENTRY_POINT_GROUP = "pidgym.controllers"


def _tf_option(tf: Any) -> Any:
    if tf in ("eq23", "free"):
        return tf
    if isinstance(tf, int | float) and tf > 0 and math.isfinite(tf):
        return float(tf)
    raise ConfigError(f"tf must be 'eq23', 'free' or a positive time constant in s, got {tf!r}")


class PID(ControllerStructure):
    """The filtered PID of eq. 22 (see the module docstring).

    Parameters
    ----------
    form : {"standard", "parallel"}
        Column layout ``kp, ti, td`` or ``kp, ki, kd``.
    tf : "eq23", "free" or float
        Filter time constant rule.
    method : {"tustin", "zoh", "forward_euler"}
        Discretisation (:func:`pidgym.controllers.pid.discretize`).
    """

    name = "pid"

    def __init__(self, form: str = "standard", tf: Any = "eq23", method: str = "tustin") -> None:
        if form not in ("standard", "parallel"):
            raise ConfigError(f"form must be 'standard' or 'parallel', got {form!r}")
        if method not in ("tustin", "zoh", "forward_euler"):
            raise ConfigError(
                f"method must be 'tustin', 'zoh' or 'forward_euler' for pid, got {method!r}"
            )
        self.form = form
        self.tf = _tf_option(tf)
        self.method = method

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        names = ("kp", "ti", "td") if self.form == "standard" else ("kp", "ki", "kd")
        if self.tf == "free":
            names = names + ("tf",)
        return tuple(pid_parameter(n) for n in names)

    def gains(self, P: Any) -> Any:
        """``(n,)`` :class:`pidgym.controllers.pid.PIDGains` of the rows of ``P``."""
        from pidgym.controllers.pid import PIDGains

        P = self.check(P)
        cols = [P[:, i] for i in range(3)]
        tf = P[:, 3] if self.tf == "free" else (None if self.tf == "eq23" else self.tf)
        if self.form == "standard":
            return PIDGains.standard(*cols, tf)
        return PIDGains.parallel(*cols, tf)

    def frequency_response(self, P: Any, omega: Any) -> np.ndarray:
        """``C(jω) = (Kp + Ki/(jω) + Kd jω)/(1 + j Tf ω)`` ``(n, m)``."""
        g = self.gains(P)
        jw = jomega(omega)
        kp, ki, kd, tf = (np.ravel(a)[:, None] for a in (g.kp, g.ki, g.kd, g.tf))
        return (kp + ki / jw + kd * jw) / (1.0 + tf * jw)

    def discretize(self, P: Any, ts: float) -> DiscreteController:
        """The PID's own coefficients (:func:`pidgym.controllers.pid.discretize`)."""
        from pidgym.controllers.pid import discretize

        ts = check_ts(ts)
        coef = discretize(self.gains(P), ts, self.method).coef
        return pid_discrete_controller(np.ascontiguousarray(coef), ts, self.method)


class PID2DOF(ControllerStructure):
    """Set-point-weighted PID (see the module docstring).

    Parameters
    ----------
    tf : float or "free"
        Filter time constant (s), default the paper's 0.0041 s, or a tuned column.
    """

    name = "pid2dof"

    def __init__(self, tf: Any = PAPER_TF) -> None:
        self.tf = _tf_option(tf)
        if self.tf == "eq23":
            raise ConfigError("pid2dof takes tf as a float or 'free' (eq. 23 is not applied)")

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        ps = tuple(pid_parameter(n) for n in ("kp", "ki", "kd"))
        ps = ps + (
            Parameter("b", "-", 0.0, 1.0, False, "proportional set-point weight"),
            Parameter("c", "-", 0.0, 1.0, False, "derivative set-point weight"),
        )
        if self.tf == "free":
            ps = ps + (pid_parameter("tf"),)
        return ps

    def _cols(self, P: Any) -> tuple[np.ndarray, ...]:
        P = self.check(P)
        self.positive(P, "kp")
        tf = self.column(P, "tf") if self.tf == "free" else np.full(P.shape[0], self.tf)
        if np.any(tf <= 0):
            raise ConfigError("tf must be > 0 in every row of P")
        return tuple(self.column(P, c) for c in ("kp", "ki", "kd", "b", "c")) + (tf,)

    def frequency_response(self, P: Any, omega: Any) -> np.ndarray:
        """Feedback part ``C(jω) = (Kp + Ki/(jω) + Kd jω)/(1 + j Tf ω)`` (``u = -C y``)."""
        kp, ki, kd, _, _, tf = (c[:, None] for c in self._cols(P))
        jw = jomega(omega)
        return (kp + ki / jw + kd * jw) / (1.0 + tf * jw)

    def discretize(self, P: Any, ts: float) -> DiscreteController:
        """Tustin discretisation of the ``[r_f, y_f, I]`` realisation (inputs r, y)."""
        ts = check_ts(ts)
        kp, ki, kd, b, c, tf = self._cols(P)
        n = kp.shape[0]
        itf = 1.0 / tf
        A = np.zeros((n, 3, 3))
        A[:, 0, 0] = -itf
        A[:, 1, 1] = -itf
        A[:, 2, 0] = 1.0
        A[:, 2, 1] = -1.0
        B = np.zeros((n, 3, 2))  # inputs [r, y]
        B[:, 0, 0] = itf
        B[:, 1, 1] = itf
        C = np.stack([kp * b - kd * c * itf, -kp + kd * itf, ki], axis=1)[:, None, :]
        D = np.stack([kd * c * itf, -kd * itf], axis=1)[:, None, :]
        ad, bd, cd, dd = c2d_batch(A, B, C, D, ts, "tustin")
        bfull = np.zeros((n, 3, N_IN))
        bfull[:, :, INPUTS.index("r")] = bd[:, :, 0]
        bfull[:, :, INPUTS.index("y")] = bd[:, :, 1]
        dfull = np.zeros((n, N_IN))
        dfull[:, INPUTS.index("r")] = dd[:, 0, 0]
        dfull[:, INPUTS.index("y")] = dd[:, 0, 1]
        integ = np.zeros((n, 3))
        integ[:, 2] = 1.0
        return DiscreteController(
            ad, bfull, np.zeros((n, 3)), cd[:, 0, :], dfull, integ, ts, "tustin"
        )


def _check_structure(name: str, cls: Any) -> None:
    if not (isinstance(cls, type) and issubclass(cls, ControllerStructure)):
        raise ConfigError(f"{cls!r} is not a ControllerStructure subclass")


STRUCTURES: Registry[type[ControllerStructure]] = Registry(
    "controller structure", ENTRY_POINT_GROUP, _check_structure
)
"""Controller structures by name (built-ins, :func:`register_structure`, entry points)."""
for _name, _cls in (("pid", PID), ("pid2dof", PID2DOF), ("fopid", FOPID), ("adrc", ADRC)):
    STRUCTURES.add(_name, _cls)


def register_structure(name: str, cls: type[ControllerStructure]) -> None:
    """Register a structure class under ``name`` (duplicates raise)."""
    STRUCTURES.add(name, cls)


def available_structures() -> tuple[str, ...]:
    """Names of the built-in, registered and entry-point structures (sorted)."""
    return tuple(STRUCTURES.names())


def get_structure(name: str, **options: Any) -> ControllerStructure:
    """An instance of structure ``name`` configured with ``options``.

    Raises
    ------
    UnknownNameError
        For a name that is neither registered nor an entry point (lists the valid ones).
    ConfigError
        For an option the structure does not take.
    """
    cls = STRUCTURES.get(name)
    try:
        return cls(**options)
    except TypeError as exc:
        raise ConfigError(f"bad option for structure {name!r}: {exc}") from exc
