"""PI/PID controllers for user loops: gain layouts, the digital law, frequency responses.

Continuous laws (``e = r − y``; setpoint weights ``b``, ``c``; derivative time constant ``tf``):

* ``filter="derivative"`` (default)::

      U = kp (b R − Y) + (ki/s) E + kd s/(1 + tf s) (c R − Y)
      C(s) = kp + ki/s + kd s/(1 + tf s)

* ``filter="output"``: the whole PID output through ``1/(tf s + 1)``::

      C(s) = (kp + ki/s + kd s)/(tf s + 1)

Gain layouts (columns of a population ``X (n, dim)``, see :func:`gain_names`):
``form="parallel"``: ``kp, ki, kd``; ``form="standard"``: ``kp, ti, td`` with ``ki = kp/ti``,
``kd = kp td``. ``pi`` drops the derivative column; ``tf="free"`` appends a ``tf`` column.

Digital law (period ``h``, sample ``k``; this is what the simulator runs and what
:func:`discrete_controller_response` describes):

* integral: forward Euler, ``I_{k+1} = I_k + ki h e_k``  ->  ``ki h/(z − 1)``;
* filtered derivative: backward difference, ``D_k = a D_{k−1} + β (ed_k − ed_{k−1})`` with
  ``ed = c r − y``, ``a = tf/(tf + h)``, ``β = kd/(tf + h)``  ->  ``kd (z − 1)/((tf + h) z − tf)``;
* ``"derivative"``: ``u_k = kp (b r_k − y_k) + I_k + D_k``;
* ``"output"``: ``v_k = kp (b r_k − y_k) + I_k + (kd/h)(ed_k − ed_{k−1})``,
  ``u_k = a u_{k−1} + (1 − a) v_k`` (backward difference of ``1/(tf s + 1)``);
* actuator limits ``[u_min, u_max]``: the applied input is ``clip(u_k)``. Anti-windup by
  clamping (conditional integration): ``I`` is not updated at sample ``k`` when ``u_k`` is
  beyond a limit and ``e_k`` would drive it further out.

Both discretisations map the stable half-plane into the unit disc (backward difference) and
need no condition on ``tf`` (``tf = 0`` gives the plain backward difference).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pidgym.controllers.structure_base import INPUTS, N_IN, DiscreteController
from pidgym.errors import ConfigError, GainError, ShapeError
from pidgym.jit import kernel

STRUCTURES = ("pi", "pid")
FORMS = ("parallel", "standard")
FILTERS = ("derivative", "output")
G_KP, G_KI, G_KD, G_TF = 0, 1, 2, 3
"""Columns of the parallel gain array ``(n, 4)``: kp, ki (1/s), kd (s), tf (s)."""


@dataclass(frozen=True)
class LoopPIDConfig:
    """Structure and fixed settings of a loop controller.

    Attributes
    ----------
    structure : {"pi", "pid"}
    form : {"parallel", "standard"}
    filter : {"derivative", "output"}
    tf : float or None
        Fixed filter time constant (s, >= 0); None means free (a gain column). Required
        (a number or None) for ``pid``; ignored for ``pi`` (no filter).
    period : float
        Control period h, s.
    b, c : float
        Setpoint weights of the proportional and derivative terms.
    u_min, u_max : float
        Actuator limits (``-inf``/``inf`` for none).
    """

    structure: str = "pi"
    form: str = "parallel"
    filter: str = "derivative"
    tf: float | None = 0.0
    period: float = 0.01
    b: float = 1.0
    c: float = 0.0
    u_min: float = -np.inf
    u_max: float = np.inf

    def __post_init__(self) -> None:
        for name, value, allowed in (
            ("structure", self.structure, STRUCTURES),
            ("form", self.form, FORMS),
            ("filter", self.filter, FILTERS),
        ):
            if value not in allowed:
                raise ConfigError(f"controller {name} must be one of {allowed}, got {value!r}")
        if not (np.isfinite(self.period) and self.period > 0):
            raise ConfigError(f"controller period must be a finite time > 0 s, got {self.period}")
        if self.tf is not None and not (np.isfinite(self.tf) and self.tf >= 0):
            raise ConfigError(f"controller tf must be >= 0 s or 'free', got {self.tf}")
        if self.structure == "pid" and self.filter == "output" and self.tf == 0.0:
            raise ConfigError("controller tf must be > 0 (or 'free') with filter='output'")
        if not self.u_min < self.u_max:
            raise ConfigError(f"u_min must be < u_max, got {self.u_min} >= {self.u_max}")
        for name in ("b", "c"):
            if not np.isfinite(getattr(self, name)):
                raise ConfigError(f"setpoint weight {name} must be finite")

    @property
    def tf_free(self) -> bool:
        """Whether ``tf`` is a tuned gain column."""
        return self.structure == "pid" and self.tf is None


def gain_names(config: LoopPIDConfig) -> tuple[str, ...]:
    """Names of the gain columns of a population for ``config`` (e.g. ``("kp", "ki")``)."""
    names = ("kp", "ki", "kd") if config.form == "parallel" else ("kp", "ti", "td")
    names = names[:2] if config.structure == "pi" else names
    return names + (("tf",) if config.tf_free else ())


def parallel_gains(config: LoopPIDConfig, X: Any) -> np.ndarray:
    """Map a population ``X (n, dim)`` (columns :func:`gain_names`) to ``(n, 4)`` kp, ki, kd, tf.

    Raises
    ------
    ShapeError
        Wrong number of columns.
    GainError
        Non-finite gains, ``ki < 0``, ``kd < 0``, ``ti <= 0``, ``td < 0`` or ``tf < 0``.
    """
    names = gain_names(config)
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != len(names):
        raise ShapeError(
            f"gains must have shape (n, {len(names)}) for columns {names}, got {X.shape}"
        )
    if not np.all(np.isfinite(X)):
        raise GainError("gains must be finite; got NaN/inf in rows " + _rows(~np.isfinite(X)))
    n = X.shape[0]
    G = np.zeros((n, 4))
    G[:, G_KP] = X[:, 0]
    if config.form == "parallel":
        G[:, G_KI] = X[:, 1]
        if config.structure == "pid":
            G[:, G_KD] = X[:, 2]
    else:
        if np.any(X[:, 1] <= 0):
            raise GainError("ti must be > 0 s; violated in rows " + _rows(X[:, 1:2] <= 0))
        G[:, G_KI] = X[:, 0] / X[:, 1]
        if config.structure == "pid":
            if np.any(X[:, 2] < 0):
                raise GainError("td must be >= 0 s; violated in rows " + _rows(X[:, 2:3] < 0))
            G[:, G_KD] = X[:, 0] * X[:, 2]
    if config.structure == "pid":
        G[:, G_TF] = X[:, -1] if config.tf_free else config.tf
    for col, name in ((G_KI, "ki"), (G_KD, "kd"), (G_TF, "tf")):
        if np.any(G[:, col] < 0):
            raise GainError(
                f"{name} must be >= 0; violated in rows " + _rows(G[:, col : col + 1] < 0)
            )
    if config.filter == "output" and config.structure == "pid" and np.any(G[:, G_TF] <= 0):
        raise GainError("tf must be > 0 with filter='output'; rows " + _rows(G[:, 3:4] <= 0))
    return G


def _rows(mask: np.ndarray) -> str:
    idx = np.flatnonzero(mask.any(axis=1))
    return str(idx[:10].tolist()) + (" ..." if idx.size > 10 else "")


def controller_response(G: np.ndarray, omega: Any, filter: str = "derivative") -> np.ndarray:
    """Continuous ``C(jω)`` for every row of ``G (n, 4)`` and frequency ``omega (m,)`` rad/s.

    Returns ``(n, m)`` complex. (``omega`` may also be ``(n, m)``, one grid per row.)
    """
    s = 1j * np.asarray(omega, dtype=float)
    kp, ki, kd, tf = (G[:, j : j + 1] for j in range(4))
    if filter == "derivative":
        return kp + ki / s + kd * s / (1.0 + tf * s)
    return (kp + ki / s + kd * s) / (1.0 + tf * s)


def discrete_controller_response(
    G: np.ndarray, omega: Any, h: float, filter: str = "derivative"
) -> np.ndarray:
    """``C_d(e^{jωh})`` of the digital law (module docstring), ``(n, m)`` complex."""
    z = np.exp(1j * np.asarray(omega, dtype=float) * h)
    kp, ki, kd, tf = (G[:, j : j + 1] for j in range(4))
    if filter == "derivative":
        return kp + ki * h / (z - 1.0) + kd * (z - 1.0) / ((tf + h) * z - tf)
    return (kp + ki * h / (z - 1.0) + kd * (1.0 - 1.0 / z) / h) * (h * z / ((tf + h) * z - tf))


def discrete_controller_ss(
    G: np.ndarray, h: float, filter: str = "derivative"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space of the digital law from ``y`` to ``u`` (``r = 0``), per row.

    State ``[I, F, ed_prev]`` (integrator, derivative state or filtered output, previous
    ``c r − y``). Returns ``Ac (n, 3, 3)``, ``Bc (n, 3)``, ``Cc (n, 3)``, ``Dc (n,)`` with
    ``x' = Ac x + Bc y``, ``u = Cc x + Dc y`` (the linear law, without actuator limits).
    """
    kp, ki, kd, tf = (G[:, j] for j in range(4))
    n = G.shape[0]
    a = tf / (tf + h)
    Ac = np.zeros((n, 3, 3))
    Bc = np.zeros((n, 3))
    Cc = np.zeros((n, 3))
    Ac[:, 0, 0] = 1.0
    Bc[:, 0] = -ki * h
    Bc[:, 2] = -1.0
    if filter == "derivative":
        beta = kd / (tf + h)
        Ac[:, 1, 1] = a
        Ac[:, 1, 2] = -beta
        Bc[:, 1] = -beta
        Cc[:, 0] = 1.0
        Cc[:, 1] = a
        Cc[:, 2] = -beta
        Dc = -(kp + beta)
    else:
        g = 1.0 - a
        Cc[:, 0] = g
        Cc[:, 1] = a
        Cc[:, 2] = -g * kd / h
        Dc = -g * (kp + kd / h)
        Ac[:, 1, :] = Cc
        Bc[:, 1] = Dc
    return Ac, Bc, Cc, Dc


