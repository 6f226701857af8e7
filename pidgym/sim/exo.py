"""Batched closed-loop simulation of the exoskeleton: human motion -> interaction -> PID -> motors.

One compiled kernel integrates a whole batch of episodes (one gain set, parameter row,
controller configuration and human motion per row) with fixed-step RK4. Rows are independent
and run in parallel (``numba.prange``); a row that diverges is stopped at once.

State per row, ``x (B, 14)``: ``q_M`` (2, rad), ``qd_M`` (2, rad/s), PID integrator ``z`` (2, A),
armature current ``i`` (2, A; used only with the armature lag), derivative filter ``f``
(2, N·m; continuous filtered derivative) or the digital controller's derivative state, the
held current command (2, A) and the previous sampled error (2, N·m) of the digital
controller (``control_period > 0``; those states change only at the control samples, the ODE
leaves them constant).

Samples: ``t_k = k dt``, ``k = 0..n_steps``. At every sample the kernel accumulates, per joint,
``sum e^2``, ``sum |e|``, ``max |e|`` of ``e = q_M - q_H`` and ``max |i|`` of the flowing
current, so eq. (33) and the error metrics use every integration sample; the time series
``q_M, q_H, i`` are recorded every ``rec_every`` samples (for step metrics and plots).

Divergence (documented, checked at every sample): a non-finite state, ``|q_M - q_H| > err_lim``
on a joint (default pi rad: the robot half a turn away from the human) or
``|qd_M| > vel_lim`` (default 1000 rad/s; the paper preset's violent step reaches 170 rad/s).
The row stops there; :class:`ExoSimResult` flags it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pidgym._jit import is_compiled, kernel, parallel_kernel
from pidgym.controllers.exo_pid import (
    CV_TS,
    ExoPIDConfig,
    _pid_joint_row,
    check_gains,
    pid_sample_row,
)
from pidgym.errors import ConfigError, ShapeError
from pidgym.plants.exoskeleton import (
    PV_KT,
    ExoParams,
    _accel_row,
    _bounds_row,
    _interaction_row,
    _motor_row,
    _trig_row,
    gravity,
    interaction_torque,
)
from pidgym.trajectories.human import HumanMotion, _human_row, pack_motions

if is_compiled():  # numba only recognises its own prange object inside a kernel
    from numba import prange
else:
    prange = range

N_STATE = 14
N_AUX = 6  # flowing current (2), interaction torque (2), q_H (2)
AUX_I = N_STATE
AUX_T = N_STATE + 2
AUX_QH = N_STATE + 4
N_ACC = 8  # sum e^2 (2), sum |e| (2), max |e| (2), max |i| (2)
REC_COLS = 6  # q_M (2), q_H (2), i (2)


@kernel
def _rhs_into(
    t: float,
    x: np.ndarray,
    r: int,
    b: int,
    gains: np.ndarray,
    pv: np.ndarray,
    cv: np.ndarray,
    tp: np.ndarray,
    seg: np.ndarray,
    seg_n: np.ndarray,
    smp: np.ndarray,
    smp_h: np.ndarray,
    smp_n: np.ndarray,
    out: np.ndarray,
) -> None:
    """Closed-loop derivative of state row ``x[r]`` with parameter row ``b``, into ``out[r]``."""
    qh1, qh2, wh1, wh2, _, _ = _human_row(t, tp, b, seg, seg_n, smp, smp_h, smp_n)
    q1 = x[r, 0]
    q2 = x[r, 1]
    w1 = x[r, 2]
    w2 = x[r, 3]
    s1, c1, s2, c2, s12, c12 = _trig_row(q1, q2)
    t1, t2, td1, td2 = _interaction_row(qh1, qh2, wh1, wh2, s1, c1, s12, c12, w1, w2, pv, b)
    lo1, hi1 = _bounds_row(w1, pv, b)
    lo2, hi2 = _bounds_row(w2, pv, b)
    if cv[b, CV_TS] > 0.0:  # digital controller: the held command, clipped by the drive
        ic1 = min(max(x[r, 10], lo1), hi1)
        ic2 = min(max(x[r, 11], lo2), hi2)
        zd1 = zd2 = fd1 = fd2 = 0.0
    else:
        ic1, zd1, fd1 = _pid_joint_row(0, t1, td1, x[r, 4], x[r, 8], gains, cv, b, lo1, hi1)
        ic2, zd2, fd2 = _pid_joint_row(1, t2, td2, x[r, 5], x[r, 9], gains, cv, b, lo2, hi2)
    di1, i1 = _motor_row(ic1, x[r, 6], w1, pv, b)
    di2, i2 = _motor_row(ic2, x[r, 7], w2, pv, b)
    kt = pv[b, PV_KT]
    a1, a2 = _accel_row(s1, s2, c2, s12, w1, w2, kt * i1 + t1, kt * i2 + t2, pv, b)
    out[r, 0] = w1
    out[r, 1] = w2
    out[r, 2] = a1
    out[r, 3] = a2
    out[r, 4] = zd1
    out[r, 5] = zd2
    out[r, 6] = di1
    out[r, 7] = di2
    out[r, 8] = fd1
    out[r, 9] = fd2
    for m in range(10, N_STATE):
        out[r, m] = 0.0
    out[r, AUX_I] = i1
    out[r, AUX_I + 1] = i2
    out[r, AUX_T] = t1
    out[r, AUX_T + 1] = t2
    out[r, AUX_QH] = qh1
    out[r, AUX_QH + 1] = qh2


@kernel
def closed_loop_rhs(
    t: float,
    x: np.ndarray,
    gains: np.ndarray,
    pv: np.ndarray,
    cv: np.ndarray,
    tp: np.ndarray,
    seg: np.ndarray,
    seg_n: np.ndarray,
    smp: np.ndarray,
    smp_h: np.ndarray,
    smp_n: np.ndarray,
) -> np.ndarray:
    """Closed-loop state derivative at time ``t`` (s) for every row of ``x (B, 10)``.

    Returns ``(B, 20)``: ``dx/dt`` (14, state order of the module docstring), then the
    flowing current ``i1, i2`` (A), the interaction torque ``T1, T2`` (N·m) and ``q_H`` (rad).
    """
    n = x.shape[0]
    out = np.empty((n, N_STATE + N_AUX))
    for b in range(n):
        _rhs_into(t, x, b, b, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n, out)
    return out


@kernel
def _simulate_row(
    b: int,
    x0: np.ndarray,
    gains: np.ndarray,
    pv: np.ndarray,
    cv: np.ndarray,
    tp: np.ndarray,
    seg: np.ndarray,
    seg_n: np.ndarray,
    smp: np.ndarray,
    smp_h: np.ndarray,
    smp_n: np.ndarray,
    dt: float,
    n_steps: int,
    rec_every: int,
    err_lim: float,
    vel_lim: float,
    rec: np.ndarray,
    acc: np.ndarray,
    stop: np.ndarray,
) -> None:
    """Integrate row ``b`` over ``n_steps`` RK4 steps into ``rec[b]``, ``acc[b]``, ``stop[b]``."""
    x = np.empty((1, N_STATE))
    xt = np.empty((1, N_STATE))
    k1 = np.empty((1, N_STATE + N_AUX))
    k2 = np.empty((1, N_STATE + N_AUX))
    k3 = np.empty((1, N_STATE + N_AUX))
    k4 = np.empty((1, N_STATE + N_AUX))
    for m in range(N_STATE):
        x[0, m] = x0[b, m]
    ts = cv[b, CV_TS]
    n_ctrl = int(round(ts / dt)) if ts > 0.0 else 0
    _rhs_into(0.0, x, 0, b, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n, k1)
    for k in range(n_steps + 1):
        # ---- digital controller sample (zero-order hold until the next one)
        if n_ctrl > 0 and k % n_ctrl == 0:
            for j in range(2):
                lo, hi = _bounds_row(x[0, 2 + j], pv, b)
                ic, e, zn, d = pid_sample_row(
                    j,
                    k1[0, AUX_T + j],
                    x[0, 12 + j],
                    x[0, 4 + j],
                    x[0, 8 + j],
                    gains,
                    cv,
                    b,
                    lo,
                    hi,
                )
                x[0, 10 + j] = ic
                x[0, 12 + j] = e
                x[0, 4 + j] = zn
                x[0, 8 + j] = d
            _rhs_into(k * dt, x, 0, b, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n, k1)
        # ---- sample t_k: accumulate, record, check divergence
        bad = False
        for m in range(N_STATE):
            if not np.isfinite(x[0, m]):
                bad = True
        if k % rec_every == 0:
            r = k // rec_every
            rec[b, r, 0] = x[0, 0]
            rec[b, r, 1] = x[0, 1]
            rec[b, r, 2] = k1[0, AUX_QH]
            rec[b, r, 3] = k1[0, AUX_QH + 1]
            rec[b, r, 4] = k1[0, AUX_I]
            rec[b, r, 5] = k1[0, AUX_I + 1]
        for j in range(2):
            e = x[0, j] - k1[0, AUX_QH + j]
            ae = abs(e)
            ai = abs(k1[0, AUX_I + j])
            acc[b, j] += e * e
            acc[b, 2 + j] += ae
            if ae > acc[b, 4 + j]:
                acc[b, 4 + j] = ae
            if ai > acc[b, 6 + j]:
                acc[b, 6 + j] = ai
            if not ae <= err_lim or not abs(x[0, 2 + j]) <= vel_lim:
                bad = True
        if bad:
            stop[b] = k
            return
        if k == n_steps:
            return
        # ---- RK4 step t_k -> t_{k+1}
        t = k * dt
        for m in range(N_STATE):
            xt[0, m] = x[0, m] + 0.5 * dt * k1[0, m]
        _rhs_into(t + 0.5 * dt, xt, 0, b, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n, k2)
        for m in range(N_STATE):
            xt[0, m] = x[0, m] + 0.5 * dt * k2[0, m]
        _rhs_into(t + 0.5 * dt, xt, 0, b, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n, k3)
        for m in range(N_STATE):
            xt[0, m] = x[0, m] + dt * k3[0, m]
        _rhs_into(t + dt, xt, 0, b, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n, k4)
        for m in range(N_STATE):
            x[0, m] = x[0, m] + dt / 6.0 * (k1[0, m] + 2.0 * k2[0, m] + 2.0 * k3[0, m] + k4[0, m])
        _rhs_into((k + 1) * dt, x, 0, b, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n, k1)


@parallel_kernel
def simulate_kernel(
    x0: np.ndarray,
    gains: np.ndarray,
    pv: np.ndarray,
    cv: np.ndarray,
    tp: np.ndarray,
    seg: np.ndarray,
    seg_n: np.ndarray,
    smp: np.ndarray,
    smp_h: np.ndarray,
    smp_n: np.ndarray,
    dt: float,
    n_steps: int,
    rec_every: int,
    err_lim: float,
    vel_lim: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate every row; returns ``rec (B, n_rec, 6)``, ``acc (B, 8)``, ``stop (B,)``.

    ``rec`` columns: ``q_M1, q_M2, q_H1, q_H2, i1, i2`` every ``rec_every`` samples (NaN after
    a divergence); ``acc`` as in the module docstring; ``stop[b]`` is the sample index at which
    row ``b`` diverged, or -1.
    """
    nb = x0.shape[0]
    n_rec = n_steps // rec_every + 1
    rec = np.full((nb, n_rec, REC_COLS), np.nan)
    acc = np.zeros((nb, N_ACC))
    stop = np.full(nb, -1, dtype=np.int64)
    for b in prange(nb):
        _simulate_row(
            b,
            x0,
            gains,
            pv,
            cv,
            tp,
            seg,
            seg_n,
            smp,
            smp_h,
            smp_n,
            dt,
            n_steps,
            rec_every,
            err_lim,
            vel_lim,
            rec,
            acc,
            stop,
        )
    return rec, acc, stop


