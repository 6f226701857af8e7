"""Compiled peak search of the loop figures ``|S|``, ``|T|``, ``|C S|``, ``|S − 1/2|``.

:func:`peaks_k` scans a shared log grid per controller row and refines the grid maximum by
golden-section search on ``log ω`` between its two grid neighbours, evaluating the plant from
its zeros, poles, gain and dead time (:func:`plant_at`) and the controller from
:func:`pidgym.controllers.loop_pid.controller_response_at`. Used by
:func:`pidgym.analysis.loop_analysis.analyze_loop` (definitions there).
"""

from __future__ import annotations

import numpy as np

from pidgym.controllers.loop_pid import controller_response_at
from pidgym.jit import kernel

GOLDEN = 0.5 * (np.sqrt(5.0) - 1.0)


@kernel
def plant_at(
    w: float, zz: np.ndarray, pp: np.ndarray, kk: float, delay: float, sampled: bool, h: float,
    m: int,
) -> complex:  # fmt: skip
    """Plant response at ω from its zeros ``zz``, poles ``pp``, gain ``kk`` and dead time."""
    if sampled:
        s = complex(np.cos(w * h), np.sin(w * h))
    else:
        s = complex(0.0, w)
    out = complex(kk, 0.0)
    for zi in zz:
        out = out * (s - zi)
    for pi in pp:
        out = out / (s - pi)
    if sampled:
        return out / s**m
    return out * complex(np.cos(w * delay), -np.sin(w * delay))


@kernel
def _figure_at(j: int, c: complex, lp: complex) -> float:
    """Figure ``j`` (0 |S|, 1 |T|, 2 |C S|, 3 |S - 1/2|) from ``C`` and ``L = C P``."""
    sv = 1.0 / (1.0 + lp)
    if j == 0:
        return abs(sv)
    if j == 1:
        return abs(lp * sv)
    if j == 2:
        return abs(c * sv)
    return abs(sv - 0.5)


@kernel
def peaks_k(
    G: np.ndarray,
    w: np.ndarray,
    Pg: np.ndarray,
    zz: np.ndarray,
    pp: np.ndarray,
    kk: float,
    delay: float,
    sampled: bool,
    h: float,
    m: int,
    output_filter: bool,
    want: np.ndarray,
    n_refine: int,
    vals: np.ndarray,
    wpk: np.ndarray,
) -> None:
    """Peaks of the figures ``want (4,)`` for every row of ``G (n, 4)`` into ``vals, wpk (n, 4)``.

    Grid maximum over ``w (m,)`` (plant response ``Pg (m,)`` on the grid), then golden-section
    search on ``log ω`` between the two grid neighbours (module docstring).
    """
    n = G.shape[0]
    ng = w.shape[0]
    best = np.empty(4)
    arg = np.empty(4, np.int64)
    for i in range(n):
        kp, ki, kd, tf = G[i, 0], G[i, 1], G[i, 2], G[i, 3]
        for j in range(4):
            best[j] = -np.inf
            arg[j] = -1
        for q in range(ng):
            c = controller_response_at(kp, ki, kd, tf, w[q], sampled, h, output_filter)
            lp = c * Pg[q]
            sv = 1.0 / (1.0 + lp)
            for j in range(4):
                if want[j]:
                    if j == 0:
                        f = abs(sv)
                    elif j == 1:
                        f = abs(lp * sv)
                    elif j == 2:
                        f = abs(c * sv)
                    else:
                        f = abs(sv - 0.5)
                    if f > best[j]:  # NaN never wins
                        best[j] = f
                        arg[j] = q
        for j in range(4):
            if not want[j] or arg[j] < 0:
                vals[i, j] = np.nan
                wpk[i, j] = np.nan
                continue
            q = arg[j]
            vals[i, j] = best[j]
            wpk[i, j] = w[q]
            if q == 0 or q == ng - 1 or n_refine <= 0:
                continue
            a = np.log(w[q - 1])
            b = np.log(w[q + 1])
            cu = b - GOLDEN * (b - a)
            du = a + GOLDEN * (b - a)
            wc = np.exp(cu)
            wd = np.exp(du)
            cc = controller_response_at(kp, ki, kd, tf, wc, sampled, h, output_filter)
            fc = _figure_at(j, cc, cc * plant_at(wc, zz, pp, kk, delay, sampled, h, m))
            cd = controller_response_at(kp, ki, kd, tf, wd, sampled, h, output_filter)
            fd = _figure_at(j, cd, cd * plant_at(wd, zz, pp, kk, delay, sampled, h, m))
            for _ in range(n_refine):
                if fc > fd:
                    b = du
                    du = cu
                    fd = fc
                    cu = b - GOLDEN * (b - a)
                    wn = np.exp(cu)
                    cn = controller_response_at(kp, ki, kd, tf, wn, sampled, h, output_filter)
                    fc = _figure_at(j, cn, cn * plant_at(wn, zz, pp, kk, delay, sampled, h, m))
                else:
                    a = cu
                    cu = du
                    fc = fd
                    du = a + GOLDEN * (b - a)
                    wn = np.exp(du)
                    cn = controller_response_at(kp, ki, kd, tf, wn, sampled, h, output_filter)
                    fd = _figure_at(j, cn, cn * plant_at(wn, zz, pp, kk, delay, sampled, h, m))
            if fc > vals[i, j]:
                vals[i, j] = fc
                wpk[i, j] = np.exp(cu)
            if fd > vals[i, j]:
                vals[i, j] = fd
                wpk[i, j] = np.exp(du)
