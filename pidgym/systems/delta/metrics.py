"""Tracking metrics of a batch of Delta runs in one compiled pass.

:data:`METRIC_NAMES` fixes the order of the eight metrics (RMS/max joint and Cartesian error,
IAE, ISE, peak/RMS torque); :func:`tracking_metrics_k` computes them from the time series of a
:class:`pidgym.systems.delta.run.DeltaRun` over the samples before divergence (one thread),
:func:`tracking_metrics_parallel_k` is the multi-threaded twin. The row-block kernel of
:mod:`pidgym.systems.delta.block` accumulates the same metrics inside its time loop.
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.jit import kernel, parallel_kernel, prange
from pidgym.systems.delta.kinematics import _fk_row

METRIC_NAMES = (
    "rms_joint_deg",
    "max_joint_deg",
    "rms_cartesian_mm",
    "max_cartesian_mm",
    "iae_joint_deg_s",
    "ise_joint_deg2_s",
    "peak_torque_nm",
    "rms_torque_nm",
)
"""Order of the metrics computed by :func:`tracking_metrics_k` (axis 1 of its output)."""

_RAD2DEG = 180.0 / math.pi


@kernel
def _metrics_row(b, theta_log, tau_log, ref_q, ref_X, pv_plant, n, dt, out):
    """Metrics of row ``b`` over its first ``n`` samples into ``out[b] (8, 3)``."""
    acc = np.zeros((8, 3))
    nan_seen = np.zeros((3, 3))  # joint / Cartesian / torque maxima hit a NaN
    for k in range(n):
        q0 = theta_log[b, k, 0]
        q1 = theta_log[b, k, 1]
        q2 = theta_log[b, k, 2]
        x, y, z = _fk_row(pv_plant, b, q0, q1, q2)
        for j in range(3):
            qj = q0 if j == 0 else (q1 if j == 1 else q2)
            xj = x if j == 0 else (y if j == 1 else z)
            ej = _RAD2DEG * (ref_q[k, j] - qj)
            ec = 1e3 * (ref_X[k, j] - xj)
            tj = tau_log[b, k, j]
            acc[0, j] += ej * ej
            acc[2, j] += ec * ec
            acc[4, j] += abs(ej)
            acc[7, j] += tj * tj
            if abs(ej) > acc[1, j]:
                acc[1, j] = abs(ej)
            elif not abs(ej) <= acc[1, j]:
                nan_seen[0, j] = 1.0
            if abs(ec) > acc[3, j]:
                acc[3, j] = abs(ec)
            elif not abs(ec) <= acc[3, j]:
                nan_seen[1, j] = 1.0
            if abs(tj) > acc[6, j]:
                acc[6, j] = abs(tj)
            elif not abs(tj) <= acc[6, j]:
                nan_seen[2, j] = 1.0
    for j in range(3):
        out[b, 0, j] = math.sqrt(acc[0, j] / n)
        out[b, 1, j] = math.nan if nan_seen[0, j] > 0.0 else acc[1, j]
        out[b, 2, j] = math.sqrt(acc[2, j] / n)
        out[b, 3, j] = math.nan if nan_seen[1, j] > 0.0 else acc[3, j]
        out[b, 4, j] = acc[4, j] * dt
        out[b, 5, j] = acc[0, j] * dt
        out[b, 6, j] = math.nan if nan_seen[2, j] > 0.0 else acc[6, j]
        out[b, 7, j] = math.sqrt(acc[7, j] / n)


@kernel
def tracking_metrics_k(theta_log, tau_log, ref_q, ref_X, pv_plant, div_step, dt):
    """Tracking metrics of a batch of runs in one pass, ``(B, 8, 3)`` (order :data:`METRIC_NAMES`).

    Per row over the samples before divergence: RMS and max of the joint error
    ``θd − θ`` (deg), of the Cartesian error ``Xd − FK(θ)`` (mm, FK with the row's plant
    ``pv_plant``), IAE (deg·s) and ISE (deg²·s) of the joint error (rectangle rule, ``dt`` s),
    peak and RMS torque (N·m). Same definitions as :mod:`pidgym.metrics.tracking` with the
    samples before ``div_step`` as the valid ones (all samples when ``div_step = -1``); NaN
    for a row without valid samples. One thread;
    :func:`tracking_metrics_parallel_k` is the multi-threaded twin.
    """
    nb = theta_log.shape[0]
    out = np.empty((nb, 8, 3))
    for b in range(nb):
        _metrics_or_nan_row(b, theta_log, tau_log, ref_q, ref_X, pv_plant, div_step, dt, out)
    return out


@parallel_kernel
def tracking_metrics_parallel_k(theta_log, tau_log, ref_q, ref_X, pv_plant, div_step, dt):
    """:func:`tracking_metrics_k` with the rows spread over the numba threads."""
    nb = theta_log.shape[0]
    out = np.empty((nb, 8, 3))
    for b in prange(nb):
        _metrics_or_nan_row(b, theta_log, tau_log, ref_q, ref_X, pv_plant, div_step, dt, out)
    return out


@kernel
def _metrics_or_nan_row(b, theta_log, tau_log, ref_q, ref_X, pv_plant, div_step, dt, out):
    n = theta_log.shape[1] if div_step[b] < 0 else div_step[b]
    if n <= 0:
        for i in range(8):
            for j in range(3):
                out[b, i, j] = np.nan
    else:
        _metrics_row(b, theta_log, tau_log, ref_q, ref_X, pv_plant, n, dt, out)
