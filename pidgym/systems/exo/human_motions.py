"""Human joint motions ``q_H(t)`` for the exoskeleton: step, smooth step, sinusoid, minimum-jerk
point-to-point chains and user-sampled trajectories.

Every motion is a small frozen :class:`~pidgym.systems.exo.human_pack.HumanMotion` (angles in
rad, times in s, index 0 = shoulder, 1 = elbow) that packs itself into the kernel layout of
:mod:`pidgym.systems.exo.human_kernel`.

Conventions where nothing is prescribed:

* :class:`StepMotion` jumps at ``t = 0^-``: ``q_H(t) = start + amplitude`` for every ``t >= 0``
  (the paper's step test; the velocity of the jump is not part of ``qd_H``).
* :class:`SinusoidMotion` is ``start + A (sin(2 pi f t + phi) - sin phi)``, so ``q_H(0) = start``;
  the paper's sinusoid has ``phi = 0`` (it starts with velocity ``2 pi f A``).
* Minimum-jerk segments are the rest-to-rest quintic ``10 s^3 - 15 s^4 + 6 s^5`` (Flash & Hogan
  1985); between and after segments the posture is held.
* Sampled trajectories are interpolated by piecewise cubic Hermite polynomials on a uniform
  knot grid (positions and velocities at the knots from a cubic spline of the user's samples,
  ``scipy.interpolate.CubicSpline``, not-a-knot); after the last sample the last posture is
  held with zero velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pidgym.errors import ShapeError, TrajectoryError
from pidgym.systems.exo.human_kernel import (
    KIND_SAMPLED,
    KIND_SEGMENTS,
    KIND_SINUSOID,
    KIND_STEP,
    SEG_COLS,
    TP_AMP,
    TP_FREQ,
    TP_KIND,
    TP_PHASE,
    TP_SIZE,
    TP_START,
)
from pidgym.systems.exo.human_pack import HumanMotion


def _vec2(x: Any, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        arr = np.full(2, float(arr))
    if arr.shape != (2,):
        raise ShapeError(
            f"{name} must be a scalar or a (shoulder, elbow) pair, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise TrajectoryError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _pos(x: float, name: str, *, allow_zero: bool = False) -> float:
    v = float(x)
    if not np.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        raise TrajectoryError(f"{name} must be a finite number > 0, got {x!r}")
    return v


def _init_start(obj: Any, start: Any) -> None:
    object.__setattr__(obj, "start", _vec2(start, "start"))


@dataclass(frozen=True, init=False, eq=False)
class StepMotion(HumanMotion):
    """Instantaneous step ``start -> start + amplitude`` at ``t = 0^-`` (the paper's step test)."""

    amplitude: np.ndarray

    def __init__(self, start: Any, amplitude: Any) -> None:
        _init_start(self, start)
        object.__setattr__(self, "amplitude", _vec2(amplitude, "amplitude"))
        object.__setattr__(self, "kind", KIND_STEP)

    @property
    def step_target(self) -> np.ndarray:
        return self.start + self.amplitude

    def _pack(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
        tp = np.zeros(TP_SIZE)
        tp[TP_KIND] = KIND_STEP
        tp[TP_START : TP_START + 2] = self.start
        tp[TP_AMP : TP_AMP + 2] = self.amplitude
        return tp, None, None, 0.0


@dataclass(frozen=True, init=False, eq=False)
class MinimumJerkMotion(HumanMotion):
    """Rest-to-rest minimum-jerk moves through ``waypoints (k, 2)`` rad.

    Segment ``s`` runs from ``waypoints[s]`` to ``waypoints[s+1]`` in ``durations[s]`` s and
    starts ``pauses[s]`` s after the previous one ended (the first after ``t_start``).
    A reach-and-lift, for example, is ``[[0.3, 0.8], [0.8, 1.2], [1.2, 0.6]]``.
    """

    waypoints: np.ndarray
    durations: np.ndarray
    pauses: np.ndarray
    t_start: float

    def __init__(
        self,
        waypoints: Any,
        durations: Any,
        pauses: Any = 0.0,
        t_start: float = 0.0,
    ) -> None:
        wp = np.asarray(waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 2:
            raise ShapeError(f"waypoints must have shape (k >= 2, 2), got {wp.shape}")
        if not np.all(np.isfinite(wp)):
            raise TrajectoryError("waypoints must be finite")
        ns = wp.shape[0] - 1
        du = np.broadcast_to(np.asarray(durations, dtype=float), (ns,)).copy()
        pa = np.broadcast_to(np.asarray(pauses, dtype=float), (ns,)).copy()
        for v in du:
            _pos(v, "every duration")
        for v in pa:
            _pos(v, "every pause", allow_zero=True)
        ts = _pos(t_start, "t_start", allow_zero=True)
        _init_start(self, wp[0])
        object.__setattr__(self, "waypoints", wp)
        object.__setattr__(self, "durations", du)
        object.__setattr__(self, "pauses", pa)
        object.__setattr__(self, "t_start", ts)
        object.__setattr__(self, "kind", KIND_SEGMENTS)

    @property
    def step_target(self) -> np.ndarray | None:
        return self.waypoints[-1] if self.waypoints.shape[0] == 2 else None

    @property
    def end_time(self) -> float:
        """Time (s) at which the last segment ends."""
        return float(self.t_start + np.sum(self.durations) + np.sum(self.pauses))

    def segments(self) -> np.ndarray:
        """Segment table ``(k - 1, 6)``: ``t0, duration, qa1, qa2, qb1, qb2``."""
        ns = self.waypoints.shape[0] - 1
        tab = np.empty((ns, SEG_COLS))
        t = self.t_start
        for s in range(ns):
            t += self.pauses[s]
            tab[s, 0] = t
            tab[s, 1] = self.durations[s]
            tab[s, 2:4] = self.waypoints[s]
            tab[s, 4:6] = self.waypoints[s + 1]
            t += self.durations[s]
        return tab

    def _pack(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
        tp = np.zeros(TP_SIZE)
        tp[TP_KIND] = KIND_SEGMENTS
        tp[TP_START : TP_START + 2] = self.start
        tp[TP_AMP : TP_AMP + 2] = self.waypoints[-1] - self.start
        return tp, self.segments(), None, 0.0


def SmoothStepMotion(  # noqa: N802 - a factory that reads like a class
    start: Any, amplitude: Any, duration: float, t_start: float = 0.0
) -> MinimumJerkMotion:
    """A step a human can make: one minimum-jerk move ``start -> start + amplitude``.

    ``duration`` (s) is the 0-100 % transition time; the peak velocity is
    ``1.875 amplitude / duration``.
    """
    s = _vec2(start, "start")
    return MinimumJerkMotion(
        np.stack([s, s + _vec2(amplitude, "amplitude")]), duration, 0.0, t_start
    )


@dataclass(frozen=True, init=False, eq=False)
class SinusoidMotion(HumanMotion):
    """``q_H = start + amplitude (sin(2 pi f t + phase) - sin(phase))``, both joints in phase."""

    amplitude: np.ndarray
    frequency: float
    phase: float

    def __init__(self, start: Any, amplitude: Any, frequency: float, phase: float = 0.0) -> None:
        _init_start(self, start)
        object.__setattr__(self, "amplitude", _vec2(amplitude, "amplitude"))
        object.__setattr__(self, "frequency", _pos(frequency, "frequency"))
        ph = float(phase)
        if not np.isfinite(ph):
            raise TrajectoryError(f"phase must be finite, got {phase!r}")
        object.__setattr__(self, "phase", ph)
        object.__setattr__(self, "kind", KIND_SINUSOID)

    def _pack(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
        tp = np.zeros(TP_SIZE)
        tp[TP_KIND] = KIND_SINUSOID
        tp[TP_START : TP_START + 2] = self.start
        tp[TP_AMP : TP_AMP + 2] = self.amplitude
        tp[TP_FREQ] = self.frequency
        tp[TP_PHASE] = self.phase
        return tp, None, None, 0.0


@dataclass(frozen=True, init=False, eq=False)
class SampledMotion(HumanMotion):
    """A user-supplied trajectory: samples ``q (n, 2)`` rad at increasing times ``t (n,)`` s.

    The samples are fitted by a cubic spline (not-a-knot) and re-gridded to the knot spacing
    ``knot_dt`` (default: the median sample spacing); ``qd`` (n, 2) may be given instead of
    the spline's derivative. The first sample must be at ``t = 0``.
    """

    knots: np.ndarray
    knot_dt: float

    def __init__(self, t: Any, q: Any, qd: Any = None, knot_dt: float | None = None) -> None:
        from scipy.interpolate import CubicHermiteSpline, CubicSpline

        tt = np.asarray(t, dtype=float)
        qq = np.asarray(q, dtype=float)
        if tt.ndim != 1 or tt.shape[0] < 4:
            raise TrajectoryError(f"t must be 1-D with at least 4 samples, got shape {tt.shape}")
        if qq.shape != (tt.shape[0], 2):
            raise ShapeError(f"q must have shape ({tt.shape[0]}, 2), got {qq.shape}")
        if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(qq))):
            raise TrajectoryError("sampled trajectory contains NaN or inf")
        if np.any(np.diff(tt) <= 0.0):
            k = int(np.nonzero(np.diff(tt) <= 0.0)[0][0])
            raise TrajectoryError(
                f"sample times must increase strictly (t[{k}]={tt[k]}, t[{k + 1}]={tt[k + 1]})"
            )
        if abs(tt[0]) > 1e-12:
            raise TrajectoryError(f"the first sample must be at t = 0, got {tt[0]}")
        if qd is None:
            spline: Any = CubicSpline(tt, qq, axis=0)
        else:
            qdd_ = np.asarray(qd, dtype=float)
            if qdd_.shape != qq.shape or not np.all(np.isfinite(qdd_)):
                raise TrajectoryError(f"qd must be finite with shape {qq.shape}")
            spline = CubicHermiteSpline(tt, qq, qdd_, axis=0)
        h = float(np.median(np.diff(tt))) if knot_dt is None else _pos(knot_dt, "knot_dt")
        n = int(np.floor(tt[-1] / h + 1e-9)) + 1
        grid = np.arange(n) * h
        knots = np.concatenate([spline(grid), spline(grid, 1)], axis=1)
        _init_start(self, qq[0])
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "knot_dt", h)
        object.__setattr__(self, "kind", KIND_SAMPLED)

    @classmethod
    def from_csv(cls, path: str, knot_dt: float | None = None) -> SampledMotion:
        """Read a CSV with header ``t,q1,q2`` (s, rad)."""
        try:
            data = np.genfromtxt(path, delimiter=",", names=True)
        except OSError as exc:
            raise TrajectoryError(f"cannot read {path}: {exc}") from exc
        names = data.dtype.names or ()
        if not {"t", "q1", "q2"} <= set(names):
            raise TrajectoryError(f"{path}: expected the header t,q1,q2, got {names}")
        return cls(data["t"], np.stack([data["q1"], data["q2"]], axis=1), knot_dt=knot_dt)

    def _pack(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
        tp = np.zeros(TP_SIZE)
        tp[TP_KIND] = KIND_SAMPLED
        tp[TP_START : TP_START + 2] = self.start
        tp[TP_AMP : TP_AMP + 2] = self.knots[-1, :2] - self.start
        return tp, None, self.knots, self.knot_dt
