"""Writers: C builds pedantically and, like the Python module, follows the documented semantics.

The generated C (through ctypes) and Python are run on random input sequences that saturate,
for every anti-windup rule and signal, and compared with an independent numpy transcription
of the update equations of :mod:`pidgym.controllers.export.model`. Also: exact coefficients,
standard-library-only Python, the ros2 YAML (control_toolbox parameter names), JSON, the
``best.json`` reader and the ``pidgym export`` command.
"""

from __future__ import annotations

import argparse
import ast
import ctypes
import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pidgym.commands import export as export_cmd
from pidgym.controllers.export import (
    AntiWindup,
    DiscreteController,
    controller_from_best,
    export_best,
    export_controller,
    pid_controller,
)
from pidgym.controllers.export.c import c_source
from pidgym.controllers.pid import PAPER_GAINS, PIDGains, discretize
from pidgym.errors import ConfigError

CC = shutil.which("cc")
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler 'cc' on PATH")


def _controller(kind: str, signal: str, seed: int = 0) -> DiscreteController:
    """Two channels, two states (a lag and an integrator), two inputs; output limits ±1."""
    rng = np.random.default_rng(seed)
    ad = np.array([[[0.9, 0.0], [0.01, 1.0]], [[0.7, 0.05], [0.02, 1.0]]])
    bd = rng.uniform(-1.0, 1.0, (2, 2, 2)) * 0.1
    cd = rng.uniform(0.5, 2.0, (2, 2))
    dd = rng.uniform(-1.0, 1.0, (2, 2))
    aw = AntiWindup(
        kind, () if kind == "none" else (1,), signal, v_min=[-2.0, -1.5], v_max=[2.0, 1.0],
        direction=[[1.0, -1.0], [1.0, 0.5]], gain=[[0.3], [0.1]] if kind != "none" else 0.0,
    )  # fmt: skip
    return DiscreteController(
        ad=ad, bd=bd, cd=cd, dd=dd, ts=0.01, method="test", u_min=[-1.0, -0.8],
        u_max=[1.0, 0.9], anti_windup=aw, x0=[[0.1, -0.2], [0.0, 0.3]],
        name=f"t_{kind}_{signal}", input_names=("r", "y"),
    )  # fmt: skip


