"""Branch-free double-precision ``sin``/``cos`` for loops the compiler vectorises.

numba calls libm's scalar ``sin``/``cos`` one value at a time (and this build has no Intel
SVML), so a loop over the rows of a block that calls them cannot become packed SIMD code.
:func:`sincos` computes both from one argument reduction and two polynomials, with only
arithmetic, ``floor`` and selects, so LLVM vectorises the loop that inlines it.

Method (the classic one of fdlibm, Sun Microsystems 1993, ``k_sin.c``/``k_cos.c``/
``e_rem_pio2.c``):

* ``n = floor(x 2/pi + 1/2)``, ``r = x - n pi/2`` with pi/2 split into three parts
  (``PIO2_1`` has 33 significant bits, so ``n PIO2_1`` and ``n PIO2_2`` are exact for
  ``|n| < 2^20``; Cody & Waite 1980), ``|r| <= pi/4``;
* ``sin r`` and ``cos r`` by fdlibm's minimax polynomials of degree 13 and 14 in ``r``
  (coefficients ``S1..S6``, ``C1..C6`` as published in ``k_sin.c``/``k_cos.c``), error below
  one unit in the last place on ``|r| <= pi/4``;
* the quadrant ``n mod 4`` swaps and negates them (selects, no branch).

Accuracy (tested in ``tests/test_exo_block.py`` and ``tests/test_delta_block.py`` against
``numpy.sin``/``numpy.cos`` and ``math``): absolute error <= 2.3e-16 for ``|x| <= 10`` rad
and <= 2^-52 ``max(1, |x|)`` up to ``|x| = 1e5``; the range reduction stays exact up to
``|x| ~ 1.6e6`` rad, beyond which the result is not accurate (the simulations stop a row long
before: the divergence limits are pi rad of tracking error).
A non-finite ``x`` gives NaN for both.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import inline_kernel, kernel

TWO_OVER_PI = 6.36619772367581382433e-01
PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
PIO2_3 = 2.02226624871116645580e-21  # the rest (pi/2 - PIO2_1 - PIO2_2, rounded)

S1 = -1.66666666666666324348e-01
S2 = 8.33333333332248946124e-03
S3 = -1.98412698298579493134e-04
S4 = 2.75573137070700676789e-06
S5 = -2.50507602534068634195e-08
S6 = 1.58969099521155010221e-10

C1 = 4.16666666666666019037e-02
C2 = -1.38888888888741095749e-03
C3 = 2.48015872894767294178e-05
C4 = -2.75573143513906633035e-07
C5 = 2.08757232129817482790e-09
C6 = -1.13596475577881948265e-11


@inline_kernel
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)`` of a float (rad), branch-free (module docstring for the accuracy)."""
    n = np.floor(x * TWO_OVER_PI + 0.5)
    r = ((x - n * PIO2_1) - n * PIO2_2) - n * PIO2_3
    z = r * r
    ps = r + z * r * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    pc = w + (((1.0 - w) - hz) + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))))
    q = n - 4.0 * np.floor(0.25 * n)  # quadrant 0..3
    odd = (q == 1.0) | (q == 3.0)
    s = pc if odd else ps
    c = ps if odd else pc
    s = -s if q >= 2.0 else s
    c = -c if (q == 1.0) | (q == 2.0) else c
    return s, c


@kernel
def sincos_array(x: np.ndarray) -> np.ndarray:
    """:func:`sincos` of every element of ``x (n,)``; returns ``(2, n)`` (sin, cos)."""
    n = x.shape[0]
    out = np.empty((2, n))
    for k in range(n):
        s, c = sincos(x[k])
        out[0, k] = s
        out[1, k] = c
    return out
