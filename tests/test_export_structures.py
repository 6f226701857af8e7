"""Exported FOPID, 2-DOF PID and ADRC run the Delta closed loop like ``simulate_delta_structure``.

A Python driver steps the *same* plant sample by sample with the kernels that
the previous one-row structure kernel inlined (``ctc_row``, ``_rk4_row``, ``_clip_row``,
``achieved_command_row`` of ``scripts/delta_row_kernels.py``, ``disturbance_table_k``,
``draw_noise``), the controller being pluggable and called in the exported calling sequence::

    u = step(inputs)          # inputs: the controller's subset of [e, r, r_dot, y] per joint
    u_cmd = ff * theta_dd_d + u;  tau = computed torque(u_cmd)
    feedback(w)               # w = u_cmd, or what the clipped torques realise (saturation)
    report(tau)               # unsaturated (applied) torque for the anti-windup

1. pidgym's own structure step (the simulator's law, :mod:`pidgym.sim.linear_law`, on
   ``structure.discretize``'s matrices): the driver reproduces
   ``simulate_delta_structure``'s θ/τ logs, so it is a faithful copy of the compiled loop;
2. the generated C (``cc -std=c99 -Wall -Wextra -Werror -pedantic``, through ctypes) and the
   generated Python module, built by :func:`pidgym.controllers.export.structure_controller`.

Each run is compared with the simulation on θ, τ (1e-9 relative) and the episode cost of
:func:`pidgym.systems.delta.episode.delta_episode_cost`. Scenario: the robust preset (noise
seed fixed) on a 1 s path with the sinusoidal disturbance moved into it (0.3-0.8 s), and the
same with a 4 N·m torque limit so that the anti-windup (FOPID, 2-DOF PID) and the
saturated-command feedback of ADRC's observer act.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from test_export_closed_loop import CC, CController, advance_plant, load_python

from pidgym.controllers.export import (
    DiscreteController,
    controller_from_best,
    export_controller,
    structure_controller,
)
from pidgym.controllers.export.api import record_structure
from pidgym.controllers.structure_base import INPUTS
from pidgym.controllers.structures import get_structure
from pidgym.errors import ConfigError
from pidgym.sim.linear_law import law_init_k, law_output_k, law_update_k, pack_linear_law
from pidgym.systems.delta.computed_torque import ctc_row
from pidgym.systems.delta.dynamics import _clip_row
from pidgym.systems.delta.episode import delta_episode_cost, episode_metrics
from pidgym.systems.delta.path import Waypoints
from pidgym.systems.delta.robot import I_TAU, stack_params
from pidgym.systems.delta.scenarios import make_scenario
from pidgym.systems.delta.simulate import (
    DeltaRun,
    disturbance_table_k,
    draw_noise,
    reference_for,
    simulate_delta_structure,
)

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
from delta_row_kernels import achieved_command_row  # noqa: E402  (the previous kernel's)

RTOL = 1e-9
SEED = 11
_PATH = np.array([[0.0, 0.0, 0.0, -0.508], [0.5, 0.1, 0.0, -0.60], [1.0, 0.0, 0.1, -0.55]])

# (structure, options, params): FOPID with λ, μ ≠ 1 (non-integer branches, 20 states), the
# paper's PID gains (eq. 32) with set-point weights, and ADRC in trajectory-tracking form.
CASES = {
    "fopid": ("fopid", {}, {"kp": 1853.4, "ki": 3000.0, "lam": 0.9, "kd": 76.5, "mu": 0.85}),
    "pid2dof": ("pid2dof", {}, {"kp": 1853.4, "ki": 1.73, "kd": 76.5, "b": 0.9, "c": 0.7}),
    "adrc": ("adrc", {"reference_rate": True}, {"b0": 1.0, "omega_c": 40.0, "omega_o": 200.0}),
}


def _scenario(name: str):
    sc = make_scenario("robust", waypoints=Waypoints.from_array(_PATH))
    sc = dataclasses.replace(sc, disturbance_window=(0.3, 0.8))
    if name == "robust_sat":  # peak torque ~7 N·m: a 4 N·m limit saturates
        sc = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, torque_limit=4.0))
    return sc


def _cost(run: DeltaRun, sc) -> float:
    m, _ = episode_metrics(run, [sc])
    return float(delta_episode_cost(m, float(run.reference.t[-1]))[0])


# ----------------------------------------------------------------------------- driver
def drive(controller, scenario, seed: int, achieved: bool = True) -> DeltaRun:
    """Step the Delta loop of ``scenario`` with ``controller`` (module docstring); mirrors
    the previous one-row structure kernel (``scripts/delta_row_kernels.py``) line by line.
    ``achieved=False`` feeds back the unclipped ``u_cmd`` even while a torque saturates."""
    ref = reference_for(scenario)
    nt = len(ref)
    ts, sub = float(scenario.ts), int(scenario.substeps)
    h = ts / sub
    pvp = np.ascontiguousarray(stack_params(scenario.plant, 1))
    pvm = np.ascontiguousarray(stack_params(scenario.model, 1))
    noise = draw_noise(np.array([scenario.noise_deg]), np.array([seed]), nt)[0]
    omega = np.asarray(scenario.disturbance_omega, dtype=float)
    t_on, t_off = (float(v) for v in scenario.disturbance_window)
    dist = disturbance_table_k(
        nt, ts, sub, omega, t_on, t_off, scenario.disturbance_phase == "shifted"
    )
    amp = [float(a) for a in scenario.disturbance_amplitude]
    ff = 1.0 if scenario.feedforward else 0.0
    lim = float(pvp[0, I_TAU])
    thr = float(scenario.divergence_threshold_rad)
    rq, rqd, rqdd = ref.theta, ref.theta_dot, ref.theta_ddot
    q = [float(x) for x in ref.theta[0]]
    v = [float(x) for x in ref.theta_dot[0]]
    theta = np.full((1, nt, 3), np.nan)
    tau = np.full((1, nt, 3), np.nan)
    div = np.array([-1], dtype=np.int64)
    prev = [0.0, 0.0, 0.0]
    for k in range(nt):
        if not (
            all(abs(rq[k, j] - q[j]) <= thr for j in range(3)) and all(math.isfinite(x) for x in v)
        ):
            div[0] = k
            break
        m = [q[j] + noise[k, j] for j in range(3)]
        inputs = [(rq[k, j] - m[j], rq[k, j], rqd[k, j], m[j]) for j in range(3)]
        u = controller.step(inputs)
        u = [ff * rqdd[k, j] + u[j] for j in range(3)]
        t = list(ctc_row(pvm, 0, m[0], m[1], m[2], v[0], v[1], v[2], u[0], u[1], u[2]))
        w = u
        if achieved and scenario.delay_steps == 0 and any(abs(x) > lim for x in t):
            s = [_clip_row(x, lim) for x in t]
            w = list(achieved_command_row(pvm, m[0], m[1], m[2], v[0], v[1], v[2], *s))
        controller.feedback(w)
        if scenario.delay_steps > 0:
            if k == 0:
                prev = list(t)
            t, prev = prev, t
        controller.report([t[j] for j in range(3)], [inputs[j][0] for j in range(3)])
        s = [_clip_row(t[j], lim) for j in range(3)]
        theta[0, k] = q
        tau[0, k] = s
        if k == nt - 1:
            break
        q, v = advance_plant(pvp, q, v, s, dist[k * sub : (k + 1) * sub], amp, h)
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=div)


class StructureStep:
    """pidgym's own structure step: the simulator's law (:mod:`pidgym.sim.linear_law`) on
    ``discretize``'s matrices, the freeze flags set by the simulation's clamping rule."""

    def __init__(self, structure, params: dict, scenario) -> None:
        P = np.array([[params[n] for n in structure.names]])
        law = pack_linear_law(structure.discretize(P, float(scenario.ts)), channels=3)
        self.coef, self.nx = law.coef, law.layout.nx
        self.x = np.zeros((1, 3, self.nx))
        self.lim = float(stack_params(scenario.plant, 1)[0, I_TAU])
        self.freeze = np.zeros((1, 3))
        self.first = True

    def step(self, inputs):
        self.v = np.array([inputs], dtype=float)
        if self.first:
            law_init_k(self.coef, self.nx, self.x, self.v)
            self.first = False
        return list(law_output_k(self.coef, self.nx, self.x, self.v)[0])

    def feedback(self, w):
        law_update_k(self.coef, self.nx, self.x, self.v, np.array([w], dtype=float), self.freeze)

    def report(self, tau, e):
        self.freeze = np.array(
            [
                [
                    1.0 if abs(t) >= self.lim and t * ej > 0.0 else 0.0
                    for t, ej in zip(tau, e, strict=True)
                ]
            ]
        )


class Exported:
    """Adapter from the driver to a generated controller (C through ctypes, or Python)."""

    def __init__(self, ctrl: DiscreteController, impl) -> None:
        self.cols = [INPUTS.index(n) for n in ctrl.source["inputs"]]
        self.impl = impl

    def step(self, inputs):
        return list(self.impl.step([float(v[i]) for v in inputs for i in self.cols]))

    def feedback(self, w):
        self.impl.feedback([float(x) for x in w])

    def report(self, tau, e):
        self.impl.report(tau)


class CWithFeedback(CController):
    """The test_export_closed_loop ctypes wrapper plus ``NAME_feedback``."""

    def __init__(self, ctrl: DiscreteController, tmp) -> None:
        super().__init__(ctrl, tmp)
        import ctypes

        self._feedback = getattr(self.lib, f"{ctrl.name}_feedback")
        self._feedback.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)]
        self.w = (ctypes.c_double * ctrl.n_channels)()

    def feedback(self, w):
        self.w[:] = w
        self._feedback(self.state, self.w)


# ----------------------------------------------------------------------------- fixtures
_SIM: dict[tuple[str, str], tuple[DeltaRun, float]] = {}


def simulated(case: str, scen: str) -> tuple[DeltaRun, float]:
    """``simulate_delta_structure``'s run and cost (cached)."""
    if (case, scen) not in _SIM:
        name, opts, params = CASES[case]
        st = get_structure(name, **opts)
        sc = _scenario(scen)
        P = np.array([[params[n] for n in st.names]])
        run = simulate_delta_structure(st, P, [sc], np.array([SEED]), parallel=False)
        _SIM[case, scen] = (run, _cost(run, sc))
    return _SIM[case, scen]


