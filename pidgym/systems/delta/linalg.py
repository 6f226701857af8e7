"""Closed-form 3x3 linear algebra for the Delta kernels: inverse and solve, NaN when singular.

The scalar row helpers ``_inv3_row`` (adjugate) and ``_solve3_row`` (Cramer) take the nine
matrix entries as floats and return tuples (no arrays, no allocation; the NaN guard is a
select with a guarded divisor, so compiled numba never divides by zero). The batched kernels
:func:`inv3_k` ``(A) -> A⁻¹`` and :func:`solve3_k` ``(A, b) -> A⁻¹b`` loop over rows calling
them (aliases :data:`inv3`, :data:`solve3`).
"""

from __future__ import annotations

import math

import numpy as np

from pidgym.jit import inline_kernel, kernel

__all__ = ["inv3", "inv3_k", "solve3", "solve3_k"]

_NAN = math.nan


@inline_kernel
def _inv3_row(a, b, c, d, e, f, g, h, k):
    """Inverse of ``[[a, b, c], [d, e, f], [g, h, k]]`` (adjugate) as a row-major 9-tuple;
    all-NaN when the determinant is 0 or not finite (selects, no branch)."""
    c00 = e * k - f * h
    c01 = f * g - d * k
    c02 = d * h - e * g
    det = a * c00 + b * c01 + c * c02
    ok = (det != 0.0) & math.isfinite(det)
    r = 1.0 / (det if ok else 1.0)
    r = r if ok else _NAN
    return (
        c00 * r,
        (c * h - b * k) * r,
        (b * f - c * e) * r,
        c01 * r,
        (a * k - c * g) * r,
        (c * d - a * f) * r,
        c02 * r,
        (b * g - a * h) * r,
        (a * e - b * d) * r,
    )


@inline_kernel
def _solve3_row(a, b, c, d, e, f, g, h, k, u, v, w):
    """``[[a, b, c], [d, e, f], [g, h, k]]⁻¹ (u, v, w)`` (Cramer); NaN when singular."""
    c00 = e * k - f * h
    c01 = f * g - d * k
    c02 = d * h - e * g
    det = a * c00 + b * c01 + c * c02
    ok = (det != 0.0) & math.isfinite(det)
    r = 1.0 / (det if ok else 1.0)
    r = r if ok else _NAN
    x0 = (u * c00 + v * (c * h - b * k) + w * (b * f - c * e)) * r
    x1 = (u * c01 + v * (a * k - c * g) + w * (c * d - a * f)) * r
    x2 = (u * c02 + v * (b * g - a * h) + w * (a * e - b * d)) * r
    return x0, x1, x2


@kernel
def inv3_k(A):
    """Inverse of each 3x3 matrix, ``A (B,3,3) -> (B,3,3)``; NaN for singular matrices."""
    out = np.empty_like(A)
    for b in range(A.shape[0]):
        r = _inv3_row(
            A[b, 0, 0],
            A[b, 0, 1],
            A[b, 0, 2],
            A[b, 1, 0],
            A[b, 1, 1],
            A[b, 1, 2],
            A[b, 2, 0],
            A[b, 2, 1],
            A[b, 2, 2],
        )
        for i in range(3):
            for j in range(3):
                out[b, i, j] = r[3 * i + j]
    return out


@kernel
def solve3_k(A, rhs):
    """Solve ``A x = rhs`` per row, ``A (B,3,3)``, ``rhs (B,3) -> x (B,3)``; NaN if singular."""
    out = np.empty_like(rhs)
    for b in range(A.shape[0]):
        x0, x1, x2 = _solve3_row(
            A[b, 0, 0],
            A[b, 0, 1],
            A[b, 0, 2],
            A[b, 1, 0],
            A[b, 1, 1],
            A[b, 1, 2],
            A[b, 2, 0],
            A[b, 2, 1],
            A[b, 2, 2],
            rhs[b, 0],
            rhs[b, 1],
            rhs[b, 2],
        )
        out[b, 0] = x0
        out[b, 1] = x1
        out[b, 2] = x2
    return out


inv3 = inv3_k
solve3 = solve3_k
