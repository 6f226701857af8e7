"""Batched closed-loop simulation of a sampled LTI plant with dead time under any discrete
controller realisation (loop PI/PID, or a structure's :class:`~pidgym.controllers.
structure_base.DiscreteController`).

One compiled kernel (:func:`pidgym.jit.parallel_kernel`; ``PIDGYM_PURE_NUMPY=1`` runs the
same source as numpy) runs a population ``(n,)`` of controllers, each on its plant row
``pidx[i]`` of stacked sampled plants (one shared plant, or one per row for model sets).

Per control sample ``k = 0..N`` (``t_k = k h``, ``N = round(horizon/h)``):

1. ``y_k = C x_k + D v_{k-m-1}`` (output just before the hold update, see
   :mod:`pidgym.analysis.lti`); the controller sees ``y_k + n_k`` (measurement noise ``n_k``
   drawn from a seeded Generator by the caller), the metrics use the true ``y_k``;
2. ``e_k = y_k − r_k`` is accumulated (below); at ``k = N`` the run ends;
3. ``u_k`` from the row's discrete law (per row, ``nc`` states ``x_c``, inputs
   ``v = [e, r, ṙ, y_meas]`` with ``e = r − y_meas`` and ``ṙ = 0``)::

       x_c[0] = init v_0,   u_k = Cd x_c + Dd v_k,   u_a = clip(u_k, u_min, u_max)
       x_c[k+1] = Ad x_c + Bd v_k + Bu u_a

   with conditional integration: the states flagged ``integrator`` keep their value at
   sample ``k`` when ``u_k > u_max`` and ``e_k > 0`` or ``u_k < u_min`` and ``e_k < 0``;
   an observer (``Bu ≠ 0``, ADRC's ESO) is fed the applied ``u_a``
   (:mod:`pidgym.systems.loop.discrete_law`). The loop PI/PID is the realisation
   :func:`pidgym.controllers.loop_pid.loop_pid_discrete_controller`;
4. the plant input is ``v_k = u_a + d_k`` (load disturbance at the plant input, so it passes
   through the dead time like ``u``); ``x_{k+1} = Phi x_k + G0 v_{k-m} + G1 v_{k-m-1}``.

Tests: ``r_k = r_amp``, ``d_k = d_amp`` for all ``k >= 0`` (steps at ``t = 0``, plant at rest).

Metrics per row (trapezoidal rule over the samples ``t_0..t_N``):
IAE ``∫|e|dt``, ISE ``∫e² dt``, ITAE ``∫t|e|dt``; on ``u_0..u_{N-1}`` (applied input):
peak ``|u|``, RMS ``u``, total variation ``Σ|u_k − u_{k-1}|`` (``u_{-1} = 0``).
Overshoot (%) ``100 max(0, max_k (y_k − r)/r)`` for a setpoint test (NaN for ``r = 0``).
Settling time (2 % band): ``t_{j+1}`` for the last sample ``j`` with ``|e_j| > 0.02 B``
(0 if none), ``B = |r|`` for a setpoint test and ``B = max|y|`` for a pure load test; NaN if
``j = N`` (not settled within the horizon).
Divergence: a non-finite ``y`` or ``|y_k| > y_bound`` stops the row at ``t_k``; ``diverged``
is 1 and ``t_div`` that time (NaN otherwise). The metrics of a diverged row cover only the
samples before it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from pidgym.controllers.loop_pid import LoopPIDConfig, loop_pid_discrete_controller
from pidgym.controllers.structure_base import DiscreteController
from pidgym.errors import ConfigError, ShapeError
from pidgym.jit import is_compiled, kernel, parallel_kernel, prange
from pidgym.systems.loop.discrete_law import law_block, law_first, law_step
from pidgym.systems.loop.metrics import METRIC_NAMES, N_METRICS, series_metrics_k

BLOCK = 32
"""Rows simulated together: time outer, rows innermost (contiguous, so the compiler can
vectorise the row loops and independent rows overlap in the CPU). 32 rows amortise the
controller law's many short row loops (8 rows were 1.7 times slower per row in one run);
the rows' numbers do not depend on the block size."""


