"""Compiled evaluation of packed human motions and the packed layout it reads.

A motion packed by :func:`pidgym.systems.exo.human_pack.pack_motions` is one float64 row
``tp (TP_SIZE,)`` — kind (``KIND_*``), start, amplitude, frequency, phase and the index of its
table, at the offsets ``TP_*`` — plus, for minimum-jerk chains, a segment table (``SEG_COLS``
columns) and, for sampled trajectories, a knot table (``SMP_COLS`` columns).
:func:`human_motion_kernel` (and its row :func:`_human_row`, which the exoskeleton block
kernels inline) evaluates ``q_H, qd_H, qdd_H`` from them inside the integration loop.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import kernel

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
