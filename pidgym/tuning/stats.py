"""Statistics of a campaign: convergence bands, rank tests, Holm correction, success rates.

* Convergence: each run's best-so-far cost as a step function of evaluations (or iterations),
  sampled on a common grid; the band is the median and the 25/75 % quantiles over the runs
  that had reached that point (a run contributes only up to the evaluations it spent).
* Friedman test (:func:`scipy.stats.friedmanchisquare`) over the seeds that every optimiser
  finished (a seed is a block: runs with equal seeds see the same noise), with the average
  rank of each optimiser (1 = best; ties get the mean rank).
* Pairwise two-sided tests: Wilcoxon signed-rank on the paired seeds (the default when at
  least ``min_pairs`` seeds are shared), otherwise Mann-Whitney U on all runs; p-values
  Holm-corrected over all pairs of one problem.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def quartiles(values: Sequence[float]) -> tuple[float, float, float]:
    """``(q25, median, q75)`` of the finite values (NaN if there are none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return (np.nan, np.nan, np.nan)
    q1, m, q3 = np.percentile(v, [25, 50, 75])
    return float(q1), float(m), float(q3)


def step_curve(
    history: Sequence[Sequence[float]], grid: np.ndarray, axis: str = "evals"
) -> np.ndarray:
    """Best-so-far cost of one run on ``grid`` (NaN before its first and after its last entry).

    ``history`` rows are ``[evaluations so far, best cost]`` per completed iteration;
    ``axis="iters"`` uses the iteration number (row index + 1) instead of evaluations.
    """
    h = np.asarray(history, dtype=float).reshape(-1, 2)
    out = np.full(grid.shape, np.nan)
    if h.shape[0] == 0:
        return out
    x = h[:, 0] if axis == "evals" else np.arange(1, h.shape[0] + 1, dtype=float)
    y = np.where(np.isfinite(h[:, 1]), h[:, 1], np.nan)
    idx = np.searchsorted(x, grid, side="right") - 1
    ok = (idx >= 0) & (grid <= x[-1])
    out[ok] = y[idx[ok]]
    return out


def curve_band(
    histories: Sequence[Sequence[Sequence[float]]],
    grid: np.ndarray,
    axis: str = "evals",
    min_fraction: float = 0.5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q25, median, q75)`` over runs on ``grid``; NaN where fewer than ``min_fraction`` of
    the runs are defined."""
    if not histories:
        nan = np.full(grid.shape, np.nan)
        return nan, nan, nan
    C = np.stack([step_curve(h, grid, axis) for h in histories])
    defined = np.isfinite(C).sum(axis=0)
    enough = defined >= max(1, int(np.ceil(min_fraction * C.shape[0])))
    q = np.full((3, grid.size), np.nan)
    if enough.any():
        q[:, enough] = np.nanpercentile(C[:, enough], [25, 50, 75], axis=0)
    return q[0], q[1], q[2]


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values (same order as the input; NaN stays NaN)."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = ok.size
    if m == 0:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out


def average_ranks(matrix: np.ndarray) -> np.ndarray:
    """Average rank of each column over the rows (1 = smallest; ties get the mean rank)."""
    from scipy.stats import rankdata

    M = np.asarray(matrix, dtype=float)
    return rankdata(M, axis=1).mean(axis=0)


def friedman(blocks: Mapping[str, Mapping[int, float]]) -> dict[str, Any]:
    """Friedman test over the seeds every optimiser has; ``blocks[optimizer][seed] = cost``.

    Returns ``{"n_blocks", "optimizers", "average_ranks", "statistic", "pvalue"}``;
    ``statistic``/``pvalue`` are ``None`` with fewer than 3 optimisers or 2 common seeds.
    """
    from scipy.stats import friedmanchisquare

    names = list(blocks)
    common = sorted(set.intersection(*(set(b) for b in blocks.values()))) if names else []
    common = [s for s in common if all(np.isfinite(blocks[n][s]) for n in names)]
    res: dict[str, Any] = {
        "n_blocks": len(common),
        "optimizers": names,
        "average_ranks": None,
        "statistic": None,
        "pvalue": None,
    }
    if not common or not names:
        return res
    M = np.array([[blocks[n][s] for n in names] for s in common])
    res["average_ranks"] = dict(zip(names, average_ranks(M).tolist(), strict=True))
    if len(names) >= 3 and len(common) >= 2:
        if np.all(M == M[:, :1]):
            res["statistic"], res["pvalue"] = 0.0, 1.0
        else:
            st = friedmanchisquare(*[M[:, j] for j in range(M.shape[1])])
            res["statistic"], res["pvalue"] = float(st.statistic), float(st.pvalue)
    return res


def pairwise(
    samples: Mapping[str, Mapping[int, float]], min_pairs: int = 5
) -> list[dict[str, Any]]:
    """Pairwise two-sided tests between optimisers (module docstring), Holm-corrected.

    ``samples[optimizer][seed] = cost``. Each result: ``a``, ``b``, ``test``, ``n``,
    ``statistic``, ``pvalue``, ``p_holm``, ``median_a``, ``median_b``, ``better`` (the
    optimiser with the lower median, or ``None`` on a tie).
    """
    from scipy.stats import mannwhitneyu, wilcoxon

    out: list[dict[str, Any]] = []
    for a, b in itertools.combinations(list(samples), 2):
        sa = {s: v for s, v in samples[a].items() if np.isfinite(v)}
        sb = {s: v for s, v in samples[b].items() if np.isfinite(v)}
        common = sorted(set(sa) & set(sb))
        row: dict[str, Any] = {"a": a, "b": b}
        xa, xb = np.array(list(sa.values())), np.array(list(sb.values()))
        row["median_a"] = float(np.median(xa)) if xa.size else None
        row["median_b"] = float(np.median(xb)) if xb.size else None
        stat = p = np.nan
        if len(common) >= min_pairs:
            x = np.array([sa[s] for s in common])
            y = np.array([sb[s] for s in common])
            row["test"], row["n"] = "wilcoxon", len(common)
            if np.all(x == y):
                stat, p = 0.0, 1.0
            else:
                r = wilcoxon(x, y, alternative="two-sided")
                stat, p = float(r.statistic), float(r.pvalue)
        elif xa.size >= 2 and xb.size >= 2:
            row["test"], row["n"] = "mannwhitneyu", int(min(xa.size, xb.size))
            r = mannwhitneyu(xa, xb, alternative="two-sided")
            stat, p = float(r.statistic), float(r.pvalue)
        else:
            row["test"], row["n"] = "none", int(min(xa.size, xb.size))
        row["statistic"], row["pvalue"] = stat, p
        ma, mb = row["median_a"], row["median_b"]
        row["better"] = None if ma is None or mb is None or ma == mb else (a if ma < mb else b)
        out.append(row)
    adj = holm([r["pvalue"] for r in out])
    for r, q in zip(out, adj, strict=True):
        r["p_holm"] = float(q)
    return out


def success_rate(costs: Sequence[float], feasible: Sequence[bool], target: float) -> float:
    """Fraction of runs that are feasible with a cost ``<= target`` (NaN for no runs)."""
    c = np.asarray(costs, dtype=float)
    f = np.asarray(feasible, dtype=bool)
    if c.size == 0:
        return float("nan")
    return float(np.mean(f & np.isfinite(c) & (c <= target)))
