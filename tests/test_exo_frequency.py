"""Exoskeleton small-signal model and loop-at-a-time frequency goals (docs/goals.md).

Independent facts: the nonlinear plant kernels (Taylor remainder O(ε²)), the analytic joint
stiffness ``−(M + J_m)⁻¹ (k_f JᵀJ + ∂G/∂q)`` of eqs. (11')-(18), python-control's
``stability_margins(returnall=True)``, ``frequency_response``, ``feedback`` and ``poles`` on
the same state-space model, a nonlinear simulation of a small human step, and the
closed-loop statement of exo_pid's docs (the literal sign
with ``K_t Kp > 1`` is unstable).
"""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest

from pidgym.errors import ConfigError
from pidgym.problems import goal_losses
from pidgym.systems.exo.frequency import (
    closed_loop_matrix,
    exo_loop_figures,
    to_control,
)
from pidgym.systems.exo.frequency_goals import frequency_goal_values
from pidgym.systems.exo.goals import FREQUENCY_GOALS
from pidgym.systems.exo.linear_model import exo_rhs, linearize_exo, small_signal_pv
from pidgym.systems.exo.pid import PAPER_ZN_GAINS, ExoPIDConfig
from pidgym.systems.exo.robot import jacobian, mass_matrix, with_payload
from pidgym.systems.exo.scenarios import DEFAULT, PAPER

GAINS = np.array(
    [
        [1.0, 5.0, 0.01, 1.0, 5.0, 0.01],
        [0.3, 1.0, 0.003, 0.2, 1.0, 0.002],
        [0.05, 0.5, 0.0005, 0.08, 0.3, 0.001],
        PAPER_ZN_GAINS,
    ]
)


def _plant(preset, payload=0.0, kf=None):
    p = preset.params if kf is None else preset.params.replace(kf=kf)
    return with_payload(p, payload)


@pytest.mark.parametrize("preset", [PAPER, DEFAULT], ids=["paper", "default"])
def test_linearisation_taylor_remainder_is_second_order(preset):
    params = _plant(preset, payload=0.7, kf=3000.0)
    q0 = np.array([0.4, 1.0])
    lin = linearize_exo(params, q0)
    pv = small_signal_pv([params])
    x0, u0 = lin.x0, lin.u0
    f0, y0 = exo_rhs(x0, u0, q0[None], pv)
    assert np.allclose(f0, 0.0, atol=1e-9) and np.allclose(y0, 0.0, atol=1e-12)
    rng = np.random.default_rng(3)
    dx, du = rng.standard_normal(x0.shape), rng.standard_normal(u0.shape)
    errs = []
    for eps in (1e-2, 5e-3, 2.5e-3):
        f, y = exo_rhs(x0 + eps * dx, u0 + eps * du, q0[None], pv)
        fl = (lin.A[0] @ (eps * dx[0]) + lin.B[0] @ (eps * du[0]))[None]
        yl = (lin.C[0] @ (eps * dx[0]) + lin.D[0] @ (eps * du[0]))[None]
        errs.append(np.abs(np.concatenate([f - fl, y - yl], axis=1)).max())
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios > 3.5) and np.all(ratios < 4.5), (errs, ratios)


def test_joint_stiffness_matches_analytic_model():
    params = _plant(PAPER, payload=0.5, kf=2500.0)
    q0 = np.array([0.3, 0.9])
    lin = linearize_exo(params, q0)
    # gravity stiffness dG/dq from eqs. (17)-(18) by hand
    g, m1, m2, l1 = params.g, params.m1, params.m2, params.l1
    lg1, lg2 = float(params.lg1), float(params.lg2)
    c1, c12 = np.cos(q0[0]), np.cos(q0.sum())
    a = m2 * g * lg2 * c12
    dG = np.array([[a + (m1 * lg1 + m2 * l1) * g * c1, a], [a, a]])
    J = jacobian(q0, params)
    K = params.kf * J.T @ J + dG
    Minv = np.linalg.inv(mass_matrix(q0, params, with_motors=True))
    assert np.allclose(lin.A[0, 2:4, 0:2], -Minv @ K, rtol=1e-7)
    assert np.allclose(lin.A[0, 2:4, 2:4], -Minv * params.bm, rtol=1e-6, atol=1e-9)
    assert np.allclose(lin.B[0, 2:4], Minv * params.kt, rtol=1e-7)
    # T = -k_f JᵀJ δq and the exact-rate output is C_T A (D = 0)
    assert np.allclose(lin.C[0, :2, :2], -params.kf * J.T @ J, rtol=1e-7)
    assert np.allclose(lin.C[0, 2:], lin.C[0, :2] @ lin.A[0], rtol=1e-6, atol=1e-6)
    assert np.abs(lin.D).max() < 1e-9


def _control_loops(gains, lin, config, model=0):
    plant, K = to_control(gains, lin, config, model)
    H = K * plant  # positive-feedback return from the currents to the controller outputs
    loops = []
    for i in range(2):
        sel = np.zeros((2, 2))
        sel[1 - i, 1 - i] = 1.0
        loops.append(-control.feedback(H, sel, sign=1)[i, i])
    poles = control.poles(control.feedback(H, np.eye(2), sign=1))
    return loops, poles


