"""Pareto reports: the knee rule, the front files and a multi-objective ``pidgym tune`` run."""

from __future__ import annotations

import csv
import json

import numpy as np

from pidgym.cli import main
from pidgym.problems import goal_losses
from pidgym.tuning.pareto import dominates, hv_band, knee_point, write_pareto


def test_knee_is_closest_to_the_ideal_after_min_max_scaling():
    # front of x + y = 1 bent inward at (0.3, 0.3): the knee
    F = np.array([[0.0, 1.0], [0.3, 0.3], [1.0, 0.0], [0.6, 0.1]])
    assert knee_point(F) == 1
    # scaling: the second objective in other units does not move the knee
    assert knee_point(F * [1.0, 1000.0]) == 1
    assert knee_point(np.array([[1.0, 2.0]])) == 0


def test_dominates_and_hv_band():
    F = np.array([[1.0, 1.0], [0.5, 2.0], [2.0, 2.0], [1.0, 2.0]])
    np.testing.assert_array_equal(dominates(F, np.array([1.0, 2.0])), [True, True, False, False])
    c1 = np.array([[10.0, 1.0], [20.0, 2.0]])
    c2 = np.array([[10.0, 3.0], [30.0, 4.0]])
    band = hv_band([c1, c2], np.array([5.0, 10.0, 25.0]))
    np.testing.assert_allclose(band[:, 1], [0.0, 2.0, 2.5])  # median of the two step curves


def test_write_pareto_round_trip(tmp_path):
    X = np.array([[1.0, 2.0], [3.0, 4.0]])
    F = np.array([[0.1, 50.0], [0.2, 40.0]])
    write_pareto(tmp_path, ["kp", "ti"], X, ["j", "pm (deg)"], F)
    rows = list(csv.reader((tmp_path / "pareto.csv").open()))
    assert rows[0] == ["kp", "ti", "j", "pm (deg)"]
    np.testing.assert_allclose(np.array(rows[1:], dtype=float), np.hstack([X, F]))
    d = json.loads((tmp_path / "pareto.json").read_text())
    assert d["x"] == X.tolist() and d["f"] == F.tolist() and d["knee"] in (0, 1)


def test_tune_writes_the_front_in_own_units(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(
        [
            "tune",
            "delta-monje",
            "--optimizer",
            "nsga2",
            "--budget",
            "60",
            "--config",
            "pop_size=20",
            "--goal",
            "ms<=2",
            "--objectives",
            "j,pm",
            "--heldout",
            "0",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0
    best = json.loads((out / "best.json").read_text())
    front = json.loads((out / "pareto.json").read_text())
    assert best["pareto"]["size"] == len(front["x"]) >= 1
    assert best["best_x"] == front["x"][best["pareto"]["knee"]]
    F = np.array(front["f"])
    assert np.all(F[:, 1] > 0)  # pm written as the margin in degrees, not its negative
    assert front["objectives"][1] == "pm (deg)"
    assert "Pareto front" in capsys.readouterr().out
    bad = ["tune", "delta-monje", "--optimizer", "nsga2", "--goal", "ms<2x", "--out", str(out)]
    assert main(bad) != 0
    assert "--goal 'ms<2x': unit 'x' not valid for ms" in capsys.readouterr().err


def test_report_fronts_marks_the_reference_and_counts_dominance(tmp_path):
    from pidgym.problems import make_problem
    from pidgym.tuning.pareto import report_fronts

    p = make_problem("delta-monje", objectives="j,ms")
    ref = p.reference_gains()["paper eq. 32"][None, :]
    L, _ = goal_losses(p, ref, 0)
    better, worse = L[0] * 0.9, L[0] * 1.1  # one design dominates the paper, one does not
    recs = {
        "nsga2": [
            {
                "pareto": {
                    "objectives": ["j", "ms (abs)"],
                    "front_f": [better.tolist(), worse.tolist()],
                }
            }
        ]
    }
    md = report_fronts(recs, p, tmp_path, "g")
    assert (tmp_path / "g_pareto.png").exists()
    assert "1 of 1 non-dominated designs dominate paper eq. 32.\n" in md
