"""Step-size study of the Delta closed loop (issue 5, item 2).

For each scenario family (``nominal``, ``robust``, ``payload``) the same ``--n`` gain sets are
simulated over the full 12 s Table III path with ``1, 2, 4, 5, 10`` RK4 sub-steps per 1 ms
control period (h = 1, 0.5, 0.25, 0.2, 0.1 ms) and against the reference ``--ref-substeps``
(default 20, h = 0.05 ms). The noise realisation is shared (it is drawn per control sample).

Gain sets: the paper's (Kp = 1853.4, Ti = 1073.7 s, Td = 0.0413 s, Tf from eq. 23) plus
``n - 1`` drawn log-uniformly from Kp in [200, 8000] 1/s², Ti in [0.05, 2000] s,
Td in [0.005, 0.2] s (a box around the tuned region that contains fast, slow, oscillatory
and diverging loops), seeded.

Criterion (issue 5): the default sub-step is the largest whose per-joint RMS joint errors
stay within 1 % of the reference for every gain set that does not diverge at the reference,
in all three families, and whose divergence verdict equals the reference's for every set.
The script also reports the Cartesian RMS and the episode cost deviations.

Usage::

    python scripts/step_size_study.py [--n 50] [--seed 0] [--out results]

Writes ``<out>/step_size_study.csv`` (one line per family and step) and
``<out>/step_size_study.json`` (the same plus provenance), and prints a table.
"""

from __future__ import annotations

import argparse
import csv
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from pidgym.controllers.pid import PIDGains, tf_eq23
from pidgym.jsonio import write_json
from pidgym.provenance import provenance
from pidgym.systems.delta.episode import evaluate_delta
from pidgym.systems.delta.scenarios import make_scenario

FAMILIES = ("nominal", "robust", "payload")
SUBSTEPS = (1, 2, 4, 5, 10)
PAPER = (1853.4, 1073.7, 0.0413)
BOX = {"kp": (200.0, 8000.0), "ti": (0.05, 2000.0), "td": (0.005, 0.2)}


def gain_sets(n: int, seed: int) -> np.ndarray:
    """``(n, 3)`` standard-form gains ``(kp, ti, td)``: the paper's first, then log-uniform."""
    rng = np.random.default_rng(seed)
    cols = [10 ** rng.uniform(np.log10(lo), np.log10(hi), n - 1) for lo, hi in BOX.values()]
    return np.vstack([np.array(PAPER), np.column_stack(cols)])


def run(x: np.ndarray, family: str, substeps: int) -> dict[str, np.ndarray]:
    sc = replace(make_scenario(family), substeps=substeps)
    gains = PIDGains.standard(x[:, 0], x[:, 1], x[:, 2], tf_eq23(x[:, 1], x[:, 2]))
    seeds = np.arange(x.shape[0]) + 1000
    ev = evaluate_delta(gains, [sc] * x.shape[0], seeds, spec=None)
    return {
        "rms_joint": ev.metrics["rms_joint_deg"],
        "rms_cart": ev.metrics["rms_cartesian_mm"],
        "cost": ev.cost,
        "diverged": ev.diverged,
    }


def rel_dev(a: np.ndarray, ref: np.ndarray, rows: np.ndarray) -> float:
    """Largest ``|a - ref| / |ref|`` over the rows ``rows`` (all columns)."""
    if not rows.any():
        return float("nan")
    return float(np.max(np.abs(a[rows] - ref[rows]) / np.abs(ref[rows])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="gain sets per family")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ref-substeps", type=int, default=20, help="reference sub-steps (0.05 ms)")
    ap.add_argument("--tol", type=float, default=0.01, help="relative RMS tolerance")
    ap.add_argument("--out", default="results")
    args = ap.parse_args()

    x = gain_sets(args.n, args.seed)
    rows = []
    verdict: dict[int, bool] = {s: True for s in SUBSTEPS}
    for fam in FAMILIES:
        t0 = time.perf_counter()
        ref = run(x, fam, args.ref_substeps)
        t_ref = time.perf_counter() - t0
        ok = ~ref["diverged"]
        for s in SUBSTEPS:
            t0 = time.perf_counter()
            r = run(x, fam, s)
            dt = time.perf_counter() - t0
            same_div = bool(np.array_equal(r["diverged"], ref["diverged"]))
            both = ok & ~r["diverged"]
            d_joint = rel_dev(r["rms_joint"], ref["rms_joint"], both)
            d_cart = rel_dev(r["rms_cart"], ref["rms_cart"], both)
            d_cost = rel_dev(r["cost"][:, None], ref["cost"][:, None], both)
            d_paper = rel_dev(r["rms_joint"][:1], ref["rms_joint"][:1], np.array([bool(ok[0])]))
            passed = same_div and d_joint <= args.tol
            verdict[s] &= passed
            rows.append(
                {
                    "family": fam,
                    "substeps": s,
                    "h_ms": 1e3 * 1e-3 / s,
                    "n_sets": int(x.shape[0]),
                    "n_stable_ref": int(ok.sum()),
                    "same_divergence": same_div,
                    "max_rel_dev_rms_joint": d_joint,
                    "max_rel_dev_rms_cartesian": d_cart,
                    "max_rel_dev_cost": d_cost,
                    "rel_dev_rms_joint_paper_gains": d_paper,
                    "pass_1pct": passed,
                    "seconds": dt,
                    "reference_seconds": t_ref,
                }
            )
            print(
                f"{fam:8s} h={1.0 / s:5.3f} ms  stable {int(ok.sum()):3d}/{x.shape[0]}  "
                f"same div {same_div!s:5s}  max rel dev RMS joint {d_joint:.2e}  "
                f"cart {d_cart:.2e}  cost {d_cost:.2e}  paper {d_paper:.2e}  "
                f"{'PASS' if passed else 'FAIL'}  ({dt:.1f} s, ref {t_ref:.1f} s)"
            )
    passing = [s for s in SUBSTEPS if verdict[s]]
    chosen = min(passing) if passing else None
    if chosen is None:
        print(f"no tested sub-step meets the {100 * args.tol:g} % criterion in every family")
    else:
        print(
            f"largest step meeting the {100 * args.tol:g} % criterion in all families: "
            f"substeps = {chosen} (h = {1.0 / chosen:g} ms)"
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "step_size_study.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    write_json(
        out / "step_size_study.json",
        {
            "rows": rows,
            "chosen_substeps": chosen,
            "tolerance": args.tol,
            "reference_substeps": args.ref_substeps,
            "gain_sets": x.tolist(),
            "provenance": provenance(),
        },
    )
    print(f"wrote {out / 'step_size_study.csv'} and {out / 'step_size_study.json'}")


if __name__ == "__main__":
    main()
