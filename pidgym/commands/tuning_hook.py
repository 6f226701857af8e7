"""``pidgym reproduce <plant> --tune``: run the paper's tuning study and print it beside the
paper's printed gains (for every plant whose command hooks name a ``TUNING_CAMPAIGN``)."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pidgym.cli_common import positive_int, seed_count, table


def add_tune_arguments(p: argparse.ArgumentParser) -> None:
    """``--tune``, ``--seeds`` and ``--workers`` of ``pidgym reproduce``."""
    p.add_argument(
        "--tune",
        action="store_true",
        help="also run the paper's tuning study (the shipped campaign) and print "
        "the tuned gains next to the paper's",
    )
    p.add_argument(
        "--seeds",
        type=seed_count,
        default=None,
        help="number of seeds of the tuning study (default: the spec's)",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes for the tuning study (default: all cores)",
    )


def run_tuning(
    campaign: str,
    out: Path,
    args: argparse.Namespace,
    paper_rows: Mapping[str, tuple[Mapping[str, float], Mapping[str, Any]]],
) -> dict[str, Any]:
    """Run the campaign into ``out/tuning`` and print median and best runs per optimiser.

    ``paper_rows`` maps a label to ``(gains, evaluate_record)`` of the paper's own gains, so
    they are printed in the same table; their tuning cost is the campaign problem's
    :func:`~pidgym.problems.score.tuning_score` at the tuning noise seed of run seed 0.
    """
    import numpy as np

    from pidgym.problems import make_problem, tuning_score
    from pidgym.tuning import run_shipped_campaign
    from pidgym.tuning.runner import tuning_noise_seed

    res = run_shipped_campaign(campaign, out / "tuning", seeds=args.seeds, workers=args.workers)
    first = next((rec for rec in res["records"] if rec.get("status") == "ok"), None)
    gain_names: list[str] = list(first["best_gains"]) if first else []
    rows: list[list[Any]] = []
    for label, (gains, ev) in paper_rows.items():
        cost = None
        if first is not None:
            problem = make_problem(first["problem"], **first["spec"]["problem_options"])
            x = np.array([[float(gains[n]) for n in problem.space.names]])
            cost = float(tuning_score(problem, x, tuning_noise_seed(0))[0])
        rows.append([label, "printed", *[gains.get(n) for n in gain_names], cost, ev.get("cost")])
    for which in ("median", "best"):
        for opt, rec in res[which].items():
            rows.append(
                [
                    opt,
                    f"{which} of {len(res['spec'].seeds)} seeds",
                    *[rec["best_gains"].get(n) for n in gain_names],
                    rec["best_cost"],
                    rec["evaluate"].get("cost"),
                ]
            )
    print()
    print(f"Tuning study ({campaign}): tuned gains beside the paper's")
    print(table(["optimiser", "run", *gain_names, "tuning cost", "episode cost"], rows))
    print("tuning cost: the problem's objective (what the campaign's optimisers minimise);")
    print(
        "episode cost: the same gains simulated as `pidgym evaluate` does "
        f"(report with statistics: {res['report'] or res['out']})"
    )
    return res
