"""Batched closed-loop simulation of the exoskeleton: human motion -> interaction -> PID -> motors.

One compiled kernel (:func:`pidgym.systems.exo.block.advance_kernel`) integrates a whole batch of
episodes (one gain set, parameter row, controller configuration and human motion per row)
with fixed-step RK4, on blocks of rows in SIMD registers, blocks in parallel
(docs/performance.md, "Round 2: exoskeleton row blocks"); a row that diverges is stopped at
once.

State per row, ``x (B, 14)``: ``q_M`` (2, rad), ``qd_M`` (2, rad/s), PID integrator ``z`` (2, A),
armature current ``i`` (2, A; used only with the armature lag), derivative filter ``f``
(2, N·m; continuous filtered derivative) or the digital controller's derivative state, the
held current command (2, A) and the previous sampled error (2, N·m) of the digital
controller (``control_period > 0``; those states change only at the control samples, the ODE
leaves them constant).

Samples: ``t_k = k dt``, ``k = 0..n_steps``. At every sample the kernel accumulates, per joint,
``sum e^2``, ``sum |e|``, ``max |e|`` of ``e = q_M - q_H`` and ``max |i|`` of the flowing
current, so eq. (33) and the error metrics use every integration sample without any time
series; the time series ``q_M, q_H, i`` are recorded every ``rec_every`` samples only when
asked for (``series``; otherwise they are re-simulated on first access, see
:class:`ExoSimResult`).

Divergence (documented, checked at every sample): a non-finite state, ``|q_M - q_H| > err_lim``
on a joint (default pi rad: the robot half a turn away from the human) or
``|qd_M| > vel_lim`` (default 1000 rad/s; the paper preset's violent step reaches 170 rad/s).
The row stops there; :class:`ExoSimResult` flags it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pidgym.errors import ConfigError, ShapeError
from pidgym.jit import is_compiled
from pidgym.systems.exo.block import advance_kernel
from pidgym.systems.exo.block_layout import (
    AUX_I,
    AUX_QH,
    AUX_T,
    N_ACC,
    N_AUX,
    N_STATE,
    REC_COLS,
    block_size,
)
from pidgym.systems.exo.block_rhs import rhs_kernel
from pidgym.systems.exo.human_pack import HumanMotion, pack_motions
from pidgym.systems.exo.linear_law import ExoLaw, empty_law
from pidgym.systems.exo.pid import ExoPIDConfig, check_gains
from pidgym.systems.exo.robot import ExoParams, gravity, interaction_torque

__all__ = [
    "AUX_I",
    "AUX_QH",
    "AUX_T",
    "N_ACC",
    "N_AUX",
    "N_STATE",
    "REC_COLS",
    "SERIES",
    "ExoSimResult",
    "closed_loop_rhs",
    "initial_state",
    "run_kernel",
    "simulate_exo",
]

SERIES = ("all", "q_m", "none")
"""Time series :func:`simulate_exo` records: every one, the robot angles only, or none."""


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
    """Closed-loop state derivative at time ``t`` (s) for every row of ``x (B, 14)``.

    Returns ``(B, 20)``: ``dx/dt`` (14, state order of the module docstring), then the
    flowing current ``i1, i2`` (A), the interaction torque ``T1, T2`` (N·m) and ``q_H`` (rad).
    The same per-row body (:func:`pidgym.systems.exo.block_rhs._rhs_lane`) as the simulation.
    """
    return rhs_kernel(t, x, gains, pv, cv, tp, seg, seg_n, smp, smp_h, smp_n)


def _threads() -> int:
    if not is_compiled():
        return 1
    import numba

    return int(numba.get_num_threads())


def run_kernel(
    x0: np.ndarray,
    gains: np.ndarray,
    pv: np.ndarray,
    cv: np.ndarray,
    pack: tuple[np.ndarray, ...],
    dt: float,
    n_steps: int,
    rec_every: int,
    err_lim: float,
    vel_lim: float,
    rec_cols: int,
    law: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The whole episode of every row; returns ``rec (B, n_rec, rec_cols)``, ``acc (B, 8)``,
    ``stop (B,)``.

    ``law``: the packed discrete laws ``(coef, bias, xc0)`` of
    :mod:`pidgym.systems.exo.linear_law` (``xc0`` is copied, not written), or ``None``: the
    exoskeleton's PID.

    ``rec`` columns ``q_M1, q_M2[, q_H1, q_H2, i1, i2]`` every ``rec_every`` samples (NaN after
    a divergence; ``rec_cols`` = 6, 2 or 0); ``acc`` as in the module docstring; ``stop[b]``
    the sample at which row ``b`` diverged, or -1.
    """
    nb = x0.shape[0]
    n_rec = n_steps // rec_every + 1 if rec_cols > 0 else 0
    rec = np.full((nb, n_rec, max(rec_cols, 2)), np.nan)
    acc = np.zeros((nb, N_ACC))
    stop = np.full(nb, -1, dtype=np.int64)
    xs = np.array(x0, dtype=float, order="C")
    coef, bias, xc0 = empty_law(nb) if law is None else law
    xc = np.array(xc0, dtype=float, order="C")
    advance_kernel(
        0, n_steps + 1, xs, gains, pv, cv, coef, bias, xc, *pack, float(dt), int(n_steps),
        int(rec_every), float(err_lim), float(vel_lim), rec, acc, stop,
        block_size(nb, _threads()),
    )  # fmt: skip
    return rec, acc, stop


