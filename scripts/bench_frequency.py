"""Time the Monje cost and the ``delta-monje`` tuning run (issue 17, item 3).

Usage::

    python scripts/bench_frequency.py [--repeat 50] [--seed 0] [--grid 2000]
                                      [--k-sweep] [--tune] [--baseline COMMIT]
                                      [--tune-repeat 2]

Prints, in one run:

* the same-run numpy matmul throughput (``scripts/bench_machine.py:matmul_gflops``);
* ms per call and per candidate of :func:`pidgym.systems.delta.monje.monje_evaluate` at
  N = 1, 10, 50 for the compiled kernel (default engine) and the vectorised numpy block
  (``engine="numpy"``, the previous path), their ratio, and the kernel's achieved Gflop/s
  (flops counted by hand from :mod:`pidgym.systems.delta.monje_kernel`: :data:`FLOP_GRID` per
  grid point, :data:`FLOP_REST` per candidate for refinements, zoom searches and J; a
  transcendental function counts as one flop) as a fraction of the matmul figure;
* the python-control reference path per candidate;
* with ``--k-sweep``: the in-process psode optimisation of ``delta-monje`` (defaults) for
  ``resample_candidates`` k = 1, 2, 4, 8 (time, constraint calls, candidate rows, best J);
* with ``--tune``: the wall (and CPU) time of ``pidgym tune delta-monje --optimizer psode``
  (defaults, output to a temporary folder, warm kernel cache: one untimed run first) for this
  checkout
  and, with ``--baseline COMMIT``, for that commit exported with ``git archive`` into a
  temporary folder (the "before" measured in the same run).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pidgym.controllers.pid import PIDGains, tf_eq23
from pidgym.problems import make_fitness
from pidgym.systems.delta.monje import MonjeSpec, monje_evaluate, monje_evaluate_control

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_machine import matmul_gflops  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FLOP_GRID = 32
"""Flops per grid point of the kernel's scan (L = (p + jq)/e, |L|², |1 + L|², 4 comparisons)."""
FLOP_REST = 9_000
"""Flops per candidate outside the scan: Newton refinements (~6 iterations of ~30 per
crossing), 4 zoom searches of 66 evaluations of ~20, J on 201 points of ~13, the rest."""


def _population(seed: int, n: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    kp = 10 ** rng.uniform(0, 4, n)  # the search box of docs/campaigns.md, log-uniform
    ti = 10 ** rng.uniform(-2, np.log10(2e3), n)
    td = 10 ** rng.uniform(-4, 0, n)
    return kp, ti, td, tf_eq23(ti, td)


def _median_call(fn, repeat: int) -> float:
    fn()  # warm-up (and compile or cache load)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _tune_wall(cwd: Path, repeat: int) -> tuple[float, float]:
    """Best wall time and CPU time (s) of the default psode delta-monje tuning run in ``cwd``."""
    best, best_cpu = np.inf, np.inf
    env = dict(os.environ, PYTHONPATH=str(cwd))
    for i in range(repeat + 1):  # the first run warms the kernel cache (untimed)
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "pidgym", "tune", "delta-monje", "--optimizer", "psode"]
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run(
                [*cmd, "--out", str(Path(tmp) / "run")],
                cwd=cwd,
                env=env,
                check=True,
                capture_output=True,
            )
            wall = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
            if i:
                best, best_cpu = min(best, wall), min(best_cpu, cpu)
    return float(best), float(best_cpu)


