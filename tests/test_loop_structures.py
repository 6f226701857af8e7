"""Controller structures on user loops: C(jω), sampled analysis, simulation, spec, errors.

Independent facts: python-control transfer functions and discretisations written here, the
closed form of ``(jω)^α``, a step-by-step Python simulation of the realisation, Åström's
ultimate frequency of ``1/(s+1)^4`` (1 rad/s, gain 1/4).
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from pidgym.analysis.loop_analysis import analyze_structure_loop
from pidgym.analysis.lti import as_lti_plant, discretize, stack_discrete
from pidgym.analysis.scale import plant_scale, ultimate_frequency
from pidgym.controllers.loop_pid import (
    LoopPIDConfig,
    loop_pid_coefficients,
    loop_pid_discrete_controller,
    loop_pid_step,
)
from pidgym.controllers.structure_base import (
    INPUTS,
    ControllerStructure,
    Parameter,
    PlantScale,
)
from pidgym.controllers.structure_base import DiscreteController as StructureRealisation
from pidgym.controllers.structures import get_structure
from pidgym.errors import ConfigError, GainError
from pidgym.systems.loop.problem import loop_problem
from pidgym.systems.loop.simulate import simulate_loop
from pidgym.systems.loop.spec import loop_from_tf, parse_loop_spec

H = 0.01
FOURTH = control.tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0])
W = np.logspace(-2, 2, 41)


def _evalfr(sys: control.LTI, w: np.ndarray) -> np.ndarray:
    return np.array([complex(control.evalfr(sys, 1j * x)) for x in w])


def _evalz(sys: control.LTI, w: np.ndarray, h: float) -> np.ndarray:
    return np.array([complex(control.evalfr(sys, np.exp(1j * x * h))) for x in w])


# ------------------------------------------------------------------ C(jω)
def test_fopid_response_is_the_closed_form_and_the_pid_at_integer_orders() -> None:
    st = get_structure("fopid", tf=0.05)
    kp, ki, kd, tf = 0.7, 0.4, 0.3, 0.05
    c = st.frequency_response([[kp, ki, 0.5, kd, 1.3]], W)[0]
    # (jω)^-0.5 = ω^-0.5 e^{-jπ/4}, (jω)^1.3 = ω^1.3 e^{j 1.3 π/2}
    ref = (kp + ki * W**-0.5 * np.exp(-0.25j * np.pi) + kd * W**1.3 * np.exp(0.65j * np.pi)) / (
        1.0 + 1j * tf * W
    )
    np.testing.assert_allclose(c, ref, rtol=1e-12)
    pid = control.tf([kd, kp, ki], [1.0, 0.0]) * control.tf([1.0], [tf, 1.0])
    c1 = st.frequency_response([[kp, ki, 1.0, kd, 1.0]], W)[0]
    np.testing.assert_allclose(c1, _evalfr(pid, W), rtol=1e-10)


def test_pid2dof_feedback_response_is_python_control_pid() -> None:
    st = get_structure("pid2dof", tf=0.02)
    c = st.frequency_response([[2.0, 1.5, 0.4, 0.5, 0.0]], W)[0]
    ref = control.tf([0.4, 2.0, 1.5], [1.0, 0.0]) * control.tf([1.0], [0.02, 1.0])
    np.testing.assert_allclose(c, _evalfr(ref, W), rtol=1e-10)


def _adrc_tf(b0: float, wc: float, wo: float) -> control.TransferFunction:
    """Gao's linear ADRC at r = 0 written out: ESO + law, from y to -u."""
    lo = np.array([[3 * wo], [3 * wo**2], [wo**3]])
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    B0 = np.array([[0.0], [b0], [0.0]])
    K = np.array([[wc**2, 2 * wc, 1.0]]) / b0  # u = -K z
    Acl = A - lo @ np.array([[1.0, 0.0, 0.0]]) - B0 @ K
    return control.tf(control.ss(Acl, lo, K, 0.0))  # C = -u/y