def exported(case: str, scen: str) -> DiscreteController:
    name, opts, params = CASES[case]
    sc = _scenario(scen)
    return structure_controller(
        get_structure(name, **opts), params, sc.ts, torque_limit=sc.plant.torque_limit,
        name=f"ctl_{case}_{scen}",
    )  # fmt: skip


MAXREL: dict[str, float] = {}


def assert_same(run: DeltaRun, ref: DeltaRun, label: str) -> None:
    assert ref.div_step[0] == -1 and run.div_step[0] == -1
    worst = 0.0
    for got, want in ((run.theta, ref.theta), (run.tau, ref.tau)):
        np.testing.assert_allclose(got, want, rtol=RTOL, atol=0.0)
        nz = want != 0.0
        worst = max(worst, float(np.max(np.abs(got[nz] - want[nz]) / np.abs(want[nz]))))
    MAXREL[label] = worst


PAIRS = [(c, s) for c in CASES for s in ("robust", "robust_sat")]
IDS = [f"{c}-{s}" for c, s in PAIRS]


# ----------------------------------------------------------------------------- tests
def test_cases_exercise_what_they_claim():
    """λ, μ ≠ 1 give the 20-state Oustaloup realisation; the limited case saturates; ADRC's
    export has the command feedback and the first-measurement start."""
    assert exported("fopid", "robust").n_states == 2 + 2 * (2 * 4 + 1)
    for case in CASES:
        run, _ = simulated(case, "robust_sat")
        assert np.isclose(np.abs(run.tau[0]), 4.0, rtol=0, atol=1e-12).sum() > 20, case
    a = exported("adrc", "robust")
    assert a.has_feedback and a.has_init_rule and a.anti_windup.kind == "none"
    assert a.source["inputs"] == ["r", "r_dot", "y"]
    assert exported("pid2dof", "robust").source["inputs"] == ["e", "r", "y"]
    assert exported("fopid", "robust").anti_windup.states == (1,)
    plain = structure_controller(get_structure("adrc"), CASES["adrc"][2], 1e-3)
    assert plain.source["inputs"] == ["r", "y"]


