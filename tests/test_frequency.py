"""Tests of the Monje frequency-domain figures: the papers' numbers, numpy vs python-control."""

from __future__ import annotations

import math
from dataclasses import fields

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidgym.controllers.pid import (
    PAPER_GAINS,
    PAPER_GAINS_TD10,
    REF2_PRINTED,
    PIDGains,
    ref2_gains,
    tf_eq23,
)
from pidgym.errors import ConfigError, GainError, ShapeError
from pidgym.systems.delta.monje import (
    VIOLATION_NAMES,
    MonjeResult,
    MonjeSpec,
    closed_loop_poles,
    loop_response,
    loop_transfer_function,
    monje_evaluate,
    monje_evaluate_control,
    monje_evaluate_gains,
    routh_stable,
    sampled_margins,
)


def one(g: PIDGains, spec: MonjeSpec | None = None) -> dict:
    return monje_evaluate_gains(g, spec).row(0)


def random_gains(seed: int, n: int, free_tf: bool = False):
    rng = np.random.default_rng(seed)
    kp = 10 ** rng.uniform(0, 4, n)
    ti = 10 ** rng.uniform(-2, math.log10(2e3), n)
    td = 10 ** rng.uniform(-4, 0, n)
    tf = 10 ** rng.uniform(-5, -1, n) if free_tf else tf_eq23(ti, td)
    return kp, ti, td, tf


# ----------------------------------------------------------------------------- paper numbers
def test_paper_gains_printed_tf():
    r = one(PAPER_GAINS)
    assert r["phase_margin_deg"] == pytest.approx(55.0, abs=0.1)
    assert r["phase_margin_deg"] == pytest.approx(55.02, abs=0.005)
    assert r["crossover_rad_s"] == pytest.approx(76.6, abs=0.1)
    assert r["t_at_omega_t_db"] == pytest.approx(-17.1, abs=0.1)
    assert r["max_t_db"] == pytest.approx(r["t_at_omega_t_db"], abs=1e-9)  # sup at ω_t
    assert r["s_at_omega_s_db"] == pytest.approx(-25.6, abs=0.1)
    assert r["max_s_db"] == pytest.approx(r["s_at_omega_s_db"], abs=1e-9)  # sup at ω_s
    assert r["violations"] == [0.0] * 6 and r["feasible"] and r["stable"]
    assert r["flat_phase_j"] == pytest.approx(3.362e-3, rel=5e-4)
    assert r["peak_s_db"] == pytest.approx(2.10, abs=0.01)
    assert r["peak_t_db"] == pytest.approx(2.10, abs=0.01)
    assert r["n_crossings"] == 1 and r["crossover_found"]


def test_paper_gains_tf_eq23():
    r = one(PAPER_GAINS_TD10)
    assert r["phase_margin_deg"] == pytest.approx(54.90, abs=0.005)
    assert r["crossover_rad_s"] == pytest.approx(76.55, abs=0.005)
    assert r["t_at_omega_t_db"] == pytest.approx(-17.12, abs=0.005)
    assert r["s_at_omega_s_db"] == pytest.approx(-25.62, abs=0.005)
    assert r["flat_phase_j"] == pytest.approx(3.408e-3, rel=5e-4)
    assert r["feasible"]
    # the same J in other conventions (notes §4.4)
    assert one(PAPER_GAINS_TD10, MonjeSpec(measure="log"))["flat_phase_j"] == pytest.approx(
        1.880e-5, rel=1e-3
    )
    assert one(PAPER_GAINS, MonjeSpec(measure="log"))["flat_phase_j"] == pytest.approx(
        1.876e-5, rel=1e-3
    )
    j_spec = one(PAPER_GAINS_TD10, MonjeSpec(flat_reference="spec"))["flat_phase_j"]
    assert j_spec == pytest.approx(1.24, abs=0.005)  # φ_m = 45° instead of the own PM


def test_paper_gains_closed_loop_poles():
    p = closed_loop_poles(PAPER_GAINS)
    assert np.allclose(np.sort(p.real), [-118.7, -73.1, -52.1, -0.001], atol=0.05)


