"""Exact hypervolume (S-metric) and hypervolume contributions for minimisation.

The hypervolume of a set ``F`` of shape ``(n, m)`` with respect to a reference point ``r``
of shape ``(m,)`` is the Lebesgue measure of ``{y : y <= r and F_i <= y for some i}``,
in the product of the objectives' own units. Rows that do not strictly dominate ``r`` in
every objective contribute nothing and are ignored (as are rows with non-finite entries).

Algorithms
----------
* ``m = 1``: ``r - min f``.
* ``m = 2``: sort by ``f1`` and sum the rectangles of the staircase, ``O(n log n)``.
* ``m = 3``: the sweep of Beume, Fonseca, López-Ibáñez, Paquete & Vahrenhold (2009): sort
  by ``f3``, keep the 2-D staircase of the points seen so far sorted by ``f1`` and update
  its area incrementally on every insertion; the volume accumulates ``area * dz``
  (compiled with numba through :mod:`pidgym.jit`). The staircase is a sorted array
  (binary search, shifted on insertion) instead of the paper's balanced tree, so the worst
  case is ``O(n^2)`` instead of ``O(n log n)``; 10,000 points take about 2 ms.
* ``m >= 4``: recursive slicing along the last objective (Zitzler's HSO, While et al.
  2006), ending in the 3-D sweep; exact but exponential in ``m``, so meant for small sets.

Contributions (the volume dominated *only* by one row, used by SMS-EMOA) are exact in
every dimension: closed form in 2-D; in 3-D, ``prod(r - F_i) - HV({max(F_j, F_i)}_{j != i})``
with the sweep (stopped at the first row above ``F_i`` that covers its ``(f1, f2)``
box), ``O(n^2 log n)`` in compiled code; from ``m >= 4`` the difference
``HV(F) - HV(F without row i)``.

References
----------
N. Beume, C. M. Fonseca, M. López-Ibáñez, L. Paquete, J. Vahrenhold, "On the complexity of
computing the hypervolume indicator", IEEE Trans. Evol. Comput. 13(5) (2009) 1075-1082.
L. While, P. Hingston, L. Barone, S. Huband, "A faster algorithm for calculating
hypervolume", IEEE Trans. Evol. Comput. 10(1) (2006) 29-38.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pidgym.errors import ShapeError
from pidgym.jit import kernel
from pidgym.optimizers.pareto import nondominated_mask


def _check(F: Any, ref: Any) -> tuple[np.ndarray, np.ndarray]:
    F = np.asarray(F, dtype=float)
    r = np.asarray(ref, dtype=float).reshape(-1)
    if F.ndim == 1 and r.size == F.size:
        F = F[None, :]
    if F.ndim != 2 or F.shape[1] != r.size:
        raise ShapeError(
            f"F has shape {F.shape} and ref_point {r.shape}; expected F (n, m) with one "
            f"reference value per objective (m = {r.size})"
        )
    if not np.isfinite(r).all():
        raise ShapeError(f"ref_point must be finite, got {r.tolist()}")
    return F, r


def _inside(F: np.ndarray, r: np.ndarray) -> np.ndarray:
    return F[np.isfinite(F).all(axis=1) & (F < r).all(axis=1)]


def _hv2d(F: np.ndarray, r: np.ndarray) -> float:
    P = F[np.lexsort((F[:, 1], F[:, 0]))]
    ymin = np.minimum.accumulate(P[:, 1])
    x_next = np.append(P[1:, 0], r[0])
    return float(((x_next - P[:, 0]) * (r[1] - ymin)).sum())


@kernel
def _hv3d_sorted(P: np.ndarray, r: np.ndarray) -> float:  # pragma: no cover - compiled
    """3-D sweep over ``P`` (n, 3) sorted by the third column, every row strictly < r."""
    n = P.shape[0]
    xs = np.empty(n + 1)
    ys = np.empty(n + 1)
    cnt = 0
    area = 0.0
    vol = 0.0
    for i in range(n):
        if i > 0:
            vol += area * (P[i, 2] - P[i - 1, 2])
        x = P[i, 0]
        y = P[i, 1]
        lo = 0  # first k with xs[k] >= x
        hi = cnt
        while lo < hi:
            mid = (lo + hi) // 2
            if xs[mid] < x:
                lo = mid + 1
            else:
                hi = mid
        k = lo
        if k > 0 and ys[k - 1] <= y:
            continue  # dominated by a point on the left
        if k < cnt and xs[k] == x and ys[k] <= y:
            continue  # dominated (or duplicated) by the point with the same x
        h = r[1] if k == 0 else ys[k - 1]
        xc = x
        e = k
        delta = 0.0
        while e < cnt and ys[e] >= y:  # points dominated by the new one
            delta += (xs[e] - xc) * (h - y)
            xc = xs[e]
            h = ys[e]
            e += 1
        xr = r[0] if e == cnt else xs[e]
        delta += (xr - xc) * (h - y)
        area += delta
        removed = e - k
        if removed == 0:
            for j in range(cnt, k, -1):
                xs[j] = xs[j - 1]
                ys[j] = ys[j - 1]
            cnt += 1
        elif removed > 1:
            for j in range(e, cnt):
                xs[j - removed + 1] = xs[j]
                ys[j - removed + 1] = ys[j]
            cnt -= removed - 1
        xs[k] = x
        ys[k] = y
    if n > 0:
        vol += area * (r[2] - P[n - 1, 2])
    return vol


@kernel
def _contrib3d_sorted(P: np.ndarray, r: np.ndarray) -> np.ndarray:  # pragma: no cover
    """Exclusive contributions of the rows of ``P`` (n, 3), sorted by column 2, all < r."""
    n = P.shape[0]
    out = np.empty(n)
    Q = np.empty((n - 1, 3)) if n > 1 else np.empty((0, 3))
    for i in range(n):
        c = 0
        for j in range(n):
            if j != i:
                for d in range(3):
                    Q[c, d] = P[j, d] if P[j, d] > P[i, d] else P[i, d]
                c += 1
                if P[j, 0] <= P[i, 0] and P[j, 1] <= P[i, 1]:
                    break  # Q[c-1] covers row i's whole (f1, f2) box from here up: exact stop
        box = (r[0] - P[i, 0]) * (r[1] - P[i, 1]) * (r[2] - P[i, 2])
        val = box - _hv3d_sorted(Q[:c], r)
        out[i] = val if val > 0.0 else 0.0
    return out


def _hv3d(F: np.ndarray, r: np.ndarray) -> float:
    P = np.ascontiguousarray(F[np.argsort(F[:, 2], kind="stable")])
    return float(_hv3d_sorted(P, r))


def _hvnd(F: np.ndarray, r: np.ndarray) -> float:
    m = F.shape[1]
    if F.shape[0] == 0:
        return 0.0
    if m == 1:
        return float(r[0] - F[:, 0].min())
    if m == 2:
        return _hv2d(F, r)
    if m == 3:
        return _hv3d(F, r)
    P = F[np.argsort(F[:, -1], kind="stable")]
    z = np.append(P[:, -1], r[-1])
    vol = 0.0
    for i in range(P.shape[0]):
        dz = z[i + 1] - z[i]
        if dz > 0:
            S = P[: i + 1, :-1]
            vol += _hvnd(S[nondominated_mask(S)], r[:-1]) * dz
    return vol


def hypervolume(F: Any, ref_point: Any) -> float:
    """Exact hypervolume of ``F`` (n, m) dominated up to ``ref_point`` (m,).

    Parameters
    ----------
    F : array_like, shape (n, m)
        Objective vectors (minimised), any units; dominated rows are allowed.
    ref_point : array_like, shape (m,)
        The upper corner; rows not strictly below it in every objective are ignored.

    Returns
    -------
    float
        In the product of the objectives' units; ``0.0`` for an empty set.
    """
    F, r = _check(F, ref_point)
    P = _inside(F, r)
    if P.shape[0] == 0:
        return 0.0
    if P.shape[1] >= 4:
        P = P[nondominated_mask(P)]
    return _hvnd(P, r)


def hv_contributions(F: Any, ref_point: Any) -> np.ndarray:
    """Exclusive hypervolume contribution of every row of ``F`` (n, m), shape ``(n,)``.

    The volume lost when row ``i`` alone is removed (rows that row ``i`` dominates are
    kept and may cover part of its region). Rows outside the reference box (or non-finite)
    contribute ``0``; so do duplicated and dominated rows. A mutually non-dominated 2-D set
    (the SMS-EMOA case) takes the closed form ``(x_next - x_i) (y_prev - y_i)``.
    """
    F, r = _check(F, ref_point)
    n, m = F.shape
    out = np.zeros(n)
    ok = np.isfinite(F).all(axis=1) & (F < r).all(axis=1)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return out
    P = F[idx]
    if m == 1:
        fmin = P[:, 0].min()
        best = np.flatnonzero(P[:, 0] == fmin)
        if best.size == 1:
            second = np.partition(np.append(P[:, 0], r[0]), 1)[1]
            out[idx[best[0]]] = second - fmin
        return out
    if m == 2:
        order = np.lexsort((P[:, 1], P[:, 0]))
        S = P[order]
        y_best = np.concatenate([[np.inf], np.minimum.accumulate(S[:-1, 1])])
        nd = S[:, 1] < y_best  # first copy of each non-dominated point
        if not nd.all():  # dominated rows can cover part of a removed row's region
            total = _hv2d(P, r)
            for j in np.flatnonzero(nd):
                out[idx[order[j]]] = max(total - _hv2d(np.delete(P, order[j], axis=0), r), 0.0)
            return out
        x_next = np.append(S[1:, 0], r[0])
        y_prev = np.append(r[1], S[:-1, 1])
        out[idx[order]] = (x_next - S[:, 0]) * (y_prev - S[:, 1])
        return out
    if m == 3:
        order = np.argsort(P[:, 2], kind="stable")
        out[idx[order]] = _contrib3d_sorted(np.ascontiguousarray(P[order]), r)
        return out
    total = _hvnd(P[nondominated_mask(P)], r)
    for j in range(P.shape[0]):
        rest = np.delete(P, j, axis=0)
        out[idx[j]] = max(total - _hvnd(rest[nondominated_mask(rest)], r), 0.0)
    return out
