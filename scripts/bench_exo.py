"""Benchmark of the exoskeleton closed loop: 2 s step test of the ``default`` preset (issue 17).

One evaluation = one 2 s episode (RK4 at 0.1 ms, 20,001 samples) of one gain set with every
metric, timed as ``gym.make_vec("ExoPID-v0", num_envs=N,
vectorization_mode="vector_entry_point").step`` wall time / N (and process CPU time / N,
summed over threads: the machine is shared). For N = 1, 10, 50, 200, 1000 the same
measurement runs, in subprocesses of this same run, on

* this tree (the row-block SIMD kernel),
* the previous kernel: ``git archive <--baseline>`` of the package extracted to a temporary
  directory (default: commit 7115a07, the last one with the per-row scalar kernel),
* the plain-numpy reference path of this tree (``PIDGYM_PURE_NUMPY=1``), on N = 2 rows of a
  ``--pure-t-end`` s episode, scaled per sample to the 2 s episode (it does not depend on N),

and reports the ratios, the peak RSS growth over the post-import, warm-cache baseline, and the
achieved Gflop/s (counted flop per RK4 step x 20,000 steps / the wall time per evaluation)
against :func:`bench_machine.matmul_gflops` measured in the same run.

    python scripts/bench_exo.py [--sizes 1 10 50 200 1000] [--baseline 7115a07] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))
from bench_machine import matmul_gflops, peak_rss_mib  # noqa: E402

DEFAULT_BASELINE = "7115a07"


# ---------------------------------------------------------------- worker (runs in a subprocess)
def worker(sizes: list[int], repeats: int, t_end: float | None) -> list[dict]:
    """Time the make_vec step at every N; returns one dict per N (ms per evaluation)."""
    import gymnasium as gym

    import pidgym  # noqa: F401  (registers the envs)

    if t_end is not None:
        return _worker_problem(sizes, t_end)
    warm = gym.make_vec("ExoPID-v0", num_envs=2, vectorization_mode="vector_entry_point")
    warm.reset(seed=0)
    t0 = time.perf_counter()
    warm.step(warm.action_space.sample())
    first_s = time.perf_counter() - t0
    warm.close()
    base_rss = peak_rss_mib()
    rows = []
    for n in sizes:
        env = gym.make_vec("ExoPID-v0", num_envs=n, vectorization_mode="vector_entry_point")
        env.reset(seed=0)
        env.action_space.seed(0)
        action = env.action_space.sample()
        walls, cpus = [], []
        for _ in range(repeats if n <= 200 else 1):
            w, c = time.perf_counter(), time.process_time()
            env.step(action)
            walls.append(time.perf_counter() - w)
            cpus.append(time.process_time() - c)
        env.close()
        rows.append(
            {
                "n": n,
                "ms_median": 1e3 * float(np.median(walls)) / n,
                "ms_best": 1e3 * min(walls) / n,
                "cpu_ms": 1e3 * float(np.median(cpus)) / n,
                "rss_growth_mib": peak_rss_mib() - base_rss,
                "load": os.getloadavg()[0],
            }
        )
    return [{"first_call_s": first_s}] + rows


def _worker_problem(sizes: list[int], t_end: float) -> list[dict]:
    """The plain-numpy reference: ``ExoProblem.evaluate`` (what the env step calls) on a
    ``t_end`` s episode of the ``default`` step test."""
    from pidgym.systems.exo.problem import ExoProblem
    from pidgym.systems.exo.scenarios import get_preset

    task = ExoProblem(preset=get_preset("default").with_changes(t_end=t_end))
    ctx = task.default_context()
    rows: list[dict] = [{"first_call_s": float("nan")}]
    for n in sizes:
        g = task.space.sample(np.random.default_rng(0), n)
        w, c = time.perf_counter(), time.process_time()
        task.evaluate(g, [ctx] * n)
        wall, cpu = time.perf_counter() - w, time.process_time() - c
        rows.append({"n": n, "ms_median": 1e3 * wall / n, "cpu_ms": 1e3 * cpu / n})
    return rows


def _run_worker(tree: Path, sizes: list[int], repeats: int, *, pure: bool = False,
                t_end: float | None = None, timeout: float = 3600) -> list[dict]:  # fmt: skip
    env = dict(os.environ, PYTHONPATH=str(tree), PIDGYM_PURE_NUMPY="1" if pure else "0")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--repeats", str(repeats)]
    cmd += ["--sizes", *map(str, sizes)]
    if t_end is not None:
        cmd += ["--pure-t-end", str(t_end)]
    out = subprocess.run(
        cmd, env=env, cwd=str(tree), capture_output=True, text=True, timeout=timeout, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _extract(rev: str, dest: Path) -> str:
    """``git archive`` of ``pidgym/`` at ``rev`` into ``dest``; returns the full commit."""
    full = subprocess.run(
        ["git", "rev-parse", rev], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    tar = dest / "src.tar"
    with open(tar, "wb") as fh:
        subprocess.run(["git", "archive", full, "pidgym"], cwd=ROOT, stdout=fh, check=True)
    with tarfile.open(tar) as tf:
        tf.extractall(dest, filter="data")
    return full


# ---------------------------------------------------------------- flop count
def count_flops() -> dict:
    """Floating-point operations per RK4 step and row, counted in the optimised LLVM IR.

    The closed-loop derivative (:func:`pidgym.systems.exo.block_rhs._rhs_block`, four per step) is
    compiled once more with the loop vectoriser off, and the scalar ``fadd/fsub/fmul/fdiv/
    fneg`` and ``floor`` of its row loop counted; the stage, update and check loops are counted
    by hand from their source (stages 3 x 10 x 2, update 10 x 7, check 14 x 2 + 10).
    """
    sys.path.insert(0, str(ROOT))  # this tree's kernel (never in a worker: it would shadow
    import numba  # the baseline's PYTHONPATH)

    from pidgym.systems.exo import block_layout as lay
    from pidgym.systems.exo import block_rhs as er

    numba.config.LOOP_VECTORIZE = 0

    @numba.njit(error_model="numpy")
    def rhs(nb, W):
        er._rhs_block(nb, W, lay.OX, lay.OHA, lay.OK1)

    W = np.ones(lay.NW * lay.BLK)
    rhs(lay.BLK, W)
    ir = "\n".join(rhs.inspect_llvm().values())
    body = ir.split("define", 1)[1] if "define" in ir else ir
    body = body.split("\ndefine", 1)[0]
    n_ops = len(re.findall(r"= (?:fadd|fsub|fmul|fdiv|fneg)[^\n]* double ", body))
    n_ops += len(re.findall(r"call double @llvm\.floor\.f64", body))
    numba.config.LOOP_VECTORIZE = 1
    small = 3 * 10 * 2 + 10 * 7 + 14 * 2 + 10
    return {"rhs_flop": n_ops, "step_flop": 4 * n_ops + small, "small_loops_flop": small}


# ---------------------------------------------------------------- step-size study
def dt_study(out: Path, n: int = 30, dts: tuple[float, ...] = (2e-4, 1e-4, 5e-5)) -> None:
    """Eq. (33) relative error of RK4 steps ``dts`` against 2.5e-5 s, ``default`` preset.

    Families: the nominal step test, the nominal sinusoid, and randomised mixed scenarios;
    ``n`` gain sets each, log-uniform in the box (seed 0), plus the paper's Z-N gains.
    """
    from pidgym.systems.exo.pid import PAPER_ZN_GAINS
    from pidgym.systems.exo.problem import ExoProblem

    rows = []
    print(
        f"step-size study, default preset, {n + 1} gain sets per family (max / median rel. error)"
    )
    for family in ("step", "sinusoid", "randomized"):
        task = ExoProblem(
            preset="default",
            test="mixed" if family == "randomized" else family,
            randomize=family == "randomized",
        )
        g = np.vstack([PAPER_ZN_GAINS, task.space.sample(np.random.default_rng(0), n)])
        rng = np.random.default_rng(1)
        ctxs = [task.draw_context(rng) for _ in range(n + 1)]
        ref = ExoProblem(preset=task.preset.with_changes(dt=2.5e-5)).evaluate(g, ctxs).cost
        line = f"  {family:<10}"
        for dt in dts:
            f = ExoProblem(preset=task.preset.with_changes(dt=dt)).evaluate(g, ctxs).cost
            rel = np.abs(f / ref - 1.0)
            rows.append(
                {
                    "family": family,
                    "dt": dt,
                    "max_rel": rel.max(),
                    "median_rel": np.median(rel),
                    "n_within_1pct": int((rel <= 0.01).sum()),
                    "n": n + 1,
                }
            )
            ok = int((rel <= 0.01).sum())
            line += f"  dt={dt:g}: {rel.max():.2e} / {np.median(rel):.1e} ({ok}/{n + 1} <1%)"
        print(line)
    with open(out / "exo_dt_study.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


# ---------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 10, 50, 200, 1000])
    ap.add_argument("--repeats", type=int, default=3, help="timing repeats for N <= 200")
    ap.add_argument(
        "--baseline", default=DEFAULT_BASELINE, help="git revision of the previous kernel"
    )
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--no-pure", action="store_true")
    ap.add_argument("--pure-t-end", type=float, default=0.05, help="s (pure reference episode)")
    ap.add_argument("--out", type=Path, default=Path("results/bench"))
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument(
        "--dt-study",
        action="store_true",
        help="also run the step-size study (eq. 33 vs a 2.5e-5 s reference, three families)",
    )
    args = ap.parse_args()
    if args.worker:
        t_end = args.pure_t_end if os.environ.get("PIDGYM_PURE_NUMPY") == "1" else None
        print(json.dumps(worker(args.sizes, args.repeats, t_end)))
        return

    commit = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    dirty = bool(
        subprocess.run(
            ["git", "status", "--porcelain", "pidgym"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
    )
    gf_before = matmul_gflops()
    print(f"numpy matmul: {gf_before:.1f} Gflop/s (same run, before)")
    new = _run_worker(ROOT, args.sizes, args.repeats)
    print(f"this tree: first call (compile or cache load) {new[0]['first_call_s']:.2f} s")
    old, base_commit = None, None
    if not args.no_baseline:
        with tempfile.TemporaryDirectory(prefix="bench_exo_") as tmp:
            base_commit = _extract(args.baseline, Path(tmp))
            old = _run_worker(Path(tmp), args.sizes, args.repeats)
        print(f"baseline {base_commit[:8]}: first call {old[0]['first_call_s']:.2f} s")
    pure_ms = None
    if not args.no_pure:
        pr = _run_worker(ROOT, [2], 1, pure=True, t_end=args.pure_t_end)
        pure_ms = pr[1]["cpu_ms"] * (2.0 / args.pure_t_end)  # per sample -> 2 s episode
        print(f"plain-numpy reference: {pure_ms / 1e3:.1f} s per 2 s evaluation (scaled)")
    gf_after = matmul_gflops()
    gf = max(gf_before, gf_after)
    flops = count_flops()
    ep_gflop = flops["step_flop"] * 20_000 / 1e9
    rows = []
    for k, r in enumerate(new[1:]):
        row = dict(r)
        row["gflops"] = ep_gflop / (r["ms_median"] / 1e3)
        row["pct_matmul"] = 100.0 * row["gflops"] / gf
        if old:
            o = old[1 + k]
            row["prev_ms"] = o["ms_median"]
            row["prev_cpu_ms"] = o["cpu_ms"]
            row["prev_rss_mib"] = o["rss_growth_mib"]
            row["x_prev"] = o["ms_median"] / r["ms_median"]
            row["x_prev_cpu"] = o["cpu_ms"] / r["cpu_ms"]
        if pure_ms:
            row["x_numpy"] = pure_ms / r["ms_median"]
        rows.append(row)
    head = ["N", "ms/eval", "best", "CPU ms", "RSS MiB", "prev ms", "prev CPU", "prev RSS",
            "x prev", "x prev CPU", "x numpy", "Gflop/s", "% matmul", "load"]  # fmt: skip
    print(" | ".join(head))
    for r in rows:
        keys = ["ms_median", "ms_best", "cpu_ms", "rss_growth_mib", "prev_ms", "prev_cpu_ms",
                "prev_rss_mib", "x_prev", "x_prev_cpu", "x_numpy", "gflops", "pct_matmul",
                "load"]  # fmt: skip
        cells = [r["n"]] + [r.get(k) for k in keys]
        print(" | ".join("-" if c is None else (f"{c:.3g}" if isinstance(c, float) else str(c))
                         for c in cells))  # fmt: skip
    print(
        f"flop per RK4 step and row: {flops['step_flop']} (4 x {flops['rhs_flop']} in the "
        f"derivative + {flops['small_loops_flop']}); {ep_gflop * 1e3:.1f} Mflop per evaluation; "
        f"matmul {gf_before:.1f} / {gf_after:.1f} Gflop/s (before / after)"
    )
    import numba

    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "bench_exo.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=sorted({k for r in rows for k in r}))
        w.writeheader()
        w.writerows(rows)
    prov = {
        "commit": commit,
        "dirty": dirty,
        "baseline_commit": base_commit,
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "numba": numba.__version__,
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "cpus": os.cpu_count(),
        "matmul_gflops": [gf_before, gf_after],
        "flops": flops,
        "pure_ms_per_eval": pure_ms,
        "first_call_s": [new[0]["first_call_s"], old[0]["first_call_s"] if old else None],
        "rows": rows,
    }  # fmt: skip
    with open(args.out / "bench_exo.json", "w") as fh:
        json.dump(prov, fh, indent=1)
    print(f"wrote {args.out / 'bench_exo.csv'} and .json")
    if args.dt_study:
        dt_study(args.out)


if __name__ == "__main__":
    main()
