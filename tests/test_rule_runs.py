"""``pidgym tune PROBLEM --rule NAME``: classic rules as run records (pidgym.tuning.rules)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pidgym.cli import main
from pidgym.controllers.tuning_rules import apply_rule
from pidgym.errors import ConfigError
from pidgym.problems import make_problem
from pidgym.systems.loop import ah_batch
from pidgym.systems.loop.evaluate import evaluate_loop
from pidgym.tuning.rules import run_rule


@pytest.mark.parametrize("rule", ["amigo", "simc", "zn_step", "zn_ultimate", "lambda"])
def test_cli_record_agrees_with_apply_rule(tmp_path, rule):
    out = tmp_path / rule
    code = main(["tune", "ah-amigo-p2", "--rule", rule, "--problem-option",
                 "member=T=1,structure=pid", "--out", str(out)])  # fmt: skip
    assert code == 0
    rec = json.loads((out / "best.json").read_text())
    m = ah_batch.family("amigo_p2").member(T=1.0)
    g = apply_rule(rule, m.num, m.den, m.delay, "pid")
    assert rec["best_gains"] == pytest.approx({"kp": g["kp"], "ki": g["ki"], "kd": g["kd"]})
    assert rec["optimizer"] == f"rule:{rule}"
    assert rec["rule"]["citation"] == g["citation"]
    assert rec["rule"]["model"]["type"] == g["model"]["type"]
    # the record's cost and Ms are the loop evaluated at those gains
    p = make_problem("ah-amigo-p2", member="T=1", structure="pid")
    r = evaluate_loop(p.spec, np.array([[g["kp"], g["ki"], g["kd"]]]))
    assert rec["best_cost"] == pytest.approx(float(r["cost"][0]), rel=1e-12)
    assert rec["evaluate"]["metrics"]["ms"] == pytest.approx(float(r["metrics"]["ms"][0]))
    assert rec["feasible"] == bool(np.all(r["violations"][0] <= 0))
    assert (out / "config.json").exists()


def test_user_loop_plant_is_recovered_from_state_space():
    # the default loop is 1/(s+1)^4; its state-space form is converted back to a TF
    rec = run_rule("loop", "amigo")
    g = apply_rule("amigo", [1.0], [1.0, 4.0, 6.0, 4.0, 1.0], 0.0, "pi")
    assert rec["best_gains"]["kp"] == pytest.approx(g["kp"], rel=1e-6)
    assert rec["best_gains"]["ki"] == pytest.approx(g["ki"], rel=1e-6)


def test_scenario_and_errors():
    rec = run_rule("ah-amigo-p1", "simc", problem_options={"member": "T=1", "scenario": "pi-ms2"})
    assert rec["run_id"] == "ah-amigo-p1@pi-ms2/rule:simc"
    assert rec["scenario"] == "pi-ms2"
    with pytest.raises(ConfigError, match="continuous LTI loop"):
        run_rule("exo", "amigo")
    with pytest.raises(ConfigError, match="unknown tuning rule"):
        run_rule("ah-amigo-p1", "cohen_coon")
    assert main(["tune", "ah-amigo-p1", "--out", "/tmp/x-never"]) != 0  # neither flag
