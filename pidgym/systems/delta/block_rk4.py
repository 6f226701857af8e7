"""RK4 sub-step of a Delta row block, with one compiled forward-dynamics loop.

:func:`rk4_block` advances every row of a block's work array ``W``
(:mod:`pidgym.systems.delta.block_layout`) by one RK4 step with the torque held, the arithmetic of
the one-row step of :mod:`pidgym.systems.delta.rk4`; each of its four stages writes the stage
input and calls :func:`_accel_stage`, the forward dynamics of every row in one straight-line
loop that LLVM compiles to packed SIMD code (docs/performance.md, "Round 2b").
"""

from __future__ import annotations

from pidgym.jit import inline_kernel, kernel
from pidgym.systems.delta.block_layout import BLK, OAM, OIN, OK, OOUT, OPP, OQ, OS
from pidgym.systems.delta.dynamics import _accel_s


@inline_kernel
def _accel_lane(W, r, q0, q1, q2, v0, v1, v2, f0, f1, f2):
    """:func:`pidgym.systems.delta.dynamics._accel_row` of row ``r`` with the plant coefficients at
    ``OPP``: ``θ̈`` (rad/s², 3-tuple) for the net torque ``f`` (N·m)."""
    return _accel_s(
        q0, q1, q2, v0, v1, v2, f0, f1, f2,
        W[(OPP + 0) * BLK + r], W[(OPP + 1) * BLK + r], W[(OPP + 2) * BLK + r],
        W[(OPP + 3) * BLK + r], W[(OPP + 4) * BLK + r], W[(OPP + 5) * BLK + r],
        W[(OPP + 6) * BLK + r],
    )  # fmt: skip


@kernel
def _accel_stage(W, nr):
    """Forward dynamics of every row of a block: ``θ``, ``θ̇``, net torque at rows ``OIN``
    (9) of ``W`` -> ``θ̈`` (rad/s²) at rows ``OOUT`` (3), plant coefficients at ``OPP``.

    The one compiled copy of the forward dynamics that the four RK4 stages call (one
    straight-line loop body, packed SIMD; four inlined copies cost 4x the compile time)."""
    for r in range(nr):
        a0, a1, a2 = _accel_lane(
            W, r, W[(OIN + 0) * BLK + r], W[(OIN + 1) * BLK + r], W[(OIN + 2) * BLK + r],
            W[(OIN + 3) * BLK + r], W[(OIN + 4) * BLK + r], W[(OIN + 5) * BLK + r],
            W[(OIN + 6) * BLK + r], W[(OIN + 7) * BLK + r], W[(OIN + 8) * BLK + r],
        )  # fmt: skip
        W[(OOUT + 0) * BLK + r] = a0
        W[(OOUT + 1) * BLK + r] = a1
        W[(OOUT + 2) * BLK + r] = a2


@kernel
def rk4_block(W, nr, d, h):
    """RK4 sub-step of every row of a block in place (state at ``OQ``, saturated torque at
    ``OS``, amplitudes at ``OAM`` of the work array ``W (NW * BLK,)``); ``d (3, 3)`` unit
    sines at the stage times (joint on axis 1).

    The arithmetic of the one-row RK4 step of :mod:`pidgym.systems.delta.rk4`: per stage a loop over
    the rows writes the stage's input at ``OIN`` and :func:`_accel_stage` evaluates the
    forward dynamics; ``OK + 0..8`` keep the stage accelerations ``a1..a3``, ``OK + 9..17``
    the stage velocities ``x2..x4``.
    """
    hh = 0.5 * h
    for r in range(nr):
        for j in range(3):
            W[(OIN + j) * BLK + r] = W[(OQ + j) * BLK + r]
            W[(OIN + 3 + j) * BLK + r] = W[(OQ + 3 + j) * BLK + r]
            W[(OIN + 6 + j) * BLK + r] = W[(OS + j) * BLK + r] + W[(OAM + j) * BLK + r] * d[0, j]
    _accel_stage(W, nr)
    for r in range(nr):
        for j in range(3):
            a = W[(OOUT + j) * BLK + r]
            v = W[(OQ + 3 + j) * BLK + r]
            x = v + hh * a
            W[(OK + j) * BLK + r] = a
            W[(OK + 9 + j) * BLK + r] = x
            W[(OIN + j) * BLK + r] = W[(OQ + j) * BLK + r] + hh * v
            W[(OIN + 3 + j) * BLK + r] = x
            W[(OIN + 6 + j) * BLK + r] = W[(OS + j) * BLK + r] + W[(OAM + j) * BLK + r] * d[1, j]
    _accel_stage(W, nr)
    for r in range(nr):
        for j in range(3):
            a = W[(OOUT + j) * BLK + r]
            x = W[(OQ + 3 + j) * BLK + r] + hh * a
            W[(OK + 3 + j) * BLK + r] = a
            W[(OK + 12 + j) * BLK + r] = x
            W[(OIN + j) * BLK + r] = W[(OQ + j) * BLK + r] + hh * W[(OK + 9 + j) * BLK + r]
            W[(OIN + 3 + j) * BLK + r] = x
    _accel_stage(W, nr)
    for r in range(nr):
        for j in range(3):
            a = W[(OOUT + j) * BLK + r]
            x = W[(OQ + 3 + j) * BLK + r] + h * a
            W[(OK + 6 + j) * BLK + r] = a
            W[(OK + 15 + j) * BLK + r] = x
            W[(OIN + j) * BLK + r] = W[(OQ + j) * BLK + r] + h * W[(OK + 12 + j) * BLK + r]
            W[(OIN + 3 + j) * BLK + r] = x
            W[(OIN + 6 + j) * BLK + r] = W[(OS + j) * BLK + r] + W[(OAM + j) * BLK + r] * d[2, j]
    _accel_stage(W, nr)
    c = h / 6.0
    for r in range(nr):
        for j in range(3):
            v = W[(OQ + 3 + j) * BLK + r]
            W[(OQ + j) * BLK + r] = W[(OQ + j) * BLK + r] + c * (
                v + 2.0 * W[(OK + 9 + j) * BLK + r] + 2.0 * W[(OK + 12 + j) * BLK + r]
                + W[(OK + 15 + j) * BLK + r]
            )  # fmt: skip
            W[(OQ + 3 + j) * BLK + r] = v + c * (
                W[(OK + j) * BLK + r] + 2.0 * W[(OK + 3 + j) * BLK + r]
                + 2.0 * W[(OK + 6 + j) * BLK + r] + W[(OOUT + j) * BLK + r]
            )  # fmt: skip
