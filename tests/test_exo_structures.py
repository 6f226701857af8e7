"""Controller structures on the exoskeleton: env, kernel vs a per-sample reference, FOPID vs PID,
the sampled loop's poles vs python-control, the CLI and bad input."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest

import pidgym  # noqa: F401  (registers the environments)
from pidgym.cli import main
from pidgym.controllers.structure_base import (
    INPUTS,
    ControllerStructure,
    DiscreteController,
    Parameter,
)
from pidgym.controllers.structures import available_structures, register_structure
from pidgym.errors import ConfigError, GainError, UnknownNameError
from pidgym.problems import make_problem
from pidgym.systems.exo.block_layout import AUX_T, N_ODE
from pidgym.systems.exo.frequency import (
    exo_loop_figures,
    plant_response,
    sampled_closed_loop_matrix,
)
from pidgym.systems.exo.human_pack import pack_motions
from pidgym.systems.exo.linear_model import linearize_exo
from pidgym.systems.exo.motor import current_bounds_kernel
from pidgym.systems.exo.pid import ExoPIDConfig
from pidgym.systems.exo.scenarios import DEFAULT, GAIN_LOWER, GAIN_UPPER, PAPER
from pidgym.systems.exo.simulate import closed_loop_rhs, initial_state, simulate_exo

FOPID_NAMES = tuple(f"{n}{j}" for j in (1, 2) for n in ("kp", "ki", "lam", "kd", "mu"))
TUNED_PID = np.array([19.66, 9.91, 0.146, 22.97, 0.50, 0.099])  # a GA best of exo-paper


def fopid_row(pid: np.ndarray, lam: float = 1.0, mu: float = 1.0) -> np.ndarray:
    """FOPID parameters (kp, ki, lam, kd, mu per joint) from PID gains (kp, ki, kd per joint)."""
    return np.array([[*pid[0:2], lam, pid[2], mu, *pid[3:5], lam, pid[5], mu]])


def test_fopid_space_names_and_box():
    pr = make_problem("exo", controller="fopid")
    assert pr.space.names == FOPID_NAMES
    lo, hi = pr.space.lower, pr.space.upper
    assert lo[0] == GAIN_LOWER[0] and hi[1] == GAIN_UPPER[1] and hi[3] == GAIN_UPPER[2]
    assert (lo[2], hi[2]) == (0.5, 1.5)  # the structure's own order range
    # the Oustaloup band is centred on the exoskeleton's reference crossover, not 86.6 rad/s
    st = pr.structure.structure
    assert st.omega_c == pytest.approx(pr.structure.omega_ref) and 150.0 < st.omega_c < 400.0
    assert st.tf == pytest.approx(1.0 / DEFAULT.controller.omega_f)


def test_adrc_box_from_the_plant():
    pr = make_problem("exo", controller="adrc")
    s = pr.structure
    assert pr.space.names == ("b01", "omega_c1", "omega_o1", "b02", "omega_c2", "omega_o2")
    # b_j: the rigid input gain of y = -T, i.e. K_t (M^-1)_jj-like, positive for the assistive sign
    assert np.all(s.b > 0)
    assert pr.space.lower[0] == pytest.approx(s.b[0] / 10) and pr.space.upper[3] == pytest.approx(
        10 * s.b[1]
    )
    assert pr.space.upper[2] <= 1.0 / s.ts + 1e-9


@pytest.mark.parametrize("controller", ["fopid", "adrc"])
def test_env_checkers_pass_without_warnings(controller):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("ExoPID-v0", controller=controller)
        check_env(env.unwrapped)
        sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
        sb3.check_env(env.unwrapped)


def test_fopid_env_step():
    env = gym.make("ExoPID-v0", controller="fopid")
    assert env.action_space.shape == (10,)
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.zeros(10, dtype=np.float32))
    assert terminated and np.isfinite(reward) and reward == pytest.approx(-info["cost"])
    assert np.shape(info["gains"]) == (10,)


def test_fopid_integer_orders_match_the_pid():
    """FOPID with λ = μ = 1 is ``(Kp + Ki/s + Kd s)/(Tf s + 1)``; with a small ``Tf`` and the
    law sampled every RK4 step it approaches the exoskeleton's continuous PID with the exact
    torque derivative. Same gains, the default preset's plant and smooth step: measured eq. 33
    +0.10 % and max |Δq_M| = 9 µrad with Tf = 0.2 ms (the filter on every term and the
    sample-and-hold); asserted to 0.5 % and 50 µrad."""
    preset = DEFAULT.with_changes(
        controller=ExoPIDConfig(derivative="exact", anti_windup="backcalc")
    )
    pid = make_problem("exo", preset=preset)
    fo = make_problem("exo", preset=preset, controller="fopid", controller_options={"tf": 2e-4})
    ctx = pid.nominal_context()
    rp = pid.simulate(TUNED_PID[None], [ctx], series="all")
    rf = fo.simulate(fopid_row(TUNED_PID), [ctx], series="all")
    assert not rp.diverged[0] and not rf.diverged[0]
    assert rf.mse[0] == pytest.approx(rp.mse[0], rel=5e-3)
    assert np.max(np.abs(rf.q_m - rp.q_m)) < 5e-5


def test_pid2dof_setpoint_weights_are_inert():
    """The torque set-point is 0: the 2-DOF weights b, c act on a zero reference."""
    pr = make_problem("exo", controller="pid2dof")
    base = np.array([20.0, 5.0, 0.1, 0.0, 0.0, 20.0, 0.5, 0.1, 0.0, 0.0])
    other = base.copy()
    other[[3, 4, 8, 9]] = [1.0, 0.7, 0.3, 1.0]
    ctx = pr.nominal_context()
    b = pr.evaluate(np.stack([base, other]), [ctx, ctx])
    assert np.isfinite(b.cost).all() and not b.diverged.any()
    assert b.cost[0] == b.cost[1]


@pytest.mark.parametrize("controller", ["adrc", "pid2dof"])
def test_structure_episodes_are_finite(controller):
    """The middle of the box (geometric for log dimensions) and draws from its middle 40 %
    track the step without diverging; every metric is finite."""
    pr = make_problem("exo", controller=controller)
    lo, hi = pr.space.lower, pr.space.upper
    log = np.array(pr.space.log)
    mid = np.where(log, np.sqrt(lo * np.where(log, hi, 1.0)), 0.5 * (lo + hi))
    rng = np.random.default_rng(0)
    X = np.vstack([mid, lo + (hi - lo) * rng.uniform(0.3, 0.7, (4, pr.space.dim))])
    b = pr.evaluate(X, [pr.nominal_context()] * X.shape[0])
    assert not b.diverged.any() and np.all(b.cost < 0.1)
    for key in ("rmse_rad", "max_error_rad", "peak_current_a"):
        assert np.all(np.isfinite(b.metrics[key]))


def _reference_episode(pr, X, ctx, t_end):
    """Direct per-sample simulation: the law in numpy from the DiscreteController matrices,
    the plant by RK4 on :func:`closed_loop_rhs` with the held command."""
    preset = pr.preset
    dt = preset.dt
    law = pr.structure.discretize(X)
    cfg = pr.controller
    params = [preset.params.replace(kf=ctx.kf)]
    motion = ctx.motion()
    x = initial_state(params, [cfg], [motion])
    pv = np.stack([p.as_array() for p in params])
    cv = cfg.as_array()[None]
    pack = pack_motions([motion]).arrays()
    g = np.zeros((1, 6))
    sg = 1.0 if cfg.sign == "assistive" else -1.0
    bias = x[0, 4:6].copy()
    ie, iy = INPUTS.index("e"), INPUTS.index("y")
    xc = []
    for j, d in enumerate(law.joints):
        e0 = x[0, 12 + j]
        v0 = np.zeros(4)
        v0[ie], v0[iy] = e0, -e0
        xc.append(d.init_matrix[0] @ v0)
    n_ctrl = int(round(pr.structure.ts / dt))
    n_steps = int(round(t_end / dt))
    q = [x[0, :2].copy()]

    def rhs(t, xx):
        return closed_loop_rhs(t, xx, g, pv, cv, *pack)

    for k in range(n_steps):
        t = k * dt
        if k % n_ctrl == 0:
            aux = rhs(t, x)
            for j, d in enumerate(law.joints):
                e = sg * aux[0, AUX_T + j]
                v = np.zeros(4)
                v[ie], v[iy] = e, -e
                u = d.cd[0] @ xc[j] + d.dd[0] @ v
                iu = bias[j] + u
                bnd = current_bounds_kernel(np.ascontiguousarray(x[:, 2:4]), pv)[0]
                lo, hi = bnd[j], bnd[2 + j]
                ic = min(max(iu, lo), hi)
                xn = d.ad[0] @ xc[j] + d.bd[0] @ v + d.bu[0] * (ic - bias[j])
                integ = d.integrator[0] > 0.5
                if integ.any() and cfg.anti_windup == "backcalc":
                    sel = integ & (d.cd[0] != 0)
                    xn[sel] += (
                        pr.structure.ts * (ic - iu) / (cfg.tracking_time * sel.sum() * d.cd[0][sel])
                    )
                xc[j] = xn
                x[0, 10 + j] = ic
        k1 = rhs(t, x)[:, :N_ODE]
        x2 = x.copy()
        x2[:, :N_ODE] += 0.5 * dt * k1
        k2 = rhs(t + 0.5 * dt, x2)[:, :N_ODE]
        x3 = x.copy()
        x3[:, :N_ODE] += 0.5 * dt * k2
        k3 = rhs(t + 0.5 * dt, x3)[:, :N_ODE]
        x4 = x.copy()
        x4[:, :N_ODE] += dt * k3
        k4 = rhs(t + dt, x4)[:, :N_ODE]
        x[:, :N_ODE] += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        q.append(x[0, :2].copy())
    return np.array(q)


@pytest.mark.parametrize(
    ("controller", "row", "period"),
    [
        ("adrc", [3000.0, 300.0, 2000.0, 1500.0, 250.0, 1500.0], 5e-4),
        ("pid2dof", [20.0, 5.0, 0.1, 0.5, 0.5, 20.0, 0.5, 0.1, 0.5, 0.5], 1e-4),
        ("fopid", [20.0, 5.0, 0.8, 0.1, 1.2, 20.0, 0.5, 1.1, 0.1, 0.9], 2e-4),
    ],
)
def test_kernel_matches_a_per_sample_reference(controller, row, period):
    pr = make_problem("exo", controller=controller, control_period=period)
    X = np.array([row])
    ctx = pr.nominal_context()
    t_end = 0.06
    ref = _reference_episode(pr, X, ctx, t_end)
    law = pr.structure.discretize(X)
    res = simulate_exo(
        None,
        pr.preset.params.replace(kf=ctx.kf),
        pr.controller,
        ctx.motion(),
        t_end=t_end,
        dt=pr.preset.dt,
        law=law,
    )
    assert np.allclose(res.q_m[0], ref, rtol=0, atol=1e-10)
    assert np.max(np.abs(ref - ref[0])) > 1e-4  # the episode moves


@pytest.mark.parametrize("controller", ["adrc", "pid2dof"])
def test_sampled_loop_poles_match_python_control(controller):
    control = pytest.importorskip("control")
    pr = make_problem("exo", controller=controller, control_period=5e-4)
    X = pr.space.lower * 0.5 + pr.space.upper * 0.5 if controller == "pid2dof" else None
    if X is None:
        X = np.sqrt(pr.space.lower * pr.space.upper)
    X = X[None]
    p = pr.preset
    lin = linearize_exo(p.params, np.array(p.q0))
    mine = np.linalg.eigvals(sampled_closed_loop_matrix(X, lin, pr.structure)[0, 0])
    ts = pr.structure.ts
    plant = control.sample_system(
        control.ss(lin.A[0], lin.B[0], lin.C[0, :2], np.zeros((2, 2))), ts, "zoh"
    )
    ie, iy = INPUTS.index("e"), INPUTS.index("y")
    ctrls = []
    for d in pr.structure.discretize(X).joints:
        # u_cmd = u: x+ = (Ad + Bu Cd) x + (Bd_e - Bd_y + Bu (Dd_e - Dd_y)) e, e = +T
        de = d.dd[0, ie] - d.dd[0, iy]
        a = d.ad[0] + np.outer(d.bu[0], d.cd[0])
        b = d.bd[0, :, ie] - d.bd[0, :, iy] + d.bu[0] * de
        ctrls.append(control.ss(a, b[:, None], d.cd[0][None], [[de]], ts))
    k = control.append(*ctrls)
    ref = control.feedback(plant, k, sign=+1).poles()
    assert np.allclose(np.sort(np.abs(mine)), np.sort(np.abs(ref)), atol=1e-8)


def test_frequency_figures_use_the_structures_response():
    """The loop figures of a FOPID come from its own C(jω): at the reported crossover the
    loop-at-a-time L_i, rebuilt here from the FOPID formula and the plant, has |L_i| = 1 and
    the reported phase margin."""
    pr = make_problem("exo", preset="paper", controller="fopid")
    X = fopid_row(TUNED_PID, lam=0.8, mu=1.2)
    lin = linearize_exo(pr.preset.params, np.array(pr.preset.q0))
    figs = exo_loop_figures(X, lin, pr.controller, structure=pr.structure)
    tf = pr.structure.structure.tf
    kp, ki, lam, kd, mu = X[0, 0::5], X[0, 1::5], X[0, 2::5], X[0, 3::5], X[0, 4::5]
    checked = 0
    for i in range(2):
        w = figs.wc[0, 0, i]
        if not np.isfinite(w):
            continue
        s = 1j * w
        c = (kp + ki * s ** (-lam) + kd * s**mu) / (1.0 + tf * s)
        gt, _ = plant_response(lin, np.array([0]), np.array([w]))
        F = -(c[:, None] * gt[0])  # assistive sign
        j = 1 - i
        L = F[i, i] - F[i, j] * F[j, i] / (1.0 + F[j, j])
        assert abs(L) == pytest.approx(1.0, abs=1e-6)
        pm = np.remainder(np.degrees(np.angle(L)), 360.0) - 180.0
        assert figs.pm[0, 0, i] == pytest.approx(pm, abs=1e-4)
        checked += 1
    assert checked >= 1
    vals = pr.goal_values(X, ["pm", "ms"])
    assert vals["pm"].shape == (1, 1) and vals["ms"].shape == (1, 1)


def test_cli_evaluate_fopid(tmp_path, capsys):
    out = tmp_path / "r.json"
    gains = ",".join(f"{n}={v}" for n, v in zip(FOPID_NAMES, fopid_row(TUNED_PID)[0], strict=True))
    assert (
        main(["evaluate", "exo", "--controller", "fopid", "--gains", gains, "--json", str(out)])
        == 0
    )
    rec = json.loads(out.read_text())
    assert rec["controller"] == "fopid" and list(rec["gains"]) == list(FOPID_NAMES)
    assert np.isfinite(rec["cost"]) and not rec["diverged"]
    assert "controller 'fopid'" in capsys.readouterr().out


def test_bad_input_is_one_line(capsys):
    with pytest.raises(UnknownNameError, match="valid: .*fopid"):
        make_problem("exo", controller="nope")
    assert main(["evaluate", "exo", "--controller", "fopid", "--gains", "kp1=1,ki1=1"]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing ['lam1'" in err
    assert main(["evaluate", "exo", "--controller", "nope", "--gains", "kp=1"]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "fopid" in err
    with pytest.raises(ConfigError, match="control_period"):
        make_problem("exo", control_period=1e-3)
    pr = make_problem("exo", controller="fopid")
    bad = fopid_row(TUNED_PID, lam=2.5)
    with pytest.raises(GainError, match="lam"):
        pr.evaluate(bad, [pr.nominal_context()])


def test_schedule_env_stays_pid():
    with pytest.raises(ConfigError, match="ExoSchedule-v0 runs the exoskeleton's PID"):
        gym.make("ExoSchedule-v0", controller="fopid")


class _StaticGain(ControllerStructure):
    """A plug-in: the static law i = kp e (no state)."""

    name = "exo_test_static"

    @property
    def parameters(self):
        return (Parameter("kp", "A/(N m)", 0.01, 100.0, True),)

    def frequency_response(self, P, omega):
        P = self.check(P)
        return np.broadcast_to(P[:, :1], (P.shape[0], np.size(omega))).astype(complex)

    def discretize(self, P, ts):
        P = self.check(P)
        n = P.shape[0]
        dd = np.zeros((n, 4))
        dd[:, INPUTS.index("e")] = P[:, 0]
        z = np.zeros((n, 0))
        return DiscreteController(np.zeros((n, 0, 0)), np.zeros((n, 0, 4)), z, z, dd, z, ts, "-")


def test_plugin_structure_runs_and_matches_the_digital_p_controller():
    """A registered plug-in (a static gain, no state) runs per joint through the law step; at
    the digital PID's period it gives the digital PID with Ki = Kd = 0 bit for bit (the same
    sample, hold and bias: the PID's integrator holds the gravity current)."""
    if "exo_test_static" not in available_structures():
        register_structure("exo_test_static", _StaticGain)
    digital = PAPER.with_changes(controller=ExoPIDConfig(control_period=2e-4))
    pr = make_problem("exo", preset=digital, controller="exo_test_static", test="sinusoid")
    assert pr.space.names == ("kp1", "kp2") and pr.structure.ts == 2e-4
    pid = make_problem("exo", preset=digital, test="sinusoid")
    ctx = pr.nominal_context()
    rs = pr.simulate(np.array([[5.0, 4.0]]), [ctx], series="all")
    rp = pid.simulate(np.array([[5.0, 0.0, 0.0, 4.0, 0.0, 0.0]]), [ctx], series="all")
    assert not rs.diverged[0]
    assert np.array_equal(rs.q_m, rp.q_m) and np.array_equal(rs.current, rp.current)
