"""Time the batched user-loop evaluation: 4th-order plant, 6,000 control periods, IAE + Ms.

Usage: ``python scripts/bench_loop.py [--repeat 20] [--seed 0]``.

Plant ``1/(s+1)^4``, PI controller, period 0.01 s, horizon 60 s (6,000 periods), load-step
IAE and the constraint ``Ms <= 1.4`` (``evaluate_loop(spec, X, full=False)``: simulation,
closed-loop spectral radius and the Ms peak search). Prints ms per evaluation (median and best
of ``--repeat`` calls) for N = 1, 10, 50, 200 candidates and the ratio against python-control
one candidate at a time in the same run: ``forced_response`` of the continuous load response
on the same 6,001 samples plus ``stability_margins`` (whose stability margin gives
``Ms = 1/sm``). Target: <= 0.3 ms per evaluation at N = 50.
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np

from pidgym.systems.loop.evaluate import evaluate_loop
from pidgym.systems.loop.spec import loop_from_tf


def _control_one(G: control.TransferFunction, kp: float, ki: float, t: np.ndarray) -> float:
    C = control.tf([kp, ki], [1.0, 0.0])
    y = control.forced_response(control.feedback(G, C), t, np.ones_like(t)).outputs
    _, _, sm, *_ = control.stability_margins(C * G)
    return float(np.trapezoid(np.abs(y), t)) + 1.0 / sm


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20, help="timed calls per N")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    G = control.tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0])
    spec = loop_from_tf(G, structure="pi", period=0.01, horizon=60.0, ms_max=1.4)
    rng = np.random.default_rng(args.seed)
    t = np.arange(6001) * 0.01

    k = 10
    Xc = rng.uniform([0.2, 0.05], [0.8, 0.4], (k, 2))
    t0 = time.perf_counter()
    for kp, ki in Xc:
        _control_one(G, kp, ki, t)
    t_ctrl = (time.perf_counter() - t0) / k
    print(f"python-control forced_response + stability_margins: {1e3 * t_ctrl:.2f} ms/evaluation")

    for n in (1, 10, 50, 200):
        X = rng.uniform([0.2, 0.05], [0.8, 0.4], (n, 2))
        evaluate_loop(spec, X, full=False)  # warm-up (compilation, caches)
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            evaluate_loop(spec, X, full=False)
            times.append((time.perf_counter() - t0) / n)
        med, best = float(np.median(times)), float(min(times))
        flag = f" (target <= 0.3: {'PASS' if med <= 3e-4 else 'FAIL'})" if n == 50 else ""
        print(
            f"N = {n:4d}: {1e3 * med:.3f} ms/evaluation median, {1e3 * best:.3f} best; "
            f"{t_ctrl / med:.0f}x faster than python-control{flag}"
        )


if __name__ == "__main__":
    main()
