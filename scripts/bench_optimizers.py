"""Benchmark of the pidgym optimisers: ask/tell overhead and final errors over seeds.

(a) **Overhead**: wall time per evaluation of the bare ``ask()/tell()`` cycle (and of
    :func:`pidgym.optimizers.minimize`) with a trivial fitness (``f = x_0``), population 50,
    dim 3 and 6, next to ``scipy.optimize.differential_evolution`` (``vectorized=True``,
    ``updating="deferred"``, population 50 via an ``init`` array, ``polish=False``) on the
    same budget. Best of ``--repeats`` runs. Goal: <= 2 us per evaluation.
(b) **Final error**: median and interquartile range of ``f(best)`` over ``--seeds`` seeds on
    shifted sphere, Rosenbrock, Rastrigin and Ackley (box [-5, 5]^dim, optimum 0.2-0.35 box
    widths off-centre per coordinate) at a fixed budget of ``--evals-per-dim`` x dim
    evaluations for *every* algorithm (IBAS gets ``max_iter = budget // 3``), with scipy's DE
    (its defaults: best1bin, popsize 15 x dim, Latin hypercube, dithered F; ``polish=False``,
    ``tol=0``, ``maxiter`` set to stay within the budget) and uniform random search as
    reference columns.

Usage::

    python scripts/bench_optimizers.py --out results/bench_optimizers [--seeds 25] [--quick]

Writes ``overhead.csv`` and ``errors.csv`` (plus ``provenance.json``) under ``--out`` and
prints both tables.
"""

from __future__ import annotations

import argparse
import csv
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

from pidgym.jsonio import write_json
from pidgym.optimizers import SearchSpace, make_optimizer, minimize
from pidgym.optimizers.benchmark_functions import FUNCTIONS, shifted_problem
from pidgym.provenance import provenance


@dataclass
class Args:
    out: Path = Path("results/bench_optimizers")
    """output folder for the CSV files"""
    seeds: int = 25
    """seeds per (algorithm, function, dim) in part (b)"""
    evals_per_dim: int = 1000
    """budget of part (b) per dimension (3000 evaluations in 3-D, 6000 in 6-D)"""
    overhead_evals: int = 50_000
    """evaluations per overhead measurement in part (a)"""
    repeats: int = 3
    """overhead repeats (the best is reported)"""
    quick: bool = False
    """a fast smoke run (few seeds, small budgets)"""
    part: str = "ab"
    """which parts to run: a (overhead), b (final errors) or ab"""


ALGOS = {
    "pso": ("pso", {}),
    "de": ("de", {}),
    "psode": ("psode", {}),
    "psode-async": ("psode", {"sync": False}),
    "ga": ("ga", {}),
    "bas": ("bas", {}),
    "ibas": ("ibas", {}),
}
POP = {"pso", "de", "psode", "psode-async", "ga"}


