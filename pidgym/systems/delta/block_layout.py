"""The work array of a Delta row block: its layout.

A block of at most :data:`BLK` rows keeps every variable in one flat work array ``W``,
variable ``m`` of row ``r`` at ``W[m * BLK + r]`` (docs/performance.md, "Round 2b"). This
module holds the block size, the row offsets fixed at compile time (the plant part ``OQ`` ...
``OOUT``, then the controller's inputs ``v``, the commands ``u_cmd`` the laws are fed and
their outputs ``u``, :data:`OV`, :data:`OU`; width :data:`NW_FIXED`) and :func:`law_rows`,
the offsets of the part that follows, which depend on the number of controller states
``nx``: the three joints' packed linear laws (:mod:`pidgym.sim.linear_law`), their states and
one scratch row per state. The rows that the vectorised row loops of the control sample
touch are all at constant offsets, so LLVM proves that their stores and loads do not overlap
without run-time checks.

The RK4 step on ``W`` is in :mod:`pidgym.systems.delta.block_rk4`, the control sample in
:mod:`pidgym.systems.delta.block_control`, the time loop in :mod:`pidgym.systems.delta.block`.
"""

from __future__ import annotations

import math

from pidgym.jit import inline_kernel
from pidgym.sim.linear_law import LANES, N_INPUTS

BLOCK_ROWS = LANES
"""Rows per block (8, the linear law's lanes): one AVX-512 vector of float64 (two AVX2)."""
BLK = BLOCK_ROWS
"""Stride of the block work array ``W``: variable ``m`` of row ``r`` is ``W[m * BLK + r]``.
One flat allocation and compile-time offsets let LLVM prove that a row loop's stores never
overlap its loads (distances are multiples of ``BLK``), so it vectorises the loop without
run-time alias checks (separate or 2-D arrays left these loops scalar)."""

RAD2DEG = 180.0 / math.pi
NAN = math.nan
N_COEF = 7  # d, L1, L2, I_bti, m_p, m_pg g, k_arm (dynamics._dyn_coefficients)
N_JOINTS = 3

# rows of W (each BLK floats): the plant part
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
OFZ = ON + 3  # anti-windup freeze flags used at this sample (3)
OFZN = OFZ + 3  # freeze flags for the next sample (3)
OPT = OFZN + 3  # delayed torque (3)
OAL = OPT + 3  # 1.0: row alive
ODV = OAL + 1  # divergence sample (float), -1 if none
OA = ODV + 1  # metric sums/maxima (24), see block_control._accumulate
ONF = OA + 24  # NaN flags of the maxima (9)
OIN = ONF + 9  # forward-dynamics input: θ (3), θ̇ (3), net torque (3)
OOUT = OIN + 9  # forward-dynamics output θ̈ (3)
NW_PLANT = OOUT + 3
"""Rows of the plant part."""

# the controller's inputs and outputs, at rows fixed whatever the laws' size
N_SOURCES = N_INPUTS + 1
"""Input rows of a joint's law: ``v = [e, r, ṙ, y]`` then the command ``u_cmd`` it is fed."""
OV = NW_PLANT  # joint j's law inputs v (4) and command u_cmd at OV + N_SOURCES j
OW = OV + N_INPUTS  # joint j's command u_cmd at OW + N_SOURCES j
OU = OV + N_JOINTS * N_SOURCES  # the laws' outputs u (3)
NW_FIXED = OU + N_JOINTS
"""Rows at compile-time offsets; the laws' coefficients and states follow (:func:`law_rows`)."""


@inline_kernel
def law_rows(nx, width):
    """Row offsets of the laws' part for laws of ``nx`` states and ``width`` packed numbers
    (:class:`pidgym.sim.linear_law.LawLayout`): ``(coef, x, nx, scratch, nw)``.

    Joint ``j``'s packed law is at ``coef + j width``, its ``nx`` states at ``x + j nx``
    (the third entry is the rows between joints' states); ``scratch`` holds ``nx`` rows;
    ``nw`` is the width of ``W`` in rows. Its inputs and output are at the fixed rows
    :data:`OV` and :data:`OU`."""
    coef = NW_FIXED
    x = coef + N_JOINTS * width
    scratch = x + N_JOINTS * nx
    return coef, x, nx, scratch, scratch + nx
