"""The exported controllers run the Delta robot's closed loop exactly like pidgym's simulation.

A Python-level driver steps the *same* plant model sample by sample, calling the kernels that
the one-row kernel of ``scripts/delta_row_kernels.py`` inlines (``ctc_row`` for eq. 18,
``_rk4_row`` for the RK4 sub-steps, ``_clip_row`` for the torque limit, ``disturbance_table_k`` and
``draw_noise``), with the PID part supplied by a pluggable controller:

1. pidgym's own :class:`~pidgym.controllers.pid.DiscretePID` (the driver's freeze flags follow
   the simulation's clamping rule): the driver reproduces ``simulate_delta``'s θ and τ logs,
   so it is a faithful copy of the compiled loop;
2. the generated C (compiled with ``cc -std=c99 -Wall -Werror -pedantic`` into a shared
   library, called through ctypes) and the generated Python module, whose anti-windup is
   fed the unsaturated torque through ``report``.

Each run is compared with ``simulate_delta`` on the logs (1e-9 relative) and on the episode
cost of :func:`pidgym.systems.delta.episode.delta_episode_cost`. The scenarios cover the
nominal and robust presets (noise seed fixed, disturbance window included: the driver runs the full
10 s episode), a torque limit low enough for the anti-windup to act, and a one-sample delay.
"""

from __future__ import annotations

import ctypes
import dataclasses
import importlib.util
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pidgym.controllers.export import DiscreteController, export_controller, pid_controller
from pidgym.controllers.pid import PAPER_GAINS, REF2_PRINTED, DiscretePID, PIDGains
from pidgym.systems.delta.computed_torque import ctc_row
from pidgym.systems.delta.dynamics import _clip_row
from pidgym.systems.delta.episode import delta_episode_cost, episode_metrics
from pidgym.systems.delta.rk4 import _rk4_row
from pidgym.systems.delta.robot import I_TAU, stack_params
from pidgym.systems.delta.scenarios import make_scenario
from pidgym.systems.delta.simulate import (
    DeltaRun,
    disturbance_table_k,
    draw_noise,
    reference_for,
    simulate_delta,
)

RTOL = 1e-9
SEED = 7
CC = shutil.which("cc")


# ----------------------------------------------------------------------------- driver
def drive(controller, scenario, seed: int, n_samples: int | None = None) -> DeltaRun:
    """Step the Delta loop of ``scenario`` sample by sample with ``controller`` for the PID.

    ``controller.step(e)`` gets the three joint errors (rad) and returns the three PID
    outputs (rad/s²); ``controller.report(tau)`` then gets the unsaturated applied torques
    (N·m). Mirrors the one-row kernel of ``scripts/delta_row_kernels.py`` line by line.
    """
    ref = reference_for(scenario)
    nt_full = len(ref)
    nt = nt_full if n_samples is None else min(n_samples, nt_full)
    ts, sub = float(scenario.ts), int(scenario.substeps)
    h = ts / sub
    pvp = np.ascontiguousarray(stack_params(scenario.plant, 1))
    pvm = np.ascontiguousarray(stack_params(scenario.model, 1))
    noise = draw_noise(np.array([scenario.noise_deg]), np.array([seed]), nt_full)[0]
    omega = np.asarray(scenario.disturbance_omega, dtype=float)
    t_on, t_off = (float(v) for v in scenario.disturbance_window)
    dist = disturbance_table_k(
        nt, ts, sub, omega, t_on, t_off, scenario.disturbance_phase == "shifted"
    )
    amp = [float(a) for a in scenario.disturbance_amplitude]
    ff = 1.0 if scenario.feedforward else 0.0
    lim = float(pvp[0, I_TAU])
    thr = float(scenario.divergence_threshold_rad)
    rq, rqdd = ref.theta, ref.theta_ddot
    q = [float(v) for v in ref.theta[0]]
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
        e = [rq[k, j] - m[j] for j in range(3)]
        u_pid = controller.step(e)
        u = [ff * rqdd[k, j] + u_pid[j] for j in range(3)]
        t = list(ctc_row(pvm, 0, m[0], m[1], m[2], v[0], v[1], v[2], u[0], u[1], u[2]))
        if scenario.delay_steps > 0:
            if k == 0:
                prev = list(t)
            t, prev = prev, t
        controller.report(t)
        s = [_clip_row(t[j], lim) for j in range(3)]
        theta[0, k] = q
        tau[0, k] = s
        if k == nt - 1:
            break
        q, v = advance_plant(pvp, q, v, s, dist[k * sub : (k + 1) * sub], amp, h)
    return DeltaRun(reference=ref, theta=theta, tau=tau, div_step=div)