def reference(ctrl: DiscreteController, E: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Independent transcription of the model's update equations; outputs ``(T, n_ch)``."""
    aw = ctrl.anti_windup
    S = list(aw.states)
    x = np.array(ctrl.x0, dtype=float)
    hold = np.zeros(ctrl.n_channels, dtype=bool)
    out = np.empty((E.shape[0], ctrl.n_channels))
    lo, hi = (ctrl.u_min, ctrl.u_max) if aw.signal == "output" else (aw.v_min, aw.v_max)
    for k in range(E.shape[0]):
        for ch in range(ctrl.n_channels):
            e = E[k, ch]
            y = ctrl.cd[ch] @ x[ch] + ctrl.dd[ch] @ e
            xn = ctrl.ad[ch] @ x[ch] + ctrl.bd[ch] @ e
            if aw.kind == "conditional" and hold[ch]:
                xn[S] = x[ch, S]
            x[ch] = xn
            out[k, ch] = np.clip(y, ctrl.u_min[ch], ctrl.u_max[ch])
            sig = y if aw.signal == "output" else V[k, ch]
            d = aw.direction[ch] @ e
            if aw.kind == "conditional":
                hold[ch] = (sig >= hi[ch] and d > 0) or (sig <= lo[ch] and d < 0)
            elif aw.kind == "back_calculation":
                x[ch, S] += aw.gain[ch] * (np.clip(sig, lo[ch], hi[ch]) - sig)
    return out


def _build_c(ctrl: DiscreteController, tmp: Path):
    _, c = export_controller(ctrl, "c", tmp)
    lib = tmp / f"lib{ctrl.name}.so"
    subprocess.run([CC, *CFLAGS, "-O2", "-fPIC", "-shared", "-o", str(lib), str(c)], check=True)
    return ctypes.CDLL(str(lib))


def _run_c(ctrl: DiscreteController, tmp: Path, E: np.ndarray, V: np.ndarray) -> np.ndarray:
    lib = _build_c(ctrl, tmp)
    n = ctrl.name
    getattr(lib, f"{n}_sizeof").restype = ctypes.c_size_t
    st = ctypes.create_string_buffer(getattr(lib, f"{n}_sizeof")())
    getattr(lib, f"{n}_init")(st)
    dbl = ctypes.POINTER(ctypes.c_double)
    step, report = getattr(lib, f"{n}_step"), getattr(lib, f"{n}_report")
    step.argtypes = [ctypes.c_void_p, dbl, dbl]
    report.argtypes = [ctypes.c_void_p, dbl]
    out = np.empty((E.shape[0], ctrl.n_channels))
    u = (ctypes.c_double * ctrl.n_channels)()
    for k in range(E.shape[0]):
        e = (ctypes.c_double * E[k].size)(*E[k].ravel())
        step(st, e, u)
        report(st, (ctypes.c_double * ctrl.n_channels)(*V[k]))
        out[k] = list(u)
    return out


def _module(ctrl: DiscreteController, tmp: Path):
    (path,) = export_controller(ctrl, "python", tmp)
    spec = importlib.util.spec_from_file_location(f"_exp_{ctrl.name}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod, path


def _run_py(ctrl: DiscreteController, tmp: Path, E: np.ndarray, V: np.ndarray) -> np.ndarray:
    mod, _ = _module(ctrl, tmp)
    c = mod.Controller()
    out = np.empty((E.shape[0], ctrl.n_channels))
    for k in range(E.shape[0]):
        out[k] = c.step(list(E[k].ravel()))
        c.report(list(V[k]))
    return out


def _signals(seed: int = 1, T: int = 400) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None, None]
    E = 1.5 * np.sin(0.02 * t + rng.uniform(0, 6, (1, 2, 2))) + 0.2 * rng.standard_normal((T, 2, 2))
    V = 3.0 * np.sin(0.03 * np.arange(T)[:, None] + np.array([0.0, 1.0]))
    return E, V


RULES = [
    (k, s) for k in ("none", "conditional", "back_calculation") for s in ("output", "external")
]


@pytest.mark.parametrize("kind,signal", RULES)
def test_python_module_follows_the_update_equations(kind, signal, tmp_path):
    ctrl = _controller(kind, signal)
    E, V = _signals()
    want = reference(ctrl, E, V)
    got = _run_py(ctrl, tmp_path, E, V)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)
    assert np.any(np.isclose(np.abs(want), 1.0)) or np.any(np.isclose(want, -0.8))  # saturates


