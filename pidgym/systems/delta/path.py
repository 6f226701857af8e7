"""Cartesian waypoint paths for the Delta robot and their joint-space references.

Reading of the paper (docs/notes/delta.md §1.3; the paper only says "modified trapezoidal
acceleration curve"):

* The path visits the waypoints in order; segment ``k`` goes from waypoint ``k`` to ``k+1`` over
  ``[t_k, t_{k+1}]`` along a **straight line**, **starting and ending at rest** (rest-to-rest
  chaining), with the same normalised law ``s(tau)`` on all three axes.
* Before the first time the first point is held, after the last time the last point is held
  (zero velocity and acceleration).
* Table III is used as printed: the last segment lasts 0.8 s (11.2 -> 12.0 s), the others 0.7 s.
* Joint references come from the inverse kinematics at each sample and *exact*
  differentiation, ``θ̇ = J⁻¹Ẋ`` and ``θ̈ = J⁻¹(Ẍ - J̇θ̇)`` (no finite differences).

Shapes: times ``(T,)``; positions, velocities, accelerations ``(T, 3)`` in m, m/s, m/s²; joint
arrays ``(T, 3)`` in rad, rad/s, rad/s².
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.errors import ConfigError, ShapeError, TrajectoryError, UnreachablePoseError
from pidgym.systems.delta.motion_laws import get_motion_law
from pidgym.systems.delta.robot import DeltaParams, ik_rates_k, stack_params

__all__ = [
    "JointReference",
    "Waypoints",
    "cartesian_jerk",
    "cartesian_reference",
    "joint_reference",
]

CSV_HEADER = ("t", "x", "y", "z")
_TABLE_III = "delta_waypoints_table3.csv"


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=np.float64, copy=True)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class Waypoints:
    """Timed Cartesian waypoints.

    Parameters
    ----------
    times : array_like, shape (n,)
        Pass times (s), finite and strictly increasing, ``n >= 2``.
    points : array_like, shape (n, 3)
        Platform positions (m) in the base frame.

    Raises
    ------
    TrajectoryError
        Wrong shapes, fewer than two points, non-finite values or non-increasing times.
    """

    times: np.ndarray
    points: np.ndarray
    source: str = field(default="array")

    def __post_init__(self) -> None:
        try:
            times = np.asarray(self.times, dtype=np.float64)
            points = np.asarray(self.points, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"waypoints ({self.source}) must be numeric") from exc
        if times.ndim != 1:
            raise TrajectoryError(f"times must have shape (n,), got {times.shape}")
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] != times.shape[0]:
            raise TrajectoryError(
                f"points must have shape (n, 3) with n = len(times) = {times.shape[0]}, "
                f"got {points.shape}"
            )
        if times.shape[0] < 2:
            raise TrajectoryError(
                f"a path needs at least 2 waypoints, got {times.shape[0]} ({self.source})"
            )
        bad = np.flatnonzero(~(np.isfinite(times) & np.all(np.isfinite(points), axis=1)))
        if bad.size:
            raise TrajectoryError(
                f"waypoint {int(bad[0]) + 1} of {times.shape[0]} ({self.source}) is not finite: "
                f"t={times[bad[0]]}, point={points[bad[0]].tolist()}"
            )
        steps = np.diff(times)
        bad = np.flatnonzero(steps <= 0.0)
        if bad.size:
            k = int(bad[0])
            raise TrajectoryError(
                f"waypoint times must strictly increase ({self.source}): waypoint {k + 2} has "
                f"t={times[k + 1]} s after waypoint {k + 1} at t={times[k]} s"
            )
        object.__setattr__(self, "times", _readonly(times))
        object.__setattr__(self, "points", _readonly(points))

    def __len__(self) -> int:
        return int(self.times.shape[0])

    @property
    def t_start(self) -> float:
        """First pass time (s)."""
        return float(self.times[0])

    @property
    def t_end(self) -> float:
        """Last pass time (s)."""
        return float(self.times[-1])

    @classmethod
    def from_array(cls, array: Any, source: str = "array") -> Waypoints:
        """From an ``(n, 4)`` array of rows ``t, x, y, z`` (s, m)."""
        try:
            arr = np.asarray(array, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TrajectoryError("waypoint array must be numeric, rows t, x, y, z") from exc
        if arr.ndim != 2 or arr.shape[1] != 4:
            raise TrajectoryError(
                f"waypoint array must have shape (n, 4) = (t, x, y, z), got {arr.shape}"
            )
        return cls(arr[:, 0], arr[:, 1:], source=source)

    @classmethod
    def from_csv(cls, path: str | Path) -> Waypoints:
        """Read a CSV file with header exactly ``t,x,y,z`` (seconds, metres).

        Blank lines are skipped; spaces around cells are ignored.

        Raises
        ------
        TrajectoryError
            Missing file, wrong header, wrong number of cells, non-numeric or non-finite
            cells, non-increasing times, fewer than 2 rows. The message names the line.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8-sig")
        except OSError as exc:
            raise TrajectoryError(f"cannot read waypoint file {path}: {exc}") from exc
        rows: list[list[float]] = []
        header_seen = False
        for lineno, cells in enumerate(csv.reader(text.splitlines()), start=1):
            if not cells or all(not c.strip() for c in cells):
                continue
            cells = [c.strip() for c in cells]
            if not header_seen:
                if tuple(cells) != CSV_HEADER:
                    raise TrajectoryError(
                        f"{path}: line {lineno}: header must be exactly 't,x,y,z' "
                        f"(time in s, position in m), got {','.join(cells)!r}"
                    )
                header_seen = True
                continue
            if len(cells) != 4:
                raise TrajectoryError(
                    f"{path}: line {lineno}: expected 4 cells t,x,y,z, got {len(cells)}: {cells}"
                )
            values = []
            for name, cell in zip(CSV_HEADER, cells, strict=True):
                try:
                    value = float(cell)
                except ValueError:
                    raise TrajectoryError(
                        f"{path}: line {lineno}: {name}={cell!r} is not a number"
                    ) from None
                if not math.isfinite(value):
                    raise TrajectoryError(f"{path}: line {lineno}: {name}={cell!r} is not finite")
                values.append(value)
            rows.append(values)
        if not header_seen:
            raise TrajectoryError(f"{path}: empty file, expected a header 't,x,y,z' and rows")
        if len(rows) < 2:
            raise TrajectoryError(f"{path}: a path needs at least 2 waypoints, got {len(rows)}")
        return cls.from_array(np.array(rows), source=str(path))

    @classmethod
    def table_iii(cls) -> Waypoints:
        """The 18 waypoints of the paper's Table III (0 … 12 s)."""
        ref = resources.files("pidgym") / "data" / _TABLE_III
        with resources.as_file(ref) as path:
            return cls.from_csv(path)