def test_unpruned_inputs_give_the_same_loop(tmp_path):
    """``prune_inputs=False`` (all four inputs e, r, r_dot, y) runs the same closed loop."""
    ref, cost = simulated("pid2dof", "robust_sat")
    name, opts, params = CASES["pid2dof"]
    sc = _scenario("robust_sat")
    ctrl = structure_controller(get_structure(name, **opts), params, sc.ts, name="ctl_all_in",
                                torque_limit=sc.plant.torque_limit, prune_inputs=False)  # fmt: skip
    assert ctrl.source["inputs"] == list(INPUTS)
    run = drive(Exported(ctrl, load_python(ctrl, tmp_path)), sc, SEED)
    assert_same(run, ref, "Python pid2dof all inputs")
    assert _cost(run, sc) == pytest.approx(cost, rel=RTOL)


@pytest.mark.parametrize("case,scen", PAIRS, ids=IDS)
def test_driver_with_pidgym_step_reproduces_simulation(case, scen):
    ref, cost = simulated(case, scen)
    name, opts, params = CASES[case]
    sc = _scenario(scen)
    run = drive(StructureStep(get_structure(name, **opts), params, sc), sc, SEED)
    assert_same(run, ref, f"pidgym {case} {scen}")
    assert _cost(run, sc) == pytest.approx(cost, rel=RTOL)