def loop_pid_discrete_controller(G: np.ndarray, config: LoopPIDConfig) -> DiscreteController:
    """The digital law (module docstring) as a :class:`DiscreteController`, one row per gain
    row of ``G (n, 4)``: what the loop simulator runs and the sampled analysis evaluates.

    States ``x = [I, F, ed_prev]`` (integral, derivative state ``D_{k-1}`` or filtered output
    ``u_{k-1}``, previous ``c r − y``); inputs of :data:`~pidgym.controllers.structure_base.
    INPUTS` (``e, r, ṙ, y``, the measured ``y``); ``I`` is the state held by conditional
    integration. With ``a = tf/(tf + h)`` and ``kdd`` of :func:`loop_pid_coefficients`::

        "derivative":  u = I + a F − kdd ed_prev + (kp b + kdd c) r − (kp + kdd) y
                       F+ = a F − kdd ed_prev + kdd c r − kdd y
        "output":      u = (1 − a)(I − kdd ed_prev + (kp b + kdd c) r − (kp + kdd) y) + a F
                       F+ = u
        I+ = I + ki h e,   ed_prev+ = c r − y
    """
    G = np.asarray(G, dtype=float)
    n = G.shape[0]
    h = float(config.period)
    kp, ki, kd, tf = (G[:, j] for j in range(4))
    out_filter = config.filter == "output"
    a = tf / (tf + h)
    kdd = kd / h if out_filter else kd / (tf + h)
    ie, ir, iy = INPUTS.index("e"), INPUTS.index("r"), INPUTS.index("y")
    b, c = float(config.b), float(config.c)
    ad = np.zeros((n, 3, 3))
    bd = np.zeros((n, 3, N_IN))
    cd = np.zeros((n, 3))
    dd = np.zeros((n, N_IN))
    g = (1.0 - a) if out_filter else np.ones(n)
    cd[:, 0] = g
    cd[:, 1] = a
    cd[:, 2] = -g * kdd
    dd[:, ir] = g * (kp * b + kdd * c)
    dd[:, iy] = -g * (kp + kdd)
    ad[:, 0, 0] = 1.0
    bd[:, 0, ie] = ki * h
    if out_filter:
        ad[:, 1, :] = cd
        bd[:, 1, :] = dd
    else:
        ad[:, 1, 1] = a
        ad[:, 1, 2] = -kdd
        bd[:, 1, ir] = kdd * c
        bd[:, 1, iy] = -kdd
    bd[:, 2, ir] = c
    bd[:, 2, iy] = -1.0
    integ = np.zeros((n, 3))
    integ[:, 0] = 1.0
    return DiscreteController(ad, bd, np.zeros((n, 3)), cd, dd, integ, h, "loop-" + config.filter)


