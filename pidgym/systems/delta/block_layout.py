"""The work array of a Delta row block: its layout.

A block of at most :data:`BLK` rows keeps every variable in one flat work array ``W``,
variable ``m`` of row ``r`` at ``W[m * BLK + r]`` (docs/performance.md, "Round 2b"). This
module holds the block size, the row offsets ``OQ`` ... ``OOUT`` and the width ``NW``; the
RK4 step on ``W`` is in :mod:`pidgym.systems.delta.block_rk4`, the control sample in
:mod:`pidgym.systems.delta.block_control`, the time loop in :mod:`pidgym.systems.delta.block`.
"""

from __future__ import annotations

import math

BLOCK_ROWS = 8
"""Rows per block (largest ``block``): one AVX-512 vector of float64 (two AVX2 vectors)."""
BLK = BLOCK_ROWS
"""Stride of the block work array ``W``: variable ``m`` of row ``r`` is ``W[m * BLK + r]``.
One flat allocation and compile-time offsets let LLVM prove that a row loop's stores never
overlap its loads (distances are multiples of ``BLK``), so it vectorises the loop without
run-time alias checks (separate or 2-D arrays left these loops scalar)."""

_RAD2DEG = 180.0 / math.pi
_NAN = math.nan
N_COEF = 7  # d, L1, L2, I_bti, m_p, m_pg g, k_arm (plants.delta_dynamics._dyn_coefficients)

# rows of W (each BLK floats)
OQ = 0  # state θ (3) rad, θ̇ (3) rad/s
OS = OQ + 6  # saturated motor torque (3) N·m
OAM = OS + 3  # disturbance amplitudes (3) N·m
OK = OAM + 3  # RK4 scratch: stage accelerations a1..a3 (9), stage velocities x2..x4 (9)
OPP = OK + 18  # plant coefficients (N_COEF)
OPM = OPP + N_COEF  # CTC model coefficients (N_COEF)
OLIM = OPM + N_COEF  # torque limit N·m
OFF = OLIM + 1  # feed-forward switch
ONA = OFF + 1  # noise half-width rad
ON = ONA + 1  # this sample's noise (3) rad
OCF = ON + 3  # PID coefficients, joint j coefficient c at OCF + 7 j + c
OST = OCF + 21  # PID state, joint j: e_f at OST + 2 j, I at OST + 2 j + 1
OFZ = OST + 6  # anti-windup freeze flags (3)
OPT = OFZ + 3  # delayed torque (3)
OAL = OPT + 3  # 1.0: row alive
ODV = OAL + 1  # divergence sample (float), -1 if none
OA = ODV + 1  # metric sums/maxima (24), see _accumulate
ONF = OA + 24  # NaN flags of the maxima (9)
OIN = ONF + 9  # forward-dynamics input: θ (3), θ̇ (3), net torque (3)
OOUT = OIN + 9  # forward-dynamics output θ̈ (3)
NW = OOUT + 3