@pytest.mark.parametrize("g", [REF2_PRINTED, ref2_gains()], ids=["printed", "computed"])
def test_ref2_gains(g):
    res = monje_evaluate_gains(g)
    r = res.row(0)
    # printed gains: 53.85°; the unrounded reconstruction: 53.76°
    assert r["phase_margin_deg"] == pytest.approx(53.9, abs=0.15)
    assert r["crossover_rad_s"] == pytest.approx(39.8, abs=0.1)
    assert r["s_at_omega_s_db"] == pytest.approx(-13.84, abs=0.01)
    assert r["t_at_omega_t_db"] == pytest.approx(-26.7, abs=0.1)
    v = dict(zip(VIOLATION_NAMES, r["violations"], strict=True))
    assert v["wcg_below"] == pytest.approx(50.0 - r["crossover_rad_s"])
    assert v["s_disturbance"] == pytest.approx(r["max_s_db"] + 15.0)
    assert [k for k, x in v.items() if x > 0] == ["wcg_below", "s_disturbance"]
    # conditionally stable: lower gain margin 0.1415 = 1/(Kp Ti (Td - Tf)) (Routh)
    k_min = 1.0 / float(g.kp * g.ti * (g.td - g.tf))
    assert r["gain_margin_lower_db"] == pytest.approx(20 * math.log10(k_min), abs=1e-6)
    assert r["gain_margin_upper_db"] == math.inf


def test_ref2_printed_exact_figures():
    r = one(REF2_PRINTED)
    assert r["phase_margin_deg"] == pytest.approx(53.85, abs=0.005)
    assert r["crossover_rad_s"] == pytest.approx(39.82, abs=0.005)
    assert r["flat_phase_j"] == pytest.approx(8.72e-3, rel=1e-3)
    assert 10 ** (r["gain_margin_db"] / 20) == pytest.approx(0.1415, abs=1e-4)
    assert r["peak_s_db"] == pytest.approx(1.98, abs=0.01)
    assert r["peak_s_rad_s"] == pytest.approx(75, abs=0.5)
    assert r["peak_t_db"] == pytest.approx(2.89, abs=0.01)
    assert r["peak_t_rad_s"] == pytest.approx(19.6, abs=0.1)
    p = np.sort_complex(closed_loop_poles(REF2_PRINTED))
    assert np.allclose(p, [-89.04, -33.61, -11.14 - 4.67j, -11.14 + 4.67j], atol=0.01)


@pytest.mark.parametrize(("wc", "t350"), [(50.0, -24.1), (76.6, -17.1), (87.5, -15.0)])
def test_lead_network_ridge(wc, t350):
    """Notes §4.5: Kp = ω²/√10, Td = √10/ω, Ti large gives PM = asin(9/11) at ω."""
    g = PIDGains.standard(wc**2 / math.sqrt(10), 1e9, math.sqrt(10) / wc)
    r = one(g)
    assert r["crossover_rad_s"] == pytest.approx(wc, rel=2e-3)
    assert r["phase_margin_deg"] == pytest.approx(math.degrees(math.asin(9 / 11)), abs=0.01)
    assert r["t_at_omega_t_db"] == pytest.approx(t350, abs=0.1)


# ----------------------------------------------------------------------------- numpy == control
_COMPARE = ("phase_margin_deg", "crossover_rad_s", "flat_phase_j", "max_t_db", "max_s_db")