def _margins(L):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, wpc, wgc, _ws = control.stability_margins(L, returnall=True)
    gm, pm, wpc, wgc = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (gm, pm, wpc, wgc))
    keep = (wgc > 1e-2) & (wgc < 1e5)
    pm, wgc = pm[keep], wgc[keep]
    k = int(np.argmin(np.abs(pm)))
    keep = (wpc > 1e-2) & (wpc < 1e5) & (gm > 0)
    gdb = 20 * np.log10(gm[keep])
    up = gdb[gdb > 0].min() if np.any(gdb > 0) else np.inf
    lo = gdb[gdb <= 0].max() if np.any(gdb <= 0) else -np.inf
    return pm[k], wgc[k], up, lo


def _sup(L, w, Lw, fig):
    """Reference peak: python-control's response on a dense grid, then a bounded scalar
    search (scipy) between the grid neighbours of the maximum."""
    from scipy import optimize

    y = fig(Lw)
    q = int(np.argmax(y))
    if q in (0, len(w) - 1):
        return float(y[q])
    res = optimize.minimize_scalar(
        lambda lw: -float(fig(complex(L(1j * 10.0**lw)))),
        bounds=(np.log10(w[q - 1]), np.log10(w[q + 1])),
        method="bounded",
        options={"xatol": 1e-12},
    )
    return max(float(y[q]), -float(res.fun))


@pytest.mark.parametrize("preset", [PAPER, DEFAULT], ids=["paper", "default"])
def test_loop_at_a_time_margins_match_python_control(preset):
    params = [_plant(preset), _plant(preset, payload=1.5, kf=4000.0)]
    lin = linearize_exo(params, np.array([preset.q0, (0.2, 1.1)]))
    figs = exo_loop_figures(GAINS, lin, preset.controller)
    w = np.logspace(-2, 5, 15000)
    for r in range(GAINS.shape[0]):
        for m in range(2):
            loops, poles = _control_loops(GAINS[r], lin, preset.controller, m)
            assert figs.stable[r, m] == (poles.real.max() < 0)
            assert figs.max_real_pole[r, m] == pytest.approx(poles.real.max(), rel=1e-6, abs=1e-9)
            for i, L in enumerate(loops):
                pm, wc, up, lo = _margins(L)
                assert figs.pm[r, m, i] == pytest.approx(pm, abs=1e-5)
                assert figs.wc[r, m, i] == pytest.approx(wc, rel=1e-6)
                assert figs.gm_upper_db[r, m, i] == pytest.approx(up, abs=1e-5)
                assert figs.gm_lower_db[r, m, i] == pytest.approx(lo, abs=1e-5)
                Lw = np.asarray(control.frequency_response(L, w).complex).reshape(-1)
                ms = _sup(L, w, Lw, lambda x: np.abs(1 / (1 + x)))
                mt = _sup(L, w, Lw, lambda x: np.abs(x / (1 + x)))
                sh = _sup(L, w, Lw, lambda x: np.abs(1 / (1 + x) - 0.5))
                assert figs.ms[r, m, i] == pytest.approx(ms, rel=1e-6)
                assert figs.mt[r, m, i] == pytest.approx(mt, rel=1e-6)
                assert figs.disk[r, m, i] == pytest.approx(1 / sh, rel=1e-6)


@pytest.mark.parametrize("derivative", ["exact", "filtered"])
def test_other_joint_open_gives_the_siso_loop(derivative):
    """Joint 2's PID off: joint 1's loop-at-a-time loop is its own SISO loop −σ·C·P₁₁."""
    config = ExoPIDConfig(derivative=derivative, omega_f=300.0)
    lin = linearize_exo(_plant(DEFAULT, kf=2000.0), DEFAULT.q0)
    kp, ki, kd = 0.4, 2.0, 0.004
    figs = exo_loop_figures([kp, ki, kd, 0.0, 0.0, 0.0], lin, config)
    A, B, C = lin.A[0], lin.B[0], lin.C[0]
    s = control.tf("s")
    P_T = control.ss(A, B[:, :1], C[:1], 0.0)
    if derivative == "exact":
        P_D = control.ss(A, B[:, :1], C[2:3], 0.0)  # dT1/dt as measured, proper
        L = -((kp + ki / s) * P_T + kd * P_D)
    else:
        L = -(kp + ki / s + kd * s / (1 + s / 300.0)) * P_T
    pm, wc, up, lo = _margins(L)
    assert figs.pm[0, 0, 0] == pytest.approx(pm, abs=1e-5)
    assert figs.wc[0, 0, 0] == pytest.approx(wc, rel=1e-6)
    assert figs.gm_upper_db[0, 0, 0] == pytest.approx(up, abs=1e-5)
    assert figs.gm_lower_db[0, 0, 0] == pytest.approx(lo, abs=1e-5)


