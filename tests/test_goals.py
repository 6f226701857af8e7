"""Tuning goals: parsing, violations and losses, and the Delta's goal values against
independent computations (closed forms for a double integrator with PD, python-control's
``stability_margins(returnall=True)`` and ``disk_margins``, a dense |S|/|T| scan)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidgym.errors import ConfigError
from pidgym.problems import all_violations, make_fitness, make_problem
from pidgym.problems.goals import (
    GOALS,
    UNDEFINED_LOSS,
    check_supported,
    goal_table,
    parse_goal,
    parse_goals,
    parse_objectives,
)
from pidgym.systems.delta.goals import FREQUENCY_GOALS, frequency_goal_values
from pidgym.systems.delta.monje import MonjeSpec

SPEC = MonjeSpec()


# ------------------------------------------------------------------------------- parsing
@pytest.mark.parametrize(
    "text, name, sense, thr",
    [
        ("ms<=1.6", "ms", "<=", 1.6),
        ("MS <= 1.6", "ms", "<=", 1.6),
        ("ms<=6db", "ms", "<=", 10 ** (6 / 20)),
        ("gm>=6db", "gm", ">=", 6.0),
        ("gm>=2x", "gm", ">=", 20 * math.log10(2)),
        ("pm>=45", "pm", ">=", 45.0),
        ("pm>0.5rad", "pm", ">=", math.degrees(0.5)),
        ("wc>=50", "wc", ">=", 50.0),
        ("delay>=5ms", "delay", ">=", 0.005),
        ("iae<=1e-2", "iae", "<=", 0.01),
        ("iae", "iae", None, None),
        ("flat_phase_j", "j", None, None),
    ],
)
def test_parse_goal(text, name, sense, thr):
    g = parse_goal(text)
    assert (g.name, g.sense) == (name, sense)
    assert g.unit == GOALS[name].unit
    if thr is None:
        assert g.threshold is None
    else:
        assert g.threshold == pytest.approx(thr, rel=1e-12)


@pytest.mark.parametrize(
    "text, match",
    [
        ("ms<=", "malformed"),
        ("ms=<1", "malformed"),
        ("bogus<=1", "unknown goal 'bogus'"),
        ("gm>=6kg", "unit 'kg' not valid for gm"),
        ("ms<=-3abs", "a ratio"),
        ("ms<=0x", "unit 'x'"),
    ],
)
def test_parse_errors_name_the_text(text, match):
    with pytest.raises(ConfigError, match=match) as info:
        parse_goal(text, "--goal")
    msg = str(info.value)
    assert "\n" not in msg and "--goal" in msg and repr(text) in msg


def test_goals_need_thresholds_objectives_must_not_have_them():
    assert [g.name for g in parse_goals("ms<=1.6; gm>=6db")] == ["ms", "gm"]
    assert [g.name for g in parse_objectives(["j,ms", "iae"])] == ["j", "ms", "iae"]
    with pytest.raises(ConfigError, match="no threshold"):
        parse_goals(["iae"])
    with pytest.raises(ConfigError, match="has a threshold"):
        parse_objectives("ms<=2")
    with pytest.raises(ConfigError, match="twice"):
        parse_objectives("ms,ms")
    with pytest.raises(ConfigError, match="cannot compute goal 'disk'"):
        check_supported(parse_objectives("disk"), ["ms"], "problem x")


def test_violation_and_loss_by_hand():
    le, ge = parse_goal("ms<=1.6"), parse_goal("pm>=45")
    ms = np.array([1.2, 1.6, 2.1, np.nan])
    pm = np.array([60.0, 45.0, 30.0, np.nan])
    np.testing.assert_allclose(le.violation(ms), [0, 0, 0.5, UNDEFINED_LOSS])
    np.testing.assert_allclose(ge.violation(pm), [0, 0, 15, UNDEFINED_LOSS])
    np.testing.assert_allclose(ge.loss(pm), [-60, -45, -30, UNDEFINED_LOSS])
    np.testing.assert_allclose(ge.from_loss(ge.loss(pm[:3])), pm[:3])
    F, V = goal_table([parse_goal("ms"), ge], {"ms": ms, "pm": pm})
    assert F.shape == (4, 1) and V.shape == (4, 1)
    # an infinite margin is a perfectly met >= goal
    assert parse_goal("gm>=6db").violation(np.array([np.inf]))[0] == 0.0


# ------------------------------------------------------- double integrator with PD: closed form
@pytest.mark.parametrize("kp, td, tf", [(400.0, 0.05, 1e-3), (2500.0, 0.03, 4e-3)])
def test_double_integrator_pd_closed_form(kp, td, tf):
    """L = Kp (1 + Td s) / (s² (Tf s + 1)): |L(jω)| = 1 at x = ω² solving
    Tf² x³ + x² − Kp² Td² x − Kp² = 0, PM = atan(Td ω) − atan(Tf ω); no phase crossover
    (φ > −180° for ω > 0 when Td > Tf), so both gain margins are infinite."""
    roots = np.roots([tf**2, 1.0, -(kp**2) * td**2, -(kp**2)])
    x = max(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)
    wc = math.sqrt(x)
    pm = math.degrees(math.atan(td * wc) - math.atan(tf * wc))
    v = frequency_goal_values([kp], [math.inf], [td], [tf], SPEC, list(FREQUENCY_GOALS))
    assert v["wc"][0, 0] == pytest.approx(wc, rel=1e-9)
    assert v["pm"][0, 0] == pytest.approx(pm, rel=1e-9)
    assert math.isinf(v["gm"][0, 0]) and v["gm"][0, 0] > 0
    assert v["delay"][0, 0] == pytest.approx(math.radians(pm) / wc, rel=1e-9)


# ------------------------------------------------------------- python-control on random PIDs
def _loop(kp, ti, td, tf):
    s = control.tf("s")
    return kp * (1 + 1 / (ti * s) + td * s) / (tf * s + 1) / s**2


def _candidates():
    """Closed-loop stable, well-damped (Ms < 20) random PIDs of the Delta box, and up to three
    conditionally stable ones (a finite lower gain margin)."""
    rng = np.random.default_rng(3)
    prob = make_problem("delta-monje")
    X = prob.space.sample(rng, 400)
    g = prob.gains(X)
    v = frequency_goal_values(g.kp, g.ti, g.td, g.tf, SPEC, list(FREQUENCY_GOALS))
    ok = (v["gm"][:, 0] > -np.inf) & (v["ms"][:, 0] < 20)
    cond = np.flatnonzero(ok & np.isfinite(v["gm_lower"][:, 0]))[:3]
    idx = np.unique(np.concatenate([np.flatnonzero(ok)[:6], cond]))
    return g, v, idx, cond


def test_margins_peaks_and_disk_margin_match_python_control():
    g, v, idx, cond = _candidates()
    assert len(idx) >= 4 and len(cond) >= 1
    w = np.geomspace(1e-3, 1e5, 20001)
    for i in idx:
        L = _loop(g.kp[i], g.ti[i], g.td[i], g.tf[i])
        gm, pm, _, wpc, wgc, _ = control.stability_margins(L, returnall=True)
        gm = np.asarray(gm, dtype=float)
        up = gm[gm > 1]
        lo = gm[gm < 1]
        exp_up = 20 * np.log10(up.min()) if up.size else np.inf
        exp_lo = -20 * np.log10(lo.max()) if lo.size else np.inf
        assert v["gm_upper"][i, 0] == pytest.approx(exp_up, abs=1e-5)
        assert v["gm_lower"][i, 0] == pytest.approx(exp_lo, abs=1e-5)
        assert v["gm"][i, 0] == pytest.approx(min(exp_up, exp_lo), abs=1e-5)
        k = int(np.argmin(np.abs(pm)))
        assert v["pm"][i, 0] == pytest.approx(pm[k], abs=1e-6)
        assert v["wc"][i, 0] == pytest.approx(wgc[k], rel=1e-6)
        resp = L(1j * w)
        S, T = 1 / (1 + resp), resp / (1 + resp)
        for key, mag in (("ms", np.abs(S)), ("mt", np.abs(T))):
            j = int(np.argmax(mag))  # scan, then a fine local grid around its maximum
            wl = np.geomspace(w[max(j - 1, 0)], w[min(j + 1, w.size - 1)], 2001)
            rl = L(1j * wl)
            fine = np.abs(1 / (1 + rl) if key == "ms" else rl / (1 + rl)).max()
            assert v[key][i, 0] == pytest.approx(max(fine, mag.max()), rel=1e-6)
        j = int(np.argmax(np.abs(S - T)))
        wl = np.geomspace(w[max(j - 1, 0)], w[min(j + 1, w.size - 1)], 801)
        dm, _, _ = control.disk_margins(L, wl, skew=0.0)
        assert v["disk"][i, 0] == pytest.approx(float(dm), rel=1e-6)


def test_unstable_loop_has_no_margin():
    # Td < Tf: no gain stabilises (Routh)
    v = frequency_goal_values([1000.0], [1.0], [1e-3], [1e-2], SPEC, ["gm", "disk", "delay"])
    assert v["gm"][0, 0] == -np.inf and v["disk"][0, 0] == -np.inf and v["delay"][0, 0] == 0
    assert parse_goal("gm>=6db").violation(v["gm"][:, 0])[0] == UNDEFINED_LOSS


def test_loop_gain_scales_the_loop():
    """Goals over loop gains k equal those of candidates with Kp·k."""
    kp, ti, td, tf = np.array([1853.4]), np.array([1073.7]), np.array([0.0413]), np.array([0.00413])
    gains = np.array([0.7, 1.0, 1.3])
    v = frequency_goal_values(kp, ti, td, tf, SPEC, ["ms", "pm", "j"], gains)
    for j, k in enumerate(gains):
        w = frequency_goal_values(kp * k, ti, td, tf, SPEC, ["ms", "pm", "j"])
        for m in ("ms", "pm", "j"):
            assert v[m][0, j] == pytest.approx(w[m][0, 0], rel=1e-12)


# ------------------------------------------------------------------ the Delta problem's goals
def test_delta_simulation_goals_equal_the_batch_metrics():
    p = make_problem("delta", frequency=False)
    x = p.reference_gains()["paper eq. 32"][None, :]
    vals = p.goal_values(x, ["rms", "iae", "peak_torque", "rms_torque", "cost"], 3)
    b = p.evaluate(x, [p.scenario], [3])
    assert vals["rms"][0, 0] == pytest.approx(np.mean(b.metrics["rms_joint_deg"][0]))
    assert vals["iae"][0, 0] == pytest.approx(np.sum(b.metrics["iae_joint_deg_s"][0]))
    assert vals["peak_torque"][0, 0] == pytest.approx(np.max(b.metrics["peak_torque_nm"][0]))
    rt = b.metrics["rms_torque_nm"][0]
    assert vals["rms_torque"][0, 0] == pytest.approx(math.sqrt(np.mean(rt**2)))
    assert vals["cost"][0, 0] == pytest.approx(b.cost[0])


def test_problem_objectives_and_goal_constraints():
    p = make_problem("delta-monje", goals="gm>=6db;ms<=1.6", objectives="j,ms")
    X = p.space.sample(np.random.default_rng(1), 12)
    f = make_fitness(p, 0)(X)
    assert f.shape == (12, 2)
    J, _ = p.monje_rows(X)
    np.testing.assert_allclose(f[:, 0], J, rtol=1e-12)  # nominal loop: J is Monje's J
    V = all_violations(p, X)
    assert V.shape == (12, 8)  # 6 Monje specs + 2 goals
    ms = p.goal_values(X, ["ms"], 0)["ms"][:, 0]
    np.testing.assert_allclose(V[:, 7], np.maximum(0, ms - 1.6))
    # deb mode returns (f, violations); goals alone switch constraints on
    q = make_problem("delta", goals=["ms<=1.6"], objectives=["ms"], constraints="none")
    fv = make_fitness(q, 0)(X)
    assert isinstance(fv, tuple) and fv[1].shape == (12, 1)
    with pytest.raises(ConfigError, match="goal 'bogus_not_there'"):
        make_problem("delta", objectives="bogus_not_there")
    with pytest.raises(ConfigError, match="unknown goal"):
        make_problem("delta", goals="foo<=1")
