"""Is the exoskeleton a tuning problem worth solving? The eq. (33) landscape over a gain grid.

Evaluates a coarse log-spaced grid (``--levels`` values per gain, bounds included) over the
whole 6-D LB/UB box on the step test of each preset, counts the diverged runs, and reports,
over the runs that did not diverge: min, max, ratio max/min, and how the best grid point
compares with the paper's Z-N gains and with the gains of our own Z-N procedure (issue 4
item 5). Saves ``exo_landscape_<preset>.png`` and ``exo_landscape.json`` in ``--out``.

    python scripts/exo_landscape.py --levels 4 --out results/exo_landscape
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np

from pidgym.errors import ConfigError
from pidgym.jsonio import write_json
from pidgym.provenance import provenance
from pidgym.systems.exo.pid import PAPER_ZN_GAINS
from pidgym.systems.exo.plots import plot_landscape
from pidgym.systems.exo.problem import ExoProblem, exo_ziegler_nichols


def grid_points(task: ExoProblem, levels: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """All ``levels**6`` grid points ``(n, 6)`` and the per-gain level values."""
    lv = [
        np.geomspace(lo, hi, levels)
        for lo, hi in zip(task.space.lower, task.space.upper, strict=True)
    ]
    pts = np.array(list(itertools.product(*lv)))
    return pts, lv


def landscape(preset: str, levels: int, out: Path) -> dict:
    task = ExoProblem(preset=preset, test="step")
    pts, lv = grid_points(task, levels)
    ctx = task.default_context()
    t0 = time.perf_counter()
    b = task.evaluate(pts, [ctx] * len(pts))
    elapsed = time.perf_counter() - t0
    ok = ~b.diverged
    f = b.cost[ok]
    refs = {"paper Z-N": PAPER_ZN_GAINS}
    zn_note = None
    try:
        ours, ult = exo_ziegler_nichols(preset)
        refs["our Z-N"] = ours
        zn_note = [{"ku": u.ku, "tu_s": u.tu} for u in ult]
    except ConfigError as exc:
        zn_note = str(exc)
    rb = task.evaluate(np.stack(list(refs.values())), [ctx] * len(refs))
    ref_costs = {k: float(rb.cost[i]) for i, k in enumerate(refs)}
    best = int(np.argmin(np.where(ok, b.cost, np.inf)))
    summary = {
        "preset": preset,
        "levels": levels,
        "n_points": int(len(pts)),
        "n_diverged": int((~ok).sum()),
        "seconds": elapsed,
        "ms_per_eval": 1e3 * elapsed / len(pts),
        "cost_min": float(f.min()) if f.size else None,
        "cost_max": float(f.max()) if f.size else None,
        "cost_median": float(np.median(f)) if f.size else None,
        "ratio_max_over_min": float(f.max() / f.min()) if f.size else None,
        "best_gains": dict(zip(task.space.names, pts[best].tolist(), strict=True)),
        "best_cost": float(b.cost[best]),
        "reference_costs": ref_costs,
        "margin_best_vs_reference": {k: v / float(b.cost[best]) for k, v in ref_costs.items()},
        "reference_gains": {k: v.tolist() for k, v in refs.items()},
        "our_zn_ultimate": zn_note,
    }
    # 2-D view: Kp and Kd equal on both joints, best cost over everything else
    z = np.full((levels, levels), np.nan)
    for a in range(levels):
        for c in range(levels):
            sel = ok & np.isclose(pts[:, 0], lv[0][a]) & np.isclose(pts[:, 3], lv[0][a])
            sel &= np.isclose(pts[:, 2], lv[2][c]) & np.isclose(pts[:, 5], lv[2][c])
            if sel.any():
                z[c, a] = b.cost[sel].min()
    plot_landscape(
        b.cost,
        b.diverged,
        ref_costs,
        f"eq. (33) step cost over a {levels}^6 grid, preset {preset!r}",
        out / f"exo_landscape_{preset}.png",
        grid_2d=(lv[0], lv[2], z),
    )
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, default=4, help="grid values per gain (default 4)")
    ap.add_argument(
        "--presets", nargs="+", default=["default", "paper"], choices=["default", "paper"]
    )
    ap.add_argument("--out", type=Path, default=Path("results/exo_landscape"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    for preset in args.presets:
        s = landscape(preset, args.levels, args.out)
        results.append(s)
        print(
            f"== preset {preset!r}: {s['n_points']} grid points in {s['seconds']:.1f} s "
            f"({s['ms_per_eval']:.1f} ms/eval), {s['n_diverged']} diverged"
        )
        if s["cost_min"] is not None:
            print(
                f"   converged cost: min {s['cost_min']:.3e}  median {s['cost_median']:.3e}  "
                f"max {s['cost_max']:.3e}  ratio {s['ratio_max_over_min']:.3g}"
            )
        print(f"   best grid point {s['best_gains']} cost {s['best_cost']:.3e}")
        for k, v in s["reference_costs"].items():
            print(
                f"   {k}: cost {v:.3e}  (best grid point is "
                f"{s['margin_best_vs_reference'][k]:.3g}x lower)"
            )
        if isinstance(s["our_zn_ultimate"], str):
            print(f"   our Z-N: {s['our_zn_ultimate']}")
    write_json(args.out / "exo_landscape.json", {"results": results, "provenance": provenance()})
    print(f"wrote {args.out}/exo_landscape.json and the PNGs")


if __name__ == "__main__":
    main()
