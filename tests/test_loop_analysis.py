"""Loop frequency analysis against python-control and closed forms."""

from __future__ import annotations

import control
import numpy as np
import pytest

from pidgym.analysis.loop_analysis import analyze_loop, closed_loop_spectral_radius
from pidgym.analysis.lti import as_lti_plant, discretize
from pidgym.controllers.loop_pid import (
    LoopPIDConfig,
    controller_response,
    discrete_controller_response,
    parallel_gains,
)

G4 = control.tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0])
SCHUR_CASES = [  # (plant, dead time s, period s, filter, structure)
    (control.tf([1.0], [1.0, 1.0]), 1.0, 0.01, "derivative", "pi"),
    (G4, 0.73, 0.02, "derivative", "pid"),
    (G4, 0.5, 0.02, "output", "pid"),
    (control.tf([-1.0, 1.0], [1.0, 3.0, 3.0, 1.0]), 0.3, 0.05, "derivative", "pid"),
]
G3 = control.tf([10.0], [1.0, 6.0, 11.0, 6.0])  # 10/((s+1)(s+2)(s+3))
W40K = np.logspace(-4, 4, 40000)


def _ctf(kp, ki, kd, tf, flt):
    s = control.tf("s")
    if flt == "derivative":
        return kp + ki / s + kd * s / (1 + tf * s)
    return (kp + ki / s + kd * s) / (tf * s + 1)


CASES = [
    (G4, "pi", "derivative", [0.43, 0.19]),
    (G4, "pi", "derivative", [0.8, 0.5]),
    (G4, "pid", "derivative", [1.0, 0.5, 1.0]),
    (G4, "pid", "output", [1.5, 0.6, 1.8]),
    (G3, "pid", "derivative", [2.0, 1.5, 0.3]),
    (G3, "pi", "derivative", [3.0, 2.0]),  # unstable
]


@pytest.mark.parametrize(("plant", "structure", "flt", "x"), CASES)
def test_margins_and_peaks_match_python_control(plant, structure, flt, x):
    cfg = LoopPIDConfig(structure, filter=flt, tf=0.1, period=0.01)
    G = parallel_gains(cfg, np.array([x]))
    a = analyze_loop(as_lti_plant(plant), G, cfg)
    L = _ctf(*G[0], flt) * plant
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L, returnall=True)
    gm_db = 20 * np.log10(np.asarray(gm))
    np.testing.assert_allclose(np.sort(a.gm_all_db[0]), np.sort(gm_db), rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(np.sort(a.wpc_all[0]), np.sort(wpc), rtol=1e-3)
    k = int(np.argmin(np.abs(pm)))
    assert a.phase_margin_deg[0] == pytest.approx(pm[k], rel=1e-3)
    assert a.crossover_rad_s[0] == pytest.approx(wgc[k], rel=1e-3)
    g1, p1, *_ = control.stability_margins(L)
    assert a.gain_margin_db[0] == pytest.approx(20 * np.log10(g1), rel=1e-3)
    Lw = L(1j * W40K)
    assert a.ms[0] == pytest.approx(np.abs(1 / (1 + Lw)).max(), rel=1e-3)
    assert a.mt[0] == pytest.approx(np.abs(Lw / (1 + Lw)).max(), rel=1e-3)
    Cw = _ctf(*G[0], flt)(1j * W40K)
    assert a.noise_gain[0] == pytest.approx(np.abs(Cw / (1 + Lw)).max(), rel=1e-3)
    dm, *_ = control.disk_margins(L, W40K)
    assert a.disk_margin[0] == pytest.approx(dm, rel=1e-3)
    # stability: the digital loop at h = 0.01 against the continuous closed-loop poles
    poles = control.poles(control.feedback(L, 1))
    assert a.stable[0] == bool(np.all(poles.real < 0))
    assert ("unstable" in a.reasons[0]) != a.stable[0]


def test_integrator_with_dead_time_closed_forms():
    """L = kp e^{-s}/s: ω_c = kp, PM = 90° - kp rad, phase crossovers (4j+1)π/2, GM = ω/kp."""
    kp = 0.5
    cfg = LoopPIDConfig("pi", period=0.01)
    p = as_lti_plant(([1.0], [1.0, 0.0]), delay=1.0)
    a = analyze_loop(p, parallel_gains(cfg, np.array([[kp, 0.0]])), cfg)
    assert a.crossover_rad_s[0] == pytest.approx(kp, rel=1e-9)
    assert a.phase_margin_deg[0] == pytest.approx(90.0 - np.degrees(kp), rel=1e-9)
    wk = (4 * np.arange(a.wpc_all[0].size) + 1) * np.pi / 2
    assert a.wpc_all[0].size >= 8  # up to the grid end (57 rad/s here)
    np.testing.assert_allclose(np.sort(a.wpc_all[0]), wk, rtol=1e-9)
    np.testing.assert_allclose(np.sort(a.gm_all_db[0]), 20 * np.log10(wk / kp), rtol=1e-8)
    assert a.gm_upper_db[0] == pytest.approx(20 * np.log10(np.pi / 2 / kp), rel=1e-9)
    assert a.gm_lower_db[0] == -np.inf
    assert a.stable[0]  # P control (ki = 0): the undriven integrator does not count
    assert not analyze_loop(p, parallel_gains(cfg, np.array([[2.0, 0.0]])), cfg).stable[0]
    # exact e^{-jω} in the peak: dense-grid check
    Lw = kp * np.exp(-1j * W40K) / (1j * W40K)
    assert a.ms[0] == pytest.approx(np.abs(1 / (1 + Lw)).max(), rel=1e-3)


@pytest.mark.filterwarnings("ignore:stability_margins:UserWarning")
@pytest.mark.parametrize("flt", ["derivative", "output"])
def test_sampled_loop_matches_python_control_discrete_margins(flt):
    h = 0.2
    cfg = LoopPIDConfig("pid", filter=flt, tf=0.3, period=h)
    G = parallel_gains(cfg, np.array([[1.0, 0.4, 1.2]]))
    a = analyze_loop(as_lti_plant(G4, delay=0.4), G, cfg, sampled=True)
    z = control.tf([1, 0], [1], h)
    kp, ki, kd, tf = G[0]
    if flt == "derivative":
        Cd = kp + ki * h / (z - 1) + kd * (z - 1) / ((tf + h) * z - tf)
    else:
        Cd = (kp + ki * h / (z - 1) + kd * (z - 1) / (h * z)) * (h * z / ((tf + h) * z - tf))
    L = Cd * control.c2d(G4, h, "zoh") * control.tf([1], [1, 0, 0], h)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L, returnall=True)
    np.testing.assert_allclose(np.sort(a.wpc_all[0]), np.sort(wpc), rtol=1e-3)
    k = int(np.argmin(np.abs(pm)))
    assert a.phase_margin_deg[0] == pytest.approx(pm[k], rel=1e-3)
    assert a.crossover_rad_s[0] == pytest.approx(wgc[k], rel=1e-3)
    zw = np.exp(1j * np.linspace(1e-4, np.pi / h, 40000) * h)
    assert a.ms[0] == pytest.approx(np.abs(1 / (1 + L(zw))).max(), rel=1e-3)
    rho = np.abs(control.poles(control.feedback(L, 1))).max()
    assert a.spectral_radius[0] == pytest.approx(rho, rel=1e-6)


