"""Time the optimisers' fitness on every design of the shipped ``ah-batch`` campaign.

Usage: ``python scripts/bench_ah_batch.py [--repeat 5] [--problems P ...]``.

For each problem of ``pidgym/campaigns/ah-batch.toml`` (its member option) and each of the
spec's scenarios (PI/PID x Ms 1.4/2.0), times the fitness the optimisers call
(``Problem.make_fitness``, fast path: stability and the constrained figures only) on random
gains inside the search box, at the two batch sizes the campaign uses: N = 50 (PSO, DE,
PSO-DE; GA uses 30) and N = 3 (one BAS/IBAS iteration). Prints ms per evaluation (median of
``--repeat`` calls) per problem (median over its scenarios) and the CPU seconds one campaign
slice (one design, one seed: four population optimisers and two beetle-antennae ones at the
spec's budget) needs by that estimate, and the whole campaign's total, to compare with the
``optimize_s`` timings in ``runs.jsonl``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pidgym.problems import make_fitness
from pidgym.problems.registry import make_problem
from pidgym.tuning.campaign_spec import CampaignSpec


def _ms_per_eval(fitness, X: np.ndarray, repeat: int) -> float:
    fitness(X)  # warm-up: compilation, caches
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fitness(X)
        times.append((time.perf_counter() - t0) / X.shape[0])
    return 1e3 * float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed calls per batch size")
    ap.add_argument("--problems", nargs="*", help="subset of the spec's problems")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    spec = CampaignSpec.load("ah-batch")
    rng = np.random.default_rng(args.seed)
    problems = args.problems or list(spec.problems)
    scenarios = spec.scenarios or (None,)
    n_pop = sum(o in ("pso", "de", "psode", "ga") for o in spec.optimizers)
    n_bas = sum(o in ("bas", "ibas") for o in spec.optimizers)
    print(f"{'problem':28s} {'ms/eval N=50':>13s} {'ms/eval N=3':>12s} {'s per slice':>12s}")
    total = 0.0
    for name in problems:
        t50, t3 = [], []
        for sc in scenarios:
            opts = dict(spec.problem_options.get(name, {}))
            if sc is not None:
                opts["scenario"] = sc
            prob = make_problem(name, **opts)
            fit = make_fitness(prob, 0)
            lo, hi = prob.space.lower, prob.space.upper
            t50.append(_ms_per_eval(fit, lo + (hi - lo) * rng.random((50, lo.size)), args.repeat))
            t3.append(_ms_per_eval(fit, lo + (hi - lo) * rng.random((3, lo.size)), args.repeat))
        slices = [spec.budget * (n_pop * a + n_bas * b) / 1e3 for a, b in zip(t50, t3, strict=True)]
        total += sum(slices) * len(spec.seeds)
        print(f"{name:28s} {np.median(t50):13.3f} {np.median(t3):12.3f} {np.median(slices):12.2f}")
    print(
        f"estimated CPU time of the campaign ({len(problems)} problems x {len(scenarios)} "
        f"scenarios x {len(spec.seeds)} seeds x {len(spec.optimizers)} optimizers at "
        f"{spec.budget} evaluations): {total / 60:.1f} min"
    )


if __name__ == "__main__":
    main()