def advance_plant(pvp, q, v, s, dists, amp, h):
    """One control period of the plant, exactly as the compiled loop: RK4 sub-steps with the
    held torque ``s`` plus the disturbance table's rows ``dists`` (one per sub-step)."""
    for d in dists:
        out = _rk4_row(
            pvp, q[0], q[1], q[2], v[0], v[1], v[2],
            s[0] + amp[0] * d[0, 0], s[1] + amp[1] * d[0, 1], s[2] + amp[2] * d[0, 2],
            s[0] + amp[0] * d[1, 0], s[1] + amp[1] * d[1, 1], s[2] + amp[2] * d[1, 2],
            s[0] + amp[0] * d[2, 0], s[1] + amp[1] * d[2, 1], s[2] + amp[2] * d[2, 2],
            h,
        )  # fmt: skip
        q, v = list(out[:3]), list(out[3:])
    return q, v


class PidgymPID:
    """pidgym's own DiscretePID with the simulation's clamping rule computed by the driver."""

    def __init__(self, gains: PIDGains, scenario) -> None:
        self.pid = DiscretePID(gains, scenario.ts, scenario.pid_method)
        self.pid.reset(batch=1, n_joints=3)
        self.lim = float(stack_params(scenario.plant, 1)[0, I_TAU])
        self.freeze = np.zeros((1, 3))
        self.e = [0.0, 0.0, 0.0]

    def step(self, e):
        self.e = e
        return list(self.pid.step(np.array([e]), self.freeze)[0])

    def report(self, tau):
        pairs = zip(tau, self.e, strict=True)
        self.freeze = np.array(
            [[1.0 if abs(t) >= self.lim and t * e > 0.0 else 0.0 for t, e in pairs]]
        )


class CController:
    """The generated C, compiled into a shared library and called through ctypes."""

    def __init__(self, ctrl: DiscreteController, tmp: Path) -> None:
        h, c = export_controller(ctrl, "c", tmp)
        lib = tmp / f"lib{ctrl.name}.so"
        flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-fPIC"]
        subprocess.run([CC, *flags, "-shared", "-o", str(lib), str(c)], check=True)
        self.lib = ctypes.CDLL(str(lib))
        n = ctrl.name
        self._step = getattr(self.lib, f"{n}_step")
        self._report = getattr(self.lib, f"{n}_report")
        self._sizeof = getattr(self.lib, f"{n}_sizeof")
        self._sizeof.restype = ctypes.c_size_t
        self.state = ctypes.create_string_buffer(self._sizeof())
        getattr(self.lib, f"{n}_init")(self.state)
        dbl = ctypes.POINTER(ctypes.c_double)
        self._step.argtypes = [ctypes.c_void_p, dbl, dbl]
        self._report.argtypes = [ctypes.c_void_p, dbl]
        nch, ni = ctrl.n_channels, ctrl.n_inputs
        self.e = (ctypes.c_double * (nch * ni))()
        self.u = (ctypes.c_double * nch)()
        self.v = (ctypes.c_double * nch)()

    def step(self, e):
        self.e[:] = [float(x) for x in e]
        self._step(self.state, self.e, self.u)
        return list(self.u)

    def report(self, tau):
        self.v[:] = [float(x) for x in tau]
        self._report(self.state, self.v)


def load_python(ctrl: DiscreteController, tmp: Path):
    """Import the generated Python module and return a new ``Controller``."""
    (path,) = export_controller(ctrl, "python", tmp)
    spec = importlib.util.spec_from_file_location(f"_export_{ctrl.name}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod.Controller()


# ----------------------------------------------------------------------------- cases
def _scenario(name: str):
    if name == "nominal":
        return make_scenario("nominal")
    if name == "robust":
        return make_scenario("robust")
    sc = make_scenario("robust")
    if name == "robust_sat":  # peak torque is ~7 N·m: a 4 N·m limit saturates and freezes I
        return dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, torque_limit=4.0))
    if name == "robust_delay":
        return dataclasses.replace(sc, delay_steps=1, substeps=2, pid_method="zoh")
    raise KeyError(name)


CASES = [
    ("nominal", PAPER_GAINS),
    ("robust", PAPER_GAINS),
    ("robust_sat", REF2_PRINTED),
    ("robust_delay", REF2_PRINTED),
]
_SIM: dict[str, tuple[DeltaRun, float]] = {}


def _cost(run: DeltaRun, sc) -> float:
    m, _ = episode_metrics(run, [sc])
    return float(delta_episode_cost(m, float(run.reference.t[-1]))[0])


def simulated(name: str, gains: PIDGains):
    """``simulate_delta``'s run and cost for a case (cached: several tests compare with it)."""
    if name not in _SIM:
        sc = _scenario(name)
        run = simulate_delta(gains.broadcast(1, 3), [sc], np.array([SEED]), parallel=False)
        _SIM[name] = (run, _cost(run, sc))
    return _SIM[name]