@pytest.mark.skipif(CC is None, reason="no C compiler 'cc' on PATH")
@pytest.mark.parametrize("case,scen", PAIRS, ids=IDS)
def test_exported_c_runs_the_closed_loop(case, scen, tmp_path):
    ref, cost = simulated(case, scen)
    ctrl = exported(case, scen)
    sc = _scenario(scen)
    run = drive(Exported(ctrl, CWithFeedback(ctrl, tmp_path)), sc, SEED)
    assert_same(run, ref, f"C {case} {scen}")
    assert _cost(run, sc) == pytest.approx(cost, rel=RTOL)


@pytest.mark.parametrize("case,scen", PAIRS, ids=IDS)
def test_exported_python_runs_the_closed_loop(case, scen, tmp_path):
    ref, cost = simulated(case, scen)
    ctrl = exported(case, scen)
    sc = _scenario(scen)
    run = drive(Exported(ctrl, load_python(ctrl, tmp_path)), sc, SEED)
    assert_same(run, ref, f"Python {case} {scen}")
    assert _cost(run, sc) == pytest.approx(cost, rel=RTOL)


# ----------------------------------------------------------------------------- sensitivity
def test_adrc_without_feedback_or_first_state_rule_does_not_match(tmp_path):
    """Dropping ADRC's command feedback (Bu) or its first-measurement start changes the run;
    so does feeding the observer the unclipped u_cmd while a torque saturates."""
    ref, _ = simulated("adrc", "robust_sat")
    sc = _scenario("robust_sat")
    base = exported("adrc", "robust_sat").to_dict()
    for key, zero in (("bu", [[0.0] * 3] * 3), ("x_init", [[[0.0] * 3] * 3] * 3)):
        d = {**base, key: zero, "name": f"ctl_no_{key}"}
        run = drive(Exported(DiscreteController.from_dict(d), load_python(
            DiscreteController.from_dict(d), tmp_path)), sc, SEED)  # fmt: skip
        assert run.div_step[0] >= 0 or np.nanmax(np.abs(run.tau - ref.tau)) > 0.1, key

    ctrl = exported("adrc", "robust_sat")
    run = drive(Exported(ctrl, load_python(ctrl, tmp_path)), sc, SEED, achieved=False)
    assert run.div_step[0] >= 0 or np.nanmax(np.abs(run.tau - ref.tau)) > 0.1


