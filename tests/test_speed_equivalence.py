"""The compiled Delta path equals the plain-numpy reference (issue 5, item 1).

The reference is the very same kernel source run as interpreted Python/numpy
(``PIDGYM_PURE_NUMPY=1``, see :mod:`pidgym.jit`). One script is run twice in subprocesses,
once compiled and once pure, and every output is compared to 1e-10 relative:

* the plant kernels on random states (both lumpings, Table I/V masses, a torque limit,
  unreachable/non-finite rows that must come back NaN in both);
* whole closed-loop episodes on a short waypoint path (0.3 s, 301 samples, so the pure run
  stays at a few seconds) in the three scenario families, with the disturbance window moved
  inside the horizon, torque saturation with anti-windup, a one-sample delay, 2 RK4
  sub-steps, the shifted disturbance phase and a diverging row; plus the episode costs and
  metrics of :func:`pidgym.systems.delta.episode.evaluate_delta` on the same batch, and the
  metrics the row-block kernel accumulates itself (``series=False``).

The serial and the multi-threaded simulation kernels must agree bit for bit, batched kernels
must treat rows independently (a row alone = the same row in a batch), and a second process
must load the kernels from numba's on-disk cache instead of compiling (slow-marked).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidgym.systems.delta import robot as dp

_SCRIPTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts")
_SCRIPT = textwrap.dedent(
    """
    import json, sys
    from dataclasses import replace
    import numpy as np
    from pidgym import jit
    from pidgym.systems.delta import robot as dp
    from pidgym.systems.delta.scenarios import make_scenario
    from pidgym.systems.delta.episode import evaluate_delta, gains_from_vectors
    from pidgym.systems.delta.episode import numpy_tracking_metrics
    from pidgym.systems.delta import simulate as sd
    from pidgym.systems.delta.path import Waypoints
    sys.path.insert(0, "SCRIPTS_DIR")
    import delta_row_kernels as previous

    out = {"compiled": jit.is_compiled()}

    # ---- plant kernels on random states
    rng = np.random.default_rng(11)
    n = 12
    P = np.column_stack(
        [rng.uniform(-.25, .25, n), rng.uniform(-.25, .25, n), rng.uniform(-.8, -.45, n)]
    )
    P[0] = [3.0, 0.0, -0.6]     # unreachable
    P[1] = [0.0, 0.0, 0.1]      # above the base
    params = [dp.DeltaParams.table_i(), dp.DeltaParams.table_v(torque_limit=2.0),
              dp.DeltaParams.table_i(gravity_lumping="consistent", m4=0.4)]
    pv = dp.stack_params(params * (n // 3), n)
    th = dp.ik_k(P, pv)
    th[0] = [0.1, 0.2, 0.3]
    th[1] = [np.nan, 0.2, 0.3]  # non-finite input
    w = rng.normal(scale=3.0, size=(n, 3))
    tau = rng.normal(scale=5.0, size=(n, 3))
    M, c, N = dp.dynamics_terms_k(th, w, pv)
    Pk, Jk, Xd, jd = dp.kinematics_k(th, w, pv)
    out.update({
        "ik": dp.ik_k(P, pv), "fk": dp.fk_k(th, pv), "J": dp.jacobian_k(th, pv),
        "J_pose": dp.jacobian_from_pose_k(th, dp.fk_k(th, pv), pv),
        "kin_P": Pk, "kin_J": Jk, "kin_Xd": Xd, "kin_jd": jd,
        "M": M, "c": c, "N": N, "Mk": dp.mass_matrix_k(th, pv),
        "ck": dp.coriolis_k(th, w, pv), "Nk": dp.gravity_k(th, pv),
        "acc": dp.forward_dynamics_k(th, w, tau, pv),
        "acc_ext": dp.forward_dynamics_ext_k(th, w, tau, 0.3 * tau, pv),
        "clip": dp.clip_torque_k(tau, pv),
        "rates": np.stack(dp.ik_rates_k(P, w, tau, pv)),
        "inv3": dp.inv3_k(M), "solve3": dp.solve3_k(M, tau),
    })

    # ---- whole short episodes
    path = Waypoints(
        times=[0.0, 0.15, 0.3],
        points=[[0.0, 0.0, -0.508], [0.05, 0.0, -0.6], [0.0, 0.03, -0.55]],
    )
    x = np.array([
        [1853.4, 1.73, 0.0413],
        [900.0, 0.5, 0.02],
        [3000.0, 5.0, 0.06],
        [9000.0, 0.02, 0.9],     # diverges
        [50.0, 100.0, 1e-4],     # sluggish
        [1500.0, 2.0, 0.03],
    ])
    seeds = np.arange(100, 100 + x.shape[0])
    cases = {
        "robust": dict(plant=dp.DeltaParams.table_v(torque_limit=12.0)),  # saturates
        "payload": dict(delay_steps=1, substeps=2, disturbance_phase="shifted",
                        disturbance_amplitude=(0.5, 0.3, 0.2), noise_deg=0.05),
        "nominal": dict(),
    }
    for name, over in cases.items():
        sc = make_scenario(name, waypoints=path, disturbance_window=(0.05, 0.25), **over)
        g = gains_from_vectors(x)
        run = sd.simulate_delta(g, sc, seeds, parallel=False)
        out[f"{name}_theta"] = run.theta
        out[f"{name}_tau"] = run.tau
        out[f"{name}_div"] = run.div_step
        if jit.is_compiled():
            par = sd.simulate_delta(g, sc, seeds, parallel=True)
            out[f"{name}_parallel_bitwise"] = bool(
                np.array_equal(par.theta, run.theta, equal_nan=True)
                and np.array_equal(par.tau, run.tau, equal_nan=True)
                and np.array_equal(par.div_step, run.div_step)
            )
            old = previous.simulate_delta_scalar(g, sc, seeds)
            out[f"{name}_scalar_bitwise"] = bool(
                np.array_equal(old.theta, run.theta, equal_nan=True)
                and np.array_equal(old.tau, run.tau, equal_nan=True)
                and np.array_equal(old.div_step, run.div_step)
            )
        lean = sd.simulate_delta(g, sc, seeds, series=False)
        out[f"{name}_lean_div"] = lean.div_step
        for k, v in lean.metrics.items():
            out[f"{name}_inkernel_{k}"] = v
        pvp = dp.stack_params([sc.plant] * x.shape[0], x.shape[0])
        for k, v in run.tracking_metrics(pvp).items():
            out[f"{name}_kernel_{k}"] = v
        for k, v in numpy_tracking_metrics(run, [sc] * x.shape[0]).items():
            out[f"{name}_numpy_{k}"] = v
        ev = evaluate_delta(g, [sc] * x.shape[0], seeds, spec=None)
        out[f"{name}_cost"] = ev.cost
        for k in ("rms_joint_deg", "rms_cartesian_mm", "max_cartesian_mm", "peak_torque_nm"):
            out[f"{name}_{k}"] = ev.metrics[k]

    def enc(v):
        if isinstance(v, bool):
            return v
        return np.asarray(v, dtype=float).tolist()

    json.dump({k: enc(v) for k, v in out.items()}, sys.stdout)
    """
)


def _run(pure: bool) -> dict:
    env = dict(os.environ)
    env["PIDGYM_PURE_NUMPY"] = "1" if pure else "0"
    res = subprocess.run(
        [sys.executable, "-c", _SCRIPT.replace("SCRIPTS_DIR", _SCRIPTS)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-4000:]
    return json.loads(res.stdout)


@pytest.fixture(scope="module")
def outputs() -> tuple[dict, dict]:
    return _run(pure=True), _run(pure=False)


def _close(a: np.ndarray, b: np.ndarray, key: str) -> None:
    """Same NaN pattern, and ``|a - b| <= 1e-10 (|b| + 1e-6 max|b|)`` elementwise.

    The small floor (1e-6 of the array's scale) only matters for entries that cross zero
    (a torque changing sign), where a purely relative test is meaningless.
    """
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=key)
    m = ~np.isnan(b)
    if not m.any():
        return
    scale = float(np.max(np.abs(b[m])))
    tol = 1e-10 * (np.abs(b[m]) + 1e-6 * scale)
    err = np.abs(a[m] - b[m])
    assert np.all(err <= tol), f"{key}: max |diff| {err.max():.3e} exceeds 1e-10 relative"


def test_reference_is_pure_and_other_is_compiled(outputs):
    pure, comp = outputs
    assert pure["compiled"] is False
    assert comp["compiled"] is True


def test_compiled_equals_pure_numpy_reference(outputs):
    pure, comp = outputs
    keys = [k for k in pure if k != "compiled"]
    assert set(keys) <= set(comp)
    for key in keys:
        _close(np.array(comp[key], dtype=float), np.array(pure[key], dtype=float), key)


def test_episodes_include_divergence_saturation_and_full_rows(outputs):
    pure, _ = outputs
    assert np.all(np.array(pure["robust_div"]) == -1)
    tau = np.array(pure["robust_tau"], dtype=float)
    assert np.sum(np.abs(tau) == 12.0) > 100, "the torque limit must be hit (anti-windup path)"
    for name in ("payload", "nominal"):
        div = np.array(pure[f"{name}_div"], dtype=int)
        assert div[3] >= 0, f"{name}: the aggressive row must diverge"
        assert np.all(div[[0, 1, 2, 5]] == -1), f"{name}: tuned rows must not diverge"
        theta = np.array(pure[f"{name}_theta"], dtype=float)
        assert np.all(np.isnan(theta[3, div[3] :])) and np.all(np.isfinite(theta[3, : div[3]]))
        assert np.all(np.isfinite(theta[[0, 1, 2, 4, 5]]))


def test_parallel_kernel_is_bitwise_serial(outputs):
    _, comp = outputs
    for name in ("robust", "payload", "nominal"):
        assert comp[f"{name}_parallel_bitwise"] is True, name


def test_row_block_kernel_is_bitwise_the_previous_row_kernel(outputs):
    """The SIMD row-block kernel (in-kernel noise) reproduces the one-row kernel with the
    noise pre-drawn by numpy, bit for bit, and its in-kernel metrics equal the metrics of the
    logs (diverged rows: same divergence step)."""
    pure, comp = outputs
    for name in ("robust", "payload", "nominal"):
        assert comp[f"{name}_scalar_bitwise"] is True, name
        for src in (pure, comp):
            div = np.array(src[f"{name}_div"])
            np.testing.assert_array_equal(np.array(src[f"{name}_lean_div"]), div)
            ok = div < 0
            for k in (
                "rms_joint_deg",
                "max_joint_deg",
                "rms_cartesian_mm",
                "max_cartesian_mm",
                "iae_joint_deg_s",
                "ise_joint_deg2_s",
                "peak_torque_nm",
                "rms_torque_nm",
            ):
                a = np.array(src[f"{name}_inkernel_{k}"], dtype=float)[ok]
                b = np.array(src[f"{name}_kernel_{k}"], dtype=float)[ok]
                _close(a, b, f"{name} {k} in-kernel vs logs")


def test_compiled_metrics_kernel_equals_numpy_metrics(outputs):
    """``DeltaRun.tracking_metrics`` (one compiled pass) equals the numpy metrics, and the
    task's metrics are those values."""
    pure, comp = outputs
    for name in ("robust", "payload", "nominal"):
        for k in ("rms_joint_deg", "rms_cartesian_mm", "max_cartesian_mm", "peak_torque_nm"):
            for src in (pure, comp):
                a = np.array(src[f"{name}_kernel_{k}"], dtype=float)
                b = np.array(src[f"{name}_numpy_{k}"], dtype=float)
                _close(a, b, f"{name} {k} kernel vs numpy")
                ok = np.array(src[f"{name}_div"]) < 0  # the task reports diverged rows as NaN
                task = np.array(src[f"{name}_{k}"], dtype=float)
                _close(task[ok], b[ok], f"{name} {k} task")
                assert np.all(np.isnan(task[~ok]))
        for src in (pure, comp):
            for k in ("max_joint_deg", "iae_joint_deg_s", "ise_joint_deg2_s", "rms_torque_nm"):
                a = np.array(src[f"{name}_kernel_{k}"], dtype=float)
                b = np.array(src[f"{name}_numpy_{k}"], dtype=float)
                _close(a, b, f"{name} {k} kernel vs numpy")


_CACHE_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from pidgym import jit
    from pidgym.systems.delta.scenarios import make_scenario
    from pidgym.systems.delta.episode import gains_from_vectors
    from pidgym.systems.delta.robot import stack_params
    from pidgym.systems.delta import simulate as sd
    from pidgym.systems.delta.path import Waypoints

    path = Waypoints(times=[0.0, 0.05], points=[[0.0, 0.0, -0.508], [0.01, 0.0, -0.52]])
    sc = make_scenario("robust", waypoints=path)
    g = gains_from_vectors(np.array([[1853.4, 1073.7, 0.0413]] * 2))
    run = sd.simulate_delta(g, sc, [0, 1], parallel=False)
    sd.simulate_delta(g, sc, [0, 1], parallel=True)
    run.tracking_metrics(stack_params(sc.plant, 2))  # two rows: threads
    one = sd.simulate_delta(gains_from_vectors(np.array([[1853.4, 1073.7, 0.0413]])), sc, [0])
    one.tracking_metrics(stack_params(sc.plant, 1))  # one row: serial
    out = {"aware": jit.DEPENDENCY_AWARE_CACHE}
    from pidgym.systems.delta import block as db
    KERNELS = ("run_blocks_k", "run_blocks_parallel_k", "tracking_metrics_k",
               "tracking_metrics_parallel_k")
    for name in KERNELS:
        st = getattr(db if "blocks" in name else sd, name).stats
        out[name] = [sum(st.cache_hits.values()), sum(st.cache_misses.values())]
    json.dump(out, sys.stdout)
    """
)


_CACHED_KERNELS = (
    "run_blocks_k",
    "run_blocks_parallel_k",
    "tracking_metrics_k",
    "tracking_metrics_parallel_k",
)


@pytest.mark.slow
def test_second_process_loads_the_kernels_from_the_cache(tmp_path):
    """``cache=True`` works from a clean cache: one process compiles, the next one loads."""
    env = dict(os.environ, PIDGYM_PURE_NUMPY="0", NUMBA_CACHE_DIR=str(tmp_path))

    def run() -> dict:
        res = subprocess.run(
            [sys.executable, "-c", _CACHE_SCRIPT], env=env, capture_output=True, text=True,
            timeout=600,
        )  # fmt: skip
        assert res.returncode == 0, res.stderr[-4000:]
        return json.loads(res.stdout)

    cold = run()
    warm = run()
    assert cold["aware"] is True and warm["aware"] is True
    for name in _CACHED_KERNELS:
        assert cold[name] == [0, 1], (name, cold[name])
        assert warm[name] == [1, 0], (name, warm[name])


# ----------------------------------------------------------------------------- batch independence
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 6))
def test_batched_plant_kernels_treat_rows_independently(seed, n):
    """Row ``i`` of a batched kernel call equals the call on row ``i`` alone (bit for bit)."""
    rng = np.random.default_rng(seed)
    P = np.column_stack(
        [rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.9, -0.4, n)]
    )
    masses = rng.uniform(0.05, 0.6, size=(n, 5))
    params = [
        dp.DeltaParams(m1=m[0], m1j=m[1], m2=m[2], m3=m[3], m4=m[4], torque_limit=5.0)
        for m in masses
    ]
    pv = dp.stack_params(params, n)
    th = dp.ik_k(P, pv)  # may contain NaN rows (unreachable): they must stay per-row
    w = rng.normal(scale=2.0, size=(n, 3))
    tau = rng.normal(scale=6.0, size=(n, 3))
    acc = dp.forward_dynamics_ext_k(th, w, tau, 0.2 * tau, pv)
    M, c, N = dp.dynamics_terms_k(th, w, pv)
    for i in range(n):
        s = slice(i, i + 1)
        np.testing.assert_array_equal(
            dp.forward_dynamics_ext_k(th[s], w[s], tau[s], 0.2 * tau[s], pv[s])[0], acc[i]
        )
        Mi, ci, Ni = dp.dynamics_terms_k(th[s], w[s], pv[s])
        np.testing.assert_array_equal(Mi[0], M[i])
        np.testing.assert_array_equal(ci[0], c[i])
        np.testing.assert_array_equal(Ni[0], N[i])


def test_simulated_rows_do_not_depend_on_the_rest_of_the_batch():
    """An episode row is the same alone, in a serial batch and in a threaded batch."""
    from pidgym.systems.delta import simulate as sd
    from pidgym.systems.delta.episode import gains_from_vectors
    from pidgym.systems.delta.path import Waypoints
    from pidgym.systems.delta.scenarios import make_scenario

    path = Waypoints(times=[0.0, 0.1], points=[[0.0, 0.0, -0.508], [0.03, -0.02, -0.56]])
    sc = make_scenario("robust", waypoints=path, disturbance_window=(0.02, 0.08))
    x = np.array([[1853.4, 1073.7, 0.0413], [9000.0, 0.02, 0.9], [700.0, 3.0, 0.02]])
    seeds = np.array([5, 6, 7])
    batch = sd.simulate_delta(gains_from_vectors(x), sc, seeds, parallel=True)
    assert batch.div_step[1] >= 0 and batch.div_step[0] == -1
    for i in range(3):
        one = sd.simulate_delta(gains_from_vectors(x[i : i + 1]), sc, seeds[i : i + 1])
        np.testing.assert_array_equal(one.theta[0], batch.theta[i])
        np.testing.assert_array_equal(one.tau[0], batch.tau[i])
        assert one.div_step[0] == batch.div_step[i]