# ============================================================== public wrapper
@dataclass(frozen=True, eq=False)
class ExoSimResult:
    """Outcome of :func:`simulate_exo` for ``B`` rows.

    Attributes
    ----------
    t : (n_rec,)
        Recording times, s.
    q_m, q_h, current : (B, n_rec, 2)
        Robot and human angles (rad), flowing motor current (A); NaN after a divergence.
    sum_sq, sum_abs, max_abs, peak_current : (B, 2)
        Accumulated over every integration sample up to the end (or the divergence).
    n_samples : (B,)
        Number of samples accumulated.
    diverged : (B,) bool
    t_diverged : (B,)
        Time of the divergence, s (NaN when the row did not diverge).
    t_end, dt : float
    """

    t: np.ndarray
    q_m: np.ndarray
    q_h: np.ndarray
    current: np.ndarray
    sum_sq: np.ndarray
    sum_abs: np.ndarray
    max_abs: np.ndarray
    peak_current: np.ndarray
    n_samples: np.ndarray
    diverged: np.ndarray
    t_diverged: np.ndarray
    t_end: float
    dt: float

    @property
    def mse(self) -> np.ndarray:
        """Eq. (33): mean of ``(q_M - q_H)^2`` over samples and both joints, ``(B,)`` rad²."""
        return self.sum_sq.sum(axis=1) / (2.0 * self.n_samples)

    @property
    def rmse(self) -> np.ndarray:
        """Per-joint RMS error over the samples, ``(B, 2)`` rad."""
        return np.sqrt(self.sum_sq / self.n_samples[:, None])

    @property
    def mae(self) -> np.ndarray:
        """Per-joint mean absolute error, ``(B, 2)`` rad."""
        return self.sum_abs / self.n_samples[:, None]


