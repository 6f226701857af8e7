"""Benchmark of the Delta closed loop as the environments see it (issue 17, items 1 and 4).

Definition. One *evaluation* = one step of ``gym.make_vec("DeltaPID-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` per sub-env, default options: one full 12 s Table III
episode of the ``robust`` scenario (Ts = 1 ms, Table V plant, ±0.1° noise, 0.5 N·m
disturbances) with every tracking metric and the Monje frequency figures. The actions are gain
sets within ×/÷ 1.35 of the paper's (seeded, none diverges). For N = 1, 50, 200, 1000 it prints

* wall ms per evaluation (median and best of the repeats) and CPU ms per evaluation summed over
  threads (``time.process_time``; on the loaded shared machine the steadier figure);
* achieved Gflop/s, counting **26.5 Mflop per episode** (the issue's count: 2,210 flop per
  control sample × 12,001 samples, sin/cos counted as the 30 calls it lists), against numpy's
  float64 matmul Gflop/s measured in the same run (``bench_machine.matmul_gflops``);
* the ratio to the previous kernel: the same measurement in a fresh process importing the
  package of ``--previous`` (default: the commit before the row-block kernel, extracted with
  ``git archive`` into a temporary directory), and to the plain-numpy reference path
  (``PIDGYM_PURE_NUMPY=1``, ``--pure-rows`` rows over the first ``--pure-horizon`` s of the path,
  scaled per row-sample to the 12 s episode);
* peak RSS growth at N = 1000 over the warm baseline (a fresh process, after one warm step at
  N = 2), for this tree and the previous one.

With ``--structures N`` it measures instead the closed loop of every controller structure
at ``N`` rows in one process: ms per evaluation of ``DeltaProblem(controller=name,
frequency=False).evaluate`` (the 12 s robust episode, metrics and cost, no frequency figures)
for ``pid``, ``fopid``, ``adrc`` (reference-rate form) and ``pid2dof``, and of one scheduling
episode (``DeltaSegmenter``: the 17 waypoint moves advanced one segment per call with the
paper's gains), each with its ratio to the PID episode of the same run; and the same in a
fresh process importing the package of each revision of ``--previous`` (one "before" column
group per revision, all measured in the same run).

Usage::

    python scripts/bench_delta.py [--sizes 1 50 200 1000] [--previous REV] [--out PATH.json]
    python scripts/bench_delta.py --structures 200 [--previous REV [REV ...]] [--out PATH.json]

Writes ``results/bench_delta_round2.json`` (provenance: commit, load, machine figures).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
FLOP_PER_EPISODE = 26.5e6
REPEATS = {1: 9, 50: 5, 200: 3, 1000: 2}
PREVIOUS = "7115a07"


def gain_rows(n: int, seed: int = 0) -> np.ndarray:
    """``(n, 3)`` standard-form gains (kp, ti, td) within ×/÷ 1.35 of the paper's (seeded)."""
    rng = np.random.default_rng(seed)
    return np.array([1853.4, 1073.7, 0.0413]) * np.exp(rng.uniform(-0.3, 0.3, size=(n, 3)))


# ----------------------------------------------------------------------------- workers
def worker_steps(sizes: list[int]) -> dict:
    """Time ``env.step`` at each N in this process (whatever ``pidgym`` it imports)."""
    import gymnasium as gym

    import pidgym
    import pidgym.envs  # noqa: F401  (registers the ids)

    rows = []
    for n in sizes:
        env = gym.make_vec("DeltaPID-v0", num_envs=n, vectorization_mode="vector_entry_point")
        env.reset(seed=0)
        act = env.problem.space.to_action(gain_rows(n)).astype(np.float32)
        _, _, _, _, info = env.step(act)  # warm (compiles on a cold cache)
        n_div = int(np.sum(info["final_info"]["diverged"]))
        walls, cpus = [], []
        for _ in range(REPEATS.get(n, 2)):
            t0, c0 = time.perf_counter(), time.process_time()
            env.step(act)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        rows.append(
            {"n": n, "wall_median_s": float(np.median(walls)) / n, "wall_best_s": min(walls) / n,
             "cpu_s": float(np.median(cpus)) / n, "diverged": n_div}
        )  # fmt: skip
    return {"pidgym": pidgym.__file__, "rows": rows}


