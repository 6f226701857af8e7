"""Smoke test of scripts/bench_optimizers.py (tiny budgets; the real run is in the report)."""

from __future__ import annotations

import csv
import runpy
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "bench_optimizers.py"


@pytest.mark.slow
def test_bench_script_writes_both_tables(tmp_path: Path) -> None:
    mod = runpy.run_path(str(SCRIPT))
    args = mod["Args"](out=tmp_path, quick=True, evals_per_dim=40, overhead_evals=600)
    mod["main"](args)
    with open(tmp_path / "overhead.csv") as fh:
        over = list(csv.DictReader(fh))
    with open(tmp_path / "errors.csv") as fh:
        errs = list(csv.DictReader(fh))
    assert {r["algorithm"] for r in over} >= {"pso", "de", "psode", "ga", "bas", "ibas", "scipy-de"}
    assert all(float(r["us_per_eval_asktell"]) > 0 for r in over)
    assert len(errs) == 2 * 4 * 9  # dims x functions x (7 pidgym + scipy-de + random)
    for r in errs:
        assert float(r["q1"]) <= float(r["median"]) <= float(r["q3"])
        assert float(r["mean_evals"]) <= int(r["budget"])