@kernel
def loop_pid_coefficients(
    kp: float, ki: float, kd: float, tf: float, h: float, output_filter: bool
) -> tuple[float, float, float, float]:
    """Per-sample coefficients ``(kp, ki h, a, kdd)`` of the digital law for :func:`loop_pid_step`.

    ``a = tf/(tf + h)``; ``kdd = kd/(tf + h)`` (derivative filter) or ``kd/h`` (output filter).
    """
    kdd = kd / h if output_filter else kd / (tf + h)
    return kp, ki * h, tf / (tf + h), kdd


@kernel
def loop_pid_step(
    kp: float,
    kih: float,
    a: float,
    kdd: float,
    output_filter: bool,
    b: float,
    c: float,
    u_min: float,
    u_max: float,
    r: float,
    y: float,
    integ: float,
    filt: float,
    ed_prev: float,
) -> tuple[float, float, float, float, float]:
    """One sample of the digital law (module docstring) for scalar signals.

    Coefficients from :func:`loop_pid_coefficients`. Returns
    ``(u_applied, u_unlimited, integ_next, filt_next, ed_next)``; ``filt`` is ``D_{k-1}``
    (derivative filter) or ``u_{k-1}`` before the limits (output filter).
    """
    e = r - y
    ed = c * r - y
    if output_filter:
        v = kp * (b * r - y) + integ + kdd * (ed - ed_prev)
        u = a * filt + (1.0 - a) * v
        filt_next = u
    else:
        d = a * filt + kdd * (ed - ed_prev)
        u = kp * (b * r - y) + integ + d
        filt_next = d
    ua = min(max(u, u_min), u_max)
    if (u > u_max and e > 0.0) or (u < u_min and e < 0.0):
        integ_next = integ
    else:
        integ_next = integ + kih * e
    return ua, u, integ_next, filt_next, ed


@kernel
def controller_response_at(
    kp: float,
    ki: float,
    kd: float,
    tf: float,
    w: float,
    sampled: bool,
    h: float,
    output_filter: bool,
) -> complex:
    """``C(jω)`` (or ``C_d(e^{jωh})`` when ``sampled``) of one controller at one ω (rad/s)."""
    if sampled:
        z = complex(np.cos(w * h), np.sin(w * h))
        if output_filter:
            v = kp + ki * h / (z - 1.0) + kd * (1.0 - 1.0 / z) / h
            return v * (h * z / ((tf + h) * z - tf))
        return kp + ki * h / (z - 1.0) + kd * (z - 1.0) / ((tf + h) * z - tf)
    if output_filter:
        return complex(kp, kd * w - ki / w) / complex(1.0, tf * w)
    q = 1.0 / (1.0 + tf * tf * w * w)  # kd jω/(1 + tf jω) = kd (tf ω² + jω) q
    return complex(kp + kd * tf * w * w * q, kd * w * q - ki / w)
