"""The work array of an exoskeleton row block: its layout and the data movement on it.

A block of at most :data:`BLK` rows keeps every variable in one flat work array ``W``,
variable ``m`` of row ``r`` at ``W[m * BLK + r]`` (docs/performance.md, "Round 2: exoskeleton
row blocks"). This module holds the layout (state sizes, auxiliaries, the row offsets ``OX``
... ``OBAD`` and the width ``NW``), :func:`_load_block` (batch rows into ``W``), the RK4
arithmetic on ``W`` that involves no physics (:func:`_copy_rows`, :func:`_stage_block`,
:func:`_update_block`) and :func:`block_size`, the rows per block for a thread count. The
closed-loop derivative on ``W`` is in :mod:`pidgym.systems.exo.block_rhs`, the time loop in
:mod:`pidgym.systems.exo.block`.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel
from pidgym.systems.exo.pid import CV_SIZE
from pidgym.systems.exo.robot import PV_SIZE

N_STATE = 14
N_ODE = 10  # states the ODE moves; 10..13 (digital controller) change only at its samples
N_AUX = 6  # flowing current (2), interaction torque (2), q_H (2)
AUX_I = N_STATE
AUX_T = N_STATE + 2
AUX_QH = N_STATE + 4
N_K = N_STATE + N_AUX
N_ACC = 8  # sum e^2 (2), sum |e| (2), max |e| (2), max |i| (2)
REC_COLS = 6  # q_M (2), q_H (2), i (2)
N_HUM = 8  # q_H (2), qd_H (2), sin qh1, cos qh1, sin(qh1+qh2), cos(qh1+qh2)

BLK = 16
"""Largest block (rows). A block's variables live in one flat work array ``W`` of
``NW * BLK`` floats, variable ``m`` of row ``r`` at ``W[m * BLK + r]``: one allocation and
compile-time offsets, so LLVM proves that the stores of a row loop never overlap its loads
(distances are multiples of ``BLK``) and vectorises without run-time alias checks."""
# rows of W
OX = 0  # state (14)
OXT = OX + N_STATE  # RK4 stage state (14)
OK1 = OXT + N_STATE  # stage derivatives and auxiliaries (20 each)
OK2 = OK1 + N_K
OK3 = OK2 + N_K
OK4 = OK3 + N_K
OHA = OK4 + N_K  # human at t + dt/2, t + dt, (k + 1) dt (8 each)
OHB = OHA + N_HUM
OHC = OHB + N_HUM
OG = OHC + N_HUM  # gains (6)
OP = OG + 6  # plant row (PV_SIZE)
OC = OP + PV_SIZE  # controller row (CV_SIZE)
OA = OC + CV_SIZE  # accumulators (8)
OLIVE = OA + N_ACC  # 1.0: row alive
OBAD = OLIVE + 1  # 1.0: row diverges at this sample
NW = OBAD + 1


@inline_kernel
def _copy_rows(nb: int, W: np.ndarray, src: int, dst: int, n: int) -> None:
    """Rows ``dst .. dst + n`` of ``W`` = rows ``src .. src + n`` (first ``nb`` columns)."""
    for m in range(n):
        for r in range(nb):
            W[(dst + m) * BLK + r] = W[(src + m) * BLK + r]


@inline_kernel
def _stage_block(nb: int, W: np.ndarray, ok: int, h: float) -> None:
    """Stage state ``XT = X + h K`` (rows ``OXT``) on the ODE states, held states copied."""
    for m in range(N_ODE):
        for r in range(nb):
            W[(OXT + m) * BLK + r] = W[(OX + m) * BLK + r] + h * W[(ok + m) * BLK + r]
    for m in range(N_ODE, N_STATE):
        for r in range(nb):
            W[(OXT + m) * BLK + r] = W[(OX + m) * BLK + r]


@inline_kernel
def _update_block(nb: int, W: np.ndarray, h6: float) -> None:
    """RK4 update ``X += h/6 (K1 + 2 K2 + 2 K3 + K4)`` on the ODE states."""
    for m in range(N_ODE):
        for r in range(nb):
            W[(OX + m) * BLK + r] = W[(OX + m) * BLK + r] + h6 * (
                W[(OK1 + m) * BLK + r]
                + 2.0 * W[(OK2 + m) * BLK + r]
                + 2.0 * W[(OK3 + m) * BLK + r]
                + W[(OK4 + m) * BLK + r]
            )


@kernel
def _load_block(r0, nb, xs, gains, pv, cv, acc, stop, W):  # fmt: skip
    """Rows ``r0 .. r0 + nb - 1`` of the batch arrays into the block's work array ``W``."""
    for r in range(nb):
        b = r0 + r
        for m in range(N_STATE):
            W[(OX + m) * BLK + r] = xs[b, m]
        for m in range(6):
            W[(OG + m) * BLK + r] = gains[b, m]
        for m in range(PV_SIZE):
            W[(OP + m) * BLK + r] = pv[b, m]
        for m in range(CV_SIZE):
            W[(OC + m) * BLK + r] = cv[b, m]
        for m in range(N_ACC):
            W[(OA + m) * BLK + r] = acc[b, m]
        W[OLIVE * BLK + r] = 1.0 if stop[b] < 0 else 0.0


def block_size(n_rows: int, n_threads: int) -> int:
    """Rows per block for ``n_rows`` rows on ``n_threads`` threads: enough blocks for every
    thread, a multiple of 4 (one AVX2 register of float64) between 4 and ``BLK`` rows."""
    per = -(-max(n_rows, 1) // max(n_threads, 1))
    return int(min(BLK, max(4, -(-per // 4) * 4)))
