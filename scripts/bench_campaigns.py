"""Time the shipped paper campaigns, one seed, on this machine (issue 6, item 6).

Usage::

    python scripts/bench_campaigns.py [--seeds 1] [--executor inprocess] [--out DIR]
                                      [--only delta|exo]

Runs ``delta-paper`` (PSO-DE, PSO, DE; NP = 50, 50 generations) and ``exo-paper`` (GA, PSO,
BAS, IBAS; 100 iterations) through :func:`pidgym.tuning.campaign.run_campaign` into a fresh
folder and prints, per run, the optimisation time, the held-out re-scoring time, the
evaluations and iterations, and the wall time of each campaign. The default executor is
``inprocess`` (one core, so the numbers are per-run costs and do not depend on the pool).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from pidgym.cli_common import table
from pidgym.tuning.campaign import CampaignSpec, run_campaign


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--executor", default="inprocess", choices=("inprocess", "process", "ray"))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None, help="keep the campaign folders here")
    ap.add_argument("--only", choices=("delta", "exo"), default=None)
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="pidgym-bench-"))
    names = {"delta": "delta-paper", "exo": "exo-paper"}
    rows, totals = [], []
    for plant, name in names.items():
        if args.only and plant != args.only:
            continue
        spec = CampaignSpec.load(name).with_seeds(args.seeds)
        out = root / name
        if out.exists():
            shutil.rmtree(out)
        t0 = time.perf_counter()
        recs = run_campaign(spec, out, executor=args.executor, workers=args.workers, progress=False)
        wall = time.perf_counter() - t0
        totals.append([name, len(recs), f"{wall:.1f}"])
        for r in recs:
            t = r.get("timing", {})
            rows.append(
                [
                    r["run_id"],
                    r["status"],
                    r.get("n_evals", "-"),
                    r.get("n_iters", "-"),
                    f"{t.get('optimize_s', float('nan')):.2f}",
                    f"{t.get('heldout_s', float('nan')):.2f}",
                    f"{r.get('best_cost', float('nan')):.4g}",
                ]
            )
    print(
        table(
            ["run", "status", "evals", "iters", "optimise (s)", "held-out (s)", "best cost"], rows
        )
    )
    print()
    print(table(["campaign", "runs", "wall time (s)"], totals))
    print(f"\nexecutor {args.executor}, seeds {args.seeds}; folders in {root}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