def _k_sweep(ks: tuple[int, ...]) -> None:
    """In-process psode delta-monje optimisation (defaults, no record) for each ``k``."""
    from pidgym.optimizers import base, minimize
    from pidgym.problems import make_problem

    calls = [0, 0]
    orig = base.Optimizer._constraint_violation

    def counted(self, X):  # noqa: ANN001, ANN202
        calls[0] += 1
        calls[1] += X.shape[0]
        return orig(self, X)

    base.Optimizer._constraint_violation = counted
    try:
        print("    k | optimise s | constraint calls | candidate rows | best J | feasible")
        for k in ks:
            p = make_problem("delta-monje")
            calls[:] = [0, 0]
            cfg = {**p.optimizer_defaults, "resample_candidates": k}
            t0 = time.perf_counter()
            res = minimize(
                make_fitness(p, 0), p.space, "psode", 2500, seed=0, constraint=p.constraint,
                config=cfg,
            )  # fmt: skip
            dt = time.perf_counter() - t0
            print(
                f"{k:5d} | {dt:10.2f} | {calls[0]:16d} | {calls[1]:14d} | {res.best_f:.6g} | "
                f"{res.feasible}"
            )
    finally:
        base.Optimizer._constraint_violation = orig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=2000, help="frequency grid points")
    ap.add_argument("--repeat", type=int, default=50, help="timed calls per size")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tune", action="store_true", help="also time the tuning run")
    ap.add_argument("--baseline", default=None, help="commit to time the tuning run of too")
    ap.add_argument("--tune-repeat", type=int, default=2, help="timed tuning runs (best)")
    ap.add_argument("--k-sweep", action="store_true", help="optimise with k = 1, 2, 4, 8")
    args = ap.parse_args()

    gf = matmul_gflops()
    print(f"numpy matmul (same run): {gf:.1f} Gflop/s; load average {os.getloadavg()[0]:.2f}")
    spec = MonjeSpec(n_grid=args.grid)
    kp, ti, td, tf = _population(args.seed, 50)
    flop = FLOP_GRID * args.grid + FLOP_REST
    print(f"Monje cost, {args.grid}-point grid, ~{flop / 1e3:.0f} kflop per candidate")
    print("    N | kernel ms/call | ms/cand | numpy ms/call | ms/cand | numpy/kernel | Gflop/s")
    for n in (1, 10, 50):
        cols = [a[:n] for a in (kp, ti, td, tf)]
        tk = _median_call(lambda c=cols: monje_evaluate(*c, spec=spec), args.repeat)
        tn = _median_call(lambda c=cols: monje_evaluate(*c, spec=spec, engine="numpy"), 10)
        g = flop * n / tk / 1e9
        print(
            f"{n:5d} | {1e3 * tk:14.3f} | {1e3 * tk / n:7.4f} | {1e3 * tn:13.2f} | "
            f"{1e3 * tn / n:7.3f} | {tn / tk:12.1f} | {g:5.2f} ({100 * g / gf:.1f} % of matmul)"
        )
    k = 5
    t0 = time.perf_counter()
    for i in range(k):
        monje_evaluate_control(PIDGains.standard(kp[i], ti[i], td[i], tf[i]), spec)
    print(f"python-control reference path: {1e3 * (time.perf_counter() - t0) / k:.1f} ms/cand")

    if args.k_sweep:
        _k_sweep((1, 2, 4, 8))
    if args.tune:
        now, cpu = _tune_wall(ROOT, args.tune_repeat)
        print(
            f"pidgym tune delta-monje --optimizer psode (this checkout): {now:.2f} s wall, "
            f"{cpu:.2f} s CPU; load average {os.getloadavg()[0]:.2f}"
        )
        if args.baseline:
            with tempfile.TemporaryDirectory() as tmp:
                arch = subprocess.run(
                    ["git", "-C", str(ROOT), "archive", args.baseline],
                    check=True,
                    capture_output=True,
                ).stdout
                subprocess.run(["tar", "-x", "-C", tmp], input=arch, check=True)
                old, old_cpu = _tune_wall(Path(tmp), args.tune_repeat)
            print(
                f"same at {args.baseline}: {old:.2f} s wall, {old_cpu:.2f} s CPU; speed-up "
                f"{old / now:.1f}x wall, {old_cpu / cpu:.1f}x CPU"
            )


if __name__ == "__main__":
    main()
