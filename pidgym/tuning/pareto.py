"""Pareto fronts of multi-objective runs: files, knee point, hypervolume bands and plots.

``pareto.csv`` / ``pareto.json`` sit beside ``best.json``: one row per non-dominated feasible
design, its gains and its objectives **in their own units** (a higher-is-better goal such as
``pm`` is written as its value, not the minimised negative).

Knee rule (:func:`knee_point`): normalise each objective to ``[0, 1]`` over the front (min-max;
a constant objective counts 0) and take the design closest, in the Euclidean norm, to the
ideal point (the origin). Ties go to the first row.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.jsonio import atomic_write_text, write_json
from pidgym.problems.fitness import goal_losses


def knee_point(F: np.ndarray) -> int:
    """Index of the knee of a front ``F (k, m)`` (minimisation form; module docstring)."""
    F = np.atleast_2d(np.asarray(F, dtype=float))
    lo, hi = F.min(axis=0), F.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    return int(np.argmin(np.linalg.norm((F - lo) / span, axis=1)))


def dominates(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows of ``a (k, m)`` that Pareto-dominate the point ``b (m,)`` (minimisation)."""
    a = np.atleast_2d(a)
    return np.all(a <= b, axis=1) & np.any(a < b, axis=1)


def write_pareto(
    out: Path,
    names: Sequence[str],
    X: np.ndarray,
    objective_names: Sequence[str],
    F_own: np.ndarray,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Path]:
    """Write ``pareto.csv`` and ``pareto.json`` of gains ``X (k, dim)`` and objectives in their
    own units ``F_own (k, m)``; returns the paths."""
    out = Path(out)
    X, F_own = np.atleast_2d(X), np.atleast_2d(F_own)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*names, *objective_names])
    for x, f in zip(X, F_own, strict=True):
        w.writerow([repr(float(v)) for v in (*x, *f)])
    atomic_write_text(out / "pareto.csv", buf.getvalue())
    payload = {
        "gain_names": list(names),
        "objectives": list(objective_names),
        "x": X.tolist(),
        "f": F_own.tolist(),
        "knee": knee_point(F_own) if len(F_own) else None,
        **dict(extra or {}),
    }
    write_json(out / "pareto.json", payload)
    return {"csv": out / "pareto.csv", "json": out / "pareto.json"}


def goal_label(problem: Any, goal: Any) -> str:
    """``"name (unit)"`` of an objective: the problem's own unit for it (``GOAL_UNITS``), else
    the library's, the problem's cost unit standing in for "problem unit"."""
    own = getattr(problem, "GOAL_UNITS", {}) or {}
    unit = own.get(goal.name, goal.unit)
    if unit == "problem unit":
        unit = getattr(problem, "cost_unit", "") or "-"
    return f"{goal.name} ({unit})"


TRACE_FILE = "pareto_trace.npz"
TRACE_POINTS = 40
"""Snapshots of the archive a run's trace keeps (about one every ``budget / TRACE_POINTS``
evaluations, plus the final archive)."""


