"""The Åström–Hägglund batch as problems ``ah-<family>`` (pidgym.systems.loop.ah)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize

from pidgym.controllers.tuning_rules import apply_rule
from pidgym.errors import ConfigError
from pidgym.problems import available_problems, make_problem, record_at
from pidgym.systems.loop import ah_batch
from pidgym.systems.loop.ah import member_text, problem_names
from pidgym.systems.loop.evaluate import evaluate_loop

W = np.logspace(-2, 1, 7)


def test_every_family_is_registered():
    names = set(available_problems())
    assert {"ah-" + f.replace("_", "-") for f in ah_batch.families()} <= names


@pytest.mark.parametrize("name", sorted(problem_names()))
def test_every_member_builds_with_its_plant(name):
    fam = ah_batch.family(problem_names()[name])
    for m in fam.members():
        for structure in ("pi", "pid"):
            p = make_problem(name, member=member_text(m), structure=structure, ms_max=2.0)
            assert p.space.names == (("kp", "ki") if structure == "pi" else ("kp", "ki", "kd"))
            # the loop's plant is the member: same frequency response, exact delay
            got = p.spec.plant.frequency_response(W)
            np.testing.assert_allclose(got, m.frequency_response(W), rtol=1e-7, atol=1e-12)
            assert p.spec.constraints["ms_max"] == 2.0
            assert p.options["member"] == member_text(m)
            c = p.spec.controller
            assert p.spec.horizon / c.period <= 40000 + 1
            if structure == "pid":
                assert c.tf > 0


def test_period_and_horizon_follow_the_ultimate_period():
    # e^{-s}/(1+s): phase crossover where ω + atan(ω) = π (independent of the package)
    w180 = scipy.optimize.brentq(lambda w: w + math.atan(w) - math.pi, 0.5, 3.0)
    tu = 2 * math.pi / w180
    p = make_problem("ah-amigo-p1", member="T=1", structure="pid")
    assert p.spec.controller.period == pytest.approx(tu / 100, rel=1e-6)
    assert p.spec.horizon == pytest.approx(60 * tu, rel=1e-6)
    assert p.spec.controller.tf == pytest.approx(tu / 50, rel=1e-6)


def test_load_iae_of_a_well_damped_pi_is_one_over_ki():
    # For a unit load step at the plant input and a PI controller, the integral of the
    # error is exactly 1/ki (final-value theorem); a well-damped response has IAE ≈ IE.
    p = make_problem("ah-amigo-p1", member="T=1")
    g = apply_rule("amigo", *p.plant_tf, "pi")
    rec = record_at(p, np.array([g["kp"], g["ki"]]), 0)
    assert rec["feasible"]
    assert 1 / g["ki"] * (1 - 2e-3) <= rec["cost"] <= 1.1 / g["ki"]
    assert 1.2 < rec["metrics"]["ms"] < 1.45


@pytest.mark.parametrize("name", sorted(n for n in problem_names() if "oscillatory" not in n))
def test_simc_responses_settle_within_the_horizon(name):
    fam = ah_batch.family(problem_names()[name])
    ms = fam.members()
    for m in {
        ms[0].label: ms[0],
        ms[len(ms) // 2].label: ms[len(ms) // 2],
        ms[-1].label: ms[-1],
    }.values():
        p = make_problem(name, member=member_text(m))
        try:
            g = apply_rule("simc", *p.plant_tf, "pi")
        except ConfigError:  # delay-free first order: SIMC needs tau_c
            continue
        r = evaluate_loop(p.spec, np.array([[g["kp"], g["ki"]]]), full=False, record=True)
        y = r["series"]["load"]["y"][0]
        assert np.abs(y[-len(y) // 20 :]).max() < 0.01 * np.abs(y).max(), m.label


def test_member_option_errors():
    with pytest.raises(ConfigError, match="member"):
        make_problem("ah-amigo-p7", member="T=1")
    with pytest.raises(ConfigError, match="member"):
        make_problem("ah-amigo-p1", member="x")
    with pytest.raises(ConfigError, match="structure"):
        make_problem("ah-amigo-p1", structure="pd")
    p = make_problem("ah-amigo-p7", member="T=2;L1=0.5")
    assert p.member.params == {"T": 2.0, "L1": 0.5}
    assert make_problem("ah-amigo-p1", member="0.5").member.params == {"T": 0.5}
    assert make_problem("ah-bench-fast-slow").member.params == {}


def test_scenario_sets_structure_and_ms_limit():
    p = make_problem("ah-amigo-p2", member="T=1", scenario="pid-ms2")
    assert p.spec.controller.structure == "pid" and p.spec.constraints["ms_max"] == 2.0
    with pytest.raises(ConfigError, match="scenario"):
        make_problem("ah-amigo-p2", scenario="pd-ms2")
