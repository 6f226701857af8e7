"""Speed of goals over a population × model set, one batched call each (issue 14 item 6).

Prints seconds per (candidate × model) for the Delta tracking cost (robust scenario,
simulated) and for the Monje margins (every frequency goal of docs/goals.md, three loops per
model) over the ``table-v`` model set (9 models). Best and median of ``--repeats`` calls after
one warm-up call (numba compilation).

``python scripts/bench_goals.py [--n 50] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pidgym.problems import make_problem
from pidgym.systems.delta.goals import FREQUENCY_GOALS


def timed(fn, repeats: int) -> tuple[float, float]:
    """(best, median) wall seconds of ``repeats`` calls of ``fn``."""
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="candidates")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    p = make_problem("delta", model_set="table-v", aggregate="mean", frequency=False)
    X = p.space.sample(rng, a.n)
    k = len(p.models()[0])
    loops = p.models()[1].size
    p.goal_values(X[:2], ["cost"], 0)  # compile
    best, med = timed(lambda: p.goal_values(X, ["cost"], 0), a.repeats)
    rows = a.n * k
    print(f"tracking cost: {a.n} candidates x {k} models = {rows} episodes per call")
    print(
        f"  {best / rows * 1e3:.2f} ms (best), {med / rows * 1e3:.2f} ms (median) per "
        "(candidate x model)"
    )
    names = list(FREQUENCY_GOALS)

    def freq():
        p._goal_cache.clear()  # time the analysis, not the memo
        p.goal_values(X, names, 0)

    freq()
    best, med = timed(freq, a.repeats)
    print(
        f"Monje margins ({', '.join(names)}): {a.n} candidates x {k} models "
        f"({loops} loops, aggregate=mean keeps all)"
    )
    print(
        f"  {best / (a.n * k) * 1e3:.3f} ms (best), {med / (a.n * k) * 1e3:.3f} ms (median) "
        f"per (candidate x model); {med / (a.n * loops) * 1e3:.3f} ms per loop"
    )


if __name__ == "__main__":
    main()