STRUCTURE_ROWS = {
    "pid": [1853.4, 1073.7, 0.0413],
    "fopid": [1853.4, 1.7262, 0.9, 76.55, 1.1],
    "adrc": [1.0, 60.0, 240.0],
    "pid2dof": [1853.4, 1.7262, 76.55, 0.8, 0.5],
}
"""Parameter rows of the structures benchmark (each spread by ×/÷ 1.1, seeded; none diverges)."""


def worker_structures(n: int, repeats: int) -> dict:
    """ms per evaluation of each structure's episode and of a scheduling episode at ``n`` rows."""
    import pidgym
    from pidgym.systems.delta.problem import DeltaProblem
    from pidgym.systems.delta.schedule import DeltaSegmenter

    rng = np.random.default_rng(0)
    out: dict = {"pidgym": pidgym.__file__, "n": n, "rows": {}}

    def timed(fn) -> dict:
        fn()  # warm (compiles on a cold cache)
        walls, cpus = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        return {"wall_median_s": float(np.median(walls)) / n, "wall_best_s": min(walls) / n,
                "cpu_s": float(np.median(cpus)) / n}  # fmt: skip

    for name, row in STRUCTURE_ROWS.items():
        opts = {"reference_rate": True} if name == "adrc" else None
        prob = DeltaProblem(controller=name, controller_options=opts, frequency=False)
        X = np.array(row) * np.exp(rng.uniform(-0.1, 0.1, size=(n, len(row))))
        if name == "pid2dof":
            X[:, 3:] = np.clip(X[:, 3:], 0.0, 1.0)  # set-point weights b, c in [0, 1]
        ctx = [prob.default_context()] * n
        seeds = np.arange(n)
        res = {}

        def run(prob=prob, X=X, ctx=ctx, seeds=seeds, res=res) -> None:
            res["batch"] = prob.evaluate(X, ctx, seeds)

        out["rows"][name] = timed(run)
        out["rows"][name]["diverged"] = int(np.sum(res["batch"].diverged))

    prob = DeltaProblem()
    seg = DeltaSegmenter(prob)
    ctx = [prob.default_context()] * n
    X = np.array(STRUCTURE_ROWS["pid"]) * np.exp(rng.uniform(-0.1, 0.1, size=(n, 3)))
    state = {}

    def schedule() -> None:
        ep = seg.start(ctx, np.arange(n), [None] * n)
        while ep.segment < ep.n_segments:
            ep.advance(X)
            ep.observe()
        state["cost"] = ep.cost_so_far()

    out["rows"]["schedule"] = timed(schedule)
    out["rows"]["schedule"]["diverged"] = int(np.sum(state["cost"] >= 1000.0))
    out["rows"]["schedule"]["segments"] = int(seg.boundaries(ctx[0]).size - 1)
    return out


def structures_main(args) -> None:
    """The ``--structures N`` table (module docstring): this tree, then each revision of
    ``--previous`` measured in the same run, one column group per revision."""
    n = int(args.structures)
    reps = str(args.repeats)
    new = _spawn(["structures", str(n), reps], ROOT)
    olds = {}
    for rev in args.previous:
        with tempfile.TemporaryDirectory() as tmp:
            olds[rev] = _spawn(["structures", str(n), reps], _extract(rev, Path(tmp)))
    print(f"N = {n}: ms per evaluation (median of {reps}) and CPU ms per evaluation, ratio to "
          f"the PID episode of the same tree; previous = {', '.join(args.previous)}")  # fmt: skip
    cols = ["ms/eval", "CPU ms/eval", "× pid"]
    head = cols + [f"{rev} {c}" for rev in args.previous for c in cols]
    print("| episode | " + " | ".join(head) + " |")
    print("|" + "---|" * (len(head) + 1))
    table = {}
    for name in new["rows"]:
        a = new["rows"][name]
        cells = [
            a["wall_median_s"],
            a["cpu_s"],
            a["wall_median_s"] / new["rows"]["pid"]["wall_median_s"],
        ]
        entry = {**a, "x_pid": cells[2], "previous": {}}
        for rev, old in olds.items():
            if name not in old["rows"]:
                cells += [math.nan] * 3
                continue
            b = old["rows"][name]
            rb = b["wall_median_s"] / old["rows"]["pid"]["wall_median_s"]
            cells += [b["wall_median_s"], b["cpu_s"], rb]
            entry["previous"][rev] = {**b, "x_pid": rb,
                                      "speedup": b["wall_median_s"] / a["wall_median_s"],
                                      "cpu_speedup": b["cpu_s"] / a["cpu_s"]}  # fmt: skip
        table[name] = entry
        text = [f"{1e3 * c:.2f}" if i % 3 != 2 else f"{c:.2f}" for i, c in enumerate(cells)]
        print(f"| {name} | " + " | ".join(text) + " |")
    out = {
        "provenance": {"commit": _commit(), "previous": args.previous,
                       "script": "scripts/bench_delta.py --structures", "date_utc":
                       time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                       "load": os.getloadavg()[0], "cpus": os.cpu_count()},
        "n": n, "rows": table,
    }  # fmt: skip
    path = ROOT / args.out
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    print(f"wrote {path}")