def _broadcast(value: Any, n: int, cls: type, name: str) -> list[Any]:
    if isinstance(value, cls):
        return [value] * n
    items = list(value)
    if len(items) != n:
        raise ShapeError(f"got {len(items)} {name} for {n} gain rows")
    for k, v in enumerate(items):
        if not isinstance(v, cls):
            raise TypeError(f"{name}[{k}] is a {type(v).__name__}, expected {cls.__name__}")
    return items


def initial_state(
    params: Sequence[ExoParams], controllers: Sequence[ExoPIDConfig], motions: Sequence[HumanMotion]
) -> np.ndarray:
    """Initial states ``(B, 14)``: robot at rest at ``motion.start``, integrator in equilibrium.

    ``z(0) = G(q0)/K_t`` (``integrator_init="gravity"``) or 0; armature current ``i(0) = z(0)``
    (the equilibrium current before ``t = 0``); derivative filter ``f(0) = sigma T(0)`` (no
    kick), or, for a digital controller, previous error ``sigma T(0)``, derivative state 0.
    """
    n = len(params)
    x0 = np.zeros((n, N_STATE))
    for b in range(n):
        p, c, m = params[b], controllers[b], motions[b]
        q0 = m.start
        x0[b, 0:2] = q0
        if c.integrator_init == "gravity":
            x0[b, 4:6] = gravity(q0, p) / p.kt
        x0[b, 6:8] = x0[b, 4:6]
        qh0, qdh0, _ = m.evaluate([0.0])
        tq, _ = interaction_torque(qh0[0], q0, p, qd_h=qdh0[0])
        e0 = (1.0 if c.sign == "assistive" else -1.0) * tq
        if c.control_period > 0.0:
            x0[b, 10:12] = x0[b, 4:6]
            x0[b, 12:14] = e0
        else:
            x0[b, 8:10] = e0
    return x0