class FrontTrace:
    """Optimiser callback recording the feasible Pareto archive (losses) over evaluations.

    Called after every ``tell`` by :func:`pidgym.optimizers.minimize`; keeps a snapshot once
    at least ``every`` evaluations passed since the last one. The report computes hypervolume
    curves from these snapshots with one reference point per campaign group
    (:mod:`pidgym.tuning.report_pareto`). A resumed run's trace starts at the resume.

    Parameters
    ----------
    every : int
        Evaluations between snapshots (>= 1).
    """

    def __init__(self, every: int) -> None:
        self.every = max(1, int(every))
        self.evals: list[int] = []
        self.fronts: list[np.ndarray] = []
        self._next = 0

    @classmethod
    def for_problem(cls, problem: Any, budget: int) -> FrontTrace | None:
        """A trace for a multi-objective problem (``>= 2`` objectives), else ``None``."""
        if len(tuple(getattr(problem, "objectives", ()))) < 2:
            return None
        return cls(max(1, int(budget) // TRACE_POINTS))

    def __call__(self, opt: Any) -> bool:
        if getattr(opt, "n_obj", 0) >= 2 and opt.n_evals >= self._next:
            self.snapshot(opt)
        return False

    def snapshot(self, opt: Any) -> None:
        """Record the feasible archive of ``opt`` now (once per evaluation count)."""
        _, F, V = opt.pareto_front()
        self.add(opt.n_evals, F, V)
        self._next = opt.n_evals + self.every

    def add(self, n_evals: int, F: np.ndarray, V: np.ndarray) -> None:
        """Record the feasible rows of a front ``F (k, m)`` (violations ``V (k,)``) at
        ``n_evals`` (once per evaluation count)."""
        if self.evals and self.evals[-1] == int(n_evals):
            return
        self.evals.append(int(n_evals))
        self.fronts.append(np.asarray(F, dtype=float)[np.asarray(V) == 0])

    def save(self, path: Path) -> Path:
        """Write ``evals (r,)``, ``sizes (r,)`` and the stacked fronts ``F (Σ sizes, m)``."""
        m = next((f.shape[1] for f in self.fronts if f.ndim == 2 and f.shape[1]), 0)
        F = np.vstack([f.reshape(-1, m) for f in self.fronts]) if m else np.zeros((0, 0))
        sizes = np.array([len(f) for f in self.fronts], dtype=np.int64)
        np.savez_compressed(path, evals=np.array(self.evals, dtype=np.int64), sizes=sizes, F=F)
        return Path(path)


def load_trace(path: Path) -> list[tuple[int, np.ndarray]]:
    """``[(evaluations, feasible front losses (k, m)), ...]`` of a saved :class:`FrontTrace`."""
    with np.load(path) as d:
        evals, sizes, F = d["evals"], d["sizes"], d["F"]
    cuts = np.cumsum(sizes)[:-1]
    return list(zip(evals.tolist(), np.split(F, cuts) if len(sizes) else [], strict=True))


def write_run_front(
    problem: Any, res: Any, out: Path, trace: FrontTrace | None = None
) -> dict[str, Any] | None:
    """Write the feasible Pareto archive of a multi-objective run (``problem.objectives``,
    ``m >= 2``) to ``out`` (and its ``trace`` to :data:`TRACE_FILE`); ``None`` for a
    single-objective run. Returns the ``pareto`` entry of ``best.json``: objectives, size,
    knee index, knee gains and objectives (own units), the front's gains and objectives."""
    goals = tuple(getattr(problem, "objectives", ()))
    if len(goals) < 2 or res.pareto_f is None or np.ndim(res.pareto_f) != 2:
        return None
    ok = np.asarray(res.pareto_violation) == 0
    if not ok.any():
        ok = np.ones(len(res.pareto_f), dtype=bool)  # no feasible design: the least violating
    X, L = np.asarray(res.pareto_x)[ok], np.asarray(res.pareto_f)[ok]
    F = np.column_stack([g.from_loss(L[:, j]) for j, g in enumerate(goals)])
    labels = [goal_label(problem, g) for g in goals]
    k = knee_point(L)
    write_pareto(out, problem.space.names, X, labels, F, {"feasible": bool(ok.all())})
    files = ["pareto.csv", "pareto.json"]
    if trace is not None:
        trace.add(res.n_evals, res.pareto_f, res.pareto_violation)  # the final archive
        trace.save(Path(out) / TRACE_FILE)
        files.append(TRACE_FILE)
    return {
        "objectives": labels,
        "size": int(len(X)),
        "feasible": bool((np.asarray(res.pareto_violation) == 0).any()),
        "knee": k,
        "knee_x": X[k].tolist(),
        "knee_f": F[k].tolist(),
        "knee_loss": L[k].tolist(),
        "front_f": F.tolist(),
        "front_x": X.tolist(),
        "files": files,
    }


def report_fronts(
    runs: Mapping[str, Sequence[Mapping[str, Any]]], problem: Any, figdir: Path, slug: str
) -> list[str]:
    """Markdown lines and a figure of the fronts of a campaign group (``optimizer -> run
    records`` with a ``pareto`` entry): every run's front (2-D or 3-D, own units), the
    problem's reference designs evaluated on the same objectives (stars), and the knee of
    the union's non-dominated set (circle)."""
    from pidgym.optimizers.pareto import nondominated_mask

    fronts, labels, losses = [], [], []
    for opt, recs in runs.items():
        F = [
            np.asarray(r["pareto"]["front_f"])
            for r in recs
            if (r.get("pareto") or {}).get("front_f")
        ]
        if F:
            fronts.append(np.vstack(F))
            labels.append(f"{opt} ({len(F)} seeds)")
    if not fronts:
        return []
    rec = next(r for recs in runs.values() for r in recs if r.get("pareto"))
    axes = rec["pareto"]["objectives"]
    if len(axes) not in (2, 3):
        return [f"\n{len(axes)}-objective fronts are listed in each run's pareto.csv.\n"]
    goals = tuple(getattr(problem, "objectives", ())) if problem is not None else ()
    marks = {}
    if len(goals) == len(axes):
        for lab, x in problem.reference_gains().items():
            L, _ = goal_losses(problem, np.asarray(x, dtype=float)[None, :], 0)
            marks[lab] = np.array([g.from_loss(L[0, j]) for j, g in enumerate(goals)])
        losses = [np.column_stack([g.loss(F[:, j]) for j, g in enumerate(goals)]) for F in fronts]
    allF = np.vstack(fronts)
    allL = np.vstack(losses) if losses else allF
    nd = nondominated_mask(allL)
    k = int(np.flatnonzero(nd)[knee_point(allL[nd])])
    path = plot_front(
        fronts,
        labels,
        axes,
        Path(figdir) / f"{slug}_pareto.png",
        marks,
        allF[k],
        f"{slug}: Pareto fronts of every run",
    )
    md = ["\n### Pareto fronts\n", f"![Pareto fronts](figures/{path.name})\n"]
    knee = ", ".join(f"{a} = {v:.4g}" for a, v in zip(axes, allF[k], strict=True))
    md.append(f"Knee of the union (min-max scaled, closest to the ideal point): {knee}.\n")
    for lab, p in marks.items():
        dom = dominates(allL[nd], np.array([g.loss(p[j]) for j, g in enumerate(goals)]))
        md.append(f"{int(dom.sum())} of {int(nd.sum())} non-dominated designs dominate {lab}.\n")
    return md


def hv_band(curves: Sequence[np.ndarray], grid: np.ndarray) -> np.ndarray:
    """Median and IQR ``(len(grid), 3)`` = (q25, median, q75) of hypervolume curves
    (each ``(r, 2)`` = [evaluations, hv], a step function) on an evaluation ``grid``."""
    vals = []
    for c in curves:
        c = np.asarray(c, dtype=float)
        idx = np.searchsorted(c[:, 0], grid, side="right") - 1
        vals.append(np.where(idx >= 0, c[np.clip(idx, 0, None), 1], 0.0))
    return np.percentile(np.array(vals), [25, 50, 75], axis=0).T


def plot_front(
    fronts: Sequence[np.ndarray],
    labels: Sequence[str],
    axes: Sequence[str],
    path: Path,
    marks: Mapping[str, np.ndarray] | None = None,
    knee: np.ndarray | None = None,
    title: str = "",
) -> Path:
    """Scatter of 2-D or 3-D fronts (own units), reference designs as stars, knee circled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = len(axes)
    fig = plt.figure(figsize=(6.5, 5))
    ax = fig.add_subplot(111, projection="3d" if m == 3 else None)
    for F, lab in zip(fronts, labels, strict=True):
        F = np.atleast_2d(F)
        ax.scatter(*[F[:, j] for j in range(m)], s=12, alpha=0.7, label=lab)
    for lab, p in (marks or {}).items():
        ax.scatter(*[[p[j]] for j in range(m)], marker="*", s=220, c="k", label=lab)
    if knee is not None:
        ax.scatter(
            *[[knee[j]] for j in range(m)],
            s=160,
            facecolors="none",
            edgecolors="r",
            linewidths=2,
            label="knee",
        )
    ax.set_xlabel(axes[0])
    ax.set_ylabel(axes[1])
    if m == 3:
        ax.set_zlabel(axes[2])
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_hv(bands: Mapping[str, tuple[np.ndarray, np.ndarray]], path: Path, title: str) -> Path:
    """Hypervolume over evaluations: median line and IQR band per label
    (``label -> (grid, band (len, 3))``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for lab, (grid, band) in bands.items():
        ax.plot(grid, band[:, 1], label=f"{lab} (median)")
        ax.fill_between(grid, band[:, 0], band[:, 2], alpha=0.25)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("hypervolume")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


__all__ = [
    "TRACE_FILE",
    "FrontTrace",
    "load_trace",
    "dominates",
    "goal_label",
    "hv_band",
    "knee_point",
    "plot_front",
    "plot_hv",
    "report_fronts",
    "write_pareto",
    "write_run_front",
]