def worker_rss(n: int) -> dict:
    """Peak RSS growth (MiB) of one ``env.step`` at ``n`` over the warm baseline."""
    import gymnasium as gym
    from bench_machine import peak_rss_mib

    import pidgym.envs  # noqa: F401

    small = gym.make_vec("DeltaPID-v0", num_envs=2, vectorization_mode="vector_entry_point")
    small.reset(seed=0)
    small.step(small.problem.space.to_action(gain_rows(2)).astype(np.float32))
    base = peak_rss_mib()
    env = gym.make_vec("DeltaPID-v0", num_envs=n, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    env.step(env.problem.space.to_action(gain_rows(n)).astype(np.float32))
    return {"n": n, "baseline_mib": base, "growth_mib": peak_rss_mib() - base}


def worker_pure(rows: int, horizon: float) -> dict:
    """The plain-numpy reference (``PIDGYM_PURE_NUMPY=1``) on a shortened path."""
    from pidgym import jit
    from pidgym.systems.delta.path import Waypoints
    from pidgym.systems.delta.problem import DeltaProblem

    assert not jit.is_compiled()
    full = Waypoints.table_iii()
    keep = full.times <= horizon + 1e-12
    short = Waypoints(times=full.times[keep], points=full.points[keep], source="table_iii[:k]")
    task = DeltaProblem(scenario="robust", waypoints=short)
    t0 = time.perf_counter()
    task.evaluate(gain_rows(rows), [task.default_context()] * rows, np.arange(rows))
    dt = time.perf_counter() - t0
    samples = int(round(float(short.times[-1]) / task.scenario.ts)) + 1
    return {
        "seconds": dt,
        "rows": rows,
        "samples": samples,
        "s_per_eval": dt / rows * 12001 / samples,
    }


def _spawn(args: list[str], tree: Path, extra_env: dict[str, str] | None = None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), **(extra_env or {}))
    res = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--worker", *args],
        cwd=tree, env=env, capture_output=True, text=True,
    )  # fmt: skip
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def _extract(rev: str, dest: Path) -> Path:
    """``git archive rev pidgym`` into ``dest`` (no change to the repository)."""
    arch = subprocess.run(["git", "archive", rev, "pidgym"], cwd=ROOT, capture_output=True)
    if arch.returncode != 0:
        raise RuntimeError(arch.stderr.decode()[-2000:])
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arch.stdout, check=True)
    return dest