@kernel
def _simulate_block(
    i0: int,
    i1: int,
    Phi: np.ndarray,
    G0: np.ndarray,
    G1: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    m_arr: np.ndarray,
    pidx: np.ndarray,
    ad: np.ndarray,
    bd: np.ndarray,
    bu: np.ndarray,
    cd: np.ndarray,
    dd: np.ndarray,
    integ: np.ndarray,
    init: np.ndarray,
    u_min: float,
    u_max: float,
    h: float,
    n_steps: int,
    r_amp: float,
    d_amp: float,
    noise: np.ndarray,
    y_bound: float,
    out: np.ndarray,
    ys: np.ndarray,
    us: np.ndarray,
) -> None:
    """Simulate rows ``i0..i1-1`` into ``out`` (and ``ys``, ``us`` when they have columns).

    The plant input ``v`` lives in a ring of ``M = max m + 2`` samples per row: ``v_k`` is
    written at ``k mod M`` before ``v_{k-m}`` and ``v_{k-m-1}`` are read. The controller is
    the discrete law of the module docstring (rows' matrices copied rows-innermost).
    """
    nb = i1 - i0
    nx = Phi.shape[1]
    nc = ad.shape[1]
    has_noise = noise.shape[1] > 0
    rec = ys.shape[1] > 0
    mmax = 0
    for q in range(nb):
        mmax = max(mmax, m_arr[pidx[i0 + q]])
    M = mmax + 2
    x = np.zeros((nx, nb))
    xn = np.zeros((nx, nb))
    buf = np.zeros((M, nb))
    yk = np.zeros(nb)
    vcur = np.zeros(nb)
    vold = np.zeros(nb)
    err = np.zeros((n_steps + 1, nb))
    uu = np.zeros((n_steps + 1, nb))
    ph = np.empty((nx, nx, nb))
    g0 = np.empty((nx, nb))
    g1 = np.empty((nx, nb))
    cc = np.empty((nx, nb))
    dpl = np.empty(nb)
    mm = np.empty(nb, np.int64)
    xc = np.zeros((nc, nb))
    xcn = np.zeros((nc, nb))
    ev = np.zeros(nb)
    ym = np.zeros(nb)
    uk = np.zeros(nb)
    ua = np.zeros(nb)
    last = np.full(nb, n_steps, np.int64)
    alive = np.ones(nb, np.bool_)
    t_div = np.full(nb, np.nan)
    for q in range(nb):
        p = pidx[i0 + q]
        mm[q] = m_arr[p]
        dpl[q] = D[p]
        for a in range(nx):
            g0[a, q] = G0[p, a]
            g1[a, q] = G1[p, a]
            cc[a, q] = C[p, a]
            for j in range(nx):
                ph[a, j, q] = Phi[p, a, j]
    ka, kb, kbu, kc, kd, kint, kinit, nz_a, nz_b, nz_bu, nz_c, nz_d, nz_int = law_block(
        ad, bd, bu, cd, dd, integ, init, i0, nb
    )
    n_alive = nb
    base = 0  # k mod M
    rd = 0.0  # reference rate: steps at t = 0, constant after
    for k in range(n_steps + 1):
        # ---- output y_k = C x_k + D v_{k-m-1}
        for q in range(nb):
            io = base - mm[q] - 1
            if io < 0:
                io += M
            yk[q] = dpl[q] * buf[io, q]
        for a in range(nx):
            for q in range(nb):
                yk[q] += cc[a, q] * x[a, q]
        for q in range(nb):
            y = yk[q]
            err[k, q] = y - r_amp
            if alive[q] and not (abs(y) <= y_bound):  # also catches NaN
                alive[q] = False
                n_alive -= 1
                t_div[q] = k * h
                last[q] = k - 1
                for a in range(nx):  # freeze the row at zero (no inf/NaN arithmetic)
                    x[a, q] = 0.0
                for j in range(M):
                    buf[j, q] = 0.0
                for a in range(nc):
                    xc[a, q] = 0.0
        if rec:
            for q in range(nb):
                if alive[q]:
                    ys[i0 + q, k] = yk[q]
        if k == n_steps or n_alive == 0:
            break
        # ---- digital law: v = [e, r, ṙ, y_meas], u = Cd x + Dd v, x+ = Ad x + Bd v + Bu u_a
        for q in range(nb):
            ym[q] = yk[q] + noise[i0 + q, k] if has_noise else yk[q]
            ev[q] = r_amp - ym[q]
        if k == 0:
            law_first(kinit, xc, ev, r_amp, rd, ym)
        law_step(
            ka, kb, kbu, kc, kd, kint, nz_a, nz_b, nz_bu, nz_c, nz_d, nz_int, xc, xcn, ev,
            r_amp, rd, ym, alive, u_min, u_max, uk, ua,
        )  # fmt: skip
        for q in range(nb):
            uu[k, q] = ua[q]
            buf[base, q] = ua[q] + d_amp
        xc, xcn = xcn, xc
        for q in range(nb):
            ic = base - mm[q]
            if ic < 0:
                ic += M
            io = ic - 1
            if io < 0:
                io += M
            vcur[q] = buf[ic, q]
            vold[q] = buf[io, q]
        # ---- x_{k+1} = Phi x_k + G0 v_{k-m} + G1 v_{k-m-1}
        for a in range(nx):
            for q in range(nb):
                xn[a, q] = g0[a, q] * vcur[q] + g1[a, q] * vold[q]
            for j in range(nx):
                for q in range(nb):
                    xn[a, q] += ph[a, j, q] * x[j, q]
        x, xn = xn, x
        base = base + 1 if base < M - 1 else 0
    series_metrics_k(err, uu, last, alive, t_div, i0, h, n_steps, r_amp, rec, out, us)


