"""Pareto dominance with constraints: non-dominated sorting, crowding distance, filters.

Conventions: objectives ``F`` of shape ``(n, m)`` are minimised; non-finite entries have been
mapped to ``+inf`` before they get here (:meth:`Optimizer.tell` does it), so a failed row is
dominated by every finite one. ``v`` of shape ``(n,)`` is the total constraint violation
(``0`` = feasible).

Constraint domination (Deb et al. 2002, Sect. VI): ``a`` c-dominates ``b`` if

1. ``a`` is feasible and ``b`` is not, or
2. both are infeasible and ``v_a < v_b``, or
3. both are feasible and ``a`` Pareto-dominates ``b`` (``F_a <= F_b`` everywhere and
   ``F_a < F_b`` somewhere).

With a single objective this is exactly the ``(violation, f)`` rule of
:mod:`pidgym.optimizers.feasibility`.

References
----------
K. Deb, A. Pratap, S. Agarwal, T. Meyarivan, "A fast and elitist multiobjective genetic
algorithm: NSGA-II", IEEE Transactions on Evolutionary Computation 6(2) (2002) 182-197.
"""

from __future__ import annotations

import numpy as np

from pidgym.jit import is_compiled, kernel

_COMPILED = is_compiled()  # plain numpy below when PIDGYM_PURE_NUMPY=1 (same ranks)


def dominates(Fa: np.ndarray, Fb: np.ndarray) -> np.ndarray:
    """Element-wise Pareto dominance ``a < b`` over the last axis (broadcasting)."""
    return (Fa <= Fb).all(axis=-1) & (Fa < Fb).any(axis=-1)


def constraint_dominates(
    Fa: np.ndarray, va: np.ndarray, Fb: np.ndarray, vb: np.ndarray
) -> np.ndarray:
    """Element-wise constraint domination (module doc, rules 1-3), broadcast over rows."""
    fa, fb = va == 0, vb == 0
    return (fa & ~fb) | (~fa & ~fb & (va < vb)) | (fa & fb & dominates(Fa, Fb))


def dominance_matrix(F: np.ndarray) -> np.ndarray:
    """``D[i, j]`` = row ``i`` Pareto-dominates row ``j``; shape ``(n, n)`` bool."""
    col = F[:, 0]
    le = col[:, None] <= col[None, :]
    lt = col[:, None] < col[None, :]
    for j in range(1, F.shape[1]):  # one (n, n) comparison per objective: no small-axis reduce
        col = F[:, j]
        le &= col[:, None] <= col[None, :]
        lt |= col[:, None] < col[None, :]
    return le & lt