def test_numpy_equals_python_control_on_random_gains():
    """≥ 200 log-uniform draws from the search box of notes §4.6, Tf from eq. 23.

    Every candidate: same stability, same number of gain crossovers, same lower/upper gain
    margins and same |T(jω_t)|, |S(jω_s)|. Candidates with a unique crossover (the
    comparison is exact there): PM, ω_cg, J, sup|T|, sup|S|, peaks, delay margin. Candidates
    with several crossovers: both report the crossing with the smallest |PM|, and its PM.
    """
    kp, ti, td, tf = random_gains(2024, 220)
    res = monje_evaluate(kp, ti, td, tf)
    n_unique = 0
    for i in range(len(kp)):
        g = PIDGains.standard(kp[i], ti[i], td[i], tf[i])
        ref = monje_evaluate_control(g).row(0)
        ours = res.row(i)
        ctx = f"candidate {i}: kp={kp[i]}, ti={ti[i]}, td={td[i]}, tf={tf[i]}"
        assert ours["stable"] == ref["stable"], ctx
        assert ours["n_crossings"] == ref["n_crossings"], ctx
        assert ours["t_at_omega_t_db"] == pytest.approx(ref["t_at_omega_t_db"], abs=1e-9), ctx
        assert ours["s_at_omega_s_db"] == pytest.approx(ref["s_at_omega_s_db"], abs=1e-9), ctx
        for key in ("gain_margin_db", "gain_margin_lower_db", "gain_margin_upper_db"):
            assert ours[key] == pytest.approx(ref[key], abs=1e-6), (ctx, key)
        assert ours["phase_margin_deg"] == pytest.approx(ref["phase_margin_deg"], abs=1e-6), ctx
        assert ours["crossover_rad_s"] == pytest.approx(ref["crossover_rad_s"], rel=1e-9), ctx
        if ours["n_crossings"] != 1:
            continue
        n_unique += 1
        assert ours["flat_phase_j"] == pytest.approx(ref["flat_phase_j"], rel=1e-5, abs=1e-12), ctx
        for key in ("max_t_db", "max_s_db", "peak_s_db", "peak_t_db"):
            assert ours[key] == pytest.approx(ref[key], abs=2e-3), (ctx, key)
        assert ours["delay_margin_s"] == pytest.approx(ref["delay_margin_s"], rel=1e-8), ctx
        assert ours["violations"] == pytest.approx(ref["violations"], rel=1e-5, abs=3e-3), ctx
    assert n_unique >= 200


def test_routh_equals_pole_stability():
    kp, ti, td, tf = random_gains(7, 300, free_tf=True)
    routh = routh_stable(kp, ti, td, tf)
    poles = np.array(
        [
            np.all(closed_loop_poles(PIDGains.standard(kp[i], ti[i], td[i], tf[i])).real < 0)
            for i in range(len(kp))
        ]
    )
    assert np.array_equal(routh, poles)
    assert 30 < routh.sum() < 270  # both outcomes are exercised
    assert np.array_equal(monje_evaluate(kp, ti, td, tf).stable, routh)


@settings(max_examples=60, deadline=None)
@given(
    lkp=st.floats(0, 4),
    lti=st.floats(-2, 3.3),
    ltd=st.floats(-4, 0),
    ltf=st.floats(-5, -1),
)
def test_routh_equals_poles_property(lkp, lti, ltd, ltf):
    kp, ti, td, tf = 10**lkp, 10**lti, 10**ltd, 10**ltf
    p = closed_loop_poles(PIDGains.standard(kp, ti, td, tf))
    margin = np.max(p.real) / max(1.0, np.max(np.abs(p)))
    if abs(margin) > 1e-9:  # skip numerically marginal loops
        assert bool(routh_stable(kp, ti, td, tf)) == bool(margin < 0)


@settings(max_examples=80, deadline=None)
@given(
    lkp=st.floats(0, 4),
    lti=st.floats(-2, 3.3) | st.just(math.inf),
    ltd=st.floats(-4, 0),
    ltf=st.floats(-5, -1),
)
def test_never_nan_and_violations_well_formed(lkp, lti, ltd, ltf):
    ti = 10**lti if math.isfinite(lti) else math.inf
    res = monje_evaluate([10**lkp], [ti], [10**ltd], [10**ltf])
    for f in fields(MonjeResult):
        v = np.asarray(getattr(res, f.name), dtype=float)
        assert not np.isnan(v).any(), f.name
        if not f.name.startswith("gain_margin"):
            assert np.isfinite(v).all(), f.name
    assert (res.violations >= 0).all()
    assert res.violations[0, 0] > 0 if not res.stable[0] else res.violations[0, 0] == 0
    assert res.feasible[0] == bool(np.all(res.violations[0] == 0))


