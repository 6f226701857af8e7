"""``pidgym report`` on a tiny campaign, and the statistics behind it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pidgym.cli import main
from pidgym.errors import ConfigError
from pidgym.tuning import stats
from pidgym.tuning.campaign import CampaignSpec, run_campaign

SHORT_PATH = [[0.0, 0.0, 0.0, -0.508], [0.5, 0.05, 0.0, -0.6], [1.0, 0.0, 0.05, -0.6]]


def test_holm_matches_hand_computation():
    p = [0.01, 0.04, 0.03, np.nan]
    # sorted 0.01, 0.03, 0.04 -> 3*0.01, max(0.03, 2*0.03), max(0.06, 1*0.04)
    np.testing.assert_allclose(stats.holm(p)[:3], [0.03, 0.06, 0.06])
    assert np.isnan(stats.holm(p)[3])
    assert stats.holm([0.9, 0.8])[0] == 1.0


def test_friedman_ranks_and_pairwise_choice_of_test():
    blocks = {
        "a": {s: 1.0 + s for s in range(6)},
        "b": {s: 2.0 + s for s in range(6)},
        "c": {s: 3.0 + s for s in range(6)},
    }
    fr = stats.friedman(blocks)
    assert fr["average_ranks"] == {"a": 1.0, "b": 2.0, "c": 3.0}
    assert fr["n_blocks"] == 6 and fr["pvalue"] < 0.01
    tests = stats.pairwise(blocks)
    assert {t["test"] for t in tests} == {"wilcoxon"}
    assert all(t["better"] == t["a"] for t in tests)
    assert tests[0]["p_holm"] >= tests[0]["pvalue"]
    unpaired = stats.pairwise({"a": {0: 1.0, 1: 2.0, 2: 1.5}, "b": {5: 3.0, 6: 4.0, 7: 3.5}})
    assert unpaired[0]["test"] == "mannwhitneyu"


def test_step_curve_and_band():
    h = [[10, 5.0], [20, 3.0], [30, 1.0]]
    grid = np.array([5, 10, 15, 20, 30, 31], dtype=float)
    c = stats.step_curve(h, grid)
    np.testing.assert_array_equal(c[1:5], [5.0, 5.0, 3.0, 1.0])
    assert np.isnan(c[0]) and np.isnan(c[5])  # before the first and after the last evaluation
    it = stats.step_curve(h, np.array([1.0, 2.0, 3.0]), axis="iters")
    np.testing.assert_array_equal(it, [5.0, 3.0, 1.0])
    q1, med, q3 = stats.curve_band([h, [[10, 7.0], [20, 2.0], [30, 2.0]]], np.array([10.0, 20.0]))
    np.testing.assert_allclose(med, [6.0, 2.5])
    assert np.all(q1 <= med) and np.all(med <= q3)


def test_report_on_a_tiny_campaign(tmp_path):
    spec = CampaignSpec.from_dict(
        {
            "name": "tiny-report",
            "problems": ["delta-monje"],
            "optimizers": ["de", "pso", "ga"],
            "seeds": 3,
            "budget": 50,
            "heldout": 2,
            "config": {"de": {"pop_size": 10}, "pso": {"pop_size": 10}, "ga": {"pop_size": 10}},
            "problem_options": {"delta-monje": {"constraints": "deb", "waypoints": SHORT_PATH}},
            "claim": {"winner": "de", "over": ["pso", "ga"], "source": "test claim"},
        }
    )
    out = tmp_path / "c"
    run_campaign(spec, out, executor="inprocess", progress=False)
    assert main(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    for text in (
        "# Campaign report: tiny-report",
        "## delta-monje",
        "Average ranks, tuning cost",
        "Friedman",
        "Holm p",
        "Claim check",
        "Best gains",
        "success",
        "evaluations median",
        "held-out median",
        "Tracking errors",
        "Reference, paper eq. 32",
    ):
        assert text in md, text
    figs = {p.name for p in (out / "figures").iterdir()}
    for name in (
        "delta-monje_convergence_evals.png",
        "delta-monje_convergence_iters.png",
        "delta-monje_final_boxes.png",
        "delta-monje_best_fig6_bode.png",
        "delta-monje_best_fig7_T.png",
        "delta-monje_best_fig8_S.png",
        "delta-monje_best_joint_errors.png",
    ):
        assert name in figs and (out / "figures" / name).stat().st_size > 5000
        assert f"figures/{name}" in md
    rep = json.loads((out / "report.json").read_text())
    g = rep["groups"]["delta-monje"]
    assert set(g["summary"]) == {"de", "pso", "ga"}
    assert g["friedman_cost"]["n_blocks"] == 3
    assert len(g["pairwise_cost"]) == 3
    assert g["summary"]["de"]["evals_median"] == 50


def test_report_without_records_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match="no run records"):
        from pidgym.tuning.report import write_report

        write_report(tmp_path)
