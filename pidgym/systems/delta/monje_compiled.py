"""The compiled path of ``monje_evaluate`` (``engine="kernel"``, the default).

``_kernel_tables`` turns a :class:`~pidgym.systems.delta.monje_spec.MonjeSpec` into the
read-only grid, zoom offsets, flat-band nodes/weights and settings the compiled block takes
(memoised per spec); ``_evaluate_kernel`` calls the block
(:func:`pidgym.systems.delta.monje_kernel.monje_block_k`) and unpacks its output columns into a
:class:`~pidgym.systems.delta.monje_spec.MonjeResult`.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from pidgym.systems.delta.monje_spec import MonjeResult, MonjeSpec


@functools.lru_cache(maxsize=16)
def _kernel_tables(spec: MonjeSpec) -> tuple:
    """The grid, zoom offsets, flat-band nodes/weights and settings of ``spec`` (read-only)."""
    u = np.linspace(math.log(spec.omega_min), math.log(spec.omega_max), spec.n_grid)
    w = np.exp(u)
    j_t = int(np.argmax(w >= spec.omega_t))
    j_s = int(np.flatnonzero(w <= spec.omega_s)[-1])
    off = np.linspace(-1.0, 1.0, 11)
    half = 0.5 * spec.flat_band_decades * math.log(10.0)
    x = np.linspace(-half, half, spec.n_flat)
    wts = np.ones(spec.n_flat)
    wts[1:-1:2] = 4.0
    wts[2:-1:2] = 2.0
    scale = 1.0 if spec.measure == "linear" else 1.0 / math.log(10.0)
    wts = scale * ((x[1] - x[0]) / 3.0) * wts
    ref = math.radians(spec.phase_margin_deg) if spec.flat_reference == "spec" else math.nan
    settings = np.array(
        [
            spec.omega_min,
            spec.omega_max,
            math.log(spec.omega_t),
            math.log(spec.omega_s),
            spec.omega_t,
            spec.omega_s,
            ref,
            1.0 if spec.measure == "linear" else 0.0,
            spec.phase_margin_deg,
            spec.crossover_band[0],
            spec.crossover_band[1],
            spec.mt_db,
            spec.ms_db,
        ]
    )
    out = (u, w, j_t, j_s, off, x, np.exp(x), wts, settings)
    for a in out:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)
    return out


def _evaluate_kernel(kp1, ti1, td1, tf1, spec: MonjeSpec) -> MonjeResult:
    """The compiled block (:func:`pidgym.systems.delta.monje_kernel.monje_block_k`)."""
    from pidgym.systems.delta.monje_kernel import monje_block_k

    o = monje_block_k(kp1, 1.0 / ti1, td1, tf1, *_kernel_tables(spec))
    return MonjeResult(
        phase_margin_deg=o[:, 0],
        crossover_rad_s=o[:, 1],
        n_crossings=o[:, 2].astype(np.int64),
        crossover_found=o[:, 17] != 0.0,
        flat_phase_j=o[:, 3],
        max_t_db=o[:, 4],
        max_s_db=o[:, 5],
        t_at_omega_t_db=o[:, 6],
        s_at_omega_s_db=o[:, 7],
        gain_margin_db=o[:, 8],
        phase_crossover_rad_s=o[:, 9],
        gain_margin_upper_db=o[:, 10],
        gain_margin_lower_db=o[:, 11],
        peak_s_db=o[:, 12],
        peak_s_rad_s=o[:, 13],
        peak_t_db=o[:, 14],
        peak_t_rad_s=o[:, 15],
        delay_margin_s=o[:, 16],
        stable=o[:, 18] != 0.0,
        violations=o[:, 19:25],
    )
