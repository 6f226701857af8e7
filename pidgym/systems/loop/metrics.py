"""Per-row metrics of sampled loop responses (definitions in
:mod:`pidgym.systems.loop.simulate`)."""

from __future__ import annotations

import math

import numpy as np

from pidgym.jit import kernel

M_IAE, M_ISE, M_ITAE, M_PEAK_U, M_RMS_U, M_TV_U, M_OVERSHOOT, M_SETTLING, M_DIV, M_TDIV = range(10)
N_METRICS = 10
METRIC_NAMES = (
    "iae",
    "ise",
    "itae",
    "peak_u",
    "rms_u",
    "tv_u",
    "overshoot_pct",
    "settling_time_s",
    "diverged",
    "t_div",
)


@kernel
def series_metrics_k(
    err: np.ndarray,
    uu: np.ndarray,
    last: np.ndarray,
    alive: np.ndarray,
    t_div: np.ndarray,
    i0: int,
    h: float,
    n_steps: int,
    r_amp: float,
    rec: bool,
    out: np.ndarray,
    us: np.ndarray,
) -> None:
    """Metrics (module docstring) of rows ``i0..`` from ``err (N + 1, nb)`` and ``uu (N + 1, nb)``.

    ``last[q]`` is the last valid sample of block row ``q``; ``alive``/``t_div`` its divergence.
    """
    nb = err.shape[1]
    for q in range(nb):
        i = i0 + q
        n_ok = last[q] + 1
        iae = 0.0
        ise = 0.0
        itae = 0.0
        emax = -math.inf
        ymax = 0.0
        for k in range(n_ok):
            w = 0.5 if (k == 0 or k == n_ok - 1) else 1.0
            ek = err[k, q]
            ae = abs(ek)
            iae += w * ae
            ise += w * ae * ae
            itae += w * k * h * ae
            if ek > emax:
                emax = ek
            ay = abs(ek + r_amp)
            if ay > ymax:
                ymax = ay
        n_u = min(n_ok, n_steps)
        peak_u = 0.0
        su2 = 0.0
        tv = 0.0
        u_prev = 0.0
        for k in range(n_u):
            u = uu[k, q]
            if abs(u) > peak_u:
                peak_u = abs(u)
            su2 += u * u
            tv += abs(u - u_prev)
            u_prev = u
            if rec:
                us[i, k] = u
        out[i, M_IAE] = iae * h
        out[i, M_ISE] = ise * h
        out[i, M_ITAE] = itae * h
        out[i, M_PEAK_U] = peak_u
        out[i, M_RMS_U] = math.sqrt(su2 / n_u) if n_u > 0 else math.nan
        out[i, M_TV_U] = tv
        out[i, M_OVERSHOOT] = 100.0 * max(0.0, emax / r_amp) if r_amp > 0.0 else math.nan
        band = 0.02 * (abs(r_amp) if r_amp != 0.0 else ymax)
        j = -1
        for k in range(n_ok - 1, -1, -1):
            if abs(err[k, q]) > band:
                j = k
                break
        diverged = not alive[q]
        out[i, M_SETTLING] = math.nan if (diverged or j == n_steps) else (j + 1) * h
        out[i, M_DIV] = 1.0 if diverged else 0.0
        out[i, M_TDIV] = t_div[q]