@kernel
def _ranks_kernel(F: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Deb's fast non-dominated sort with explicit loops (numba), ``F`` (n, m) -> (n,)."""
    n, m = F.shape
    count = np.zeros(n, dtype=np.int64)
    dom = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(i + 1, n):
            le_ij = True
            le_ji = True
            eq = True
            for d in range(m):
                a = F[i, d]
                b = F[j, d]
                if a > b:
                    le_ij = False
                if b > a:
                    le_ji = False
                if a != b:
                    eq = False
            if not eq:
                if le_ij:
                    dom[i, j] = True
                    count[j] += 1
                elif le_ji:
                    dom[j, i] = True
                    count[i] += 1
    rank = np.full(n, -1, dtype=np.int64)
    front = np.empty(n, dtype=np.int64)
    nxt = np.empty(n, dtype=np.int64)
    nf = 0
    for i in range(n):
        if count[i] == 0:
            front[nf] = i
            nf += 1
    r = 0
    while nf > 0:
        nn = 0
        for a in range(nf):
            i = front[a]
            rank[i] = r
            for j in range(n):
                if dom[i, j]:
                    count[j] -= 1
                    if count[j] == 0:
                        nxt[nn] = j
                        nn += 1
        for a in range(nn):
            front[a] = nxt[a]
        nf = nn
        r += 1
    return rank


def pareto_ranks(F: np.ndarray) -> np.ndarray:
    """Front index of every row (0 = non-dominated), Deb's fast non-dominated sort.

    Compiled loops (numba) when available, otherwise the same peeling with numpy matrices.

    Parameters
    ----------
    F : ndarray, shape (n, m)

    Returns
    -------
    ndarray of int64, shape (n,)
    """
    n = F.shape[0]
    rank = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return rank
    if F.shape[1] == 1:  # one objective: fronts are the distinct values in order
        _, inv = np.unique(F[:, 0], return_inverse=True)
        return inv.astype(np.int64).reshape(n)
    if _COMPILED and n > 8:
        return _ranks_kernel(np.ascontiguousarray(F, dtype=np.float64))
    D = dominance_matrix(F)
    count = D.sum(axis=0, dtype=np.int64)  # how many rows dominate each row
    front = np.flatnonzero(count == 0)
    r = 0
    while front.size:
        rank[front] = r
        count[front] = -1
        if front.size == 1:
            count -= D[front[0]]
        else:
            count -= D[front].sum(axis=0, dtype=np.int64)
        front = np.flatnonzero(count == 0)
        r += 1
    return rank


def constrained_ranks(F: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Front index under constraint domination, shape ``(n,)``.

    Feasible rows are sorted into Pareto fronts ``0, 1, ...``; the infeasible rows follow,
    one front per distinct violation value in increasing order (rows with equal violation do
    not c-dominate each other, so they share a front).
    """
    feas = v == 0
    if feas.all():
        return pareto_ranks(F)
    rank = np.empty(F.shape[0], dtype=np.int64)
    start = 0
    if feas.any():
        rf = pareto_ranks(F[feas])
        rank[feas] = rf
        start = int(rf.max()) + 1
    _, inv = np.unique(v[~feas], return_inverse=True)
    rank[~feas] = start + inv.reshape(-1)
    return rank


def crowding_distance(F: np.ndarray) -> np.ndarray:
    """Crowding distance of the rows of one front (Deb et al. 2002, Fig. 5), shape ``(n,)``.

    Per objective, the rows are sorted; the two boundary rows get ``inf`` and every other
    row adds the normalised gap ``(f[next] - f[prev]) / (f_max - f_min)`` between its two
    neighbours (an objective with ``f_max == f_min`` adds nothing). Rows with a non-finite
    objective get distance ``0`` and are left out of the computation for the others.
    Ties are ordered by row index (stable sort).
    """
    n = F.shape[0]
    fin = np.isfinite(F).all(axis=1)
    if not fin.all():
        d = np.zeros(n)
        d[fin] = crowding_distance(F[fin])
        return d
    if n <= 2:
        return np.full(n, np.inf)
    order = np.argsort(F, axis=0, kind="stable")
    Fs = np.take_along_axis(F, order, axis=0)
    span = Fs[-1] - Fs[0]
    gap = np.zeros_like(Fs)
    ok = span > 0
    gap[1:-1, ok] = (Fs[2:, ok] - Fs[:-2, ok]) / span[ok]
    gap[0] = np.inf
    gap[-1] = np.inf
    per = np.empty_like(gap)
    np.put_along_axis(per, order, gap, axis=0)
    return per.sum(axis=1)


def rank_and_crowding(F: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constraint-domination rank and per-front crowding distance, both shape ``(n,)``."""
    rank = constrained_ranks(F, v)
    crowd = np.zeros(F.shape[0])
    for r in np.unique(rank):
        idx = np.flatnonzero(rank == r)
        crowd[idx] = crowding_distance(F[idx])
    return rank, crowd


def nondominated_mask(F: np.ndarray) -> np.ndarray:
    """Rows not Pareto-dominated by any other row and not duplicating an earlier row.

    Parameters
    ----------
    F : ndarray, shape (n, m)

    Returns
    -------
    ndarray of bool, shape (n,)
        ``True`` for the first copy of every non-dominated objective vector.
    """
    n = F.shape[0]
    if n == 0:
        return np.zeros(0, dtype=bool)
    if F.shape[1] <= 2:  # sweep: sorted by (f1, f2), keep rows below the running minimum
        order = np.lexsort(tuple(F[:, j] for j in range(F.shape[1] - 1, -1, -1)))
        last = F[order, -1]
        best = np.concatenate([[np.inf], np.minimum.accumulate(last)[:-1]])
        keep = np.zeros(n, dtype=bool)
        if F.shape[1] == 1:
            keep[order[0]] = True
        else:
            keep[order[last < best]] = True
        return keep
    keep = ~dominance_matrix(F).any(axis=0)
    idx = np.flatnonzero(keep)
    if idx.size > 1:
        _, first = np.unique(F[idx], axis=0, return_index=True)
        dup = np.ones(idx.size, dtype=bool)
        dup[first] = False
        keep[idx[dup]] = False
    return keep