@needs_cc
@pytest.mark.parametrize("kind,signal", RULES)
def test_c_builds_pedantic_and_equals_python_bit_for_bit(kind, signal, tmp_path):
    ctrl = _controller(kind, signal)
    E, V = _signals()
    got_c = _run_c(ctrl, tmp_path, E, V)
    got_py = _run_py(ctrl, tmp_path, E, V)
    np.testing.assert_array_equal(got_c, got_py)
    np.testing.assert_allclose(got_c, reference(ctrl, E, V), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("signal", ["output", "external"])
def test_the_rules_differ(signal):
    """Sanity: the anti-windup rules change the output on these signals (tests can fail)."""
    E, V = _signals()
    outs = [reference(_controller(k, signal), E, V) for k in ("none", "conditional",
                                                                "back_calculation")]  # fmt: skip
    assert np.abs(outs[0] - outs[1]).max() > 1e-2 and np.abs(outs[0] - outs[2]).max() > 1e-2


@needs_cc
def test_c_header_alone_compiles_in_a_1khz_loop(tmp_path):
    """The docs' calling pattern compiles against the header and links with the source."""
    ctrl = pid_controller(PAPER_GAINS, 1e-3, torque_limit=10.0)
    export_controller(ctrl, "c", tmp_path)
    main = tmp_path / "main.c"
    main.write_text(
        '#include <stdio.h>\n#include "pidgym_pid.h"\n'
        "int main(void) {\n    pidgym_pid_t c;\n    double e[3] = {0.01, 0.0, -0.01};\n"
        "    double u[3], tau[3];\n    int k;\n    pidgym_pid_init(&c);\n"
        "    for (k = 0; k < 1000; ++k) {\n        pidgym_pid_step(&c, e, u);\n"
        "        tau[0] = u[0]; tau[1] = u[1]; tau[2] = u[2];\n"
        "        pidgym_pid_report(&c, tau);\n    }\n"
        '    printf("%.17g\\n", u[0]);\n    return 0;\n}\n'
    )
    exe = tmp_path / "loop"
    src = [str(main), str(tmp_path / "pidgym_pid.c")]
    subprocess.run([CC, *CFLAGS, "-o", str(exe), *src], check=True)
    got = float(subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout)
    mod, _ = _module(ctrl, tmp_path / "py")
    c = mod.Controller()
    for _ in range(1000):
        u = c.step([0.01, 0.0, -0.01])
        c.report(u)
    assert got == u[0]


def test_c_coefficients_are_exact_doubles():
    ctrl = pid_controller(PIDGains.standard(1853.4, 1073.7, 0.0413), 1e-3)
    src = c_source(ctrl)
    lits = re.findall(r"static const double AD[^=]*= (\{.*?\});", src, re.S)[0]
    nums = [float(s) for s in re.findall(r"-?\d[\d.e+-]*", lits)]
    np.testing.assert_array_equal(nums, ctrl.ad.ravel())
    for v in np.concatenate([ctrl.bd.ravel(), ctrl.cd.ravel(), ctrl.dd.ravel()]):
        assert repr(float(v)) in src


def test_python_module_imports_only_the_standard_library(tmp_path):
    _, path = _module(_controller("back_calculation", "external"), tmp_path)
    tree = ast.parse(path.read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert names == {"math"}


def test_python_module_checks_its_input(tmp_path):
    mod, _ = _module(_controller("none", "output"), tmp_path)
    with pytest.raises(ValueError, match="e must hold 4 values"):
        mod.Controller().step([0.0])


# ----------------------------------------------------------------------------- ros2 / json
CONTROL_TOOLBOX_PARAMS = {  # control_toolbox src/pid_ros.cpp (2025), PidROS parameter names
    "p", "i", "d", "i_clamp_max", "i_clamp_min", "u_clamp_max", "u_clamp_min",
    "tracking_time_constant", "saturation", "antiwindup", "antiwindup_strategy", "save_i_term",
}  # fmt: skip


def test_ros2_yaml_carries_the_parallel_gains(tmp_path):
    gains = PIDGains.standard([1853.4, 900.0, 1200.0], [1073.7, 50.0, 20.0], 0.0413, 0.0041)
    ctrl = pid_controller(gains, 1e-3)
    (path,) = export_controller(ctrl, "ros2", tmp_path)
    text = path.read_text()
    doc = yaml.safe_load(text)
    joints = doc["controller"]["ros__parameters"]["gains"]
    assert list(joints) == ["joint_1", "joint_2", "joint_3"]
    for j, p in enumerate(joints.values()):
        assert set(p) == CONTROL_TOOLBOX_PARAMS
        assert (p["p"], p["i"], p["d"]) == (gains.kp[j], gains.ki[j], gains.kd[j])
        assert p["antiwindup_strategy"] == "conditional_integration"
    for phrase in ("Tf s + 1", "'tustin'", "computed-torque", "APPROXIMATION"):
        assert phrase in text


def test_ros2_refuses_a_general_state_space(tmp_path):
    with pytest.raises(ConfigError, match="pid_controller"):
        export_controller(_controller("none", "output"), "ros2", tmp_path)


def test_json_file_round_trips(tmp_path):
    ctrl = _controller("conditional", "external")
    (path,) = export_controller(ctrl, "json", tmp_path)
    assert DiscreteController.from_json(path.read_text()).to_json() == ctrl.to_json()


def test_unknown_format():
    with pytest.raises(ConfigError, match="unknown export format 'matlab'"):
        export_controller(_controller("none", "output"), "matlab", ".")


# ----------------------------------------------------------------------------- best.json
def _record(gains: dict, tf_mode: str = "eq23", **scenario) -> dict:
    """The fields of a pidgym tune best.json (pidgym.tuning.runner) that the reader uses."""
    sc = {"ts_s": 0.001, "pid_method": "tustin", "torque_limit_nm": None, **scenario}
    return {
        "run_id": "delta-robust/psode/s0",
        "plant": "delta",
        "spec": {"problem": "delta-robust", "problem_options": {"tf": tf_mode}},
        "best_gains": gains,
        "best_cost": 0.47,
        "evaluate": {"scenario": sc},
    }


def test_best_json_standard_gains_with_eq23():
    g = {"kp": 811.1434012313036, "ti": 402.777804248217, "td": 0.06157510585532571}
    ctrl = controller_from_best(_record(g))
    want = discretize(PIDGains.standard(g["kp"], g["ti"], g["td"]), 1e-3, "tustin")
    ad, bd, cd, dd = want.state_space()
    np.testing.assert_array_equal(ctrl.ad, np.broadcast_to(ad, (3, 2, 2)))
    np.testing.assert_array_equal(ctrl.dd, np.broadcast_to(dd[0], (3, 1)))
    assert ctrl.source["gains_standard"]["tf"] == pytest.approx(g["td"] / 10, rel=1e-15)
    assert ctrl.source["run_id"] == "delta-robust/psode/s0"


def test_best_json_free_tf_and_scenario_settings(tmp_path):
    g = {"kp": 1853.4, "ti": 1073.7, "td": 0.0413, "tf": 0.0041}
    rec = _record(g, "free", ts_s=0.002, pid_method="zoh", torque_limit_nm=3.0)
    path = tmp_path / "best.json"
    path.write_text(json.dumps(rec))
    ctrl = controller_from_best(path)
    assert (ctrl.ts, ctrl.method) == (0.002, "zoh")
    np.testing.assert_array_equal(ctrl.anti_windup.v_max, [3.0] * 3)
    want = discretize(PIDGains.standard(1853.4, 1073.7, 0.0413, 0.0041), 0.002, "zoh")
    np.testing.assert_array_equal(ctrl.cd[0], want.state_space()[2][0])
    files = export_best(path, "c", tmp_path / "out", name="robot_pid")
    assert [p.name for p in files] == ["robot_pid.h", "robot_pid.c"]


def test_best_json_errors():
    with pytest.raises(ConfigError, match="tf = 'free'"):
        controller_from_best(_record({"kp": 1.0, "ti": 1.0, "td": 0.1}, "free"))
    # a record is judged by what it describes, not by its plant's name: gains of another
    # layout are refused naming the missing gain
    with pytest.raises(ConfigError, match="lacks 'kp'"):
        controller_from_best({**_record({}), "plant": "exo"})
    with pytest.raises(ConfigError, match="lacks 'td'"):
        controller_from_best(_record({"kp": 1.0, "ti": 1.0}))
    with pytest.raises(ConfigError, match="best_gains"):
        controller_from_best({"plant": "delta"})


def test_export_command(tmp_path, capsys):
    path = tmp_path / "best.json"
    path.write_text(json.dumps(_record({"kp": 1853.4, "ti": 1073.7, "td": 0.0413})))
    p = argparse.ArgumentParser()
    export_cmd.add_arguments(p)
    args = p.parse_args([str(path), "--format", "python", "--out", str(tmp_path / "o")])
    assert export_cmd.run(args) == 0
    assert (tmp_path / "o" / "pidgym_pid.py").exists()
    assert "wrote" in capsys.readouterr().out


def test_a_record_without_an_exportable_controller_is_refused_in_one_line():
    """A record whose evaluate block describes no controller period (e.g. an exoskeleton run)
    is refused, naming what is missing, instead of being read as the Delta's PID."""
    rec = {
        "plant": "exo",
        "problem": "exo",
        "best_gains": {"kp1": 1.0, "ki1": 1.0, "kd1": 0.1, "kp2": 1.0, "ki2": 1.0, "kd2": 0.1},
        "evaluate": {"preset": "default", "test": "step"},
    }
    with pytest.raises(ConfigError, match="describes no exportable controller") as e:
        controller_from_best(rec)
    assert "\n" not in str(e.value)