def test_adrc_response_is_the_eso_and_law_written_out() -> None:
    st = get_structure("adrc")
    c = st.frequency_response([[0.8, 2.0, 9.0]], W)[0]
    np.testing.assert_allclose(c, _evalfr(_adrc_tf(0.8, 2.0, 9.0), W), rtol=1e-9)


@pytest.mark.parametrize(
    ("name", "opts", "P"),
    [
        ("fopid", {"tf": 0.05}, [[0.7, 0.4, 0.8, 0.3, 1.2], [1.0, 0.2, 1.1, 0.1, 0.7]]),
        ("adrc", {}, [[0.8, 2.0, 9.0], [1.2, 1.0, 5.0]]),
        ("pid2dof", {"tf": 0.02}, [[2.0, 1.5, 0.4, 0.5, 0.0], [1.0, 0.5, 0.1, 1.0, 1.0]]),
    ],
)
def test_per_row_grids_equal_row_by_row(name: str, opts: dict, P: list) -> None:
    st = get_structure(name, **opts)
    w2 = np.stack([W, 2.0 * W])
    got = st.response_per_row(P, w2)
    for i in range(2):
        np.testing.assert_allclose(got[i], st.frequency_response([P[i]], w2[i])[0], rtol=1e-12)


# ------------------------------------------------------------------ plant scale
def test_plant_scale_of_the_fourth_order_lag() -> None:
    p = as_lti_plant(FOURTH, 0.0, H)
    w = np.logspace(-3, 3, 2000)
    assert ultimate_frequency(p.frequency_response, w) == pytest.approx(1.0, rel=1e-9)
    sc = plant_scale(p.frequency_response, w, H)
    assert sc.crossover == pytest.approx(0.5, rel=1e-9)
    assert sc.gain == pytest.approx(1.0 / 1.25**2, rel=1e-9)


def test_scaled_box_and_unscaled_box() -> None:
    st = get_structure("adrc")
    assert st.box() == {"b0": (0.1, 10.0), "omega_c": (5.0, 500.0), "omega_o": (10.0, 5000.0)}
    box = st.box(PlantScale(gain=0.5, crossover=2.0))
    assert box["b0"] == pytest.approx((0.1 * 0.5 * 4.0, 10.0 * 0.5 * 4.0))
    assert box["omega_c"] == pytest.approx((0.2, 20.0))
    fo = get_structure("fopid").box(PlantScale(gain=0.5, crossover=2.0))
    assert fo["kp"] == pytest.approx((2e-3, 2e3))
    assert fo["ki"] == pytest.approx((4e-3, 4e3))
    assert fo["kd"] == pytest.approx((1e-3, 1e3))
    assert fo["lam"] == (0.5, 1.5)


# ------------------------------------------------------------------ sampled analysis
def _zoh_plant(delay_samples: int) -> control.TransferFunction:
    return control.c2d(FOURTH, H, "zoh") * control.tf([1.0], [1.0] + [0.0] * delay_samples, H)


def _sampled_controller(name: str, opts: dict, P: np.ndarray) -> control.LTI:
    """The discrete controller built here from the structure's equations (y -> -u)."""
    st = get_structure(name, **opts)
    if name == "fopid":
        A, B, C, D = (np.asarray(a)[0] for a in st.continuous_ss(P, H))
        cont = control.ss(A, B[:, None], C[None, :], D)
        return control.c2d(cont, H, "tustin")
    if name == "pid2dof":
        kp, ki, kd, _, _ = P[0]
        tf = opts["tf"]
        cont = control.tf([kd, kp, ki], [1.0, 0.0]) * control.tf([1.0], [tf, 1.0])
        return control.c2d(cont, H, "tustin")
    b0, wc, wo = P[0]  # adrc: ESO discretised by ZOH for u and y held, predictive output
    lo = np.array([[3 * wo], [3 * wo**2], [wo**3]])
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    Ae = A - lo @ np.array([[1.0, 0.0, 0.0]])
    Be = np.hstack([np.array([[0.0], [b0], [0.0]]), lo])
    d = control.c2d(control.ss(Ae, Be, np.eye(3), np.zeros((3, 2))), H, "zoh")
    K = np.array([[wc**2, 2 * wc, 1.0]]) / b0
    Ad = d.A - d.B[:, :1] @ K
    return control.ss(Ad, d.B[:, 1:], K, 0.0, H)