def simulate_exo(
    gains: Any,
    params: ExoParams | Sequence[ExoParams],
    controller: ExoPIDConfig | Sequence[ExoPIDConfig],
    motion: HumanMotion | Sequence[HumanMotion],
    *,
    t_end: float = 2.0,
    dt: float = 1e-4,
    record_dt: float | None = None,
    err_lim: float = np.pi,
    vel_lim: float = 1000.0,
) -> ExoSimResult:
    """Simulate ``B`` closed-loop episodes in one compiled, parallel call.

    Parameters
    ----------
    gains : array_like, (B, 6) or (B, 3)
        ``kp1, ki1, kd1, kp2, ki2, kd2`` (A/(N·m), A/(N·m·s), A·s/(N·m)); a ``(B, 3)`` triple is
        shared by both joints.
    params, controller, motion
        One object for every row, or a sequence of ``B``.
    t_end, dt : float
        Horizon and RK4 step, s (``t_end / dt`` must be an integer up to 1e-9).
    record_dt : float, optional
        Recording period, s (a multiple of ``dt``; default ``dt``).
    err_lim, vel_lim : float
        Divergence thresholds (rad, rad/s), see the module docstring.
    """
    g = check_gains(gains)
    n = g.shape[0]
    plist = _broadcast(params, n, ExoParams, "params")
    clist = _broadcast(controller, n, ExoPIDConfig, "controllers")
    mlist = _broadcast(motion, n, HumanMotion, "motions")
    for name, v in (("t_end", t_end), ("dt", dt)):
        if not np.isfinite(v) or v <= 0.0:
            raise ConfigError(f"{name} must be a finite number > 0, got {v}")
    n_steps = int(round(t_end / dt))
    if abs(n_steps * dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ConfigError(f"t_end = {t_end} s is not a whole number of steps dt = {dt} s")
    rdt = dt if record_dt is None else float(record_dt)
    rec_every = int(round(rdt / dt))
    if rec_every < 1 or abs(rec_every * dt - rdt) > 1e-9:
        raise ConfigError(f"record_dt = {rdt} s must be a positive multiple of dt = {dt} s")
    for c in clist:
        if c.control_period > 0.0:
            n_ctrl = int(round(c.control_period / dt))
            if n_ctrl < 1 or abs(n_ctrl * dt - c.control_period) > 1e-9:
                raise ConfigError(
                    f"control_period = {c.control_period} s must be a positive multiple of "
                    f"dt = {dt} s"
                )
    if not (err_lim > 0 and vel_lim > 0):
        raise ConfigError("err_lim and vel_lim must be > 0")
    pv = np.ascontiguousarray(np.stack([p.as_array() for p in plist]))
    cv = np.ascontiguousarray(np.stack([c.as_array() for c in clist]))
    pack = pack_motions(mlist)
    x0 = initial_state(plist, clist, mlist)
    rec, acc, stop = simulate_kernel(
        x0, g, pv, cv, *pack.arrays(), float(dt), n_steps, rec_every, float(err_lim), float(vel_lim)
    )
    diverged = stop >= 0
    n_samples = np.where(diverged, stop + 1, n_steps + 1).astype(float)
    t_rec = np.arange(rec.shape[1]) * rec_every * dt
    return ExoSimResult(
        t=t_rec,
        q_m=rec[:, :, 0:2],
        q_h=rec[:, :, 2:4],
        current=rec[:, :, 4:6],
        sum_sq=acc[:, 0:2],
        sum_abs=acc[:, 2:4],
        max_abs=acc[:, 4:6],
        peak_current=acc[:, 6:8],
        n_samples=n_samples,
        diverged=diverged,
        t_diverged=np.where(diverged, stop * dt, np.nan),
        t_end=float(t_end),
        dt=float(dt),
    )