def test_spectral_radius_with_fractional_delay_decides_divergence():
    from pidgym.analysis.lti import stack_discrete
    from pidgym.systems.loop.simulate import simulate_loop

    h = 0.05
    cfg = LoopPIDConfig("pi", period=h)
    X = np.array([[0.3, 0.1], [0.5, 0.3], [2.5, 1.0], [1.5, 2.0], [1.2, 0.6]])
    G = parallel_gains(cfg, X)
    d = discretize(as_lti_plant(([1.0], [1.0, 1.0]), delay=1.37), h)
    rho = closed_loop_spectral_radius(d, G, cfg)
    r = simulate_loop(stack_discrete([d]), G, cfg, 400.0, y_bound=1e3)
    assert (rho < 1).any() and (rho > 1).any()
    np.testing.assert_array_equal(r.metrics["diverged"], rho > 1)


def test_controller_responses_are_vectorised():
    cfg = LoopPIDConfig("pid", tf=0.1, period=0.01)
    G = parallel_gains(cfg, np.random.default_rng(1).uniform(0.1, 2.0, (5, 3)))
    w = np.logspace(-2, 2, 7)
    C = controller_response(G, w)
    assert C.shape == (5, 7)
    for i in range(5):
        np.testing.assert_allclose(C[i], _ctf(*G[i], "derivative")(1j * w), rtol=1e-12)
    # the digital law approaches the continuous one at low frequency
    Cd = discrete_controller_response(G, w[:3], 0.01)
    np.testing.assert_allclose(Cd, C[:, :3], rtol=2e-2)


def test_figures_subset_leaves_the_rest_nan_with_a_reason():
    cfg = LoopPIDConfig("pi", period=0.01)
    G = parallel_gains(cfg, np.array([[0.43, 0.19]]))
    a = analyze_loop(as_lti_plant(G4), G, cfg, figures=("ms",))
    assert np.isfinite(a.ms[0]) and np.isnan(a.mt[0]) and np.isnan(a.phase_margin_deg[0])
    assert "not computed" in a.reasons[0] and a.stable[0]


def test_a_row_alone_equals_the_same_row_in_a_batch():
    cfg = LoopPIDConfig("pid", tf=0.1, period=0.01)
    X = np.random.default_rng(4).uniform([0.1, 0.05, 0.0], [3.0, 2.0, 3.0], (9, 3))
    G = parallel_gains(cfg, X)
    p = as_lti_plant(G4, delay=0.4)
    a = analyze_loop(p, G, cfg)
    for i in (0, 4, 8):
        b = analyze_loop(p, G[i : i + 1], cfg)
        for f in ("ms", "mt", "noise_gain", "disk_margin", "gain_margin_db", "phase_margin_deg",
                  "crossover_rad_s", "spectral_radius"):  # fmt: skip
            np.testing.assert_allclose(getattr(b, f)[0], getattr(a, f)[i], rtol=1e-13)
        assert b.reasons[0] == a.reasons[i]