@pytest.mark.parametrize(
    ("name", "opts", "row"),
    [
        ("fopid", {"tf": 0.2, "omega_c": 0.5}, [0.45, 0.3, 0.9, 0.4, 1.1]),
        ("adrc", {}, [1.0, 0.3, 1.0]),
        ("pid2dof", {"tf": 0.2}, [0.8, 0.4, 0.5, 0.5, 0.0]),
    ],
)
def test_sampled_ms_against_a_construction(name: str, opts: dict, row: list) -> None:
    P = np.array([row])
    m = 20  # dead time 0.2 s = 20 samples
    plant = as_lti_plant(FOURTH, m * H, H)
    cfg = LoopPIDConfig(period=H)
    st = get_structure(name, **opts)
    a = analyze_structure_loop(plant, st, P, cfg, sampled=True)
    w = np.logspace(-3, np.log10(np.pi / H * (1 - 1e-9)), 20000)
    Cd = _evalz(_sampled_controller(name, opts, P), w, H)
    np.testing.assert_allclose(st.discretize(P, H).feedback_response(w)[0], Cd, rtol=1e-7)
    L = Cd * _evalz(_zoh_plant(m), w, H)
    ms = np.abs(1.0 / (1.0 + L)).max()
    assert a.stable[0]
    assert a.ms[0] == pytest.approx(ms, rel=1e-5)
    assert a.ms[0] >= ms * (1 - 1e-12)  # refined peak is at least the dense grid's


# ------------------------------------------------------------------ simulation
def _step_by_step(dc, plant, n_steps, r, d, u_min, u_max):
    """The loop simulated sample by sample from the realisation's matrices (no kernel)."""
    dp = discretize(plant, H)
    x = np.zeros(dp.nx)
    v_hist = [0.0] * (dp.m + 2)  # v_{k-1}, v_{k-2}, ... (zeros before t = 0)
    xc = np.zeros(dc.nx)
    us = []
    for k in range(n_steps):
        y = dp.C @ x + dp.D * v_hist[dp.m]
        vin = np.array([r - y, r, 0.0, y])
        if k == 0:
            xc = dc.init_matrix[0] @ vin
        u = dc.cd[0] @ xc + dc.dd[0] @ vin
        ua = min(max(u, u_min), u_max)
        hold = (u > u_max and vin[0] > 0) or (u < u_min and vin[0] < 0)
        xn = dc.ad[0] @ xc + dc.bd[0] @ vin + dc.bu[0] * ua
        if hold:
            xn[dc.integrator[0] != 0] = xc[dc.integrator[0] != 0]
        xc = xn
        v_hist = [ua + d] + v_hist[:-1]
        # x_{k+1} = Phi x + G0 v_{k-m} + G1 v_{k-m-1}; v_hist[0] is now v_k
        x = dp.Phi @ x + dp.G0 * v_hist[dp.m] + dp.G1 * v_hist[dp.m + 1]
        us.append(ua)
    return np.array(us)


