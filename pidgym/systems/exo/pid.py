"""Per-joint PID on the exoskeleton's interaction torque, giving the motor current (eqs. 31-32).

Continuous-time controller (the paper states no sampling period), integrated by the same RK4
step as the plant. Per joint ``j``, with the torque error ``e_j = sigma T_j``::

    i_u = Kp e + z + D,   z' = Ki e (+ anti-windup),   i_cmd = clip(i_u, lo, hi)

* ``sigma = +1`` (**assistive**, default): the motor pushes the way the human pulls. The
  literal eq. (31), ``T_err = 0 - T`` (``sigma = -1``), makes the net stiffness
  ``(1 - K_t Kp) k_f J^T J`` negative once ``K_t Kp > 1``: unstable (docs/notes/exo.md §1.5).
* The integrator state ``z`` is kept **in amperes** (``z = Ki * integral of e``), so it can be
  started at the gravity equilibrium ``z(0) = G(q0)/K_t`` for any ``Ki`` (the reconstruction's
  ``int T = G/(K_t Ki)``), including ``Ki = 0``, where ``z`` then stays a constant gravity bias.
* Derivative ``D``: ``"exact"`` uses the exact ``dT/dt`` of the measured torque computed from the
  state and the human's velocity (no kick, includes the human's motion — docs/notes/exo.md §6.4);
  ``"filtered"`` is ``Kd s / (1 + s/w_f)`` applied to ``e``: ``D = Kd w_f (e - f)``,
  ``f' = w_f (e - f)``, with ``f(0) = e(0)``.
* Anti-windup on the current bounds ``[lo, hi]`` (current limit and, for a directly commanded
  current, the voltage limit): ``"none"``; ``"clamp"`` (conditional integration: ``z`` is frozen
  while the output is saturated and ``e`` pushes further out); ``"backcalc"``
  (``z' = Ki e + (i_cmd - i_u)/T_t``, tracking time ``T_t``).

Gain units: ``Kp`` A/(N·m), ``Ki`` A/(N·m·s), ``Kd`` A·s/(N·m). Packed gains ``(B, 6)`` are
``kp1, ki1, kd1, kp2, ki2, kd2`` (joint 1 = shoulder); the packed configuration
``ExoPIDConfig.as_array()`` is ``sign, filtered, w_f, anti_windup, T_t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pidgym.errors import ConfigError, GainError, ShapeError
from pidgym.jit import inline_kernel, kernel

CV_SIGN = 0
CV_FILTERED = 1
CV_OMEGA_F = 2
CV_AW = 3
CV_TT = 4
CV_TS = 5
CV_SIZE = 6

AW_NONE = 0.0
AW_CLAMP = 1.0
AW_BACKCALC = 2.0
_AW_CODES = {"none": AW_NONE, "clamp": AW_CLAMP, "backcalc": AW_BACKCALC}

GAIN_NAMES = ("kp1", "ki1", "kd1", "kp2", "ki2", "kd2")

PAPER_ZN_GAINS = np.array([30.5, 1.2, 0.98, 25.6, 1.26, 0.118])
"""The paper's Ziegler-Nichols ("Normal-PID") gains: shoulder (30.5, 1.2, 0.98), elbow
(25.6, 1.26, 0.118), in ``GAIN_NAMES`` order (docs/notes/exo.md §3)."""


@dataclass(frozen=True)
class ExoPIDConfig:
    """Structure of the exoskeleton PID (everything but the gains).

    Attributes
    ----------
    sign : {"assistive", "literal"}
        ``"assistive"`` (default) uses ``e = +T``; ``"literal"`` the paper's ``e = -T``.
    derivative : {"exact", "filtered"}
        Exact ``dT/dt`` of the measured torque (default) or a first-order filtered derivative.
    omega_f : float
        Derivative filter bandwidth, rad/s (only for ``"filtered"``; default 1000).
    anti_windup : {"none", "clamp", "backcalc"}
        Integrator handling while the current command saturates.
    tracking_time : float
        Back-calculation time constant ``T_t``, s (default 0.01).
    integrator_init : {"gravity", "zero"}
        ``z(0) = G(q0)/K_t`` (start in equilibrium, default) or 0.
    control_period : float
        0 (default): continuous-time controller. ``> 0``: a digital controller sampled every
        ``control_period`` s (a multiple of the simulation step) with the current command
        held in between (zero-order hold); see :func:`pid_sample_row` for its discretisation.
    """

    sign: Literal["assistive", "literal"] = "assistive"
    derivative: Literal["exact", "filtered"] = "exact"
    omega_f: float = 1000.0
    anti_windup: Literal["none", "clamp", "backcalc"] = "none"
    tracking_time: float = 0.01
    integrator_init: Literal["gravity", "zero"] = "gravity"
    control_period: float = 0.0

    def __post_init__(self) -> None:
        if self.sign not in ("assistive", "literal"):
            raise ConfigError(f"sign must be 'assistive' or 'literal', got {self.sign!r}")
        if self.derivative not in ("exact", "filtered"):
            raise ConfigError(f"derivative must be 'exact' or 'filtered', got {self.derivative!r}")
        if self.anti_windup not in _AW_CODES:
            raise ConfigError(
                f"anti_windup must be one of {sorted(_AW_CODES)}, got {self.anti_windup!r}"
            )
        if self.integrator_init not in ("gravity", "zero"):
            raise ConfigError(
                f"integrator_init must be 'gravity' or 'zero', got {self.integrator_init!r}"
            )
        ts = float(self.control_period)
        if not math.isfinite(ts) or ts < 0.0:
            raise ConfigError(f"control_period must be a finite number >= 0 s, got {ts}")
        for name in ("omega_f", "tracking_time"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v <= 0.0:
                raise ConfigError(f"{name} must be a finite number > 0, got {v}")

    def as_array(self) -> np.ndarray:
        """Packed ``(CV_SIZE,)`` vector (``CV_*`` order)."""
        cv = np.empty(CV_SIZE)
        cv[CV_SIGN] = 1.0 if self.sign == "assistive" else -1.0
        cv[CV_FILTERED] = 1.0 if self.derivative == "filtered" else 0.0
        cv[CV_OMEGA_F] = self.omega_f
        cv[CV_AW] = _AW_CODES[self.anti_windup]
        cv[CV_TT] = self.tracking_time
        cv[CV_TS] = self.control_period
        return cv


def check_gains(gains: Any, *, dim: int = 6) -> np.ndarray:
    """Validate gains ``(n, 6)`` (or ``(6,)``; ``(…, 3)`` shared triples are expanded).

    Raises :class:`GainError` for NaN/inf or negative gains, :class:`ShapeError` for a wrong
    trailing dimension. Returns a float64 ``(n, 6)`` array.
    """
    arr = np.asarray(gains, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] not in (3, 6):
        raise ShapeError(
            f"gains must have shape (n, 6) = {GAIN_NAMES} or (n, 3) = (kp, ki, kd) shared by "
            f"both joints, got {np.shape(gains)}"
        )
    if arr.shape[1] == 3:
        arr = np.concatenate([arr, arr], axis=1)
    if not np.all(np.isfinite(arr)):
        rows = np.unique(np.nonzero(~np.isfinite(arr))[0]).tolist()
        raise GainError(f"gains must be finite; NaN or inf in rows {rows}")
    if np.any(arr < 0.0):
        r, c = np.argwhere(arr < 0.0)[0]
        raise GainError(
            f"gains must be >= 0 (the sign convention is ExoPIDConfig.sign); "
            f"row {r} has {GAIN_NAMES[c]} = {arr[r, c]}"
        )
    return np.ascontiguousarray(arr)


@inline_kernel
def _pid_joint_s(
    t_meas: float, t_rate: float, z: float, f: float, kp: float, ki: float, kd: float,
    sg: float, filtered: float, omega_f: float, aw: float, tt: float, lo: float, hi: float,
) -> tuple[float, float, float]:  # fmt: skip
    """Continuous PID of one joint, branch-free: ``(i_cmd, z', f')`` from ``T``, ``dT/dt``
    (N·m, N·m/s), the integrator ``z`` (A), the filter ``f`` (N·m), the gains, the packed
    configuration scalars (``CV_*``) and the command bounds ``lo, hi`` (A)."""
    e = sg * t_meas
    filt = filtered > 0.5
    de = omega_f * (e - f) if filt else sg * t_rate
    fd = de if filt else 0.0
    iu = kp * e + z + kd * de
    ic = hi if iu > hi else iu
    ic = lo if iu < lo and not iu > hi else ic
    zd = ki * e
    frozen = (aw == AW_CLAMP) & (((iu > hi) & (e > 0.0)) | ((iu < lo) & (e < 0.0)))
    zd = 0.0 if frozen else zd
    zd = zd + (ic - iu) / tt if aw == AW_BACKCALC else zd
    return ic, zd, fd


@inline_kernel
def _pid_joint_row(
    j: int,
    t_meas: float,
    t_rate: float,
    z: float,
    f: float,
    gains: np.ndarray,
    cv: np.ndarray,
    b: int,
    lo: float,
    hi: float,
) -> tuple[float, float, float]:
    """One joint of row ``b``: ``(i_cmd, z', f')`` from ``T``, ``dT/dt`` and the states."""
    return _pid_joint_s(
        t_meas, t_rate, z, f, gains[b, 3 * j], gains[b, 3 * j + 1], gains[b, 3 * j + 2],
        cv[b, CV_SIGN], cv[b, CV_FILTERED], cv[b, CV_OMEGA_F], cv[b, CV_AW], cv[b, CV_TT],
        lo, hi,
    )  # fmt: skip


@kernel
def exo_pid_kernel(
    tq: np.ndarray,
    z: np.ndarray,
    f: np.ndarray,
    gains: np.ndarray,
    cv: np.ndarray,
    bounds: np.ndarray,
) -> np.ndarray:
    """Current command and controller state derivatives, per joint.

    Parameters
    ----------
    tq : (B, 4)
        ``T1, T2`` (N·m) and ``dT1/dt, dT2/dt`` (N·m/s).
    z, f : (B, 2)
        Integrator (A) and derivative-filter (N·m) states.
    gains : (B, 6)
        ``kp1, ki1, kd1, kp2, ki2, kd2``.
    cv : (B, CV_SIZE)
        Packed :class:`ExoPIDConfig`.
    bounds : (B, 4)
        ``lo1, lo2, hi1, hi2`` (A) on the current command.

    Returns
    -------
    (B, 6)
        ``i_cmd1, i_cmd2`` (A), ``z1', z2'`` (A/s), ``f1', f2'`` (N·m/s).
    """
    n = tq.shape[0]
    out = np.empty((n, 6))
    for b in range(n):
        for j in range(2):
            out[b, j], out[b, 2 + j], out[b, 4 + j] = _pid_joint_row(
                j,
                tq[b, j],
                tq[b, 2 + j],
                z[b, j],
                f[b, j],
                gains,
                cv,
                b,
                bounds[b, j],
                bounds[b, 2 + j],
            )
    return out


@kernel
def pid_sample_row(
    j: int,
    t_meas: float,
    e_prev: float,
    z: float,
    d_prev: float,
    gains: np.ndarray,
    cv: np.ndarray,
    b: int,
    lo: float,
    hi: float,
) -> tuple[float, float, float, float]:
    """One sample of the digital controller (``control_period = ts > 0``), joint ``j`` of row ``b``.

    ``e = sigma T`` is sampled; the derivative is the backward difference
    ``(e - e_prev)/ts`` (``"exact"``: the best a sampled controller can do) or that difference
    through the discrete first-order filter ``d = a d_prev + (1 - a) (e - e_prev)/ts``,
    ``a = exp(-w_f ts)`` (``"filtered"``); ``i_u = Kp e + z + Kd d``, held until the next sample;
    the integrator is forward Euler ``z += ts Ki e`` (frozen while saturated and pushing further
    for ``"clamp"``; ``+ ts (i_cmd - i_u)/T_t`` for ``"backcalc"``).

    Returns ``(i_cmd, e, z_next, d)``: the held command (A), the sampled error (the next
    ``e_prev``), the next integrator state (A) and the derivative state.
    """
    ts = cv[b, CV_TS]
    kp = gains[b, 3 * j]
    ki = gains[b, 3 * j + 1]
    kd = gains[b, 3 * j + 2]
    e = cv[b, CV_SIGN] * t_meas
    de = (e - e_prev) / ts
    if cv[b, CV_FILTERED] > 0.5:
        a = np.exp(-cv[b, CV_OMEGA_F] * ts)
        de = a * d_prev + (1.0 - a) * de
    iu = kp * e + z + kd * de
    ic = iu
    if ic > hi:
        ic = hi
    elif ic < lo:
        ic = lo
    zn = z + ts * ki * e
    aw = cv[b, CV_AW]
    if aw == AW_CLAMP:
        if (iu > hi and e > 0.0) or (iu < lo and e < 0.0):
            zn = z
    elif aw == AW_BACKCALC:
        zn = zn + ts * (ic - iu) / cv[b, CV_TT]
    return ic, e, zn, de