def assert_same(run: DeltaRun, ref: DeltaRun, n: int | None = None) -> None:
    n = ref.theta.shape[1] if n is None else n
    assert run.div_step[0] == ref.div_step[0]
    for got, want in ((run.theta, ref.theta), (run.tau, ref.tau)):
        np.testing.assert_allclose(got[0, :n], want[0, :n], rtol=RTOL, atol=0.0)


def test_saturated_case_actually_freezes_the_integrator():
    """The torque-limited case exercises the anti-windup: torque sits at the 4 N·m limit."""
    run, _ = simulated("robust_sat", REF2_PRINTED)
    at_limit = np.isclose(np.abs(run.tau[0]), 4.0, rtol=0, atol=1e-12)
    assert at_limit.sum() > 100


@pytest.mark.parametrize("name,gains", CASES[:2], ids=[c[0] for c in CASES[:2]])
def test_driver_reproduces_simulation_on_first_second(name, gains):
    """The driver with pidgym's DiscretePID reproduces simulate_delta over the first 1 s."""
    ref, _ = simulated(name, gains)
    sc = _scenario(name)
    run = drive(PidgymPID(gains.broadcast(1, 3), sc), sc, SEED, n_samples=1001)
    assert_same(run, ref, 1001)


@pytest.mark.parametrize("name,gains", CASES, ids=[c[0] for c in CASES])
def test_driver_reproduces_simulation_full_episode(name, gains):
    """Full 10 s episode (disturbance window 4-8 s included): logs and cost."""
    ref, cost = simulated(name, gains)
    sc = _scenario(name)
    run = drive(PidgymPID(gains.broadcast(1, 3), sc), sc, SEED)
    assert_same(run, ref)
    assert _cost(run, sc) == pytest.approx(cost, rel=RTOL)


def _exported(name: str, gains: PIDGains) -> DiscreteController:
    sc = _scenario(name)
    return pid_controller(
        gains, sc.ts, sc.pid_method, torque_limit=sc.plant.torque_limit, name=f"ctl_{name}"
    )


@pytest.mark.skipif(CC is None, reason="no C compiler 'cc' on PATH")
@pytest.mark.parametrize("name,gains", CASES, ids=[c[0] for c in CASES])
def test_exported_c_runs_the_closed_loop(name, gains, tmp_path):
    ref, cost = simulated(name, gains)
    sc = _scenario(name)
    run = drive(CController(_exported(name, gains), tmp_path), sc, SEED)
    assert_same(run, ref)
    assert _cost(run, sc) == pytest.approx(cost, rel=RTOL)


@pytest.mark.parametrize("name,gains", CASES, ids=[c[0] for c in CASES])
def test_exported_python_runs_the_closed_loop(name, gains, tmp_path):
    ref, cost = simulated(name, gains)
    sc = _scenario(name)
    run = drive(load_python(_exported(name, gains), tmp_path), sc, SEED)
    assert_same(run, ref)
    assert _cost(run, sc) == pytest.approx(cost, rel=RTOL)


def test_export_without_anti_windup_does_not_match(tmp_path):
    """Sensitivity check: dropping the anti-windup from the export changes the saturated run."""
    ref, cost = simulated("robust_sat", REF2_PRINTED)
    d = _exported("robust_sat", REF2_PRINTED).to_dict()
    d["anti_windup"] = {**d["anti_windup"], "kind": "none", "states": [], "gain": [[], [], []]}
    d["name"] = "ctl_no_aw"
    run = drive(load_python(DiscreteController.from_dict(d), tmp_path), _scenario("robust_sat"),
                SEED)  # fmt: skip
    assert np.nanmax(np.abs(run.tau - ref.tau)) > 1.0  # N·m
    assert _cost(run, _scenario("robust_sat")) > 1.5 * cost


@pytest.mark.skipif(CC is None, reason="no C compiler 'cc' on PATH")
def test_exported_best_json_reproduces_the_recorded_cost(tmp_path):
    """End to end: ``pidgym tune`` record -> ``export_best`` C -> closed loop -> recorded cost.

    The record's ``evaluate`` entry is the robust scenario simulated with the noise seed it
    stores; the exported C, driven in that scenario with that seed, gives the same cost.
    """
    from pidgym.controllers.export import controller_from_best
    from pidgym.tuning.runner import RunSpec, run_tuning

    spec = RunSpec(problem="delta-tracking", optimizer="pso", seed=0, budget=10, heldout=0)
    run_tuning(spec, tmp_path / "run", progress=False)
    best = tmp_path / "run" / "best.json"
    ev = json.loads(best.read_text())["evaluate"]
    sc = make_scenario(ev["scenario"]["name"])
    ctrl = controller_from_best(best, name="ctl_best")
    run = drive(CController(ctrl, tmp_path), sc, int(ev["seed"]))
    assert _cost(run, sc) == pytest.approx(ev["cost"], rel=RTOL)