def _chi_by_numpy_polynomials(d, G, cfg):
    """χ(z) row by row with numpy's polynomial arithmetic (descending powers), ascending out."""
    from pidgym.analysis.stability import plant_polynomials

    num_p, den_p = plant_polynomials(d)
    h, m = d.h, d.m
    rows = []
    for kp, ki, kd, tf in G:
        pole = np.array([tf + h, -tf])
        dc = np.polymul([1.0, -1.0], pole)
        d2 = kd * np.polymul([1.0, -1.0], [1.0, -1.0])
        if cfg.filter == "derivative":
            nc = np.polyadd(np.polyadd(kp * dc, ki * h * pole), d2)
        else:
            nc = np.polyadd(np.polyadd(kp * h * np.array([1.0, -1.0, 0.0]), [ki * h * h, 0.0]), d2)
        left = np.append(np.polymul(dc, den_p), np.zeros(m))
        rows.append(np.polyadd(left, np.polymul(nc, num_p))[::-1])
    out = np.zeros((len(rows), max(r.size for r in rows)))
    for i, r in enumerate(rows):
        out[i, : r.size] = r
    return out


@pytest.mark.parametrize(
    ("plant", "L", "h", "flt", "structure"),
    [*SCHUR_CASES, (control.tf([2.0], [1.0, 0.0]), 0.0, 0.05, "output", "pid")],
)
def test_batched_characteristic_polynomial_equals_row_by_row_numpy(plant, L, h, flt, structure):
    from pidgym.analysis.stability import characteristic_polynomial

    cfg = LoopPIDConfig(structure, filter=flt, tf=0.1, period=h)
    X = np.random.default_rng(1).uniform(0.0, 3.0, (40, 2 if structure == "pi" else 3))
    X[0] = 0.0  # all-zero gains: the numerator term vanishes
    G = parallel_gains(cfg, X)
    d = discretize(as_lti_plant(plant, delay=L), h)
    ref = _chi_by_numpy_polynomials(d, G, cfg)
    got = characteristic_polynomial(d, G, cfg)
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-15 * np.abs(ref).max())


@pytest.mark.parametrize(
    ("plant", "L", "h", "flt", "structure"),
    SCHUR_CASES,
)
def test_schur_cohn_radius_equals_the_eigenvalue_radius(plant, L, h, flt, structure):
    from pidgym.analysis.stability import characteristic_polynomial

    cfg = LoopPIDConfig(structure, filter=flt, tf=0.1, period=h)
    X = np.random.default_rng(0).uniform(0.05, 2.0, (30, 2 if structure == "pi" else 3))
    G = parallel_gains(cfg, X)
    d = discretize(as_lti_plant(plant, delay=L), h)
    a = closed_loop_spectral_radius(d, G, cfg, method="eig")
    b = closed_loop_spectral_radius(d, G, cfg, method="schur")
    assert (a < 1).any() and (a > 1).any()
    np.testing.assert_array_equal(a < 1, b < 1)
    np.testing.assert_allclose(b, a, rtol=1e-4)
    # and the polynomial's roots (numpy companion matrix) give the same radius
    c = characteristic_polynomial(d, G[:3], cfg)
    r = [np.abs(np.roots(ci[::-1])).max() for ci in c]
    np.testing.assert_allclose(b[:3], r, rtol=1e-4)
    # ki = 0 rows take the eigenvalue path (undriven integrator left out)
    G0 = G[:2].copy()
    G0[:, 1] = 0.0
    r_s = closed_loop_spectral_radius(d, G0, cfg, method="schur")
    np.testing.assert_array_equal(r_s, closed_loop_spectral_radius(d, G0, cfg, method="eig"))


def test_cached_plant_side_gives_the_uncached_figures():
    """The default grid and plant response are cached per plant: same numbers as passing the
    grid explicitly (uncached path), on the first and on a repeated call."""
    from pidgym.analysis.loop_analysis import frequency_grid

    cfg = LoopPIDConfig("pid", filter="derivative", tf=0.1, period=0.02)
    plant = as_lti_plant(G4, delay=0.73)
    G = parallel_gains(cfg, np.random.default_rng(2).uniform(0.05, 2.0, (12, 3)))
    w = frequency_grid(plant, cfg, False)
    ref = analyze_loop(plant, G, cfg, omega=w.copy())
    for _ in range(2):
        got = analyze_loop(plant, G, cfg)
        for f in ("ms", "mt", "noise_gain", "disk_margin", "gain_margin_db", "phase_margin_deg",
                  "spectral_radius"):  # fmt: skip
            np.testing.assert_array_equal(getattr(got, f), getattr(ref, f))