@kernel
def simulate_loop_k(
    Phi: np.ndarray,
    G0: np.ndarray,
    G1: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    m_arr: np.ndarray,
    pidx: np.ndarray,
    ad: np.ndarray,
    bd: np.ndarray,
    bu: np.ndarray,
    cd: np.ndarray,
    dd: np.ndarray,
    integ: np.ndarray,
    init: np.ndarray,
    u_min: float,
    u_max: float,
    h: float,
    n_steps: int,
    r_amp: float,
    d_amp: float,
    noise: np.ndarray,
    y_bound: float,
    out: np.ndarray,
    ys: np.ndarray,
    us: np.ndarray,
) -> None:
    """All rows, in blocks of :data:`BLOCK` rows, on one thread."""
    n = ad.shape[0]
    for i0 in range(0, n, BLOCK):
        _simulate_block(
            i0, min(n, i0 + BLOCK), Phi, G0, G1, C, D, m_arr, pidx, ad, bd, bu, cd, dd, integ,
            init, u_min, u_max, h, n_steps, r_amp, d_amp, noise, y_bound, out, ys, us,
        )  # fmt: skip


@parallel_kernel
def simulate_loop_parallel_k(
    Phi: np.ndarray,
    G0: np.ndarray,
    G1: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    m_arr: np.ndarray,
    pidx: np.ndarray,
    ad: np.ndarray,
    bd: np.ndarray,
    bu: np.ndarray,
    cd: np.ndarray,
    dd: np.ndarray,
    integ: np.ndarray,
    init: np.ndarray,
    u_min: float,
    u_max: float,
    h: float,
    n_steps: int,
    r_amp: float,
    d_amp: float,
    noise: np.ndarray,
    y_bound: float,
    out: np.ndarray,
    ys: np.ndarray,
    us: np.ndarray,
) -> None:
    """:func:`simulate_loop_k` with the blocks spread over the numba threads (same numbers)."""
    n = ad.shape[0]
    n_blocks = (n + BLOCK - 1) // BLOCK
    for blk in prange(n_blocks):
        i0 = blk * BLOCK
        _simulate_block(
            i0, min(n, i0 + BLOCK), Phi, G0, G1, C, D, m_arr, pidx, ad, bd, bu, cd, dd, integ,
            init, u_min, u_max, h, n_steps, r_amp, d_amp, noise, y_bound, out, ys, us,
        )  # fmt: skip


def resolve_loop_controller(
    gains: np.ndarray | None,
    controller: DiscreteController | None,
    config: LoopPIDConfig,
    horizon: float,
    caller: str,
) -> tuple[DiscreteController, int]:
    """The realisation a loop simulation runs and its number of control samples.

    ``gains (n, 4)`` (``kp, ki, kd, tf``) build the loop PI/PID's realisation
    (:func:`~pidgym.controllers.loop_pid.loop_pid_discrete_controller`); otherwise
    ``controller`` must be discretised at ``config.period`` (s). ``horizon`` (s) must cover at
    least one period. One-line errors name ``caller``'s argument.
    """
    h = float(config.period)
    if controller is None:
        if gains is None:
            raise ConfigError(f"{caller} needs gains (n, 4) or a DiscreteController")
        gains = np.ascontiguousarray(gains, dtype=float)
        if gains.ndim != 2 or gains.shape[1] != 4:
            raise ShapeError(f"gains must have shape (n, 4) (kp, ki, kd, tf), got {gains.shape}")
        controller = loop_pid_discrete_controller(gains, config)
    elif abs(controller.ts - h) > 1e-12 * h:
        raise ConfigError(
            f"the controller is discretised at {controller.ts} s; the loop runs at {h} s"
        )
    if not (np.isfinite(horizon) and horizon >= h):
        raise ConfigError(f"horizon must be >= the control period {h} s, got {horizon}")
    return controller, int(round(horizon / h))


@dataclass(frozen=True, eq=False)
class LoopSimResult:
    """Per-row results of :func:`simulate_loop`.

    Attributes
    ----------
    metrics : dict of str to ndarray, each shape (n,)
        Keys :data:`METRIC_NAMES` (``diverged`` as bool).
    t : ndarray, shape (N + 1,) or None
        Sample times, s (only with ``record=True``).
    y, u : ndarray, shape (n, N + 1) or None
        Output and applied input (``u[:, N]`` is NaN; NaN after a divergence).
    """

    metrics: dict[str, np.ndarray]
    t: np.ndarray | None = None
    y: np.ndarray | None = None
    u: np.ndarray | None = None


