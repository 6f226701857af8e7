"""Human joint motions ``q_H(t)`` for the exoskeleton: step, smooth step, sinusoid, minimum-jerk
point-to-point chains and user-sampled trajectories, with analytic ``qd_H`` and ``qdd_H``.

Every motion is a small frozen object (angles in rad, times in s, index 0 = shoulder,
1 = elbow) with

* :meth:`HumanMotion.evaluate` ``(t (n_t,)) -> (q, qd, qdd)``, each ``(n_t, 2)``, and
* :attr:`HumanMotion.start` — the posture before ``t = 0`` (where the robot starts at rest).

For the compiled simulation a list of motions is packed by :func:`pack_motions` into a
per-row float64 array ``tp (batch, TP_SIZE)`` plus two shared tables (minimum-jerk segments,
sampled knots); :func:`human_motion_kernel` evaluates them inside the integration loop, so no
time series has to be precomputed. The public :meth:`evaluate` calls the same kernel.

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

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pidgym._jit import kernel
from pidgym.errors import ShapeError, TrajectoryError

KIND_STEP = 0.0
KIND_SEGMENTS = 1.0
KIND_SINUSOID = 2.0
KIND_SAMPLED = 3.0

TP_KIND = 0
TP_START = 1  # 1, 2
TP_AMP = 3  # 3, 4
TP_FREQ = 5
TP_PHASE = 6
TP_TABLE = 7
TP_SIZE = 8

SEG_COLS = 6  # t0, duration, qa1, qa2, qb1, qb2
SMP_COLS = 4  # q1, q2, qd1, qd2 at the knots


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


# ==================================================================== kernel
@kernel
def _min_jerk(qa: float, qb: float, s: float, dur: float) -> tuple[float, float, float]:
    d = qb - qa
    s2 = s * s
    s3 = s2 * s
    pos = qa + d * (10.0 * s3 - 15.0 * s3 * s + 6.0 * s3 * s2)
    vel = d * (30.0 * s2 - 60.0 * s3 + 30.0 * s2 * s2) / dur
    acc = d * (60.0 * s - 180.0 * s2 + 120.0 * s3) / (dur * dur)
    return pos, vel, acc


@kernel
def _human_row(
    t: float,
    tp: np.ndarray,
    b: int,
    seg: np.ndarray,
    seg_n: np.ndarray,
    smp: np.ndarray,
    smp_h: np.ndarray,
    smp_n: np.ndarray,
) -> tuple[float, float, float, float, float, float]:
    """Row ``b`` of :func:`human_motion_kernel`: ``(q1, q2, qd1, qd2, qdd1, qdd2)``."""
    kind = tp[b, TP_KIND]
    if kind == KIND_STEP:
        return (
            tp[b, TP_START] + tp[b, TP_AMP],
            tp[b, TP_START + 1] + tp[b, TP_AMP + 1],
            0.0,
            0.0,
            0.0,
            0.0,
        )
    if kind == KIND_SINUSOID:
        w = 2.0 * np.pi * tp[b, TP_FREQ]
        ph = tp[b, TP_PHASE]
        sn = np.sin(w * t + ph)
        cs = np.cos(w * t + ph)
        s0 = np.sin(ph)
        a1 = tp[b, TP_AMP]
        a2 = tp[b, TP_AMP + 1]
        return (
            tp[b, TP_START] + a1 * (sn - s0),
            tp[b, TP_START + 1] + a2 * (sn - s0),
            a1 * w * cs,
            a2 * w * cs,
            -a1 * w * w * sn,
            -a2 * w * w * sn,
        )
    if kind == KIND_SEGMENTS:
        k = int(tp[b, TP_TABLE])
        ns = int(seg_n[k])
        p1 = seg[k, 0, 2]  # before the first segment: its start
        p2 = seg[k, 0, 3]
        for s in range(ns):
            t0 = seg[k, s, 0]
            dur = seg[k, s, 1]
            if t < t0:
                break
            if t >= t0 + dur:
                p1 = seg[k, s, 4]
                p2 = seg[k, s, 5]
                continue
            u = (t - t0) / dur
            x1, v1, c1 = _min_jerk(seg[k, s, 2], seg[k, s, 4], u, dur)
            x2, v2, c2 = _min_jerk(seg[k, s, 3], seg[k, s, 5], u, dur)
            return x1, x2, v1, v2, c1, c2
        return p1, p2, 0.0, 0.0, 0.0, 0.0
    # sampled: cubic Hermite on a uniform grid
    k = int(tp[b, TP_TABLE])
    h = smp_h[k]
    nk = int(smp_n[k])
    tt = t if t > 0.0 else 0.0
    x = tt / h
    i = int(np.floor(x))
    if i >= nk - 1:
        return smp[k, nk - 1, 0], smp[k, nk - 1, 1], 0.0, 0.0, 0.0, 0.0
    s = x - i
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = s3 - 2.0 * s2 + s
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = s3 - s2
    d00 = (6.0 * s2 - 6.0 * s) / h
    d10 = (3.0 * s2 - 4.0 * s + 1.0) / h
    d01 = (-6.0 * s2 + 6.0 * s) / h
    d11 = (3.0 * s2 - 2.0 * s) / h
    a00 = (12.0 * s - 6.0) / (h * h)
    a10 = (6.0 * s - 4.0) / (h * h)
    a01 = (-12.0 * s + 6.0) / (h * h)
    a11 = (6.0 * s - 2.0) / (h * h)
    m01 = smp[k, i, 2] * h
    m11 = smp[k, i + 1, 2] * h
    m02 = smp[k, i, 3] * h
    m12 = smp[k, i + 1, 3] * h
    p01 = smp[k, i, 0]
    p11 = smp[k, i + 1, 0]
    p02 = smp[k, i, 1]
    p12 = smp[k, i + 1, 1]
    return (
        h00 * p01 + h10 * m01 + h01 * p11 + h11 * m11,
        h00 * p02 + h10 * m02 + h01 * p12 + h11 * m12,
        d00 * p01 + d10 * m01 + d01 * p11 + d11 * m11,
        d00 * p02 + d10 * m02 + d01 * p12 + d11 * m12,
        a00 * p01 + a10 * m01 + a01 * p11 + a11 * m11,
        a00 * p02 + a10 * m02 + a01 * p12 + a11 * m12,
    )


@kernel
def human_motion_kernel(
    t: float,
    tp: np.ndarray,
    seg: np.ndarray,
    seg_n: np.ndarray,
    smp: np.ndarray,
    smp_h: np.ndarray,
    smp_n: np.ndarray,
) -> np.ndarray:
    """Human posture at time ``t`` (s) for every row of ``tp (B, TP_SIZE)``.

    Returns ``(B, 6)``: ``q1, q2`` (rad), ``qd1, qd2`` (rad/s), ``qdd1, qdd2`` (rad/s²).
    ``seg (n_tab, S, 6)``/``seg_n (n_tab,)`` hold minimum-jerk segments, ``smp (n_tab, K, 4)``,
    ``smp_h (n_tab,)`` (knot spacing, s) and ``smp_n (n_tab,)`` the sampled knots.
    """
    n = tp.shape[0]
    out = np.empty((n, 6))
    for b in range(n):
        r = _human_row(t, tp, b, seg, seg_n, smp, smp_h, smp_n)
        for k in range(6):
            out[b, k] = r[k]
    return out


# ==================================================================== motions
@dataclass(frozen=True, eq=False)
class HumanMotion(ABC):
    """Base class: a human joint motion starting from :attr:`start` (rad)."""

    start: np.ndarray

    kind: float = field(default=KIND_STEP, init=False, repr=False)

    @property
    def step_target(self) -> np.ndarray | None:
        """Final posture of a step-like motion (rad), ``None`` when the motion is not a step."""
        return None

    @property
    def label(self) -> str:
        """A short name for tables and plots."""
        return type(self).__name__

    @abstractmethod
    def _pack(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
        """Kernel form of the motion: ``(tp, segments, samples, h)``.

        ``tp`` is the ``(TP_SIZE,)`` parameter row; ``segments`` the ``(k, SEG_COLS)`` table of a
        piecewise motion or None; ``samples`` the sampled trajectory or None; ``h`` its sample
        period (s, 0 when unused).
        """

    def evaluate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q_H, qd_H, qdd_H`` at times ``t (n_t,)`` s, each ``(n_t, 2)``."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1 or not np.all(np.isfinite(tt)):
            raise TrajectoryError("t must be a finite 1-D array of times in s")
        pack = pack_motions([self])
        out = np.empty((tt.shape[0], 6))
        for k, tk in enumerate(tt):
            out[k] = human_motion_kernel(float(tk), *pack.arrays())[0]
        return out[:, 0:2], out[:, 2:4], out[:, 4:6]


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


# ====================================================================== packing
@dataclass(frozen=True)
class MotionPack:
    """Packed motions for :func:`human_motion_kernel` (see its docstring for the shapes)."""

    tp: np.ndarray
    seg: np.ndarray
    seg_n: np.ndarray
    smp: np.ndarray
    smp_h: np.ndarray
    smp_n: np.ndarray

    def arrays(self) -> tuple[np.ndarray, ...]:
        """``(tp, seg, seg_n, smp, smp_h, smp_n)`` in kernel order."""
        return self.tp, self.seg, self.seg_n, self.smp, self.smp_h, self.smp_n


def pack_motions(motions: Sequence[HumanMotion]) -> MotionPack:
    """Pack one motion per batch row; identical motion objects share one table entry."""
    if len(motions) == 0:
        raise ShapeError("need at least one motion")
    tps = np.empty((len(motions), TP_SIZE))
    seg_tabs: list[np.ndarray] = []
    smp_tabs: list[tuple[np.ndarray, float]] = []
    seen: dict[int, float] = {}
    for r, m in enumerate(motions):
        if not isinstance(m, HumanMotion):
            raise TypeError(f"motion {r} is a {type(m).__name__}, not a HumanMotion")
        tp, seg, smp, h = m._pack()
        key = id(m)
        if seg is not None:
            if key not in seen:
                seen[key] = float(len(seg_tabs))
                seg_tabs.append(seg)
            tp[TP_TABLE] = seen[key]
        elif smp is not None:
            if key not in seen:
                seen[key] = float(len(smp_tabs))
                smp_tabs.append((smp, h))
            tp[TP_TABLE] = seen[key]
        tps[r] = tp
    s_max = max([s.shape[0] for s in seg_tabs], default=1)
    seg_arr = np.zeros((max(len(seg_tabs), 1), s_max, SEG_COLS))
    seg_n = np.zeros(max(len(seg_tabs), 1), dtype=np.int64)
    for k, s in enumerate(seg_tabs):
        seg_arr[k, : s.shape[0]] = s
        seg_n[k] = s.shape[0]
    k_max = max([s.shape[0] for s, _ in smp_tabs], default=1)
    smp_arr = np.zeros((max(len(smp_tabs), 1), k_max, SMP_COLS))
    smp_h = np.ones(max(len(smp_tabs), 1))
    smp_n = np.ones(max(len(smp_tabs), 1), dtype=np.int64)
    for k, (s, h) in enumerate(smp_tabs):
        smp_arr[k, : s.shape[0]] = s
        smp_h[k] = h
        smp_n[k] = s.shape[0]
    return MotionPack(tps, seg_arr, seg_n, smp_arr, smp_h, smp_n)
