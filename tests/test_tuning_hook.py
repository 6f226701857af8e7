"""``pidgym reproduce PLANT --tune``: the paper's row of the tuning table is scored by the
campaign problem's tuning score, the number its optimisers minimise."""

from __future__ import annotations

import argparse

import numpy as np

from pidgym.commands import tuning_hook
from pidgym.problems import make_problem, record_at
from pidgym.systems.delta.paper import PAPER_STANDARD


def test_paper_row_tuning_cost_is_the_campaign_objective(monkeypatch, tmp_path, capsys):
    problem = make_problem("delta-monje", constraints="resample")
    x = np.array([PAPER_STANDARD[n] for n in problem.space.names])
    paper = record_at(problem, x, 0)
    fake = {
        "records": [
            {
                "status": "ok",
                "problem": "delta-monje",
                "spec": {"problem_options": {"constraints": "resample"}},
                "best_gains": dict(zip(problem.space.names, x, strict=True)),
                "best_cost": 1.0,
                "evaluate": {"cost": 2.0},
            }
        ],
        "median": {},
        "best": {},
        "spec": argparse.Namespace(seeds=[0]),
        "report": None,
        "out": tmp_path,
    }
    import pidgym.tuning

    monkeypatch.setattr(pidgym.tuning, "run_shipped_campaign", lambda *a, **k: fake)
    args = argparse.Namespace(seeds=None, workers=None)
    tuning_hook.run_tuning("delta-paper", tmp_path, args, {"paper": (PAPER_STANDARD, paper)})
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("paper"))
    # J of eq. 29 as the frequency record computes it, printed in the tuning-cost column
    j = paper["frequency"]["flat_phase_j"]
    assert f"{j:.4g}" in line or f"{j:.4}" in line, (line, j)
