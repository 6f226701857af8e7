"""Measurement noise drawn inside the simulation kernels: numpy's PCG64 stream, reproduced.

The Delta episode adds uniform noise ``U(−a, a)`` (rad) to the measured joint angles, row
``i`` drawn from ``numpy.random.default_rng(seed_i).uniform(-a, a, size=(T, 3))``. Drawing it
in the kernel, one sample at a time, avoids the ``(B, T, 3)`` array; to keep the very same
numbers, the kernel advances numpy's own generator: PCG64 (O'Neill 2014, "PCG: a family of
simple fast space-efficient statistically good algorithms for random number generation",
generator XSL-RR 128/64 with the default multiplier), whose 128-bit state and increment after
numpy's seeding are read from ``Generator.bit_generator.state``. A double is
``(next64 >> 11) · 2⁻⁵³`` and ``uniform(low, high) = low + (high − low) · double`` as in
numpy's ``random_uniform``, so the stream is bit-identical to the pre-drawn one (tested).

The 128-bit arithmetic runs on four 32-bit limbs held in ``uint64`` (no product or sum
overflows), so the same source is exact compiled and in the interpreted reference, and a loop
over the rows of a block vectorises (64-bit lanes).

State layout: ``(8, B)`` ``uint64``; rows 0-3 the state limbs (least significant first), rows
4-7 the increment limbs, one column per simulated row.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pidgym.jit import inline_kernel

_MULT = 0x2360ED051FC65DA44385DF649FCCF645  # PCG_DEFAULT_MULTIPLIER_128
_M32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S26 = np.uint64(26)
_S11 = np.uint64(11)
_S63 = np.uint64(63)
_S64 = np.uint64(64)
_A0 = np.uint64(_MULT & 0xFFFFFFFF)
_A1 = np.uint64((_MULT >> 32) & 0xFFFFFFFF)
_A2 = np.uint64((_MULT >> 64) & 0xFFFFFFFF)
_A3 = np.uint64((_MULT >> 96) & 0xFFFFFFFF)
_TWO_M53 = 1.0 / 9007199254740992.0


def pcg64_states(
    seeds: Sequence[int] | np.ndarray, active: Sequence[bool] | np.ndarray
) -> np.ndarray:
    """PCG64 state and increment of ``default_rng(seed)`` per row, ``(8, B)`` uint64 limbs.

    Rows with ``active`` False (zero noise amplitude) get zeros and are not seeded.
    """
    seeds = np.asarray(seeds, dtype=np.int64)
    out = np.zeros((8, seeds.shape[0]), dtype=np.uint64)
    for i, (s, on) in enumerate(zip(seeds, active, strict=True)):
        if not on:
            continue
        st = np.random.default_rng(int(s)).bit_generator.state["state"]
        for k in range(4):
            out[k, i] = (st["state"] >> (32 * k)) & 0xFFFFFFFF
            out[4 + k, i] = (st["inc"] >> (32 * k)) & 0xFFFFFFFF
    return out


@inline_kernel
def pcg64_uniform(st, r, a):
    """Advance column ``r`` of the state ``st (8, n)`` one PCG64 step and return the uniform
    draw ``−a + (a − (−a)) · u`` in ``[−a, a)`` (``a`` in rad), as numpy's ``uniform``."""
    s0 = st[0, r]
    s1 = st[1, r]
    s2 = st[2, r]
    s3 = st[3, r]
    # state * multiplier mod 2^128, schoolbook on 32-bit limbs
    p = s0 * _A0
    r0 = p & _M32
    c = p >> _S32
    p = s0 * _A1
    t = (p & _M32) + c
    c = p >> _S32
    p = s1 * _A0
    t = t + (p & _M32)
    c = c + (p >> _S32)
    r1 = t & _M32
    c = c + (t >> _S32)
    t = c
    p = s0 * _A2
    t = t + (p & _M32)
    c = p >> _S32
    p = s1 * _A1
    t = t + (p & _M32)
    c = c + (p >> _S32)
    p = s2 * _A0
    t = t + (p & _M32)
    c = c + (p >> _S32)
    r2 = t & _M32
    c = c + (t >> _S32)
    t = (c + ((s0 * _A3) & _M32)) & _M32
    t = (t + ((s1 * _A2) & _M32)) & _M32
    t = (t + ((s2 * _A1) & _M32)) & _M32
    r3 = (t + ((s3 * _A0) & _M32)) & _M32
    # + increment
    t = r0 + st[4, r]
    r0 = t & _M32
    t = r1 + st[5, r] + (t >> _S32)
    r1 = t & _M32
    t = r2 + st[6, r] + (t >> _S32)
    r2 = t & _M32
    r3 = (r3 + st[7, r] + (t >> _S32)) & _M32
    st[0, r] = r0
    st[1, r] = r1
    st[2, r] = r2
    st[3, r] = r3
    # XSL-RR output of the new state
    hi = (r3 << _S32) | r2
    x = hi ^ ((r1 << _S32) | r0)
    rot = r3 >> _S26
    out = (x >> rot) | (x << ((_S64 - rot) & _S63))
    u = float(out >> _S11) * _TWO_M53
    return -a + (a - (-a)) * u