def test_fopid_without_anti_windup_does_not_match(tmp_path):
    ref, cost = simulated("fopid", "robust_sat")
    d = exported("fopid", "robust_sat").to_dict()
    d["anti_windup"] = {**d["anti_windup"], "kind": "none", "states": [], "gain": [[], [], []]}
    d["name"] = "ctl_fopid_no_aw"
    ctrl = DiscreteController.from_dict(d)
    run = drive(Exported(ctrl, load_python(ctrl, tmp_path)), _scenario("robust_sat"), SEED)
    assert np.nanmax(np.abs(run.tau - ref.tau)) > 0.1  # N·m


# ----------------------------------------------------------------------------- records
def _record(case: str, *, via: str = "evaluate", limit: float | None = None) -> dict:
    """A Delta tune record with the keys ``pidgym tune`` writes (``best.json``)."""
    name, opts, params = CASES[case]
    problem = {"fopid": "delta-fopid", "adrc": "delta-adrc"}.get(name, "delta-tracking")
    rec = {
        "run_id": f"{problem}/de/s0",
        "problem": problem,
        "plant": "delta",
        "best_gains": dict(params),
        "best_cost": 0.5,
        "spec": {"problem": problem, "problem_options": {}},
        "evaluate": {"scenario": {"name": "robust", "ts_s": 0.001, "torque_limit_nm": limit}},
    }
    if via == "evaluate":  # as DeltaProblem.record writes it (adrc: reference_rate implied)
        shown = {k: v for k, v in opts.items() if k != "reference_rate"}
        rec["evaluate"]["controller"] = {"structure": name, "options": shown}
    else:
        rec["spec"]["problem_options"] = {"controller": name, "controller_options": opts}
    return rec


@pytest.mark.parametrize("via", ["evaluate", "spec"])
@pytest.mark.parametrize("case", list(CASES))
def test_controller_from_best_reads_structure_records(case, via):
    ctrl = controller_from_best(_record(case, via=via, limit=4.0), name="ctl_rec")
    want = exported(case, "robust_sat")
    for key in ("ad", "bd", "bu", "cd", "dd", "x_init"):
        np.testing.assert_array_equal(getattr(ctrl, key), getattr(want, key), err_msg=key)
    assert ctrl.anti_windup.states == want.anti_windup.states
    np.testing.assert_array_equal(ctrl.anti_windup.v_max, want.anti_windup.v_max)
    assert ctrl.source["run_id"].endswith("/de/s0") and ctrl.name == "ctl_rec"
    assert controller_from_best(_record(case)).name == f"pidgym_{CASES[case][0]}"


def test_record_structure_rules():
    spec = {"spec": {"problem_options": {"controller": "fopid", "tf": "free"}}}
    assert record_structure(spec) == ("fopid", {"tf": "free"})
    assert record_structure({"spec": {"problem_options": {"tf": "free"}}}) == (
        "pid", {"tf": "free"})  # fmt: skip
    assert record_structure({}) == ("pid", {})
    adrc = {"spec": {"problem_options": {"controller": "adrc", "tf": 0.004}}}
    assert record_structure(adrc) == ("adrc", {"reference_rate": True})


