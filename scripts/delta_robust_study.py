"""The robust Delta study (issue 14 item 5): Monje's problem with gain-margin and Ms goals,
worst case over the Table V mass set, NSGA-II fronts, held-out robust tracking.

Problem: ``delta-monje`` (the paper's specs (a)-(e), re-drawn until feasible) plus the hard
goals ``gm>=6db`` and ``ms<=2`` (≈ 6 dB) on every loop of the model set ``table-v`` (Table V
plant, payload 0-0.5 kg, each mass ×0.8-1.25: nominal + 8 seeded draws), objectives
flat-phase J and Ms, both worst case over the model set (docs/goals.md). NSGA-II with
``pop_size = 50`` at the paper's budget 50 × 50 = 2,500 and at 3× (7,500), seeds 0..S-1.
Each final front design is then simulated in the robust scenario on the first 20 held-out
noise seeds (the problem's held-out stream, never a tuning seed); the three axes are
J, held-out mean RMS joint error (deg) and Ms, and each front is compared with the paper's
eq. 32 gains on the same three numbers.

``python scripts/delta_robust_study.py [--seeds 10] [--budgets 2500,7500] [--out DIR]``
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from pidgym.optimizers import minimize
from pidgym.optimizers.hypervolume import hypervolume
from pidgym.optimizers.pareto import nondominated_mask
from pidgym.problems import goal_losses, heldout_scenarios, make_fitness, make_problem
from pidgym.tuning.pareto import dominates, hv_band, knee_point, plot_front, plot_hv

GOALS = "gm>=6db;ms<=2"
OBJECTIVES = "j,ms"
REF = np.array([0.05, 2.0])  # (J rad²·rad/s, Ms): beyond every front seen; Ms cap 2


def heldout_rms(problem, X: np.ndarray, n: int) -> np.ndarray:
    """Mean over ``n`` held-out noise seeds of the robust-scenario mean RMS joint error (deg);
    a diverged episode counts its documented penalty cost."""
    ctxs, seeds = heldout_scenarios(problem, n, exclude=0)
    k = X.shape[0]
    rows = np.repeat(X, n, axis=0)
    batch = problem.evaluate(rows, [c for _ in range(k) for c in ctxs], np.tile(seeds, k))
    return batch.cost.reshape(k, n).mean(axis=1), batch.diverged.reshape(k, n).sum(axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first..first+seeds-1")
    ap.add_argument("--heldout", type=int, default=20)
    ap.add_argument("--budgets", default="2500,7500")
    ap.add_argument("--out", type=Path, default=Path("docs/results/delta-robust"))
    ap.add_argument("--max-designs", type=int, default=40, help="front designs simulated")
    ap.add_argument("--report", action="store_true", help="only merge runs_*.json and plot")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    problem = make_problem(
        "delta-monje", goals=GOALS, objectives=OBJECTIVES, model_set="table-v", frequency=False
    )
    paper = problem.reference_gains()["paper eq. 32"][None, :]
    Fp, Vp = goal_losses(problem, paper, 0)
    rms_p, div_p = heldout_rms(problem, paper, a.heldout)
    paper3 = np.array([Fp[0, 0], rms_p[0], Fp[0, 1]])
    if a.report:
        report(a, problem, paper, paper3, Vp, div_p)
        return
    fitness = make_fitness(problem, 0)
    runs, curves = [], {}
    for budget in (int(b) for b in a.budgets.split(",")):
        curves[budget] = []
        for seed in range(a.first_seed, a.first_seed + a.seeds):
            t0 = time.perf_counter()
            res = minimize(
                fitness,
                problem.space,
                "nsga2",
                budget,
                seed=seed,
                config={"pop_size": 50},
                constraint=problem.constraint,
                ref_point=REF,
            )
            t_opt = time.perf_counter() - t0
            ok = res.pareto_violation == 0
            X, F = res.pareto_x[ok], res.pareto_f[ok]
            if len(X) > a.max_designs:  # held-out simulation of an even spread along J
                keep = np.argsort(F[:, 0])[np.linspace(0, len(X) - 1, a.max_designs).astype(int)]
                X, F = X[keep], F[keep]
            rms, div = heldout_rms(problem, X, a.heldout)
            F3 = np.column_stack([F[:, 0], rms, F[:, 1]])
            nd = nondominated_mask(F3)
            dom = dominates(F3, paper3)
            better_all = np.all(F3 < paper3, axis=1)
            runs.append(
                {
                    "budget": budget,
                    "seed": seed,
                    "optimize_s": t_opt,
                    "total_s": time.perf_counter() - t0,
                    "archive_size": int(ok.sum()),
                    "front_size": int(len(F)),
                    "front3_size": int(nd.sum()),
                    "hypervolume": float(hypervolume(res.pareto_f[ok], REF)) if ok.any() else 0.0,
                    "n_dominating_paper": int(dom.sum()),
                    "n_better_on_all_three": int(better_all.sum()),
                    "heldout_diverged_episodes": int(div.sum()),
                    "x": X.tolist(),
                    "f3": F3.tolist(),
                    "knee3": int(knee_point(F3)) if len(F3) else None,
                }
            )
            curves[budget].append(res.hypervolume)
            r = runs[-1]
            print(
                f"budget {budget} seed {seed}: {r['optimize_s']:.1f}+"
                f"{r['total_s'] - r['optimize_s']:.1f} s, front {r['front_size']}, "
                f"HV {r['hypervolume']:.5f}, dominate paper {r['n_dominating_paper']}, "
                f"better on all three {r['n_better_on_all_three']}",
                flush=True,
            )
    for budget in curves:
        part = {
            "runs": [r for r in runs if r["budget"] == budget],
            "curves": [np.asarray(c).tolist() for c in curves[budget]],
        }
        suffix = f"_{a.first_seed}" if a.first_seed else ""
        (a.out / f"runs_{budget}{suffix}.json").write_text(json.dumps(part), encoding="utf-8")
    report(a, problem, paper, paper3, Vp, div_p)


def report(a, problem, paper, paper3, Vp, div_p) -> None:
    """Merge every ``runs_*.json`` in ``a.out`` into ``summary.json`` and the figures."""
    runs, curves = [], {}
    for f in sorted(a.out.glob("runs_*.json")):
        part = json.loads(f.read_text(encoding="utf-8"))
        runs += part["runs"]
        b = part["runs"][0]["budget"]
        curves.setdefault(b, []).extend(np.array(c) for c in part["curves"])
    summary = {
        "problem": problem.describe(),
        "goals": GOALS,
        "objectives": ["J (rad²·rad/s, worst model)", "held-out RMS (deg)", "Ms (worst model)"],
        "ref_point": REF.tolist(),
        "heldout_seeds": a.heldout,
        "paper": {
            "x": paper[0].tolist(),
            "f3": paper3.tolist(),
            "goal_violations": Vp[0].tolist(),
            "heldout_diverged": int(div_p[0]),
        },
        "runs": [{k: v for k, v in r.items() if k != "x"} for r in runs],
    }
    by_b = {}
    for budget in curves:
        rs = [r for r in runs if r["budget"] == budget]
        hv = np.array([r["hypervolume"] for r in rs])
        by_b[budget] = {
            "seeds": len(rs),
            "hv_median": float(np.median(hv)),
            "hv_iqr": float(np.subtract(*np.percentile(hv, [75, 25]))),
            "front_size_median": float(np.median([r["front_size"] for r in rs])),
            "dominating_paper_total": int(sum(r["n_dominating_paper"] for r in rs)),
            "dominating_paper_runs": int(sum(r["n_dominating_paper"] > 0 for r in rs)),
            "better_on_all_three_total": int(sum(r["n_better_on_all_three"] for r in rs)),
            "designs_total": int(sum(r["front_size"] for r in rs)),
            "optimize_s_median": float(np.median([r["optimize_s"] for r in rs])),
        }
        allF = np.vstack([np.array(r["f3"]) for r in rs if r["f3"]])
        two = np.all(allF[:, [0, 2]] <= paper3[[0, 2]], axis=1)
        by_b[budget].update(
            {
                "dominating_paper_on_j_ms": int(two.sum()),
                "rms_min": float(allF[:, 1].min()),
                "rms_min_among_j_ms_dominating": float(allF[two, 1].min()) if two.any() else None,
                "j_min": float(allF[:, 0].min()),
                "ms_min": float(allF[:, 2].min()),
            }
        )
    summary["by_budget"] = by_b
    (a.out / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    # figures
    axes3 = ["J worst (rad²·rad/s)", "held-out RMS (deg)", "Ms worst"]
    for budget in curves:
        rs = [r for r in runs if r["budget"] == budget]
        allF = np.vstack([np.array(r["f3"]) for r in rs if r["f3"]])
        nd = nondominated_mask(allF)
        k = knee_point(allF[nd])
        plot_front(
            [allF[nd][:, [0, 2]]],
            [f"union of {len(rs)} seeds"],
            [axes3[0], axes3[2]],
            a.out / f"front_j_ms_{budget}.png",
            {"paper eq. 32": paper3[[0, 2]]},
            allF[nd][k, [0, 2]],
            f"NSGA-II {budget} evals, worst case over table-v",
        )
        plot_front(
            [allF[nd]],
            ["non-dominated (3 axes)"],
            axes3,
            a.out / f"front3_{budget}.png",
            {"paper eq. 32": paper3},
            allF[nd][k],
            f"NSGA-II {budget} evals",
        )
    grid = np.linspace(50, max(curves), 200)
    bands = {f"{b} evals": (grid[grid <= b], hv_band(curves[b], grid[grid <= b])) for b in curves}
    plot_hv(
        bands,
        a.out / "hypervolume.png",
        f"hypervolume (J, Ms) vs ref {REF.tolist()}, "
        + ", ".join(f"{b}: {len(c)} seeds" for b, c in curves.items())
        + "; median and IQR",
    )
    print(json.dumps(by_b, indent=1))


if __name__ == "__main__":
    main()
