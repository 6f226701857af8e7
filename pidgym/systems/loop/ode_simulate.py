"""Batched closed loop of a user nonlinear plant (:mod:`pidgym.systems.loop.ode_plant`) under a
loop PI/PID.

Loop test around the operating point of ``u0``
(:func:`pidgym.systems.loop.ode_plant.operating_point`): the controller sees the deviation
``y − y_op`` (plus noise), its output is added to ``u0``, and the load step enters at the plant
input as for LTI plants; the metrics (:mod:`pidgym.systems.loop.simulate`, same definitions) use the
deviation. With actuator limits the applied input is ``u0 + clip(u_pid)``: the limits are on the
deviation.

Integration: the input is held over each control period (zero-order hold) and ``substeps``
classical RK4 steps advance the batch ``x (n, nx)`` with the user's batched ``f``. The loop
runs compiled when ``numba.njit`` accepts the user's ``f`` and ``h`` (numba's first-class
function arguments), and as plain numpy otherwise (``backend="numpy"`` forces it; both give
the same numbers). A row whose ``|y − y_op|`` exceeds ``y_bound`` or turns non-finite is
stopped and frozen at the operating point.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from pidgym.controllers.loop_pid import LoopPIDConfig
from pidgym.controllers.structure_base import DiscreteController
from pidgym.errors import ConfigError, ShapeError
from pidgym.jit import is_compiled
from pidgym.systems.loop.discrete_law import law_block, law_first, law_step
from pidgym.systems.loop.metrics import METRIC_NAMES, N_METRICS, series_metrics_k
from pidgym.systems.loop.ode_plant import ODEPlant, operating_point
from pidgym.systems.loop.simulate import LoopSimResult, resolve_loop_controller


def _ode_loop(
    f: Any,
    hfun: Any,
    p: np.ndarray,
    x_op: np.ndarray,
    y_op: float,
    u0: float,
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
    substeps: int,
    r_amp: float,
    d_amp: float,
    noise: np.ndarray,
    y_bound: float,
    out: np.ndarray,
    ys: np.ndarray,
    us: np.ndarray,
) -> None:
    """The loop of the module docstring for all rows (numpy or numba-compiled by the caller)."""
    n = ad.shape[0]
    nx = x_op.shape[0]
    nc = ad.shape[1]
    has_noise = noise.shape[1] > 0
    rec = ys.shape[1] > 0
    x = np.empty((n, nx))
    for i in range(n):
        for a in range(nx):
            x[i, a] = x_op[a]
    ka, kb, kbu, kc, kd, kint, kinit, nz_a, nz_b, nz_bu, nz_c, nz_d, nz_int = law_block(
        ad, bd, bu, cd, dd, integ, init, 0, n
    )
    xc = np.zeros((nc, n))
    xcn = np.zeros((nc, n))
    ev = np.zeros(n)
    ym = np.zeros(n)
    uk = np.zeros(n)
    ua = np.zeros(n)
    rd = 0.0
    err = np.zeros((n_steps + 1, n))
    uu = np.zeros((n_steps + 1, n))
    v = np.empty(n)
    last = np.full(n, n_steps, np.int64)
    alive = np.ones(n, np.bool_)
    t_div = np.full(n, np.nan)
    dt = h / substeps
    for k in range(n_steps + 1):
        y = hfun(x, p)
        for i in range(n):
            yd = y[i] - y_op
            err[k, i] = yd - r_amp if alive[i] else 0.0
            if alive[i] and not (abs(yd) <= y_bound):
                alive[i] = False
                t_div[i] = k * h
                last[i] = k - 1
            if not alive[i]:
                for a in range(nx):
                    x[i, a] = x_op[a]
                for a in range(nc):
                    xc[a, i] = 0.0
            elif rec:
                ys[i, k] = yd
        if k == n_steps:
            break
        for i in range(n):
            ym[i] = y[i] - y_op + noise[i, k] if has_noise else y[i] - y_op
            ev[i] = r_amp - ym[i]
        if k == 0:
            law_first(kinit, xc, ev, r_amp, rd, ym)
        law_step(
            ka, kb, kbu, kc, kd, kint, nz_a, nz_b, nz_bu, nz_c, nz_d, nz_int, xc, xcn, ev,
            r_amp, rd, ym, alive, u_min, u_max, uk, ua,
        )  # fmt: skip
        xc, xcn = xcn, xc
        for i in range(n):
            ui = ua[i] if alive[i] else 0.0
            uu[k, i] = ui
            v[i] = u0 + ui + (d_amp if alive[i] else 0.0)
        t = k * h
        for _ in range(substeps):
            k1 = f(t, x, v, p)
            k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1, v, p)
            k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2, v, p)
            k4 = f(t + dt, x + dt * k3, v, p)
            x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            t += dt
    series_metrics_k(err, uu, last, alive, t_div, 0, h, n_steps, r_amp, rec, out, us)


_COMPILED: dict[str, Any] = {}


def _compiled_loop() -> Any:
    if "loop" not in _COMPILED:
        import numba

        _COMPILED["loop"] = numba.njit(_ode_loop)
    return _COMPILED["loop"]


def simulate_ode_loop(
    plant: ODEPlant,
    gains: np.ndarray | None,
    config: LoopPIDConfig,
    horizon: float,
    *,
    u0: float | None = None,
    setpoint: float = 0.0,
    load: float = 1.0,
    noise: np.ndarray | None = None,
    substeps: int = 4,
    y_bound: float = 1e6,
    record: bool = False,
    backend: str = "auto",
    controller: DiscreteController | None = None,
) -> LoopSimResult:
    """Simulate a population of loop controllers ``gains (n, 4)`` on a nonlinear plant.

    Parameters as :func:`pidgym.systems.loop.simulate.simulate_loop`; ``u0`` sets the operating
    point, ``substeps`` the RK4 steps per control period, ``backend`` is ``"auto"`` (numba when it
    compiles the user's functions, else numpy), ``"numba"`` or ``"numpy"``;
    :func:`last_backend` tells which one ran. ``controller`` (a structure's realisation at
    ``config.period``) replaces the PI/PID ``gains``, as in ``simulate_loop``; the law is
    :mod:`pidgym.systems.loop.discrete_law`.
    """
    if backend not in ("auto", "numba", "numpy"):
        raise ConfigError(f"backend must be 'auto', 'numba' or 'numpy', got {backend!r}")
    if not (isinstance(substeps, int | np.integer) and substeps >= 1):
        raise ConfigError(f"substeps must be an integer >= 1, got {substeps!r}")
    h = float(config.period)
    controller, n_steps = resolve_loop_controller(
        gains, controller, config, horizon, "simulate_ode_loop"
    )
    n = controller.n
    noise_a = np.zeros((n, 0)) if noise is None else np.ascontiguousarray(noise, dtype=float)
    if noise is not None and noise_a.shape != (n, n_steps + 1):
        raise ShapeError(f"noise must have shape {(n, n_steps + 1)}, got {noise_a.shape}")
    u0 = plant.u0 if u0 is None else float(u0)
    x_op, y_op = operating_point(plant, u0)
    f64 = functools.partial(np.ascontiguousarray, dtype=np.float64)
    c = controller
    law = tuple(f64(a) for a in (c.ad, c.bd, c.bu, c.cd, c.dd, c.integrator, c.init_matrix))
    out = np.empty((n, N_METRICS))
    ys = np.full((n, n_steps + 1) if record else (n, 0), np.nan)
    us = np.full((n, n_steps + 1) if record else (n, 0), np.nan)
    args = (plant.p, x_op, y_op, float(u0), *law, float(config.u_min), float(config.u_max), h,
            n_steps, int(substeps), float(setpoint), float(load), noise_a, float(y_bound), out,
            ys, us)  # fmt: skip
    ran = "numpy"
    if backend != "numpy" and is_compiled():
        try:
            import numba

            fj = plant.f if hasattr(plant.f, "py_func") else numba.njit(plant.f)
            hj = plant.h if hasattr(plant.h, "py_func") else numba.njit(plant.h)
            _compiled_loop()(fj, hj, *args)
            ran = "numba"
        except Exception as exc:  # numba rejected the user's functions
            if backend == "numba":
                raise ConfigError(f"numba cannot compile the plant's f/h: {exc}") from None
    if ran == "numpy":
        _ode_loop(plant.f, plant.h, *args)
    _LAST["backend"] = ran
    metrics = {name: out[:, j].copy() for j, name in enumerate(METRIC_NAMES)}
    metrics["diverged"] = metrics["diverged"] > 0.5
    if not record:
        return LoopSimResult(metrics)
    return LoopSimResult(metrics, np.arange(n_steps + 1) * h, ys, us)


_LAST: dict[str, str] = {"backend": ""}


def last_backend() -> str:
    """``"numba"`` or ``"numpy"``: the path the last :func:`simulate_ode_loop` call ran."""
    return _LAST["backend"]