def _commit() -> str:
    out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    dirty = subprocess.run(["git", "status", "--porcelain", "pidgym", "scripts"], cwd=ROOT,
                           capture_output=True, text=True).stdout.strip()  # fmt: skip
    return out.stdout.strip() + ("+dirty" if dirty else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 50, 200, 1000])
    ap.add_argument("--previous", nargs="+", default=[PREVIOUS],
                    help="git revisions of previous kernels (--structures: each measured; "
                    "otherwise the first)")  # fmt: skip
    ap.add_argument("--pure-rows", type=int, default=2)
    ap.add_argument("--pure-horizon", type=float, default=0.7)
    ap.add_argument("--rss-n", type=int, default=1000)
    ap.add_argument("--out", default="results/bench_delta_round2.json")
    ap.add_argument("--structures", type=int, help="structures table at N rows (docstring)")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats (--structures)")
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        kind, *rest = args.worker
        if kind == "structures":
            out = worker_structures(int(rest[0]), int(rest[1]))
        elif kind == "steps":
            out = worker_steps([int(v) for v in rest])
        elif kind == "rss":
            out = worker_rss(int(rest[0]))
        else:
            out = worker_pure(int(rest[0]), float(rest[1]))
        print(json.dumps(out))
        return

    if args.structures:
        if args.out == ap.get_default("out"):
            args.out = "results/bench_delta_structures.json"
        structures_main(args)
        return
    from bench_machine import matmul_gflops

    load0 = os.getloadavg()[0]
    gflops_mm = matmul_gflops()
    sizes = [str(n) for n in args.sizes]
    new = _spawn(["steps", *sizes], ROOT)
    with tempfile.TemporaryDirectory() as tmp:
        prev_tree = _extract(args.previous[0], Path(tmp))
        old = _spawn(["steps", *sizes], prev_tree)
        rss_old = _spawn(["rss", str(args.rss_n)], prev_tree)
    rss_new = _spawn(["rss", str(args.rss_n)], ROOT)
    pure = _spawn(["pure", str(args.pure_rows), str(args.pure_horizon)], ROOT,
                  {"PIDGYM_PURE_NUMPY": "1"})  # fmt: skip
    gflops_mm_end = matmul_gflops()
    load1 = os.getloadavg()[0]
    mm = max(gflops_mm, gflops_mm_end)  # the less disturbed of the two same-run measurements

    mflop = FLOP_PER_EPISODE / 1e6
    print(f"numpy matmul: {gflops_mm:.1f} Gflop/s at start, {gflops_mm_end:.1f} at end; "
          f"load {load0:.1f} -> {load1:.1f}; {mflop:.1f} Mflop/episode")  # fmt: skip
    hdr = ("| N | ms/eval (median) | best | CPU ms/eval | Gflop/s | % of matmul | "
           "previous ms/eval | × previous | × numpy path |")  # fmt: skip
    print(hdr)
    print("|" + "---|" * 9)
    table = []
    for a, b in zip(new["rows"], old["rows"], strict=True):
        gf = FLOP_PER_EPISODE / a["wall_median_s"] / 1e9
        row = {**a, "gflops": gf, "pct_matmul": 100 * gf / mm,
               "previous_wall_median_s": b["wall_median_s"], "previous_cpu_s": b["cpu_s"],
               "x_previous": b["wall_median_s"] / a["wall_median_s"],
               "x_numpy": pure["s_per_eval"] / a["wall_median_s"]}  # fmt: skip
        table.append(row)
        print(f"| {a['n']} | {1e3 * a['wall_median_s']:.2f} | {1e3 * a['wall_best_s']:.2f} | "
              f"{1e3 * a['cpu_s']:.2f} | {gf:.2f} | {row['pct_matmul']:.1f} | "
              f"{1e3 * b['wall_median_s']:.2f} | {row['x_previous']:.2f} | "
              f"{row['x_numpy']:.0f} |")  # fmt: skip
    print(f"peak RSS growth at N = {args.rss_n}: {rss_new['growth_mib']:.0f} MiB "
          f"(previous kernel {rss_old['growth_mib']:.0f} MiB); numpy path "
          f"{pure['s_per_eval']:.2f} s per evaluation (scaled)")  # fmt: skip
    out = {
        "provenance": {"commit": _commit(), "previous": args.previous[0],
                       "script": "scripts/bench_delta.py", "date_utc":
                       time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                       "load_start": load0, "load_end": load1, "cpus": os.cpu_count()},
        "flop_per_episode": FLOP_PER_EPISODE,
        "matmul_gflops": [gflops_mm, gflops_mm_end],
        "rows": table, "rss": {"new": rss_new, "previous": rss_old}, "pure": pure,
        "pidgym_new": new["pidgym"], "pidgym_previous": old["pidgym"],
    }  # fmt: skip
    path = ROOT / args.out
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