@pytest.mark.parametrize(
    ("name", "opts", "row", "limits"),
    [
        ("fopid", {"tf": 0.2, "omega_c": 0.5}, [0.45, 0.3, 0.9, 0.4, 1.1], (-0.6, 0.6)),
        ("adrc", {}, [1.0, 0.3, 1.0], (-np.inf, np.inf)),
        ("adrc", {}, [1.0, 0.3, 1.0], (-0.8, 0.8)),
        ("pid2dof", {"tf": 0.2}, [0.8, 0.4, 0.5, 0.5, 0.0], (-0.7, 0.7)),
    ],
)
def test_simulated_control_is_the_realisation_step_by_step(name, opts, row, limits) -> None:
    plant = as_lti_plant(FOURTH, 0.155, H)  # fractional dead time
    dc = get_structure(name, **opts).discretize(np.array([row]), H)
    cfg = LoopPIDConfig(period=H, u_min=limits[0], u_max=limits[1])
    stacked = stack_discrete([discretize(plant, H)])
    for r, d in ((1.0, 0.0), (0.0, 1.0)):
        res = simulate_loop(stacked, None, cfg, 8.0, setpoint=r, load=d, record=True, controller=dc)
        ref = _step_by_step(dc, plant, 800, r, d, *limits)
        np.testing.assert_allclose(res.u[0, :800], ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("filt", ["derivative", "output"])
def test_loop_pid_realisation_is_the_digital_law(filt: str) -> None:
    cfg = LoopPIDConfig("pid", "parallel", filt, 0.05, H, b=0.7, c=0.3)
    kp, ki, kd, tf = 1.3, 0.6, 0.4, 0.05
    dc = loop_pid_discrete_controller(np.array([[kp, ki, kd, tf]]), cfg)
    co = loop_pid_coefficients(kp, ki, kd, tf, H, filt == "output")
    rng = np.random.default_rng(3)
    integ = filt_s = edp = 0.0
    xc = np.zeros(3)
    for _ in range(200):
        r, y = rng.normal(size=2)
        ref = loop_pid_step(*co, filt == "output", 0.7, 0.3, -np.inf, np.inf, r, y, integ,
                            filt_s, edp)  # fmt: skip
        u, _, integ, filt_s, edp = ref
        vin = np.array([r - y, r, 0.0, y])
        assert dc.cd[0] @ xc + dc.dd[0] @ vin == pytest.approx(u, rel=1e-12, abs=1e-12)
        xc = dc.ad[0] @ xc + dc.bd[0] @ vin
        np.testing.assert_allclose(xc, [integ, filt_s, edp], rtol=1e-12, atol=1e-12)
    assert INPUTS == ("e", "r", "r_dot", "y")


# ------------------------------------------------------------------ specs, problems, errors
SPEC = {
    "plant": {"num": [1.0], "den": [1.0, 4.0, 6.0, 4.0, 1.0], "delay": 0.1},
    "controller": {"structure": "fopid", "period": 0.01, "omega_c": 0.4},
    "test": {"horizon": 30.0},
    "constraints": {"ms_max": 1.4},
}


def test_toml_structure_spec_equals_loop_problem() -> None:
    spec = parse_loop_spec(SPEC)
    assert spec.gain_names == ("kp", "ki", "lam", "kd", "mu")
    assert spec.structure.omega_c == 0.4 and spec.structure.tf == pytest.approx(0.25)
    assert spec.scale.crossover == 0.4
    p = loop_problem(FOURTH, structure="fopid", delay=0.1, period=0.01, horizon=30.0,
                     omega_c=0.4, ms_max=1.4)  # fmt: skip
    X = np.array([[0.45, 0.3, 0.9, 0.4, 1.1]])
    from pidgym.systems.loop.evaluate import evaluate_loop

    a = evaluate_loop(spec, X)
    b = evaluate_loop(p.spec, X)
    assert a["cost"][0] == b["cost"][0]
    assert a["metrics"]["ms"][0] == b["metrics"]["ms"][0]
    rec = p.record(X, p.evaluate(X, [p.default_context()], [0]), 0, 0)
    assert rec["frequency"]["ms"] == pytest.approx(a["metrics"]["ms"][0])
    assert rec["frequency_sampled"]["ms"] != rec["frequency"]["ms"]
    assert rec["frequency_sampled"]["ms"] == pytest.approx(rec["frequency"]["ms"], rel=0.05)


@pytest.mark.parametrize("name", ["adrc", "pid2dof"])
def test_other_structures_from_toml(name: str) -> None:
    spec = parse_loop_spec({**SPEC, "controller": {"structure": name, "period": 0.01}})
    assert spec.structure.name == name
    assert spec.scale.crossover == pytest.approx(
        0.5 * ultimate_frequency(spec.plant.frequency_response, np.logspace(-3, 2, 4000))
    )


def test_bad_input_is_one_line() -> None:
    def one_line(exc: pytest.ExceptionInfo) -> str:
        msg = str(exc.value)
        assert "\n" not in msg
        return msg

    with pytest.raises(ConfigError) as e:
        parse_loop_spec({**SPEC, "controller": {"structure": "fuzzy", "period": 0.01}})
    assert "fopid" in one_line(e) and "fuzzy" in one_line(e)
    with pytest.raises(ConfigError) as e:
        parse_loop_spec({**SPEC, "bounds": {"lam": [0.5, 2.5]}})
    assert "(0.0, 2.0)" in one_line(e)
    with pytest.raises(ConfigError) as e:
        parse_loop_spec({**SPEC, "bounds": {"ti": [1.0, 2.0]}})
    assert "kp" in one_line(e)
    with pytest.raises(ConfigError) as e:
        loop_from_tf(FOURTH, structure="adrc", tf=0.1)
    one_line(e)
    p = loop_problem(FOURTH, structure="fopid")
    with pytest.raises(GainError) as e:
        p.evaluate(np.array([[0.4, 0.3, 2.2, 0.3, 1.0]]), [p.default_context()], [0])
    assert "lam" in one_line(e) and "(0, 2)" in one_line(e)


def test_a_short_fopid_run_beats_the_best_pi() -> None:
    """600 evaluations of FOPID beat the PI optimum (IAE 5.32 at Ms 1.40, psode with 1500
    evaluations on the same problem) under the same Ms <= 1.4 constraint."""
    from pidgym.optimizers import minimize
    from pidgym.problems import make_fitness

    p = loop_problem(FOURTH, structure="fopid", period=0.01, horizon=40.0, ms_max=1.4)
    res = minimize(make_fitness(p, 0), p.space, "psode", budget=600, seed=1)
    r = p.evaluate(np.atleast_2d(res.best_x), [p.default_context()], [0])
    assert r.metrics["ms"][0] <= 1.4 + 1e-9
    assert r.extra["stable"][0]
    assert r.cost[0] < 5.32


# ------------------------------------------------------------------ export round trip
EXPORT_CASES = {
    "fopid": ({}, [0.45, 0.3, 0.9, 0.4, 1.1]),
    "adrc": ({}, [1.0, 0.3, 1.0]),
    "pid2dof": ({}, [0.8, 0.4, 0.5, 0.5, 0.2]),
    "pid": ({"tf": 0.1, "filter": "derivative"}, [0.8, 0.4, 0.5]),
    "pi": ({}, [0.45, 0.2]),
}


@pytest.mark.parametrize("name", list(EXPORT_CASES))
def test_exported_python_reproduces_the_simulated_control(name: str, tmp_path) -> None:
    """best.json of a loop -> controller_from_best -> generated Python module, driven with the
    simulated measurements, gives the simulated control sequence (setpoint test)."""
    import importlib.util
    import sys

    from pidgym.controllers.export.api import controller_from_best, export_controller
    from pidgym.systems.loop.evaluate import evaluate_loop

    opts, row = EXPORT_CASES[name]
    p = loop_problem(FOURTH, structure=name, delay=0.155, period=H, horizon=10.0,
                     test="setpoint-step", **opts)  # fmt: skip
    X = np.array([row])
    rec = p.record(X, p.evaluate(X, [p.default_context()], [0]), 0, 0)
    best = {"plant": "loop", "best_gains": rec["gains"], "evaluate": rec, "run_id": "t/0"}
    ctrl = controller_from_best(best, name=f"loop_{name}")
    (path,) = export_controller(ctrl, "python", tmp_path)
    spec = importlib.util.spec_from_file_location(f"_export_loop_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    c = mod.Controller()
    sim = evaluate_loop(p.spec, X, record=True)["series"]["setpoint"]
    y, u = sim["y"][0], sim["u"][0]
    cols = ctrl.source["inputs"]
    out = []
    for k in range(y.size - 1):
        v = {"e": 1.0 - y[k], "r": 1.0, "r_dot": 0.0, "y": y[k]}
        (uk,) = c.step([v[n] for n in cols])
        if ctrl.has_feedback:
            c.feedback([uk])
        out.append(uk)
    np.testing.assert_allclose(out, u[:-1], rtol=1e-10, atol=1e-13)
    assert (name == "adrc") == ctrl.has_feedback


def test_loop_export_with_limits_is_refused() -> None:
    from pidgym.controllers.export.api import controller_from_best

    p = loop_problem(FOURTH, structure="fopid", u_min=-1.0, u_max=1.0)
    X = np.array([[0.45, 0.3, 0.9, 0.4, 1.1]])
    rec = p.record(X, p.evaluate(X, [p.default_context()], [0]), 0, 0)
    with pytest.raises(ConfigError, match="actuator limits"):
        controller_from_best({"plant": "loop", "best_gains": rec["gains"], "evaluate": rec})


# ------------------------------------------------------------------ a plug-in structure
class _PlugInPI(ControllerStructure):
    """A PI written as a plug-in: ``u = kp e + I``, ``I+ = I + ki h e`` (the loop PI's law),
    with a frequency response that takes only a shared grid."""

    name = "plugin-pi"

    @property
    def parameters(self):
        return (
            Parameter("kp", "-", 1.0, 10.0, True, "", (1e-3, 1e3), -1.0, 0.0, (0.0, np.inf), True),
            Parameter("ki", "1/s", 1.0, 10.0, True, "", (1e-3, 1e3), -1.0, 1.0, (0.0, np.inf)),
        )

    def frequency_response(self, P, omega):
        P = self.check(P)
        w = np.asarray(omega, dtype=float)
        if w.ndim != 1:
            raise ValueError("shared grid only")
        return P[:, :1] + P[:, 1:] / (1j * w[None, :])

    def discretize(self, P, ts):
        P = self.check(P)
        n = P.shape[0]
        ad = np.ones((n, 1, 1))
        bd = np.zeros((n, 1, 4))
        bd[:, 0, 0] = P[:, 1] * ts
        dd = np.zeros((n, 4))
        dd[:, 0] = P[:, 0]
        return StructureRealisation(
            ad, bd, np.zeros((n, 1)), np.ones((n, 1)), dd, np.ones((n, 1)), ts, "euler"
        )


def test_a_plug_in_structure_runs_on_a_loop_as_the_loop_pi() -> None:
    """Registered in-process, a plug-in gets the scaled box, the simulation, the continuous and
    sampled analysis and the stability test from the base class; with the loop PI's law it
    gives the loop PI's numbers (10 dead-time samples: both stability tests by eigenvalues)."""
    from pidgym.controllers.structures import STRUCTURES, register_structure

    register_structure("plugin-pi", _PlugInPI)
    try:
        _plug_in_equals_loop_pi()
    finally:
        STRUCTURES.remove("plugin-pi")


def _plug_in_equals_loop_pi() -> None:
    from pidgym.systems.loop.evaluate import evaluate_loop

    plug = loop_problem(FOURTH, structure="plugin-pi", delay=0.1, horizon=30.0, ms_max=1.4,
                        u_min=-0.8, u_max=0.8)  # fmt: skip
    pi = loop_problem(FOURTH, structure="pi", delay=0.1, horizon=30.0, ms_max=1.4,
                      u_min=-0.8, u_max=0.8)  # fmt: skip
    sc = plug.spec.scale
    assert plug.space.lower[0] == pytest.approx(1e-3 / sc.gain)
    assert plug.space.upper[1] == pytest.approx(1e3 * sc.crossover / sc.gain)
    X = np.array([[0.4, 0.2], [0.6, 0.35], [3.0, 2.0]])
    a = evaluate_loop(plug.spec, X)
    b = evaluate_loop(pi.spec, X)
    np.testing.assert_allclose(a["cost"], b["cost"], rtol=1e-12)
    for key in ("ms", "mt", "phase_margin_deg", "gain_margin_db", "spectral_radius"):
        np.testing.assert_allclose(a["metrics"][key], b["metrics"][key], rtol=1e-9)
    np.testing.assert_array_equal(a["metrics"]["stable"], b["metrics"]["stable"])
    sa = plug.spec.structure
    s2 = sampled_figures_of(plug, X)
    s1 = sampled_figures_of(pi, X)
    np.testing.assert_allclose(s2, s1, rtol=1e-9)
    assert sa.name == "plugin-pi"


def sampled_figures_of(problem, X):
    from pidgym.systems.loop.evaluate import sampled_figures

    f = sampled_figures(problem.spec, X)
    return np.array([f["ms"], f["mt"], f["spectral_radius"]])


# ------------------------------------------------------------------ nonlinear (ODE) loops
_A2 = np.array([[-0.5, 1.0], [-1.0, -0.7]])
_B2 = np.array([0.0, 2.0])


def _lin_f(t, x, u, p):
    return x @ _A2.T + u[:, None] * _B2[None, :]


def _lin_h(x, p):
    return x[:, 0] + 0.5 * x[:, 1]


@pytest.mark.parametrize(
    ("name", "row"),
    [("fopid", [0.6, 0.4, 0.9, 0.2, 1.1]), ("adrc", [1.0, 0.8, 3.0]),
     ("pid2dof", [0.8, 0.4, 0.2, 0.5, 0.0])],
)  # fmt: skip
def test_structure_on_a_linear_ode_equals_the_exact_zoh_loop(name: str, row: list) -> None:
    """An ODE model runs the same realisation as the LTI loop: RK4 with 8 steps per period on
    a linear ODE follows the exact ZOH loop of its linearisation."""
    from pidgym.systems.loop.evaluate import evaluate_loop
    from pidgym.systems.loop.ode_plant import ODEPlant, linearize

    model = ODEPlant(_lin_f, _lin_h, np.zeros(2))
    data = {
        "plant": {"model": "x:y"},
        "controller": {"structure": name, "period": 0.1, "u_min": -1.5, "u_max": 1.5},
        "test": {"kind": "both", "horizon": 20.0},
    }
    from unittest import mock

    with mock.patch("pidgym.systems.loop.spec._load_model", return_value=model):
        spec_ode = parse_loop_spec(data)
    lin = linearize(model)
    spec_lti = loop_from_tf(
        (lin.A, lin.B, lin.C, lin.D), structure=name, period=0.1, horizon=20.0, test="both",
        u_min=-1.5, u_max=1.5, omega_c=spec_ode.scale.crossover,
        tf=getattr(spec_ode.structure, "tf", None),
    )  # fmt: skip
    X = np.array([row])
    a = evaluate_loop(spec_ode, X, ode_backend="numpy", record=True)
    b = evaluate_loop(spec_lti, X, record=True)
    for test in ("load", "setpoint"):
        np.testing.assert_allclose(a["series"][test]["y"], b["series"][test]["y"], atol=1e-6)
        np.testing.assert_allclose(a["series"][test]["u"], b["series"][test]["u"], atol=1e-5)
    np.testing.assert_allclose(a["cost"], b["cost"], rtol=1e-5)
    np.testing.assert_allclose(a["metrics"]["ms"], b["metrics"]["ms"], rtol=1e-6)