def test_controller_from_best_tf_free_and_errors():
    rec = _record("fopid", via="spec")
    rec["spec"]["problem_options"]["tf"] = "free"
    rec["best_gains"]["tf"] = 0.003
    ctrl = controller_from_best(rec)
    st = get_structure("fopid", tf="free")
    want = structure_controller(st, {**CASES["fopid"][2], "tf": 0.003}, 1e-3)
    np.testing.assert_array_equal(ctrl.ad, want.ad)
    del rec["best_gains"]["mu"]
    with pytest.raises(ConfigError, match=r"best_gains lacks \['mu'\]"):
        controller_from_best(rec)
    with pytest.raises(ConfigError, match="method"):
        controller_from_best(_record("adrc"), method="zoh")


def test_ros2_refuses_structures(tmp_path):
    with pytest.raises(ConfigError, match="ros2 format describes a PID"):
        export_controller(exported("fopid", "robust"), "ros2", tmp_path)


def test_json_round_trip_keeps_feedback_and_first_state_rule():
    ctrl = exported("adrc", "robust_sat")
    back = DiscreteController.from_json(ctrl.to_json())
    for key in ("ad", "bd", "bu", "cd", "dd", "x_init", "x0"):
        np.testing.assert_array_equal(getattr(back, key), getattr(ctrl, key), err_msg=key)
    assert back.feedback_name == ctrl.feedback_name and back.has_feedback


# ----------------------------------------------------------------------------- full episode
@pytest.mark.skipif(CC is None, reason="no C compiler 'cc' on PATH")
@pytest.mark.parametrize("case", list(CASES))
def test_exported_c_full_table_iii_episode(case, tmp_path):
    """The robust preset unchanged (Table III path, 10 s, disturbance 4-8 s): the C export
    reproduces simulate_delta_structure's logs and cost."""
    name, opts, params = CASES[case]
    st = get_structure(name, **opts)
    sc = make_scenario("robust")
    P = np.array([[params[n] for n in st.names]])
    ref = simulate_delta_structure(st, P, [sc], np.array([SEED]), parallel=False)
    ctrl = structure_controller(st, params, sc.ts, name=f"ctl_full_{case}")
    run = drive(Exported(ctrl, CWithFeedback(ctrl, tmp_path)), sc, SEED)
    assert run.theta.shape[1] > 9000
    assert_same(run, ref, f"C {case} full")
    assert _cost(run, sc) == pytest.approx(_cost(ref, sc), rel=RTOL)


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="no C compiler 'cc' on PATH")
@pytest.mark.parametrize("problem", ["delta-fopid", "delta-adrc"])
def test_exported_structure_record_reproduces_the_recorded_cost(problem, tmp_path):
    """End to end: ``pidgym tune delta-fopid`` / ``delta-adrc`` record -> export_best C ->
    closed loop in the record's scenario with its noise seed -> the recorded cost."""
    import json

    from pidgym.controllers.export import export_best
    from pidgym.tuning import RunSpec, run_tuning

    csv = tmp_path / "short.csv"
    csv.write_text("t,x,y,z\n" + "\n".join(",".join(map(str, r)) for r in _PATH) + "\n")
    spec = RunSpec(problem, "de", seed=0, budget=20, config={"pop_size": 10}, heldout=0,
                   problem_options={"waypoints": str(csv)})  # fmt: skip
    run_tuning(spec, tmp_path / "run", progress=False)
    best = tmp_path / "run" / "best.json"
    ev = json.loads(best.read_text())["evaluate"]
    assert ev["controller"]["structure"] == problem.removeprefix("delta-")
    sc = make_scenario(ev["scenario"]["name"], waypoints=Waypoints.from_csv(csv))
    ctrl = controller_from_best(best, name="ctl_best")
    h, c = export_best(best, "c", tmp_path / "c", name="ctl_best")
    assert c.read_text() == (tmp_path / "c" / "ctl_best.c").read_text()
    run = drive(Exported(ctrl, CWithFeedback(ctrl, tmp_path)), sc, int(ev["seed"]))
    assert run.div_step[0] == -1
    assert _cost(run, sc) == pytest.approx(ev["cost"], rel=RTOL)