def test_literal_sign_is_unstable_and_assistive_low_gain_is_stable():
    lin = linearize_exo(_plant(PAPER), PAPER.q0)
    g = [0.5, 1.0, 0.01, 0.5, 1.0, 0.01]  # K_t Kp = 2.02 > 1
    lit = exo_loop_figures(g, lin, ExoPIDConfig(sign="literal"))
    ok = exo_loop_figures(g, lin, ExoPIDConfig())
    assert not lit.stable[0, 0] and ok.stable[0, 0]
    eig = np.linalg.eigvals(closed_loop_matrix(np.atleast_2d(g), lin, ExoPIDConfig()))
    assert eig.real.max() < 0


def test_sampled_controller_is_refused():
    lin = linearize_exo(_plant(PAPER), PAPER.q0)
    with pytest.raises(ConfigError, match="control_period"):
        exo_loop_figures(GAINS, lin, ExoPIDConfig(control_period=1e-3))


def test_goal_values_worst_joint_and_model_set():
    from pidgym.problems import make_problem
    from pidgym.systems.exo.simulate_contexts import params_for

    prob = make_problem("exo", goals="ms<=1.6", objectives="pm,ms", model_set="interface")
    vals = prob.goal_values(GAINS, list(FREQUENCY_GOALS))
    ctxs, _ = prob.goal_contexts()
    assert all(v.shape == (GAINS.shape[0], len(ctxs)) for v in vals.values())
    plants = [params_for(prob.preset, c) for c in ctxs]
    lin = linearize_exo(plants, np.array([c.q0 for c in ctxs]))
    figs = exo_loop_figures(GAINS, lin, prob.preset.controller)
    st = figs.stable
    assert st.any() and (~st).any()  # the gains span stable and unstable models
    assert np.array_equal(vals["ms"][st], figs.ms.max(axis=2)[st])
    assert np.array_equal(vals["pm"][st], figs.pm.min(axis=2)[st])
    assert np.array_equal(vals["gm_lower"][st], -figs.gm_lower_db.max(axis=2)[st])
    gm = np.minimum(figs.gm_upper_db, -figs.gm_lower_db).min(axis=2)
    assert np.array_equal(vals["gm"][st], gm[st])
    assert np.all(np.isinf(vals["ms"][~st])) and np.all(vals["gm"][~st] == -np.inf)
    F, V = goal_losses(prob, GAINS, 0)
    assert np.allclose(F[:, 1], np.minimum(vals["ms"], 1e6).max(axis=1))  # worst model
    assert np.allclose(F[:, 0], np.minimum(-vals["pm"], 1e6).max(axis=1))
    assert np.allclose(V[:, 0], np.clip(vals["ms"] - 1.6, 0, 1e6).max(axis=1))
    direct = frequency_goal_values(
        GAINS, plants, np.array([c.q0 for c in ctxs]), prob.preset.controller, ["disk"]
    )
    assert np.array_equal(direct["disk"], vals["disk"])


def test_linear_closed_loop_reproduces_small_step_simulation():
    """The nonlinear simulation of a 1e-4 rad human step (paper preset: no limits, exact
    derivative) follows the linear closed loop ``[x; x_c]' = A_cl [x; x_c] + B_cl δ``."""
    from scipy.linalg import expm

    from pidgym.systems.exo.frequency import controller_matrices
    from pidgym.systems.exo.goals import interaction_series
    from pidgym.systems.exo.scenarios import ExoContext
    from pidgym.systems.exo.simulate_contexts import params_for, simulate_contexts

    g = np.array([[0.5, 1.0, 0.01, 0.5, 1.0, 0.01]])
    delta = np.array([1e-4, -0.6e-4])
    ctx = ExoContext("step", PAPER.q0, tuple(delta), 0.0, 0.5, 0.0, PAPER.params.kf)
    res = simulate_contexts(PAPER, g, [ctx], series="all")
    assert not res.diverged[0]
    T_sim = interaction_series(res, [params_for(PAPER, ctx)])[0]  # (n_rec, 2)
    lin = linearize_exo(params_for(PAPER, ctx), PAPER.q0)
    Acl = closed_loop_matrix(g, lin, PAPER.controller)[0, 0]
    _Ac, Bc, _Cc, Dc = controller_matrices(g, PAPER.controller)
    nx = lin.nx
    Bcl = np.concatenate([lin.E[0] + lin.B[0] @ Dc[0] @ lin.F[0], Bc[0] @ lin.F[0]]) @ delta
    Ccl = np.concatenate([lin.C[0, :2], np.zeros((2, Acl.shape[0] - nx))], axis=1)
    assert np.abs(np.linalg.eigvals(Acl)).min() > 1e-9  # invertible: x(t) in closed form
    t = res.t[:: max(1, len(res.t) // 200)]
    x = np.stack([np.linalg.solve(Acl, (expm(Acl * ti) - np.eye(len(Acl))) @ Bcl) for ti in t])
    T_lin = x @ Ccl.T + (lin.F[0, :2] @ delta)[None]
    T_s = T_sim[:: max(1, len(res.t) // 200)]
    scale = np.abs(T_lin).max()
    assert scale > 0.01
    err = np.abs(T_s - T_lin).max()
    assert err < 5e-4 * scale  # measured 1.2e-5 of the 0.038 N·m peak