def test_no_crossover_on_grid_is_finite_and_flagged():
    # paper gains cross at 76.6: move the grid so it starts above the crossover
    spec = MonjeSpec(omega_min=100.0, omega_s=200.0, omega_t=350.0, omega_max=1e5)
    r = one(PAPER_GAINS, spec)
    assert not r["crossover_found"] and r["n_crossings"] == 0
    assert r["crossover_rad_s"] == 100.0  # clamped to the grid end
    assert math.isfinite(r["phase_margin_deg"]) and math.isfinite(r["flat_phase_j"])
    assert r["delay_margin_s"] == 0.0


def test_unstable_candidates_report_finite_violations():
    # Td < Tf: no gain stabilises; Td > Tf but Kp Ti (Td - Tf) < 1: gain too low
    res = monje_evaluate([100.0, 1.0], [1.0, 0.05], [0.001, 0.01], [0.01, 0.001])
    assert not res.stable.any()
    assert res.violations[0, 0] == pytest.approx(20 + 20 * math.log10(10.0))
    need = 1 / (1.0 * 0.05 * (0.01 - 0.001))
    assert res.violations[1, 0] == pytest.approx(20 * math.log10(need))
    assert np.isfinite(res.violations).all()


def test_chunking_and_pd_controllers():
    kp, ti, td, tf = random_gains(3, 37)
    ti[::5] = np.inf  # PD controllers (no integral action)
    a = monje_evaluate(kp, ti, td, tf)
    b = monje_evaluate(kp, ti, td, tf, chunk=8)
    for f in fields(MonjeResult):
        assert np.array_equal(getattr(a, f.name), getattr(b, f.name)), f.name
    # PD: no lower gain margin, and python-control agrees on the unique crossover
    i = 5
    ref = monje_evaluate_control(PIDGains.standard(kp[i], ti[i], td[i], tf[i])).row(0)
    assert a.gain_margin_lower_db[i] == -math.inf
    assert a.phase_margin_deg[i] == pytest.approx(ref["phase_margin_deg"], abs=1e-6)


def test_loop_response_matches_transfer_function():
    g = REF2_PRINTED
    w = np.logspace(-2, 4, 50)
    ours = loop_response(g.kp, g.ti, g.td, g.tf, w)[0]
    ref = loop_transfer_function(g)(1j * w)
    assert np.allclose(ours, ref, rtol=1e-12)


def test_n_grid_override_and_input_errors():
    r = monje_evaluate([1853.4], [1073.7], [0.0413], [0.0041], n_grid=500)
    assert r.phase_margin_deg[0] == pytest.approx(55.02, abs=0.005)
    with pytest.raises(GainError, match=r"kp\[1\]"):
        monje_evaluate([1.0, np.nan], [1.0, 1.0], [0.1, 0.1])
    with pytest.raises(GainError, match="ti"):
        monje_evaluate([1.0], [-1.0], [0.1])
    with pytest.raises(ShapeError):
        monje_evaluate(np.ones((2, 2)), 1.0, 0.1)
    with pytest.raises(ConfigError):
        MonjeSpec(measure="dB")
    with pytest.raises(ConfigError):
        MonjeSpec(crossover_band=(150.0, 50.0))
    with pytest.raises(ShapeError, match="one controller"):
        loop_transfer_function(PIDGains.standard([1.0, 2.0], 1.0, 0.1))
    # identical per-joint gains count as one controller
    assert loop_transfer_function(PIDGains.standard([2.0, 2.0], 1.0, 0.1)) is not None


# ----------------------------------------------------------------------------- sampled data
def test_sampled_margins_tustin_loses_half_sample_delay():
    s = sampled_margins(PAPER_GAINS, 1e-3, "tustin")
    cont = one(PAPER_GAINS)
    loss = cont["phase_margin_deg"] - s["phase_margin_deg"]
    assert s["stable"]
    assert s["crossover_rad_s"] == pytest.approx(cont["crossover_rad_s"], rel=2e-3)
    # the ZOH of the plant delays by ts/2: ω_cg·ts/2 rad of phase, ≈ 2.2°
    assert loss == pytest.approx(math.degrees(cont["crossover_rad_s"] * 1e-3 / 2), abs=0.05)
    assert 1.5 < loss < 2.5  # the notes' "~2°"
    # one extra sample of computational delay costs another ω_cg·ts
    s1 = sampled_margins(PAPER_GAINS, 1e-3, "tustin", delay_samples=1)
    assert s["phase_margin_deg"] - s1["phase_margin_deg"] == pytest.approx(
        math.degrees(cont["crossover_rad_s"] * 1e-3), abs=0.2
    )