def _as_times(t: Any) -> np.ndarray:
    try:
        arr = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError("t must be a numeric array of times (s)") from exc
    if arr.ndim != 1:
        raise ShapeError(f"t must have shape (T,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise TrajectoryError("t must be finite (got NaN or inf)")
    return arr


def _segments(waypoints: Waypoints, t: np.ndarray, law: str, jerk: bool):
    if not isinstance(waypoints, Waypoints):
        raise TypeError(f"waypoints must be a Waypoints, got {type(waypoints).__name__}")
    fn = get_motion_law(law)
    times = waypoints.times
    pts = waypoints.points
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    dur = times[k + 1] - times[k]
    tau = (t - times[k]) / dur
    h = pts[k + 1] - pts[k]
    s, v, a, j = fn(tau, jerk=True)
    X = pts[k] + h * s[:, None]
    Xd = h * (v / dur)[:, None]
    Xdd = h * (a / dur**2)[:, None]
    if jerk:
        return X, Xd, Xdd, h * (j / dur**3)[:, None]
    return X, Xd, Xdd


def cartesian_reference(waypoints: Waypoints, t: Any, law: str = "mta"):
    """Chained rest-to-rest straight-line motion through the waypoints.

    Parameters
    ----------
    waypoints : Waypoints
    t : array_like, shape (T,)
        Sample times (s), any order; times outside ``[t_0, t_end]`` hold the end points.
    law : {"mta", "min_jerk"}
        Normalised motion law of every segment (default: the paper's MTA).

    Returns
    -------
    X, X_dot, X_ddot : ndarray, shape (T, 3)
        Position (m), velocity (m/s) and acceleration (m/s²). At a waypoint time the value of
        the segment that starts there is returned (both segments are at rest there anyway).
    """
    return _segments(waypoints, _as_times(t), law, jerk=False)


def cartesian_jerk(waypoints: Waypoints, t: Any, law: str = "mta") -> np.ndarray:
    """Cartesian jerk (m/s³), shape ``(T, 3)``, of :func:`cartesian_reference` (jumps at ends)."""
    return _segments(waypoints, _as_times(t), law, jerk=True)[3]


@dataclass(frozen=True, eq=False)
class JointReference:
    """Cartesian and joint-space reference on a time grid.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Sample times (s).
    X, X_dot, X_ddot : ndarray, shape (T, 3)
        Platform position (m), velocity (m/s), acceleration (m/s²).
    theta, theta_dot, theta_ddot : ndarray, shape (T, 3)
        Joint angles (rad, positive down), rates (rad/s), accelerations (rad/s²).
    """

    t: np.ndarray
    X: np.ndarray
    X_dot: np.ndarray
    X_ddot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


def joint_reference(
    waypoints: Waypoints, t: Any, params: DeltaParams, law: str = "mta"
) -> JointReference:
    """Joint references ``θd, θ̇d, θ̈d`` of the chained Cartesian path (IK + exact rates).

    Parameters
    ----------
    waypoints : Waypoints
    t : array_like, shape (T,)
        Sample times (s).
    params : DeltaParams
        Geometry used for the inverse kinematics (masses are irrelevant here).
    law : {"mta", "min_jerk"}

    Returns
    -------
    JointReference

    Raises
    ------
    UnreachablePoseError
        If the path leaves the workspace or passes a leg singularity; the message names the
        first offending times and poses.
    """
    if not isinstance(params, DeltaParams):
        raise TypeError(f"params must be a DeltaParams, got {type(params).__name__}")
    tt = _as_times(t)
    X, Xd, Xdd = _segments(waypoints, tt, law, jerk=False)
    X = np.ascontiguousarray(X)
    Xd = np.ascontiguousarray(Xd)
    Xdd = np.ascontiguousarray(Xdd)
    pv = stack_params(params, tt.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        theta, qd, qdd = ik_rates_k(X, Xd, Xdd, pv)
    ok = np.all(np.isfinite(theta) & np.isfinite(qd) & np.isfinite(qdd), axis=1)
    if not np.all(ok):
        bad = np.flatnonzero(~ok)
        shown = ", ".join(
            f"t={tt[i]:.6g} s at ({X[i, 0]:.6g}, {X[i, 1]:.6g}, {X[i, 2]:.6g}) m" for i in bad[:3]
        )
        more = f" and {bad.size - 3} more samples" if bad.size > 3 else ""
        what = (
            "leaves the Delta workspace"
            if not np.all(np.isfinite(theta[bad]))
            else "passes a singular configuration"
        )
        raise UnreachablePoseError(f"the waypoint path ({waypoints.source}) {what}: {shown}{more}")
    return JointReference(
        t=_readonly(tt),
        X=_readonly(X),
        X_dot=_readonly(Xd),
        X_ddot=_readonly(Xdd),
        theta=_readonly(theta),
        theta_dot=_readonly(qd),
        theta_ddot=_readonly(qdd),
    )


# ------------------------------------------------------------------------- size limits
TRAJECTORY_BYTES_PER_SAMPLE = 512
"""Memory of one control sample of one Delta episode (bytes; measured about 410 B with
tracemalloc for ``evaluate delta``: joint reference, noise, states, torques), rounded up."""

DEFAULT_TS = 1e-3
"""Control period of the shipped Delta scenarios (s), used to size a waypoint option."""


def physical_memory() -> int:
    """Installed memory of this machine (bytes; 2**63 where unknown)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return 2**63


def check_trajectory_size(
    t_end: float, ts: float, flag: str = "--waypoints", *, episodes: int = 1, source: str = ""
) -> int:
    """Refuse a Delta path whose sampled reference would not fit in memory; return samples.

    The Delta trajectory is sampled at the control period ``ts`` (s) from 0 to the last
    waypoint time ``t_end`` (s): ``round(t_end / ts) + 1`` samples, each about
    :data:`TRAJECTORY_BYTES_PER_SAMPLE` bytes per episode.

    Raises
    ------
    ConfigError
        The estimate exceeds :func:`physical_memory`; the message names ``flag``, the
        duration, the sample count and the estimate.
    """
    n = int(round(t_end / ts)) + 1 if math.isfinite(t_end / ts) else 2**63
    need = n * TRAJECTORY_BYTES_PER_SAMPLE * max(1, episodes)
    have = physical_memory()
    if need > have:
        raise ConfigError(
            f"{flag} {source}: the path lasts {t_end:.6g} s, i.e. {n:.3g} samples at the "
            f"control period {ts:g} s, needing about {need / 2**30:.3g} GiB; this machine has "
            f"{have / 2**30:.3g} GiB: use shorter waypoint times"
        )
    return n


def check_waypoints_value(value: Any, flag: str, ts: float = DEFAULT_TS) -> None:
    """Size check (:func:`check_trajectory_size`) of a ``waypoints`` option value.

    ``value`` is a CSV path, a :class:`Waypoints` or an ``(n, 4)`` list of rows ``t, x, y, z``
    (s, m); ``""`` and ``"table3"`` (the paper's path) and anything else are left to the
    problem's own validation.
    """
    if isinstance(value, Waypoints):
        wp = value
    elif isinstance(value, str | os.PathLike):
        if str(value) in ("", "table3"):
            return
        wp = Waypoints.from_csv(value)
    elif isinstance(value, list | tuple | np.ndarray):
        wp = Waypoints.from_array(value, source=flag)
    else:
        return
    check_trajectory_size(wp.t_end, ts, flag, source=str(value)[:80])