def simulate_loop(
    plants: dict[str, np.ndarray],
    gains: np.ndarray | None,
    config: LoopPIDConfig,
    horizon: float,
    *,
    setpoint: float = 0.0,
    load: float = 1.0,
    noise: np.ndarray | None = None,
    pidx: np.ndarray | None = None,
    y_bound: float = 1e6,
    record: bool = False,
    parallel: bool = False,
    controller: DiscreteController | None = None,
) -> LoopSimResult:
    """Simulate a population of loop controllers on stacked sampled plants.

    Parameters
    ----------
    plants : dict
        :func:`pidgym.analysis.lti.stack_discrete` arrays (``P`` plants of one ``nx``), sampled
        at ``config.period``.
    gains : ndarray, shape (n, 4), or None
        Parallel PI/PID gains kp, ki, kd, tf (:func:`pidgym.controllers.loop_pid.
        parallel_gains`), run as :func:`~pidgym.controllers.loop_pid.
        loop_pid_discrete_controller`; ``None`` with ``controller``.
    config : LoopPIDConfig
        Control period and actuator limits (and the PI/PID settings of ``gains``).
    horizon : float
        Simulated time, s (``N = round(horizon / period)`` samples after ``t = 0``).
    setpoint, load : float
        Step amplitudes at ``t = 0`` of the setpoint and of the plant-input load disturbance.
    noise : ndarray, shape (n, N + 1), optional
        Measurement noise added to the controller's ``y`` sample by sample.
    pidx : ndarray of int, shape (n,), optional
        Plant row of every controller (default: 0 for a single plant, else ``arange(n)``).
    y_bound : float
        Divergence bound on ``|y|``.
    record : bool
        Also return the time series.
    parallel : bool
        Spread the rows over the numba threads (identical results).
    controller : DiscreteController, optional
        The discrete realisations ``(n,)`` to run instead of ``gains`` (period
        ``config.period``).
    """
    h = float(config.period)
    controller, n_steps = resolve_loop_controller(
        gains, controller, config, horizon, "simulate_loop"
    )
    n = controller.n
    n_p = plants["Phi"].shape[0]
    if pidx is None:
        pidx = np.zeros(n, np.int64) if n_p == 1 else np.arange(n, dtype=np.int64)
    pidx = np.ascontiguousarray(pidx, dtype=np.int64)
    if pidx.shape != (n,) or pidx.min(initial=0) < 0 or pidx.max(initial=0) >= n_p:
        raise ShapeError(f"pidx must be (n,)={n} indices into {n_p} plants, got {pidx.shape}")
    if noise is None:
        noise_a = np.zeros((n, 0))
    else:
        noise_a = np.ascontiguousarray(noise, dtype=float)
        if noise_a.shape != (n, n_steps + 1):
            raise ShapeError(f"noise must have shape {(n, n_steps + 1)}, got {noise_a.shape}")
    out = np.empty((n, N_METRICS))
    ys = np.full((n, n_steps + 1) if record else (n, 0), np.nan)
    us = np.full((n, n_steps + 1) if record else (n, 0), np.nan)
    kern = simulate_loop_parallel_k if parallel else simulate_loop_k
    f64 = functools.partial(np.ascontiguousarray, dtype=np.float64)
    kern(
        f64(plants["Phi"]), f64(plants["G0"]), f64(plants["G1"]), f64(plants["C"]),
        f64(plants["D"]), np.ascontiguousarray(plants["m"], dtype=np.int64), pidx,
        f64(controller.ad), f64(controller.bd), f64(controller.bu), f64(controller.cd),
        f64(controller.dd), f64(controller.integrator), f64(controller.init_matrix),
        float(config.u_min), float(config.u_max), h, n_steps, float(setpoint), float(load),
        noise_a, float(y_bound), out, ys, us,
    )  # fmt: skip
    metrics = {name: out[:, j].copy() for j, name in enumerate(METRIC_NAMES)}
    metrics["diverged"] = metrics["diverged"] > 0.5
    if not record:
        return LoopSimResult(metrics)
    return LoopSimResult(metrics, np.arange(n_steps + 1) * h, ys, us)


def noise_matrix(seeds: Any, n_steps: int, std: float) -> np.ndarray:
    """Measurement noise ``(n, n_steps + 1)``, row ``i`` drawn from ``default_rng(seeds[i])``.

    Gaussian, standard deviation ``std`` (units of y).
    """
    seeds = np.asarray(seeds).reshape(-1)
    out = np.empty((seeds.size, n_steps + 1))
    for i, s in enumerate(seeds):
        out[i] = np.random.default_rng(int(s)).normal(0.0, std, n_steps + 1)
    return out


__all__ = ["LoopSimResult", "METRIC_NAMES", "noise_matrix", "simulate_loop", "is_compiled"]