def test_sampled_margins_converge_to_continuous():
    cont = one(REF2_PRINTED)
    for method in ("tustin", "zoh", "forward_euler"):
        s = sampled_margins(REF2_PRINTED, 1e-5, method)
        assert s["phase_margin_deg"] == pytest.approx(cont["phase_margin_deg"], abs=0.05)
        assert s["crossover_rad_s"] == pytest.approx(cont["crossover_rad_s"], rel=1e-3)
    # the ZOH-discretised controller shifts the crossover up at 1 ms (documented)
    z = sampled_margins(PAPER_GAINS, 1e-3, "zoh")
    assert z["crossover_rad_s"] == pytest.approx(83.4, abs=0.1)
    assert z["phase_margin_deg"] == pytest.approx(54.05, abs=0.02)


def test_python_control_loop_matches_closed_form_poles():
    g = PAPER_GAINS
    kp, ki, kd, tf = (float(x) for x in (g.kp, g.ki, g.kd, g.tf))
    p_char = np.roots([tf, 1.0, kd, kp, ki])
    assert np.allclose(np.sort(p_char.real), np.sort(closed_loop_poles(g).real), rtol=1e-6)
    L = loop_transfer_function(g)
    assert control.dcgain(control.feedback(L, 1)) == pytest.approx(1.0)


def test_multiple_crossovers_agree_with_python_control():
    """Lightly damped PID zeros (Ti << Td) notch |L| and give three gain crossovers."""
    g = PIDGains.standard(50.0, 0.01, 1.0)  # zeros of s² + s + 100: ζ = 0.05 at 10 rad/s
    ours, ref = one(g), monje_evaluate_control(g).row(0)
    assert ours["n_crossings"] == ref["n_crossings"] == 3
    assert ours["phase_margin_deg"] == pytest.approx(ref["phase_margin_deg"], abs=1e-6)
    assert ours["crossover_rad_s"] == pytest.approx(ref["crossover_rad_s"], rel=1e-9)
    assert ours["delay_margin_s"] == pytest.approx(ref["delay_margin_s"], rel=1e-8)
    assert ours["max_s_db"] == pytest.approx(ref["max_s_db"], abs=2e-3)


def test_numpy_equals_python_control_with_free_tf():
    """Tf drawn freely (unstable loops included): margins and stability still agree."""
    kp, ti, td, tf = random_gains(99, 60, free_tf=True)
    res = monje_evaluate(kp, ti, td, tf)
    for i in range(len(kp)):
        ref = monje_evaluate_control(PIDGains.standard(kp[i], ti[i], td[i], tf[i])).row(0)
        o = res.row(i)
        assert o["stable"] == ref["stable"]
        assert o["n_crossings"] == ref["n_crossings"]
        assert o["phase_margin_deg"] == pytest.approx(ref["phase_margin_deg"], abs=1e-6)
        assert o["crossover_rad_s"] == pytest.approx(ref["crossover_rad_s"], rel=1e-9)
        assert o["violations"][0] == pytest.approx(ref["violations"][0], rel=1e-9)


def test_frequency_figures_are_written(tmp_path):
    from pidgym.systems.delta.frequency_plots import plot_frequency_figures, plot_loop_bode

    paths = plot_frequency_figures(
        {"paper": PAPER_GAINS, "ref. [2]": REF2_PRINTED}, tmp_path, prefix="delta_"
    )
    assert set(paths) == {"bode", "T", "S"}
    for p in paths.values():
        assert p.exists() and p.stat().st_size > 10_000
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plot_loop_bode(PAPER_GAINS, tmp_path / "one.png").exists()
    with pytest.raises(ConfigError):
        plot_frequency_figures({}, tmp_path)