def _config(label: str, budget: int, overhead: bool) -> tuple[str, dict]:
    name, cfg = ALGOS[label]
    cfg = dict(cfg)
    if label in POP:
        cfg["pop_size"] = 50 if overhead or label != "ga" else cfg.get("pop_size", 30)
    if label == "ibas":
        cfg["max_iter"] = max(1, budget // 3)
    return name, cfg


def _trivial(X: np.ndarray) -> np.ndarray:
    return X[:, 0].copy()


def overhead_askt(label: str, dim: int, evals: int, repeats: int) -> tuple[float, float]:
    """Best-of-``repeats`` microseconds per evaluation: bare ask/tell loop, and minimize."""
    space = SearchSpace([-5.0] * dim, [5.0] * dim)
    name, cfg = _config(label, evals, overhead=True)
    best_loop = best_min = np.inf
    for r in range(repeats):
        opt = make_optimizer(name, space, seed=r, **cfg)
        n = 0
        t0 = time.perf_counter()
        while n < evals:
            X = opt.ask()
            opt.tell(X, _trivial(X))
            n += X.shape[0]
        best_loop = min(best_loop, (time.perf_counter() - t0) / n)
        t0 = time.perf_counter()
        res = minimize(_trivial, space, name, evals, seed=r, config=cfg, progress=False)
        best_min = min(best_min, (time.perf_counter() - t0) / res.n_evals)
    return best_loop * 1e6, best_min * 1e6


def overhead_scipy(dim: int, evals: int, repeats: int) -> float:
    bounds = [(-5.0, 5.0)] * dim
    best = np.inf
    for r in range(repeats):
        init = np.random.default_rng(r).uniform(-5.0, 5.0, (50, dim))
        count = [0]

        def f(X: np.ndarray, count: list[int] = count) -> np.ndarray:
            count[0] += X.shape[1]  # scipy's nfev counts calls, not rows, when vectorized
            return X[0].copy()

        t0 = time.perf_counter()
        differential_evolution(
            f,
            bounds,
            init=init,
            maxiter=evals // 50 - 1,
            tol=0.0,
            atol=0.0,
            polish=False,
            vectorized=True,
            updating="deferred",
            seed=r,
        )
        best = min(best, (time.perf_counter() - t0) / count[0])
    return best * 1e6


def scipy_de_error(prob, budget: int, seed: int) -> tuple[float, int]:
    dim = prob.space.dim
    popsize = 15
    maxiter = max(0, budget // (popsize * dim) - 1)
    bounds = list(zip(prob.space.lower, prob.space.upper, strict=True))
    count = [0]

    def f(X: np.ndarray) -> np.ndarray:
        count[0] += X.shape[1]  # scipy's nfev counts calls, not rows, when vectorized
        return prob(X.T)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = differential_evolution(
            f,
            bounds,
            popsize=popsize,
            maxiter=maxiter,
            tol=0.0,
            atol=0.0,
            polish=False,
            vectorized=True,
            updating="deferred",
            seed=seed,
        )
    return float(res.fun), count[0]


def main(args: Args) -> None:
    args.out.mkdir(parents=True, exist_ok=True)
    if args.quick:
        args.seeds, args.overhead_evals, args.repeats = 3, 5000, 1
    write_json(args.out / "provenance.json", {"provenance": provenance(), "args": vars(args)})

    if "a" in args.part:
        # ---------------------------------------------------------------- (a) overhead
        rows = []
        print("\n(a) ask/tell overhead, us per evaluation (trivial fitness, best of repeats)")
        print(f"{'algorithm':<13}{'dim':>4}{'batch':>7}{'ask/tell':>10}{'minimize':>10}")
        for dim in (3, 6):
            for label in ALGOS:
                loop, mini = overhead_askt(label, dim, args.overhead_evals, args.repeats)
                batch = {"bas": 3, "ibas": 3, "psode-async": 1}.get(label, 50)
                rows.append(
                    {
                        "algorithm": label,
                        "dim": dim,
                        "batch": batch,
                        "us_per_eval_asktell": loop,
                        "us_per_eval_minimize": mini,
                    }
                )
                print(f"{label:<13}{dim:>4}{batch:>7}{loop:>10.2f}{mini:>10.2f}")
            sp = overhead_scipy(dim, args.overhead_evals, args.repeats)
            rows.append(
                {
                    "algorithm": "scipy-de",
                    "dim": dim,
                    "batch": 50,
                    "us_per_eval_asktell": sp,
                    "us_per_eval_minimize": sp,
                }
            )
            print(f"{'scipy-de':<13}{dim:>4}{50:>7}{sp:>10.2f}{sp:>10.2f}")
        with open(args.out / "overhead.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)

    if "b" in args.part:
        # ---------------------------------------------------------------- (b) final errors
        erows = []
        labels = list(ALGOS) + ["scipy-de", "random"]
        for dim in (3, 6):
            budget = args.evals_per_dim * dim
            print(
                f"\n(b) final error f(best), median [IQR] over {args.seeds} seeds, "
                f"dim {dim}, budget {budget} evaluations"
            )
            print(f"{'function':<11}" + "".join(f"{lab:>28}" for lab in labels))
            for fn in FUNCTIONS:
                line = f"{fn:<11}"
                for label in labels:
                    errs, nfev = [], []
                    t0 = time.perf_counter()
                    for s in range(args.seeds):
                        prob = shifted_problem(fn, dim, s)
                        if label == "scipy-de":
                            e, n = scipy_de_error(prob, budget, s)
                        elif label == "random":
                            X = prob.space.sample(np.random.default_rng(1000 + s), budget)
                            e, n = float(prob(X).min()), budget
                        else:
                            name, cfg = _config(label, budget, overhead=False)
                            res = minimize(prob, prob.space, name, budget, seed=s, config=cfg)
                            e, n = res.best_f, res.n_evals
                        errs.append(e)
                        nfev.append(n)
                    q1, med, q3 = np.percentile(errs, [25, 50, 75])
                    erows.append(
                        {
                            "function": fn,
                            "dim": dim,
                            "algorithm": label,
                            "budget": budget,
                            "median": med,
                            "q1": q1,
                            "q3": q3,
                            "iqr": q3 - q1,
                            "min": min(errs),
                            "max": max(errs),
                            "mean_evals": float(np.mean(nfev)),
                            "seeds": args.seeds,
                            "seconds": time.perf_counter() - t0,
                        }
                    )
                    line += f"{f'{med:.2e} [{q1:.1e}, {q3:.1e}]':>28}"
                print(line, flush=True)
        with open(args.out / "errors.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(erows[0]))
            w.writeheader()
            w.writerows(erows)
    print(f"\nwrote the CSV files under {args.out}")


def parse() -> Args:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    d = Args()
    p.add_argument("--out", type=Path, default=d.out)
    p.add_argument("--seeds", type=int, default=d.seeds)
    p.add_argument("--evals-per-dim", type=int, default=d.evals_per_dim)
    p.add_argument("--overhead-evals", type=int, default=d.overhead_evals)
    p.add_argument("--repeats", type=int, default=d.repeats)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--part", choices=["a", "b", "ab"], default=d.part)
    return Args(**vars(p.parse_args()))


if __name__ == "__main__":
    main(parse())
