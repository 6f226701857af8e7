"""Deb's feasibility rules, vectorised, and the small index helpers the algorithms share.

Every comparison between two evaluated points in :mod:`pidgym.optimizers` uses the
lexicographic key ``(violation, f)`` (Deb, 2000):

1. a feasible point (total violation 0) beats an infeasible one;
2. between two infeasible points the smaller total violation wins;
3. between two feasible points the smaller ``f`` wins.

Rule 2 is refined by ``f`` when two violations are exactly equal (which only happens in
practice when both are 0, i.e. rule 3). Non-finite fitness has been mapped to ``+inf``
before any comparison, so it never wins against a finite value.

References
----------
K. Deb, "An efficient constraint handling method for genetic algorithms", Computer Methods
in Applied Mechanics and Engineering 186 (2000) 311-338.
"""

from __future__ import annotations

import numpy as np


def better(fa: np.ndarray, va: np.ndarray, fb: np.ndarray, vb: np.ndarray) -> np.ndarray:
    """Element-wise "a strictly beats b" under Deb's rules, shape of the broadcast inputs."""
    return (va < vb) | ((va == vb) & (fa < fb))


def better_or_equal(fa: np.ndarray, va: np.ndarray, fb: np.ndarray, vb: np.ndarray) -> np.ndarray:
    """Element-wise "a is not worse than b" under Deb's rules."""
    return (va < vb) | ((va == vb) & (fa <= fb))


def best_index(f: np.ndarray, v: np.ndarray) -> int:
    """Index of the best row of ``(f, v)``, both shape ``(n,)``; first one on ties."""
    if not v.any():
        return int(np.argmin(f))
    vmin = v.min()
    cand = np.flatnonzero(v == vmin)
    return int(cand[np.argmin(f[cand])])


def ranks(f: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rank of every row (0 = best) under Deb's rules; ties broken by index (stable)."""
    order = np.lexsort((f, v)) if v.any() else np.argsort(f, kind="stable")
    r = np.empty(f.shape[0], dtype=np.int64)
    r[order] = np.arange(f.shape[0])
    return r


def distinct_indices(rng: np.random.Generator, n_pop: int, rows: np.ndarray, k: int) -> np.ndarray:
    """Draw ``k`` indices per row, distinct from each other and from the row's own index.

    Uniform over the ordered ``k``-tuples of ``{0, ..., n_pop-1} \\ {row}`` without
    repetition (sequential draw: each new index is drawn from the values still free and
    shifted past the excluded ones in increasing order).

    Parameters
    ----------
    rng : numpy.random.Generator
    n_pop : int
        Population size; must be at least ``k + 1``.
    rows : ndarray of int, shape (m,)
        The target indices ``i`` to exclude.
    k : int
        Number of indices per row.

    Returns
    -------
    ndarray of int64, shape (m, k)
    """
    m = rows.shape[0]
    u = rng.random((m, k))  # one draw for all k columns; index j = floor(u * free_j)
    out = np.empty((m, k), dtype=np.int64)
    srt = rows[:, None].astype(np.int64)  # excluded values, sorted per row
    for j in range(k):
        r = (u[:, j] * (n_pop - 1 - j)).astype(np.int64)
        for c in range(j + 1):
            r += r >= srt[:, c]
        out[:, j] = r
        if j + 1 < k:
            srt = np.sort(np.concatenate([srt, r[:, None]], axis=1), axis=1)
    return out