# ============================================================== public wrapper
class ExoSimResult:
    """Outcome of :func:`simulate_exo` for ``B`` rows.

    Attributes
    ----------
    t : (n_rec,)
        Recording times, s.
    q_m, q_h, current : (B, n_rec, 2)
        Robot and human angles (rad), flowing motor current (A); NaN after a divergence.
        A series the simulation did not record (``series``) is re-simulated on first access
        (the kernel is deterministic: the same values as if recorded) and kept.
    sum_sq, sum_abs, max_abs, peak_current : (B, 2)
        Accumulated over every integration sample up to the end (or the divergence).
    n_samples : (B,)
        Number of samples accumulated.
    diverged : (B,) bool
    t_diverged : (B,)
        Time of the divergence, s (NaN when the row did not diverge).
    t_end, dt : float
    """

    def __init__(
        self,
        *,
        t: np.ndarray,
        q_m: np.ndarray | None,
        q_h: np.ndarray | None,
        current: np.ndarray | None,
        sum_sq: np.ndarray,
        sum_abs: np.ndarray,
        max_abs: np.ndarray,
        peak_current: np.ndarray,
        n_samples: np.ndarray,
        diverged: np.ndarray,
        t_diverged: np.ndarray,
        t_end: float,
        dt: float,
        series_fn: Callable[[], np.ndarray] | None = None,
    ) -> None:
        self.t = t
        self._series = {"q_m": q_m, "q_h": q_h, "current": current}
        self._series_fn = series_fn
        self.sum_sq = sum_sq
        self.sum_abs = sum_abs
        self.max_abs = max_abs
        self.peak_current = peak_current
        self.n_samples = n_samples
        self.diverged = diverged
        self.t_diverged = t_diverged
        self.t_end = t_end
        self.dt = dt

    def _get(self, name: str) -> np.ndarray:
        arr = self._series[name]
        if arr is None:
            if self._series_fn is None:  # pragma: no cover - constructed without series
                raise ConfigError(f"this result has no {name!r} time series")
            rec = self._series_fn()
            self._series = {"q_m": rec[:, :, 0:2], "q_h": rec[:, :, 2:4], "current": rec[:, :, 4:6]}
            self._series_fn = None
            arr = self._series[name]
        return arr

    @property
    def q_m(self) -> np.ndarray:
        """Robot joint angles ``(B, n_rec, 2)``, rad."""
        return self._get("q_m")

    @property
    def q_h(self) -> np.ndarray:
        """Human joint angles ``(B, n_rec, 2)``, rad."""
        return self._get("q_h")

    @property
    def current(self) -> np.ndarray:
        """Flowing motor current ``(B, n_rec, 2)``, A."""
        return self._get("current")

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
    series: str = "all",
    law: ExoLaw | None = None,
) -> ExoSimResult:
    """Simulate ``B`` closed-loop episodes in one compiled, parallel call.

    Parameters
    ----------
    gains : array_like, (B, 6) or (B, 3), or None
        ``kp1, ki1, kd1, kp2, ki2, kd2`` (A/(N·m), A/(N·m·s), A·s/(N·m)); a ``(B, 3)`` triple is
        shared by both joints. ``None`` with a ``law``.
    params, controller, motion
        One object for every row, or a sequence of ``B``.
    t_end, dt : float
        Horizon and RK4 step, s (``t_end / dt`` must be an integer up to 1e-9).
    record_dt : float, optional
        Recording period, s (a multiple of ``dt``; default ``dt``).
    err_lim, vel_lim : float
        Divergence thresholds (rad, rad/s), see the module docstring.
    series : {"all", "q_m", "none"}
        Time series recorded in the run (:data:`SERIES`); the others are re-simulated on
        first access. ``"none"`` keeps memory flat in ``B`` (no ``(B, n_rec, ·)`` array) when
        only the accumulated metrics are needed.
    law : ExoLaw, optional
        A discrete controller per row and joint (:mod:`pidgym.systems.exo.linear_law`) instead
        of the PID: every ``controller`` must then be digital with ``control_period`` equal to
        the law's period; it acts on the same sign, bounds and anti-windup setting, and the
        gravity current ``G(q0)/K_t`` of ``integrator_init="gravity"`` is its bias current.
    """
    if series not in SERIES:
        raise ConfigError(f"series must be one of {SERIES}, got {series!r}")
    if law is not None and gains is None:
        gains = np.zeros((law.n, 6))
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
    pack = pack_motions(mlist).arrays()
    x0 = initial_state(plist, clist, mlist)
    packed = None
    if law is not None:
        if law.n != n:
            raise ShapeError(f"the law has {law.n} rows for {n} gain rows")
        bad = [c.control_period for c in clist if abs(c.control_period - law.ts) > 1e-12]
        if bad:
            raise ConfigError(
                f"a discrete law at ts = {law.ts} s needs control_period = {law.ts} s, got {bad[0]}"
            )
        packed = law.packed(x0[:, 4:6], x0[:, 12:14])
    g = np.ascontiguousarray(g, dtype=float)
    args = (x0, g, pv, cv, pack, float(dt), n_steps, rec_every, float(err_lim), float(vel_lim))
    cols = {"all": REC_COLS, "q_m": 2, "none": 0}[series]
    rec, acc, stop = run_kernel(*args, cols, packed)
    diverged = stop >= 0
    n_samples = np.where(diverged, stop + 1, n_steps + 1).astype(float)
    t_rec = np.arange(n_steps // rec_every + 1) * rec_every * dt
    return ExoSimResult(
        t=t_rec,
        q_m=rec[:, :, 0:2] if cols >= 2 else None,
        q_h=rec[:, :, 2:4] if cols == REC_COLS else None,
        current=rec[:, :, 4:6] if cols == REC_COLS else None,
        sum_sq=acc[:, 0:2],
        sum_abs=acc[:, 2:4],
        max_abs=acc[:, 4:6],
        peak_current=acc[:, 6:8],
        n_samples=n_samples,
        diverged=diverged,
        t_diverged=np.where(diverged, stop * dt, np.nan),
        t_end=float(t_end),
        dt=float(dt),
        series_fn=None if cols == REC_COLS else (lambda: run_kernel(*args, REC_COLS, packed)[0]),
    )
